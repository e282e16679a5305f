// Fused get_occ voxelisation (docs/model.md §9, docs/data-eval.md §5.3); reference: eval/voxelize.h (the ATen path,
// op by op). Three kernels per grid instead of a few dozen dense ATen passes:
//   1. points: one block per query; sigmoid, spread suppression, decode, keep mask and voxel index per point,
//      then a per-class max scattered into the zeroed (X, Y, Z, C) volume with integer atomicMax (the scores
//      are >= 0, whose float bit patterns order like their values);
//   2. dilation: the 3x3x3 per-class max of that volume (out-of-grid neighbours ignored, as max_pool3d's
//      -inf padding);
//   3. erosion of the dilated volume, restore of the voxels whose original max beats its class threshold,
//      and the label arg-max, one thread per voxel, written as uint8.
// Every scalar step uses the same float32 operation as the ATen path, without FMA contraction (explicit
// __f*_rn intrinsics), so values agree bit for bit except where a reduction order differs (the per-query
// centroids), which can move a point across a threshold only when it lies within rounding of it.
#include <cuda_runtime.h>

#include "ops/cuda_kernels.h"

namespace sw::ops::cuda {
namespace {

constexpr int kPointThreads = 64;
constexpr int kManmade = 15;
constexpr int kVegetation = 16;

// ATen's floor division of floats (c10 div_floor_floating), for b > 0
__device__ __forceinline__ float div_floor(float a, float b) {
  const float mod = fmodf(a, b);
  float div = __fdiv_rn(__fsub_rn(a, mod), b);
  if (mod != 0.f && (b < 0.f) != (mod < 0.f)) div = __fsub_rn(div, 1.f);
  if (div != 0.f) {
    float fl = floorf(div);
    if (__fsub_rn(div, fl) > 0.5f) fl = __fadd_rn(fl, 1.f);
    return fl;
  }
  return copysignf(0.f, __fdiv_rn(a, b));
}

__device__ __forceinline__ float norm3(float x, float y, float z) {
  return __fsqrt_rn(__fadd_rn(__fadd_rn(__fmul_rn(x, x), __fmul_rn(y, y)), __fmul_rn(z, z)));
}

// first index of the maximum; NaN counts as the maximum (as ATen's argmax); sets *nan when one is seen
__device__ __forceinline__ int argmax_of(const float* s, int c, bool* nan) {
  int best = 0;
  float v = s[0];
  *nan = v != v;
  for (int k = 1; k < c && !*nan; ++k) {
    if (s[k] != s[k]) {
      *nan = true;
      best = k;
    } else if (s[k] > v) {
      v = s[k];
      best = k;
    }
  }
  return best;
}

__global__ void points_kernel(const float* __restrict__ logits, const float* __restrict__ pts, int r, int c,
                              const float* __restrict__ thr, VoxelGridParams g, float* __restrict__ occ) {
  __shared__ float sums[6][kPointThreads];
  const int q = blockIdx.x, t = threadIdx.x;
  const float* pq = pts + static_cast<int64_t>(q) * r * 3;
  // per-query centroids: of the normalised points (spread rule) and of the decoded ones (distance rule)
  float acc[6] = {0.f, 0.f, 0.f, 0.f, 0.f, 0.f};
  for (int i = t; i < r; i += kPointThreads)
    for (int a = 0; a < 3; ++a) {
      const float n = pq[i * 3 + a];
      acc[a] = __fadd_rn(acc[a], n);
      acc[3 + a] = __fadd_rn(acc[3 + a], __fadd_rn(__fmul_rn(n, g.range[a]), g.pmin[a]));
    }
  for (int a = 0; a < 6; ++a) sums[a][t] = acc[a];
  __syncthreads();
  for (int stride = kPointThreads / 2; stride > 0; stride >>= 1) {
    if (t < stride)
      for (int a = 0; a < 6; ++a) sums[a][t] = __fadd_rn(sums[a][t], sums[a][t + stride]);
    __syncthreads();
  }
  const float inv_r = __fdiv_rn(1.f, static_cast<float>(r));
  float centre[6];
  for (int a = 0; a < 6; ++a) centre[a] = __fmul_rn(sums[a][0], inv_r);

  for (int i = t; i < r; i += kPointThreads) {
    const int64_t row = static_cast<int64_t>(q) * r + i;
    float s[kMaxVoxelClasses];
    for (int k = 0; k < c; ++k)
      s[k] = __fdiv_rn(1.f, __fadd_rn(1.f, expf(-logits[row * c + k])));  // step 1, as ATen's sigmoid
    float n[3], m[3];
    for (int a = 0; a < 3; ++a) {
      n[a] = pq[i * 3 + a];
      m[a] = __fadd_rn(__fmul_rn(n[a], g.range[a]), g.pmin[a]);  // step 3: decode
    }
    // step 2: spread suppression of manmade, then (recomputed) vegetation points
    const float rho = norm3(__fsub_rn(n[0], centre[0]), __fsub_rn(n[1], centre[1]), __fsub_rn(n[2], centre[2]));
    const float factor = fminf(__fmul_rn(__fdiv_rn(1.f, rho), g.spread_thr), 1.f);
    bool nan = false;
    for (int cls = kManmade; cls <= kVegetation; ++cls) {
      if (cls >= c) break;
      if (argmax_of(s, c, &nan) == cls)
        for (int k = 0; k < c; ++k) s[k] = __fmul_rn(s[k], factor);
    }
    // step 3: keep mask (strict comparisons, as the reference)
    const int arg = argmax_of(s, c, &nan);
    const float dist = norm3(__fsub_rn(m[0], centre[3]), __fsub_rn(m[1], centre[4]), __fsub_rn(m[2], centre[5]));
    if (nan || !(dist < g.ctr_dist_thr) || !(s[arg] > thr[arg])) continue;
    // step 4: voxel index by floor division of (p - p_min) by the voxel size; outside the grid dropped
    int64_t v = 0;
    bool inside = true;
    for (int a = 0; a < 3; ++a) {
      const float f = div_floor(__fsub_rn(m[a], g.pmin[a]), g.voxel_size);
      inside = inside && f >= 0.f && f < static_cast<float>(g.dims[a]);
      if (inside) v = v * g.dims[a] + static_cast<int64_t>(f);
    }
    if (!inside) continue;
    int* cell = reinterpret_cast<int*>(occ + v * c);
    for (int k = 0; k < c; ++k)
      if (s[k] > 0.f) atomicMax(cell + k, __float_as_int(s[k]));
  }
}

// out[x, y, z, k] = max over the in-grid 3x3x3 neighbourhood of in[., ., ., k]
__global__ void dilate_kernel(const float* __restrict__ in, float* __restrict__ out, int dx, int dy, int dz, int c) {
  const int64_t total = static_cast<int64_t>(dx) * dy * dz * c;
  for (int64_t e = blockIdx.x * static_cast<int64_t>(blockDim.x) + threadIdx.x; e < total;
       e += static_cast<int64_t>(gridDim.x) * blockDim.x) {
    const int k = static_cast<int>(e % c);
    const int64_t vox = e / c;
    const int z = static_cast<int>(vox % dz), y = static_cast<int>((vox / dz) % dy), x = static_cast<int>(vox / (static_cast<int64_t>(dz) * dy));
    float best = -__int_as_float(0x7f800000);
    for (int i = max(x - 1, 0); i <= min(x + 1, dx - 1); ++i)
      for (int j = max(y - 1, 0); j <= min(y + 1, dy - 1); ++j)
        for (int l = max(z - 1, 0); l <= min(z + 1, dz - 1); ++l)
          best = fmaxf(best, in[((static_cast<int64_t>(i) * dy + j) * dz + l) * c + k]);
    out[e] = best;
  }
}

// per voxel: restore-or-erode (step 5), then label (step 6)
__global__ void label_kernel(const float* __restrict__ occ, const float* __restrict__ dil,
                             const float* __restrict__ thr, unsigned char* __restrict__ labels, int dx, int dy, int dz,
                             int c, bool padding) {
  const int64_t nvox = static_cast<int64_t>(dx) * dy * dz;
  for (int64_t vox = blockIdx.x * static_cast<int64_t>(blockDim.x) + threadIdx.x; vox < nvox;
       vox += static_cast<int64_t>(gridDim.x) * blockDim.x) {
    float s[kMaxVoxelClasses];
    for (int k = 0; k < c; ++k) s[k] = occ[vox * c + k];
    bool nan = false;
    const int arg = argmax_of(s, c, &nan);
    if (padding && !(s[arg] > thr[arg])) {
      const int z = static_cast<int>(vox % dz), y = static_cast<int>((vox / dz) % dy),
                x = static_cast<int>(vox / (static_cast<int64_t>(dz) * dy));
      // the voxel's own dilated scores are part of its erosion's minimum; where they are all 0 (no point
      // within one voxel, most of the grid) the minimum is 0 and the neighbourhood need not be read
      bool any = false;
      for (int k = 0; k < c; ++k) {
        s[k] = dil[vox * c + k];
        any = any || s[k] != 0.f;
      }
      for (int i = max(x - 1, 0); any && i <= min(x + 1, dx - 1); ++i)
        for (int j = max(y - 1, 0); j <= min(y + 1, dy - 1); ++j)
          for (int l = max(z - 1, 0); l <= min(z + 1, dz - 1); ++l) {
            const float* d = dil + ((static_cast<int64_t>(i) * dy + j) * dz + l) * c;
            for (int k = 0; k < c; ++k) s[k] = fminf(s[k], d[k]);
          }
    }
    bool occupied = false;
    for (int k = 0; k < c; ++k) occupied = occupied || s[k] > thr[k];
    labels[vox] = static_cast<unsigned char>(occupied ? argmax_of(s, c, &nan) : c);
  }
}

unsigned blocks_for(int64_t n, int threads) {
  const int64_t b = (n + threads - 1) / threads;
  return static_cast<unsigned>(b < 65535 * 16 ? b : 65535 * 16);
}

}  // namespace

void voxelize_points(const float* logits, const float* points_norm, int q, int r, int c, const float* thr,
                     const VoxelGridParams& g, float* occ, cudaStream_t stream) {
  if (q == 0 || r == 0) return;
  points_kernel<<<static_cast<unsigned>(q), kPointThreads, 0, stream>>>(logits, points_norm, r, c, thr, g, occ);
}

void voxelize_close_and_label(const float* occ, float* dilated, const float* thr, int c, const VoxelGridParams& g,
                              unsigned char* labels, cudaStream_t stream) {
  const int64_t nvox = static_cast<int64_t>(g.dims[0]) * g.dims[1] * g.dims[2];
  if (nvox == 0) return;
  constexpr int kThreads = 256;
  if (g.padding)
    dilate_kernel<<<blocks_for(nvox * c, kThreads), kThreads, 0, stream>>>(occ, dilated, g.dims[0], g.dims[1], g.dims[2], c);
  label_kernel<<<blocks_for(nvox, kThreads), kThreads, 0, stream>>>(occ, dilated, thr, labels, g.dims[0], g.dims[1],
                                                                    g.dims[2], c, g.padding);
}

}  // namespace sw::ops::cuda
