// get_occ (docs/model.md §9, docs/data-eval.md §5.3). Follows the reference op by op so that results match bit for
// bit where the same float32 ops are used (e.g. 0.1 / rho is computed as reciprocal(rho) * 0.1 like Python's
// scalar / tensor, and the voxel index uses floor division, not floor(a / b)).
#include "eval/voxelize.h"

#include <cmath>
#include <map>
#include <mutex>
#include <sstream>

#include "core/error.h"
#include "eval/eval_config.h"
#include "ops/cuda_ops.h"

namespace sw {

namespace {
constexpr int64_t kManmade = 15;
constexpr int64_t kVegetation = 16;

// Euclidean norm over the last axis (what Python's torch.norm(x, dim=-1) dispatches to)
torch::Tensor norm_last(const torch::Tensor& x) {
  const std::vector<int64_t> last{-1};
  return at::linalg_vector_norm(x, 2, last);
}

// Small constant tensors (thresholds, grid origin, voxel size, grid size) per device and option values, made
// once: building them from host values is a host-to-device copy, which would stall every call on CUDA and is
// not allowed inside CUDA-graph capture.
struct VoxelConstants {
  torch::Tensor thr, pmin, vs, hi;
};

const VoxelConstants& constants_for(const VoxelizeOptions& opts, const torch::Device& device) {
  static std::mutex mu;
  static std::map<std::string, VoxelConstants> cache;
  std::ostringstream key;
  key.precision(17);
  key << device << '|' << opts.voxel_size;
  for (double v : opts.pc_range) key << ',' << v;
  key << '|';
  for (double v : opts.score_thr) key << ',' << v;
  std::lock_guard<std::mutex> lock(mu);
  auto it = cache.find(key.str());
  if (it != cache.end()) return it->second;
  VoxelConstants c;
  std::vector<float> t(opts.score_thr.begin(), opts.score_thr.end());
  c.thr = torch::tensor(t, torch::dtype(torch::kFloat32)).to(device);
  c.pmin = torch::tensor({static_cast<float>(opts.pc_range[0]), static_cast<float>(opts.pc_range[1]),
                          static_cast<float>(opts.pc_range[2])}, torch::kFloat32).to(device);
  c.vs = torch::full({3}, static_cast<float>(opts.voxel_size), torch::dtype(torch::kFloat32)).to(device);
  const auto dims = opts.grid_dims();
  c.hi = torch::tensor({dims[0], dims[1], dims[2]}, torch::kLong).to(device);
  return cache.emplace(key.str(), c).first->second;
}

void check_pair(const torch::Tensor& scores, const torch::Tensor& points, const char* what) {
  SW_CHECK(scores.dim() == 3 && points.dim() == 3 && points.size(2) == 3 && scores.size(0) == points.size(0) &&
               scores.size(1) == points.size(1),
           what, ": expected scores (Q, R, C) and points (Q, R, 3), got ", scores.sizes(), " and ", points.sizes());
}
}  // namespace

VoxelizeOptions VoxelizeOptions::from_config(const std::vector<double>& pc_range, double voxel_size,
                                             const EvalConfig& eval) {
  VoxelizeOptions o;
  SW_CHECK(pc_range.size() == 6, "model.pc_range needs 6 values, got ", pc_range.size());
  for (size_t i = 0; i < 6; ++i) o.pc_range[i] = pc_range[i];
  o.voxel_size = voxel_size;
  o.score_thr = eval.score_thr;
  o.ctr_dist_thr = eval.ctr_dist_thr;
  o.spread_thr = eval.spread_thr;
  o.padding = eval.padding;
  o.validate();
  return o;
}

std::array<int64_t, 3> VoxelizeOptions::grid_dims() const {
  std::array<int64_t, 3> d{};
  for (int a = 0; a < 3; ++a) d[a] = std::llround((pc_range[a + 3] - pc_range[a]) / voxel_size);
  return d;
}

void VoxelizeOptions::validate() const {
  for (int a = 0; a < 3; ++a)
    if (!(pc_range[a + 3] > pc_range[a]))
      SW_THROW(ConfigError, "voxelisation: pc_range axis ", a, " is empty (", pc_range[a], " .. ", pc_range[a + 3], ")");
  if (!(voxel_size > 0)) SW_THROW(ConfigError, "voxelisation: voxel_size must be > 0, got ", voxel_size);
  if (score_thr.empty() || score_thr.size() > 255)
    SW_THROW(ConfigError, "voxelisation: score_thr needs 1..255 values (one per class), got ", score_thr.size());
}

torch::Tensor threshold_tensor(const VoxelizeOptions& opts, const torch::Device& device) {
  return constants_for(opts, device).thr;
}

torch::Tensor spread_suppress(const torch::Tensor& scores, const torch::Tensor& points_norm, double spread_thr) {
  check_pair(scores, points_norm, "spread_suppress");
  const torch::Tensor centre = points_norm.mean(1, /*keepdim=*/true);
  const torch::Tensor rho = norm_last(points_norm - centre);  // (Q, R)
  // reference: s[mask] * clamp(thr / rho[mask], max=1); rho = 0 gives inf -> 1
  const torch::Tensor factor = torch::clamp_max(rho.reciprocal() * spread_thr, 1.0).unsqueeze(-1);
  torch::Tensor s = scores;
  for (int64_t cls : {kManmade, kVegetation}) {
    if (cls >= s.size(2)) continue;
    const torch::Tensor mask = (s.argmax(-1) == cls).unsqueeze(-1);  // argmax recomputed after the 15 pass
    s = torch::where(mask, s * factor, s);
  }
  return s;
}

torch::Tensor decode_points(const torch::Tensor& points_norm, const std::array<double, 6>& pc_range) {
  std::vector<torch::Tensor> axes;
  for (int64_t a = 0; a < 3; ++a)
    axes.push_back(points_norm.select(-1, a) * (pc_range[a + 3] - pc_range[a]) + pc_range[a]);
  return torch::stack(axes, -1);
}

torch::Tensor point_keep_mask(const torch::Tensor& scores, const torch::Tensor& points_m, const torch::Tensor& thr,
                              double ctr_dist_thr) {
  check_pair(scores, points_m, "point_keep_mask");
  SW_CHECK(thr.dim() == 1 && thr.size(0) == scores.size(2), "point_keep_mask: ", thr.numel(),
           " thresholds for ", scores.size(2), " classes");
  const torch::Tensor centre = points_m.mean(1, true);
  const torch::Tensor dist = norm_last(points_m - centre);
  auto [max_score, arg] = scores.max(-1);
  return (dist < ctr_dist_thr).logical_and(max_score > thr.index_select(0, arg.flatten()).view_as(max_score));
}

torch::Tensor voxel_rows(const torch::Tensor& points_m, const VoxelizeOptions& opts) {
  SW_CHECK(points_m.dim() == 2 && points_m.size(1) == 3, "voxel_rows: expected points (P, 3), got ", points_m.sizes());
  const auto dims = opts.grid_dims();
  const VoxelConstants& k = constants_for(opts, points_m.device());
  const torch::Tensor idx =
      torch::div(points_m.to(torch::kFloat32) - k.pmin, k.vs, "floor").to(torch::kLong);  // (P, 3)
  const torch::Tensor inside = idx.ge(0).logical_and(idx.lt(k.hi)).all(-1);               // (P,)
  const torch::Tensor v = idx.select(1, 0) * (dims[1] * dims[2]) + idx.select(1, 1) * dims[2] + idx.select(1, 2);
  return torch::where(inside, v, torch::full_like(v, dims[0] * dims[1] * dims[2]));
}

torch::Tensor scatter_max_voxels(const torch::Tensor& points_m, const torch::Tensor& scores,
                                 const VoxelizeOptions& opts, const torch::Tensor& keep) {
  SW_CHECK(points_m.dim() == 2 && points_m.size(1) == 3 && scores.dim() == 2 && scores.size(0) == points_m.size(0),
           "scatter_max_voxels: expected points (P, 3) and scores (P, C), got ", points_m.sizes(), " and ",
           scores.sizes());
  const auto dims = opts.grid_dims();
  const int64_t c = scores.size(1);
  const int64_t nvox = dims[0] * dims[1] * dims[2];
  const auto fopt = torch::TensorOptions().dtype(torch::kFloat32).device(points_m.device());
  // Dropped and out-of-range points go to an extra dump row that is cut off afterwards: no boolean
  // compaction (host sync) needed.
  torch::Tensor row = voxel_rows(points_m, opts);
  if (keep.defined()) {
    SW_CHECK(keep.dim() == 1 && keep.size(0) == points_m.size(0), "scatter_max_voxels: keep mask ", keep.sizes(),
             " for ", points_m.size(0), " points");
    row = torch::where(keep.to(torch::kBool), row, torch::full_like(row, nvox));
  }
  torch::Tensor occ = torch::zeros({nvox + 1, c}, fopt);
  // amax with include_self over a zero volume == per-voxel max, since scores are probabilities (>= 0)
  occ = occ.scatter_reduce(0, row.unsqueeze(1).expand({row.size(0), c}), scores.to(torch::kFloat32), "amax",
                           /*include_self=*/true);
  return occ.narrow(0, 0, nvox).view({dims[0], dims[1], dims[2], c});
}

namespace {

// out[i] = op(x[i - 1], x[i], x[i + 1]) along `dim`, the border taking the two elements it has: a 3-wide max (or
// min) filter with max_pool3d's -inf padding, exactly (max and min are exact). Two in-place passes on a copy,
// without a (C, X, Y, Z) permute; about 3x faster than max_pool3d on the CPU for a 200 x 200 x 16 x 17 volume.
torch::Tensor box3(const torch::Tensor& x, int64_t dim, bool max) {
  torch::Tensor out = x.clone();
  const int64_t n = x.size(dim);
  if (n < 2) return out;
  torch::Tensor hi = out.narrow(dim, 1, n - 1), lo = out.narrow(dim, 0, n - 1);
  if (max) {
    at::maximum_out(hi, hi, x.narrow(dim, 0, n - 1));
    at::maximum_out(lo, lo, x.narrow(dim, 1, n - 1));
  } else {
    at::minimum_out(hi, hi, x.narrow(dim, 0, n - 1));
    at::minimum_out(lo, lo, x.narrow(dim, 1, n - 1));
  }
  return out;
}

}  // namespace

torch::Tensor close_and_restore(const torch::Tensor& occ, const torch::Tensor& thr) {
  SW_CHECK(occ.dim() == 4 && thr.dim() == 1 && occ.size(3) == thr.size(0),
           "close_and_restore: expected occ (X, Y, Z, C) and C thresholds, got ", occ.sizes(), " and ", thr.sizes());
  // closing = 3x3x3 dilation then 3x3x3 erosion per class (the reference's two max_pool3d calls), each a
  // separable product of three 1-D filters over X, Y, Z
  torch::Tensor closed = occ;
  for (int64_t d = 0; d < 3; ++d) closed = box3(closed, d, true);
  for (int64_t d = 0; d < 3; ++d) closed = box3(closed, d, false);
  auto [max_score, arg] = occ.max(-1);  // (X, Y, Z)
  const torch::Tensor keep = max_score > thr.index_select(0, arg.flatten()).view_as(max_score);
  return torch::where(keep.unsqueeze(-1), occ, closed);
}

torch::Tensor label_voxels(const torch::Tensor& occ, const torch::Tensor& thr) {
  SW_CHECK(occ.dim() == 4 && thr.dim() == 1 && occ.size(3) == thr.size(0),
           "label_voxels: expected occ (X, Y, Z, C) and C thresholds, got ", occ.sizes(), " and ", thr.sizes());
  const int64_t c = occ.size(3);
  const torch::Tensor occupied = (occ > thr).any(-1);
  const torch::Tensor label = occ.argmax(-1);
  return torch::where(occupied, label, torch::full_like(label, c)).to(torch::kUInt8);
}

torch::Tensor voxelize_occupancy(const torch::Tensor& logits, const torch::Tensor& points_norm,
                                 const VoxelizeOptions& opts) {
  opts.validate();
  check_pair(logits, points_norm, "voxelize_occupancy");
  SW_CHECK(logits.size(2) == opts.num_classes(), "voxelize_occupancy: logits have ", logits.size(2),
           " classes but score_thr has ", opts.num_classes(), " values");
  SW_CHECK(logits.device() == points_norm.device(), "voxelize_occupancy: logits on ", logits.device(),
           " but points on ", points_norm.device());
  torch::NoGradGuard no_grad;
  const torch::Tensor& thr = threshold_tensor(opts, logits.device());
  if (ops::use_cuda_kernel(opts.backend, logits.device()) && opts.num_classes() <= ops::kVoxelizeCudaMaxClasses) {
    ops::VoxelizeParams p;
    p.pc_range = opts.pc_range;
    p.voxel_size = opts.voxel_size;
    p.dims = opts.grid_dims();
    p.spread_thr = opts.spread_thr;
    p.ctr_dist_thr = opts.ctr_dist_thr;
    p.padding = opts.padding;
    return ops::voxelize_cuda(logits, points_norm, thr, p);  // the fused kernels (ops/voxelize_kernel.cu)
  }
  return voxelize_with_thresholds(logits, points_norm, opts, thr);
}

torch::Tensor voxelize_with_thresholds(const torch::Tensor& logits, const torch::Tensor& points_norm,
                                       const VoxelizeOptions& opts, const torch::Tensor& thr) {
  const torch::Tensor pts_n = points_norm.to(torch::kFloat32);
  torch::Tensor scores = torch::sigmoid(logits.to(torch::kFloat32));          // step 1
  scores = spread_suppress(scores, pts_n, opts.spread_thr);                    // step 2
  const torch::Tensor pts_m = decode_points(pts_n, opts.pc_range);            // step 3
  const torch::Tensor keep = point_keep_mask(scores, pts_m, thr, opts.ctr_dist_thr);
  const int64_t c = scores.size(2);
  torch::Tensor occ = scatter_max_voxels(pts_m.reshape({-1, 3}), scores.reshape({-1, c}), opts,  // step 4
                                         keep.reshape({-1}));
  if (opts.padding) occ = close_and_restore(occ, thr);                         // step 5
  return label_voxels(occ, thr);                                               // step 6
}

}  // namespace sw
