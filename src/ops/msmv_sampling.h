// Multi-scale multi-view bilinear sampling (docs/model.md §12): the ATen reference of the fused CUDA kernel
// `msmv_sampling` ("c2345" variant) inherited from SparseBEV/OPUS. Written with differentiable ATen ops,
// so autograd returns the same gradients the kernel's backward computes: features, u/v locations and
// level weights; none for the (discrete) view coordinate.
#pragma once
#include <torch/torch.h>

#include <vector>

#include "ops/op_backend.h"

namespace sw::ops {

/// For every (b, q, c, p):
///   view = round(loc[b,q,p,2] * (N_v - 1))
///   out[b,q,c,p] = sum_l  w[b,q,p,l] * BIL(F_l[b, view, :, :, c], y = loc[b,q,p,1] * (H_l - 1),
///                                                                x = loc[b,q,p,0] * (W_l - 1))
/// BIL contributes only if -1 < y < H_l and -1 < x < W_l (the kernel's 1-pixel border rule); it is the
/// 4-tap bilinear interpolation with corner-wise zero padding (taps outside the map read as 0).
///
/// @param feats      L tensors, level l of shape (Bk, N_v, H_l, W_l, C), float32 or float64, channels-last
///                   (Bk = B*T*G flattened b*T*G + t*G + g in the model, docs/model.md §11). Any contiguity.
/// @param locations  (Bk, Q, P, 3): (u, v, view / (N_v - 1)); u, v in [0, 1] for points inside the image
///                   (align_corners mapping x = u * (W_l - 1)).
/// @param weights    (Bk, Q, P, L): level weights, paired with the location of the same flat index.
/// @return           (Bk, Q, C, P), same dtype as the features.
/// The one dispatch point: with ops::use_cuda_kernel(backend, device) the fused kernel (ops::msmv_sampling_cuda;
/// it reads and accumulates float32, so other dtypes are cast and the output is float32), else the reference.
torch::Tensor msmv_sampling(const std::vector<torch::Tensor>& feats, const torch::Tensor& locations,
                            const torch::Tensor& weights, OpBackend backend = OpBackend::kAuto);
/// The ATen reference itself (any device and dtype).
torch::Tensor msmv_sampling_reference(const std::vector<torch::Tensor>& feats, const torch::Tensor& locations,
                                      const torch::Tensor& weights);

/// One level of the above without the level weight: (Bk, Q, P, C). Exposed for tests and for a
/// per-level fused path.
torch::Tensor msmv_bilinear_level(const torch::Tensor& feat, const torch::Tensor& locations);

}  // namespace sw::ops
