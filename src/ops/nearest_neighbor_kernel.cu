// Exact tiled 1-nearest-neighbour search (docs/model.md §6.1); reference: losses/nearest_neighbor.h.
#include <cuda_runtime.h>

#include "ops/cuda_kernels.h"

namespace sw::ops::cuda {
namespace {

constexpr int kThreads = 256;
constexpr int kTile = 1024;

__global__ void nn_kernel(const float* __restrict__ query, int64_t n, const float* __restrict__ ref, int64_t m,
                          int64_t* __restrict__ index, float* __restrict__ dist2) {
  __shared__ float tile[kTile * 3];
  const int64_t qi = blockIdx.x * static_cast<int64_t>(blockDim.x) + threadIdx.x;
  float qx = 0.f, qy = 0.f, qz = 0.f;
  if (qi < n) {
    qx = query[qi * 3 + 0];
    qy = query[qi * 3 + 1];
    qz = query[qi * 3 + 2];
  }
  float best = __int_as_float(0x7f800000);  // +inf, as the CPU path
  int64_t best_i = 0;
  for (int64_t start = 0; start < m; start += kTile) {
    const int count = static_cast<int>(m - start < kTile ? m - start : kTile);
    __syncthreads();
    for (int k = threadIdx.x; k < count * 3; k += blockDim.x) tile[k] = ref[start * 3 + k];
    __syncthreads();
    if (qi < n) {
      for (int k = 0; k < count; ++k) {
        // no FMA contraction: identical rounding to the CPU path (dx*dx + dy*dy) + dz*dz
        const float dx = __fsub_rn(qx, tile[k * 3 + 0]);
        const float dy = __fsub_rn(qy, tile[k * 3 + 1]);
        const float dz = __fsub_rn(qz, tile[k * 3 + 2]);
        const float d = __fadd_rn(__fadd_rn(__fmul_rn(dx, dx), __fmul_rn(dy, dy)), __fmul_rn(dz, dz));
        // strictly smaller replaces: ties keep the lowest index; NaN (and +inf) never replace
        if (d < best) {
          best = d;
          best_i = start + k;
        }
      }
    }
  }
  if (qi < n) {
    index[qi] = best_i;
    dist2[qi] = best;
  }
}

// ---- exact grid search (the CPU nearest_neighbor_grid's algorithm, losses/nearest_neighbor.cpp) ----------

__device__ __forceinline__ float dist2_of(float qx, float qy, float qz, float rx, float ry, float rz) {
  const float dx = __fsub_rn(qx, rx), dy = __fsub_rn(qy, ry), dz = __fsub_rn(qz, rz);
  return __fadd_rn(__fadd_rn(__fmul_rn(dx, dx), __fmul_rn(dy, dy)), __fmul_rn(dz, dz));
}

__device__ __forceinline__ bool finite3(float x, float y, float z) { return isfinite(x) && isfinite(y) && isfinite(z); }

// one thread: the grid of the reference set from its bounding box (ops/grid_search.h, the CPU search's rule)
__global__ void grid_params_kernel(const float* __restrict__ lo, const float* __restrict__ hi, int64_t m,
                                   int64_t max_cells, NnGridParams* __restrict__ p) {
  NnGridParams g;
  g.brute = 0;
  double l[3], h[3];
  for (int a = 0; a < 3; ++a) {
    l[a] = lo[a];
    h[a] = hi[a];
    if (!isfinite(lo[a]) || !isfinite(hi[a])) g.brute = 1;  // NaN / inf coordinates: the brute-force rule
  }
  if (!g.brute) g.shape = grid::shape_from_box(l, h, m, max_cells);
  *p = g;
}

__global__ void cell_id_kernel(const float* __restrict__ ref, int64_t m, const NnGridParams* __restrict__ pp,
                               int64_t* __restrict__ cell_id) {
  const NnGridParams g = *pp;
  for (int64_t j = blockIdx.x * static_cast<int64_t>(blockDim.x) + threadIdx.x; j < m;
       j += static_cast<int64_t>(gridDim.x) * blockDim.x)
    cell_id[j] = g.brute ? 0 : grid::ref_cell_id(g.shape, ref[3 * j], ref[3 * j + 1], ref[3 * j + 2]);
}

__global__ void grid_query_kernel(const float* __restrict__ query, int64_t n, const float* __restrict__ ref, int64_t m,
                                  const float* __restrict__ sorted, const int* __restrict__ id,
                                  const int64_t* __restrict__ start, const NnGridParams* __restrict__ pp,
                                  int64_t* __restrict__ index, float* __restrict__ dist2) {
  const NnGridParams g = *pp;
  for (int64_t i = blockIdx.x * static_cast<int64_t>(blockDim.x) + threadIdx.x; i < n;
       i += static_cast<int64_t>(gridDim.x) * blockDim.x) {
    const float qx = query[3 * i], qy = query[3 * i + 1], qz = query[3 * i + 2];
    if (g.brute || !finite3(qx, qy, qz)) {
      // the brute-force rule over all rows in order: strictly smaller replaces, NaN never does
      float best = __int_as_float(0x7f800000);
      int64_t bi = 0;
      for (int64_t j = 0; j < m; ++j) {
        const float d = dist2_of(qx, qy, qz, ref[3 * j], ref[3 * j + 1], ref[3 * j + 2]);
        if (d < best) best = d, bi = j;
      }
      index[i] = bi;
      dist2[i] = best;
      continue;
    }
    const int64_t c[3] = {grid::cell_of(g.shape, qx, 0), grid::cell_of(g.shape, qy, 1), grid::cell_of(g.shape, qz, 2)};
    float best = __int_as_float(0x7f800000);
    int bi = 0x7fffffff;
    auto scan = [&](int64_t cell) {
      for (int64_t t = start[cell], e = start[cell + 1]; t < e; ++t) {
        const float d = dist2_of(qx, qy, qz, sorted[3 * t], sorted[3 * t + 1], sorted[3 * t + 2]);
        const int j = id[t];
        if (d < best || (d == best && j < bi)) best = d, bi = j;
      }
    };
    grid::scan_shells(g.shape, c, best, scan);
    index[i] = bi;
    dist2[i] = best;
  }
}

unsigned grid_blocks(int64_t n) {
  const int64_t b = (n + kThreads - 1) / kThreads;
  return static_cast<unsigned>(b < 65535 * 8 ? b : 65535 * 8);
}

}  // namespace

void nn_grid_params(const float* lo, const float* hi, int64_t m, int64_t max_cells, NnGridParams* params,
                    cudaStream_t stream) {
  grid_params_kernel<<<1, 1, 0, stream>>>(lo, hi, m, max_cells, params);
}

void nn_cell_ids(const float* ref, int64_t m, const NnGridParams* params, int64_t* cell_id, cudaStream_t stream) {
  if (m == 0) return;
  cell_id_kernel<<<grid_blocks(m), kThreads, 0, stream>>>(ref, m, params, cell_id);
}

void nn_grid_query(const float* query, int64_t n, const float* ref, int64_t m, const float* sorted_ref,
                   const int* sorted_id, const int64_t* cell_start, const NnGridParams* params, int64_t* index,
                   float* dist2, cudaStream_t stream) {
  if (n == 0) return;
  // small blocks: a query's work follows its local density, so warps diverge; more blocks balance the SMs
  grid_query_kernel<<<grid_blocks(n), kThreads, 0, stream>>>(query, n, ref, m, sorted_ref, sorted_id, cell_start,
                                                             params, index, dist2);
}

void nearest_neighbor(const float* query, int64_t n, const float* ref, int64_t m, int64_t* index, float* dist2,
                      cudaStream_t stream) {
  if (n == 0) return;
  const int64_t blocks = (n + kThreads - 1) / kThreads;
  nn_kernel<<<static_cast<unsigned>(blocks), kThreads, 0, stream>>>(query, n, ref, m, index, dist2);
}

}  // namespace sw::ops::cuda
