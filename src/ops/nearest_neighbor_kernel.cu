// Exact tiled 1-nearest-neighbour search (model-spec 6.1); reference: losses/nearest_neighbor.h.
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

}  // namespace

void nearest_neighbor(const float* query, int64_t n, const float* ref, int64_t m, int64_t* index, float* dist2,
                      cudaStream_t stream) {
  if (n == 0) return;
  const int64_t blocks = (n + kThreads - 1) / kThreads;
  nn_kernel<<<static_cast<unsigned>(blocks), kThreads, 0, stream>>>(query, n, ref, m, index, dist2);
}

}  // namespace sw::ops::cuda
