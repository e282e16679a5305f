// CUDA kernels of the multi-scale multi-view sampling (docs/model.md §12); reference: ops/msmv_sampling.h.
#include <cuda_runtime.h>

#include "ops/cuda_kernels.h"

namespace sw::ops::cuda {
namespace {

struct Taps {
  bool inside;
  int y0, x0;
  float ly, lx;
};

__device__ __forceinline__ Taps taps_of(float u, float v, int h, int w) {
  Taps t;
  const float y = v * (h - 1), x = u * (w - 1);
  t.inside = y > -1.f && y < h && x > -1.f && x < w;
  const float fy = floorf(y), fx = floorf(x);
  t.y0 = static_cast<int>(fy);
  t.x0 = static_cast<int>(fx);
  t.ly = y - fy;
  t.lx = x - fx;
  return t;
}

__device__ __forceinline__ float tap(const float* f, int h, int w, int c, int y, int x, int ch) {
  return (y >= 0 && y < h && x >= 0 && x < w) ? f[(static_cast<int64_t>(y) * w + x) * c + ch] : 0.f;
}

// one thread per (b, q, p, channel); channels fastest so that the channels-last feature reads coalesce
__global__ void forward_kernel(LevelPtrs feats, const float* __restrict__ loc, const float* __restrict__ weights,
                               float* __restrict__ out, int bk, int nv, int q, int p, int c) {
  const int64_t total = static_cast<int64_t>(bk) * q * p * c;
  for (int64_t i = blockIdx.x * static_cast<int64_t>(blockDim.x) + threadIdx.x; i < total;
       i += static_cast<int64_t>(gridDim.x) * blockDim.x) {
    const int ch = static_cast<int>(i % c);
    const int64_t bqp = i / c;  // (b * q + qi) * p + pi
    const int pi = static_cast<int>(bqp % p);
    const int64_t bq = bqp / p;
    const int b = static_cast<int>(bq / q);
    const float* l3 = loc + bqp * 3;
    const int view = static_cast<int>(rintf(l3[2] * (nv - 1)));
    float acc = 0.f;
    for (int l = 0; l < feats.levels; ++l) {
      const int h = feats.h[l], w = feats.w[l];
      const Taps t = taps_of(l3[0], l3[1], h, w);
      if (!t.inside || view < 0 || view >= nv) continue;
      const float* f = feats.data[l] + (static_cast<int64_t>(b) * nv + view) * h * w * c;
      const float v00 = tap(f, h, w, c, t.y0, t.x0, ch), v01 = tap(f, h, w, c, t.y0, t.x0 + 1, ch);
      const float v10 = tap(f, h, w, c, t.y0 + 1, t.x0, ch), v11 = tap(f, h, w, c, t.y0 + 1, t.x0 + 1, ch);
      const float hy = 1.f - t.ly, hx = 1.f - t.lx;
      const float val = hy * hx * v00 + hy * t.lx * v01 + t.ly * hx * v10 + t.ly * t.lx * v11;
      acc += weights[bqp * feats.levels + l] * val;
    }
    out[(bq * c + ch) * p + pi] = acc;
  }
}

__global__ void backward_kernel(LevelPtrs feats, const float* __restrict__ loc, const float* __restrict__ weights,
                                const float* __restrict__ grad_out, LevelGradPtrs grad_feats, float* grad_loc,
                                float* grad_w, int bk, int nv, int q, int p, int c) {
  const int64_t total = static_cast<int64_t>(bk) * q * p * c;
  for (int64_t i = blockIdx.x * static_cast<int64_t>(blockDim.x) + threadIdx.x; i < total;
       i += static_cast<int64_t>(gridDim.x) * blockDim.x) {
    const int ch = static_cast<int>(i % c);
    const int64_t bqp = i / c;
    const int pi = static_cast<int>(bqp % p);
    const int64_t bq = bqp / p;
    const int b = static_cast<int>(bq / q);
    const float g = grad_out[(bq * c + ch) * p + pi];
    const float* l3 = loc + bqp * 3;
    const int view = static_cast<int>(rintf(l3[2] * (nv - 1)));
    float gu = 0.f, gv = 0.f;
    for (int l = 0; l < feats.levels; ++l) {
      const int h = feats.h[l], w = feats.w[l];
      const Taps t = taps_of(l3[0], l3[1], h, w);
      if (!t.inside || view < 0 || view >= nv) continue;
      const int64_t base = (static_cast<int64_t>(b) * nv + view) * h * w * c;
      const float* f = feats.data[l] + base;
      float* gf = grad_feats.data[l] + base;
      const float wl = weights[bqp * feats.levels + l];
      const float v00 = tap(f, h, w, c, t.y0, t.x0, ch), v01 = tap(f, h, w, c, t.y0, t.x0 + 1, ch);
      const float v10 = tap(f, h, w, c, t.y0 + 1, t.x0, ch), v11 = tap(f, h, w, c, t.y0 + 1, t.x0 + 1, ch);
      const float hy = 1.f - t.ly, hx = 1.f - t.lx;
      const float val = hy * hx * v00 + hy * t.lx * v01 + t.ly * hx * v10 + t.ly * t.lx * v11;
      atomicAdd(grad_w + bqp * feats.levels + l, g * val);
      const float gw = g * wl;
      auto add = [&](int y, int x, float coef) {
        if (y >= 0 && y < h && x >= 0 && x < w) atomicAdd(gf + (static_cast<int64_t>(y) * w + x) * c + ch, gw * coef);
      };
      add(t.y0, t.x0, hy * hx);
      add(t.y0, t.x0 + 1, hy * t.lx);
      add(t.y0 + 1, t.x0, t.ly * hx);
      add(t.y0 + 1, t.x0 + 1, t.ly * t.lx);
      gu += gw * (hy * (v01 - v00) + t.ly * (v11 - v10)) * (w - 1);
      gv += gw * (hx * (v10 - v00) + t.lx * (v11 - v01)) * (h - 1);
    }
    atomicAdd(grad_loc + bqp * 3 + 0, gu);
    atomicAdd(grad_loc + bqp * 3 + 1, gv);
  }
}

int blocks_for(int64_t total, int threads) {
  int64_t b = (total + threads - 1) / threads;
  return static_cast<int>(b < 65535 * 8 ? (b > 0 ? b : 1) : 65535 * 8);
}

}  // namespace

void msmv_sampling_forward(const LevelPtrs& feats, const float* loc, const float* weights, float* out, int bk, int nv,
                           int q, int p, int c, cudaStream_t stream) {
  const int threads = 256;
  const int64_t total = static_cast<int64_t>(bk) * q * p * c;
  forward_kernel<<<blocks_for(total, threads), threads, 0, stream>>>(feats, loc, weights, out, bk, nv, q, p, c);
}

void msmv_sampling_backward(const LevelPtrs& feats, const float* loc, const float* weights, const float* grad_out,
                            const LevelGradPtrs& grad_feats, float* grad_loc, float* grad_w, int bk, int nv, int q,
                            int p, int c, cudaStream_t stream) {
  const int threads = 256;
  const int64_t total = static_cast<int64_t>(bk) * q * p * c;
  backward_kernel<<<blocks_for(total, threads), threads, 0, stream>>>(feats, loc, weights, grad_out, grad_feats,
                                                                      grad_loc, grad_w, bk, nv, q, p, c);
}

}  // namespace sw::ops::cuda
