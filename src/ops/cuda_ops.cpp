#include "ops/cuda_ops.h"

#include "core/error.h"

#ifdef SW_WITH_CUDA
#include <c10/cuda/CUDAException.h>
#include <c10/cuda/CUDAStream.h>

#include "ops/cuda_kernels.h"
#endif

namespace sw::ops {

#ifdef SW_WITH_CUDA
bool cuda_kernels_compiled() { return true; }

namespace {

cuda::LevelPtrs level_ptrs(const std::vector<torch::Tensor>& feats) {
  SW_CHECK(!feats.empty() && feats.size() <= static_cast<size_t>(cuda::kMaxLevels), "msmv_sampling_cuda: 1..",
           cuda::kMaxLevels, " levels, got ", feats.size());
  cuda::LevelPtrs p{};
  p.levels = static_cast<int>(feats.size());
  for (size_t l = 0; l < feats.size(); ++l) {
    p.data[l] = feats[l].data_ptr<float>();
    p.h[l] = static_cast<int>(feats[l].size(2));
    p.w[l] = static_cast<int>(feats[l].size(3));
  }
  return p;
}

class MsmvSamplingFn : public torch::autograd::Function<MsmvSamplingFn> {
 public:
  static torch::Tensor forward(torch::autograd::AutogradContext* ctx, torch::Tensor loc, torch::Tensor w,
                               torch::Tensor f0, torch::Tensor f1, torch::Tensor f2, torch::Tensor f3, int64_t levels) {
    std::vector<torch::Tensor> feats{f0, f1, f2, f3};
    feats.resize(static_cast<size_t>(levels));
    for (auto& f : feats) f = f.contiguous();
    loc = loc.contiguous();
    w = w.contiguous();
    const int bk = static_cast<int>(loc.size(0)), q = static_cast<int>(loc.size(1)), p = static_cast<int>(loc.size(2));
    const int nv = static_cast<int>(feats[0].size(1)), c = static_cast<int>(feats[0].size(4));
    auto out = torch::empty({bk, q, c, p}, feats[0].options());
    cuda::msmv_sampling_forward(level_ptrs(feats), loc.data_ptr<float>(), w.data_ptr<float>(), out.data_ptr<float>(), bk,
                                nv, q, p, c, c10::cuda::getCurrentCUDAStream().stream());
    ctx->save_for_backward({loc, w, f0, f1, f2, f3});
    ctx->saved_data["levels"] = levels;
    return out;
  }
  static torch::autograd::tensor_list backward(torch::autograd::AutogradContext* ctx,
                                               torch::autograd::tensor_list grads) {
    auto s = ctx->get_saved_variables();
    const int64_t levels = ctx->saved_data["levels"].toInt();
    auto loc = s[0], w = s[1];
    std::vector<torch::Tensor> feats(s.begin() + 2, s.begin() + 2 + levels);
    for (auto& f : feats) f = f.contiguous();
    auto g = grads[0].contiguous();
    const int bk = static_cast<int>(loc.size(0)), q = static_cast<int>(loc.size(1)), p = static_cast<int>(loc.size(2));
    const int nv = static_cast<int>(feats[0].size(1)), c = static_cast<int>(feats[0].size(4));
    auto gloc = torch::zeros_like(loc), gw = torch::zeros_like(w);
    std::vector<torch::Tensor> gf;
    cuda::LevelGradPtrs gp{};
    for (int64_t l = 0; l < levels; ++l) {
      gf.push_back(torch::zeros_like(feats[static_cast<size_t>(l)]));
      gp.data[l] = gf.back().data_ptr<float>();
    }
    cuda::msmv_sampling_backward(level_ptrs(feats), loc.data_ptr<float>(), w.data_ptr<float>(), g.data_ptr<float>(), gp,
                                 gloc.data_ptr<float>(), gw.data_ptr<float>(), bk, nv, q, p, c,
                                 c10::cuda::getCurrentCUDAStream().stream());
    torch::autograd::tensor_list out{gloc, gw};
    for (int64_t l = 0; l < 4; ++l) out.push_back(l < levels ? gf[static_cast<size_t>(l)] : torch::Tensor());
    out.push_back(torch::Tensor());
    return out;
  }
};

}  // namespace

torch::Tensor msmv_sampling_cuda(const std::vector<torch::Tensor>& feats, const torch::Tensor& locations,
                                 const torch::Tensor& weights) {
  SW_CHECK(locations.is_cuda() && locations.scalar_type() == torch::kFloat, "msmv_sampling_cuda: float32 CUDA tensors");
  std::vector<torch::Tensor> f = feats;
  const int64_t levels = static_cast<int64_t>(f.size());
  SW_CHECK(levels >= 1 && levels <= 4, "msmv_sampling_cuda: 1..4 levels, got ", levels);
  while (f.size() < 4) f.push_back(f[0]);  // placeholders, ignored by the kernel
  return MsmvSamplingFn::apply(locations, weights, f[0], f[1], f[2], f[3], levels);
}

std::pair<torch::Tensor, torch::Tensor> nearest_neighbor_cuda(const torch::Tensor& query, const torch::Tensor& ref) {
  SW_CHECK(query.is_cuda() && ref.is_cuda(), "nearest_neighbor_cuda: CUDA tensors expected");
  auto q = query.to(torch::kFloat).contiguous(), r = ref.to(torch::kFloat).contiguous();
  SW_CHECK(q.size(0) == 0 || r.size(0) > 0, "nearest_neighbor_cuda: empty reference set for ", q.size(0), " queries");
  auto index = torch::zeros({q.size(0)}, q.options().dtype(torch::kLong));
  auto dist = torch::empty({q.size(0)}, q.options());
  cuda::nearest_neighbor(q.data_ptr<float>(), q.size(0), r.data_ptr<float>(), r.size(0), index.data_ptr<int64_t>(),
                         dist.data_ptr<float>(), c10::cuda::getCurrentCUDAStream().stream());
  return {index, dist};
}
std::pair<torch::Tensor, torch::Tensor> nearest_neighbor_grid_cuda(const torch::Tensor& query, const torch::Tensor& ref) {
  SW_CHECK(query.is_cuda() && ref.device() == query.device(), "nearest_neighbor_grid_cuda: CUDA tensors on one device");
  SW_CHECK(query.dim() == 2 && query.size(1) == 3 && ref.dim() == 2 && ref.size(1) == 3,
           "nearest_neighbor_grid_cuda: expected (N, 3) and (M, 3), got ", query.sizes(), " and ", ref.sizes());
  auto q = query.to(torch::kFloat).contiguous(), r = ref.to(torch::kFloat).contiguous();
  const int64_t n = q.size(0), m = r.size(0);
  SW_CHECK(n == 0 || m > 0, "nearest_neighbor_grid_cuda: empty reference set for ", n, " queries");
  SW_CHECK(m < (int64_t{1} << 31), "nearest_neighbor_grid_cuda: at most 2^31 - 1 reference points, got ", m);
  auto index = torch::zeros({n}, q.options().dtype(torch::kLong));
  auto dist = torch::empty({n}, q.options());
  if (n == 0) return {index, dist};
  constexpr int64_t kMaxCells = int64_t{1} << 21;
  const auto stream = c10::cuda::getCurrentCUDAStream().stream();
  const torch::Tensor lo = r.amin(0), hi = r.amax(0);  // NaN propagates: the params kernel then picks brute force
  torch::Tensor params = torch::empty({static_cast<int64_t>(sizeof(cuda::NnGridParams))}, q.options().dtype(torch::kUInt8));
  auto* pp = reinterpret_cast<cuda::NnGridParams*>(params.data_ptr<uint8_t>());
  cuda::nn_grid_params(lo.data_ptr<float>(), hi.data_ptr<float>(), m, kMaxCells, pp, stream);
  torch::Tensor cell_id = torch::empty({m}, q.options().dtype(torch::kLong));
  cuda::nn_cell_ids(r.data_ptr<float>(), m, pp, cell_id.data_ptr<int64_t>(), stream);
  // counting sort by cell: start[c] = points in cells < c; the order within a cell does not matter (the search
  // breaks ties by the original row explicitly)
  torch::Tensor counts = torch::zeros({kMaxCells + 1}, cell_id.options());
  counts.index_add_(0, cell_id + 1, torch::ones_like(cell_id));
  const torch::Tensor start = counts.cumsum(0);
  const torch::Tensor order = std::get<1>(cell_id.sort());
  const torch::Tensor sorted = r.index_select(0, order).contiguous();
  const torch::Tensor ids = order.to(torch::kInt);
  cuda::nn_grid_query(q.data_ptr<float>(), n, r.data_ptr<float>(), m, sorted.data_ptr<float>(), ids.data_ptr<int>(),
                      start.data_ptr<int64_t>(), pp, index.data_ptr<int64_t>(), dist.data_ptr<float>(), stream);
  C10_CUDA_KERNEL_LAUNCH_CHECK();
  return {index, dist};
}

static_assert(cuda::kMaxVoxelClasses == kVoxelizeCudaMaxClasses, "one class limit for the kernel and its callers");

torch::Tensor voxelize_cuda(const torch::Tensor& logits, const torch::Tensor& points_norm, const torch::Tensor& thr,
                            const VoxelizeParams& params) {
  SW_CHECK(logits.is_cuda() && points_norm.device() == logits.device() && thr.device() == logits.device(),
           "voxelize_cuda: logits, points and thresholds on one CUDA device, got ", logits.device(), ", ",
           points_norm.device(), ", ", thr.device());
  SW_CHECK(logits.dim() == 3 && points_norm.dim() == 3 && points_norm.size(2) == 3 &&
               logits.size(0) == points_norm.size(0) && logits.size(1) == points_norm.size(1),
           "voxelize_cuda: expected logits (Q, R, C) and points (Q, R, 3), got ", logits.sizes(), " and ",
           points_norm.sizes());
  const int64_t c = logits.size(2);
  SW_CHECK(c >= 1 && c <= cuda::kMaxVoxelClasses, "voxelize_cuda: 1..", cuda::kMaxVoxelClasses, " classes, got ", c);
  SW_CHECK(thr.dim() == 1 && thr.size(0) == c && thr.scalar_type() == torch::kFloat, "voxelize_cuda: ", c,
           " float32 thresholds expected, got ", thr.sizes(), " ", thr.scalar_type());
  cuda::VoxelGridParams g{};
  for (int a = 0; a < 3; ++a) {
    // the float32 scalars the ATen path multiplies and adds with (double scalars cast to the tensor's type)
    g.range[a] = static_cast<float>(params.pc_range[a + 3] - params.pc_range[a]);
    g.pmin[a] = static_cast<float>(params.pc_range[a]);
    SW_CHECK(params.dims[a] > 0 && params.dims[a] < (int64_t{1} << 20), "voxelize_cuda: grid size ", params.dims[a],
             " on axis ", a);
    g.dims[a] = static_cast<int>(params.dims[a]);
  }
  g.voxel_size = static_cast<float>(params.voxel_size);
  g.spread_thr = static_cast<float>(params.spread_thr);
  g.ctr_dist_thr = static_cast<float>(params.ctr_dist_thr);
  g.padding = params.padding;
  const auto l = logits.to(torch::kFloat).contiguous(), p = points_norm.to(torch::kFloat).contiguous();
  const auto t = thr.contiguous();
  const int64_t nvox = params.dims[0] * params.dims[1] * params.dims[2];
  auto occ = torch::zeros({nvox, c}, l.options());
  auto dilated = params.padding ? torch::empty({nvox, c}, l.options()) : torch::Tensor();
  auto labels = torch::empty({params.dims[0], params.dims[1], params.dims[2]}, l.options().dtype(torch::kUInt8));
  const auto stream = c10::cuda::getCurrentCUDAStream().stream();
  cuda::voxelize_points(l.data_ptr<float>(), p.data_ptr<float>(), static_cast<int>(l.size(0)),
                        static_cast<int>(l.size(1)), static_cast<int>(c), t.data_ptr<float>(), g,
                        occ.data_ptr<float>(), stream);
  cuda::voxelize_close_and_label(occ.data_ptr<float>(), params.padding ? dilated.data_ptr<float>() : nullptr,
                                 t.data_ptr<float>(), static_cast<int>(c), g, labels.data_ptr<uint8_t>(), stream);
  C10_CUDA_KERNEL_LAUNCH_CHECK();
  return labels;
}
#else
bool cuda_kernels_compiled() { return false; }
torch::Tensor voxelize_cuda(const torch::Tensor&, const torch::Tensor&, const torch::Tensor&, const VoxelizeParams&) {
  SW_THROW(Error, "voxelize_cuda: this build has no CUDA kernels");
}
torch::Tensor msmv_sampling_cuda(const std::vector<torch::Tensor>&, const torch::Tensor&, const torch::Tensor&) {
  SW_THROW(Error, "msmv_sampling_cuda: this build has no CUDA kernels");
}
std::pair<torch::Tensor, torch::Tensor> nearest_neighbor_cuda(const torch::Tensor&, const torch::Tensor&) {
  SW_THROW(Error, "nearest_neighbor_cuda: this build has no CUDA kernels");
}
std::pair<torch::Tensor, torch::Tensor> nearest_neighbor_grid_cuda(const torch::Tensor&, const torch::Tensor&) {
  SW_THROW(Error, "nearest_neighbor_grid_cuda: this build has no CUDA kernels");
}
#endif

}  // namespace sw::ops
