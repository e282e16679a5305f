// Exact 1-NN matching (docs/model.md §6.1). See nearest_neighbor.h for the semantics shared by both paths.
#include "ops/nearest_neighbor.h"

#include "ops/cuda_ops.h"
#include "ops/grid_search.h"

#include <ATen/Parallel.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <vector>

#include "core/error.h"

namespace sw {
namespace {

void check_inputs(const torch::Tensor& query, const torch::Tensor& ref, int64_t chunk) {
  SW_CHECK(query.defined() && ref.defined(), "nearest_neighbor: undefined input tensor");
  SW_CHECK(query.dim() == 2 && query.size(1) == 3, "nearest_neighbor: query must be (N, 3), got ", query.sizes());
  SW_CHECK(ref.dim() == 2 && ref.size(1) == 3, "nearest_neighbor: ref must be (M, 3), got ", ref.sizes());
  SW_CHECK(query.is_floating_point() && ref.is_floating_point(), "nearest_neighbor: points must be floating point, got ",
           query.scalar_type(), " and ", ref.scalar_type());
  SW_CHECK(query.device() == ref.device(), "nearest_neighbor: query on ", query.device(), " but ref on ", ref.device());
  SW_CHECK(query.size(0) == 0 || ref.size(0) > 0, "nearest_neighbor: ", query.size(0),
           " query points but an empty reference set");
  SW_CHECK(chunk >= 1, "nearest_neighbor: chunk must be >= 1, got ", chunk);
}

NearestNeighbor empty_result(const torch::Tensor& query) {
  auto opts = torch::TensorOptions().device(query.device());
  return {torch::zeros({0}, opts.dtype(torch::kLong)), torch::zeros({0}, opts.dtype(torch::kFloat))};
}

// ---- CPU kernel --------------------------------------------------------------------------------
// Eight float lanes (two SSE registers by default, one AVX register in the avx2 clone); kV vectors per
// group of query rows give the out-of-order core independent dependency chains.
typedef float V8f __attribute__((vector_size(32)));
typedef int32_t V8i __attribute__((vector_size(32)));
constexpr int kLanes = 8;
constexpr int kVecs = 2;
constexpr int kGroup = kLanes * kVecs;  // query rows processed together

#if defined(__x86_64__) && defined(__GNUC__) && !defined(__clang__)
#define SW_NN_CLONES __attribute__((target_clones("avx2", "default")))
#else
#define SW_NN_CLONES
#endif

// q{x,y,z}: kGroup query coordinates; r{x,y,z}: m reference coordinates (SoA). Reference rows are visited in
// ascending order and replaced only on d < best, so the lowest index wins ties. No FMA is available to
// either clone, so d is rounded exactly as (dx*dx + dy*dy) + dz*dz.
SW_NN_CLONES void nn_group(const float* qx, const float* qy, const float* qz, const float* rx, const float* ry,
                           const float* rz, int64_t m, int32_t* out_index, float* out_dist) {
  V8f ax[kVecs], ay[kVecs], az[kVecs], best[kVecs];
  V8i bi[kVecs];
  for (int v = 0; v < kVecs; ++v) {
    std::memcpy(&ax[v], qx + v * kLanes, sizeof(V8f));
    std::memcpy(&ay[v], qy + v * kLanes, sizeof(V8f));
    std::memcpy(&az[v], qz + v * kLanes, sizeof(V8f));
    best[v] = V8f{} + std::numeric_limits<float>::infinity();
    bi[v] = V8i{};
  }
  for (int64_t j = 0; j < m; ++j) {
    const float x = rx[j], y = ry[j], z = rz[j];
    const V8i jv = V8i{} + static_cast<int32_t>(j);
    for (int v = 0; v < kVecs; ++v) {
      const V8f dx = ax[v] - x, dy = ay[v] - y, dz = az[v] - z;
      const V8f d = (dx * dx + dy * dy) + dz * dz;
      const V8i lt = d < best[v];
      best[v] = lt ? d : best[v];
      bi[v] = lt ? jv : bi[v];
    }
  }
  for (int v = 0; v < kVecs; ++v) {
    std::memcpy(out_dist + v * kLanes, &best[v], sizeof(V8f));
    std::memcpy(out_index + v * kLanes, &bi[v], sizeof(V8i));
  }
}

}  // namespace

NearestNeighbor nearest_neighbor_cpu(const torch::Tensor& query, const torch::Tensor& ref, int64_t chunk) {
  check_inputs(query, ref, chunk);
  SW_CHECK(query.device().is_cpu(), "nearest_neighbor_cpu: tensors must be on the CPU, got ", query.device());
  SW_CHECK(ref.size(0) < (int64_t(1) << 31), "nearest_neighbor_cpu: at most 2^31 - 1 reference points, got ", ref.size(0));
  const int64_t n = query.size(0), m = ref.size(0);
  if (n == 0) return empty_result(query);

  // Structure-of-arrays copies: (3, N) and (3, M) float32.
  const torch::Tensor q = query.detach().to(torch::kFloat).t().contiguous();
  const torch::Tensor r = ref.detach().to(torch::kFloat).t().contiguous();
  const float* qp = q.data_ptr<float>();
  const float* rp = r.data_ptr<float>();
  torch::Tensor index = torch::empty({n}, torch::kLong);
  torch::Tensor dist = torch::empty({n}, torch::kFloat);
  int64_t* ip = index.data_ptr<int64_t>();
  float* dp = dist.data_ptr<float>();

  const int64_t groups = (n + kGroup - 1) / kGroup;
  const int64_t grain = std::max<int64_t>(1, chunk / kGroup);
  at::parallel_for(0, groups, grain, [&](int64_t g0, int64_t g1) {
    float bx[kGroup], by[kGroup], bz[kGroup], bd[kGroup];
    int32_t bidx[kGroup];
    for (int64_t g = g0; g < g1; ++g) {
      const int64_t s = g * kGroup;
      const int64_t cnt = std::min<int64_t>(kGroup, n - s);
      for (int64_t k = 0; k < kGroup; ++k) {
        const int64_t row = s + std::min(k, cnt - 1);  // pad the last group with copies of its last row
        bx[k] = qp[row];
        by[k] = qp[n + row];
        bz[k] = qp[2 * n + row];
      }
      nn_group(bx, by, bz, rp, rp + m, rp + 2 * m, m, bidx, bd);
      for (int64_t k = 0; k < cnt; ++k) {
        ip[s + k] = bidx[k];
        dp[s + k] = bd[k];
      }
    }
  });
  return {index, dist};
}

NearestNeighbor nearest_neighbor_blocked(const torch::Tensor& query, const torch::Tensor& ref, int64_t chunk) {
  check_inputs(query, ref, chunk);
  torch::NoGradGuard no_grad;
  const int64_t n = query.size(0), m = ref.size(0);
  if (n == 0) return empty_result(query);
  const torch::Tensor q = query.detach().to(torch::kFloat);
  const torch::Tensor r = ref.detach().to(torch::kFloat);
  const torch::Tensor rx = r.select(1, 0).unsqueeze(0), ry = r.select(1, 1).unsqueeze(0), rz = r.select(1, 2).unsqueeze(0);
  const int64_t rows = std::max<int64_t>(1, std::min<int64_t>(chunk, (int64_t(1) << 25) / m));
  std::vector<torch::Tensor> idx, dst;
  for (int64_t s = 0; s < n; s += rows) {
    const torch::Tensor qb = q.slice(0, s, std::min(n, s + rows));
    torch::Tensor dx = qb.select(1, 0).unsqueeze(1) - rx;
    torch::Tensor dy = qb.select(1, 1).unsqueeze(1) - ry;
    torch::Tensor dz = qb.select(1, 2).unsqueeze(1) - rz;
    torch::Tensor d = dx.mul_(dx);
    d.add_(dy.mul_(dy)).add_(dz.mul_(dz));  // (dx*dx + dy*dy) + dz*dz, as the CPU kernel
    // argmin would pick a NaN; the kernel never selects one (NaN < best is false), so map NaN to +inf.
    d.masked_fill_(d.isnan(), std::numeric_limits<double>::infinity());
    torch::Tensor i = d.argmin(1);  // first minimum on ties
    dst.push_back(d.gather(1, i.unsqueeze(1)).squeeze(1));
    idx.push_back(i);
  }
  return {torch::cat(idx), torch::cat(dst)};
}

namespace {

// The reference points bucketed into a uniform grid of cubic cells (counting sort by cell), coordinates SoA; the
// grid's shape, cells and shell walk are ops/grid_search.h, shared with the CUDA search.
struct PointGrid {
  ops::grid::GridShape shape;
  std::vector<int64_t> start;  // cell id -> first sorted point; size cells + 1
  std::vector<float> x, y, z;  // sorted by cell
  std::vector<int32_t> id;     // original row of each sorted point
};

constexpr int64_t kMaxCells = int64_t(1) << 22;

PointGrid build_grid(const float* r, int64_t m) {
  PointGrid g;
  double lo[3], hi[3];
  for (int a = 0; a < 3; ++a) lo[a] = hi[a] = r[a];
  for (int64_t j = 1; j < m; ++j)
    for (int a = 0; a < 3; ++a) {
      lo[a] = std::min<double>(lo[a], r[3 * j + a]);
      hi[a] = std::max<double>(hi[a], r[3 * j + a]);
    }
  g.shape = ops::grid::shape_from_box(lo, hi, m, kMaxCells);
  const int64_t cells = g.shape.dims[0] * g.shape.dims[1] * g.shape.dims[2];
  std::vector<int64_t> cell_id(static_cast<size_t>(m));
  g.start.assign(static_cast<size_t>(cells + 1), 0);
  for (int64_t j = 0; j < m; ++j) {
    cell_id[static_cast<size_t>(j)] = ops::grid::ref_cell_id(g.shape, r[3 * j], r[3 * j + 1], r[3 * j + 2]);
    ++g.start[static_cast<size_t>(cell_id[static_cast<size_t>(j)] + 1)];
  }
  for (int64_t c = 0; c < cells; ++c) g.start[static_cast<size_t>(c + 1)] += g.start[static_cast<size_t>(c)];
  std::vector<int64_t> fill(g.start.begin(), g.start.end() - 1);
  g.x.resize(static_cast<size_t>(m)), g.y.resize(static_cast<size_t>(m)), g.z.resize(static_cast<size_t>(m));
  g.id.resize(static_cast<size_t>(m));
  for (int64_t j = 0; j < m; ++j) {  // ascending j within each cell
    const size_t t = static_cast<size_t>(fill[static_cast<size_t>(cell_id[static_cast<size_t>(j)])]++);
    g.x[t] = r[3 * j], g.y[t] = r[3 * j + 1], g.z[t] = r[3 * j + 2];
    g.id[t] = static_cast<int32_t>(j);
  }
  return g;
}

// The shells of ops::grid::scan_shells around the query's cell; ties between equal distances go to the lower
// original index, as in the brute-force kernel.
void grid_query(const PointGrid& g, float qx, float qy, float qz, int64_t* out_index, float* out_dist) {
  const int64_t c[3] = {ops::grid::cell_of(g.shape, qx, 0), ops::grid::cell_of(g.shape, qy, 1),
                        ops::grid::cell_of(g.shape, qz, 2)};
  float best = std::numeric_limits<float>::infinity();
  int32_t bi = std::numeric_limits<int32_t>::max();
  auto scan = [&](int64_t cell) {
    for (int64_t t = g.start[static_cast<size_t>(cell)], e = g.start[static_cast<size_t>(cell + 1)]; t < e; ++t) {
      const float dx = qx - g.x[static_cast<size_t>(t)], dy = qy - g.y[static_cast<size_t>(t)];
      const float dz = qz - g.z[static_cast<size_t>(t)];
      const float d = (dx * dx + dy * dy) + dz * dz;
      const int32_t j = g.id[static_cast<size_t>(t)];
      if (d < best || (d == best && j < bi)) best = d, bi = j;
    }
  };
  ops::grid::scan_shells(g.shape, c, best, scan);
  *out_index = bi;
  *out_dist = best;
}

}  // namespace

NearestNeighbor nearest_neighbor_grid(const torch::Tensor& query, const torch::Tensor& ref, int64_t chunk) {
  check_inputs(query, ref, chunk);
  SW_CHECK(query.device().is_cpu(), "nearest_neighbor_grid: tensors must be on the CPU, got ", query.device());
  SW_CHECK(ref.size(0) < (int64_t(1) << 31), "nearest_neighbor_grid: at most 2^31 - 1 reference points, got ",
           ref.size(0));
  const int64_t n = query.size(0), m = ref.size(0);
  if (n == 0) return empty_result(query);
  const torch::Tensor q = query.detach().to(torch::kFloat).contiguous();
  const torch::Tensor r = ref.detach().to(torch::kFloat).contiguous();
  // non-finite coordinates: the brute-force kernel's NaN rule (never selected) has no geometric meaning
  if (!torch::isfinite(q).all().item<bool>() || !torch::isfinite(r).all().item<bool>())
    return nearest_neighbor_cpu(query, ref, chunk);
  const PointGrid g = build_grid(r.data_ptr<float>(), m);
  const float* qp = q.data_ptr<float>();
  torch::Tensor index = torch::empty({n}, torch::kLong);
  torch::Tensor dist = torch::empty({n}, torch::kFloat);
  int64_t* ip = index.data_ptr<int64_t>();
  float* dp = dist.data_ptr<float>();
  at::parallel_for(0, n, std::max<int64_t>(1, chunk / 4), [&](int64_t i0, int64_t i1) {
    for (int64_t i = i0; i < i1; ++i) grid_query(g, qp[3 * i], qp[3 * i + 1], qp[3 * i + 2], ip + i, dp + i);
  });
  return {index, dist};
}

NearestNeighbor nearest_neighbor(const torch::Tensor& query, const torch::Tensor& ref, const NearestNeighborOptions& o) {
  check_inputs(query, ref, o.chunk());
  const bool large = query.size(0) * ref.size(0) >= (int64_t(1) << 22);
  if (query.device().is_cpu())  // small sets: the brute-force kernel; large ones: the exact grid search
    return large && o.grid() ? nearest_neighbor_grid(query, ref, o.chunk()) : nearest_neighbor_cpu(query, ref, o.chunk());
  if (ops::use_cuda_kernel(o.backend(), query.device()) && query.size(0) > 0) {
    // large sets: the exact grid search on the device; small ones: the tiled shared-memory kernel (same contract)
    auto [index, dist2] = large && o.grid() && ref.size(0) < (int64_t(1) << 31)
                              ? ops::nearest_neighbor_grid_cuda(query, ref)
                              : ops::nearest_neighbor_cuda(query.to(torch::kFloat32).contiguous(),
                                                           ref.to(torch::kFloat32).contiguous());
    return {index, dist2};
  }
  return nearest_neighbor_blocked(query, ref, o.chunk());
}

}  // namespace sw
