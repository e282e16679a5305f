// 4-D multi-frame sampling of the decoder ("OPUSSampling", docs/model.md §4.2 + §12).
#pragma once
#include <torch/torch.h>

#include <string>
#include <vector>

#include "models/model_modes.h"
#include "ops/op_backend.h"

namespace sw {

struct SamplingOptions {
  TORCH_ARG(int64_t, embed_dims) = 256;
  TORCH_ARG(int64_t, num_frames) = 5;   ///< T
  TORCH_ARG(int64_t, num_views) = 6;    ///< N_v
  TORCH_ARG(int64_t, num_groups) = 4;   ///< G
  TORCH_ARG(int64_t, num_points) = 4;   ///< P
  TORCH_ARG(int64_t, num_levels) = 4;   ///< L
  TORCH_ARG(int64_t, image_h) = 256;    ///< network input height (pixels), normalises v
  TORCH_ARG(int64_t, image_w) = 704;    ///< network input width (pixels), normalises u
  TORCH_ARG(std::vector<double>, pc_range) = std::vector<double>{-40, -40, -1, 40, 40, 5.4};
  /// [compat] reference: level weights of (t, g) come from group floor((t*G+g)/T) (docs/model.md §4.2 step 6);
  /// paper: from group g.
  TORCH_ARG(LevelWeightPairing, level_weight_pairing) = LevelWeightPairing::kReference;
};

/// Projected sampling locations of one call (exposed for tests).
struct SamplingGeometry {
  torch::Tensor locations;  ///< (B*T*G, N, P, 3): (u, v, view/(N_v-1)), flat index b*T*G + t*G + g
  torch::Tensor weights;    ///< (B*T*G, N, P, L) level weights as paired by the kernel
  torch::Tensor valid;      ///< (B, T, N, G, P) bool: the chosen view is valid (the flag is NOT applied, QUIRK)
};

class SamplingImpl : public torch::nn::Module {
 public:
  /// sampling_offset: weight 0, bias U(-0.5, 0.5); scale_weights: PyTorch default (docs/model.md §8.1).
  explicit SamplingImpl(const SamplingOptions& o);

  /// points  (B, N, R, 3) normalised, current ego frame (detached by the caller)
  /// x       (B, N, D) query features (PE already added)
  /// feats   L tensors (B*T*G, N_v, H_l, W_l, D/G): FPN maps in kernel layout (see SparseWorld::extract_features)
  /// ego2img (B, T*N_v, 4, 4): current ego (m, homogeneous) -> augmented image pixels (u*d, v*d, d, 1)
  /// returns (B, N, G, T*P, D/G), point axis t*P + p
  torch::Tensor forward(const torch::Tensor& points, const torch::Tensor& x, const std::vector<torch::Tensor>& feats,
                        const torch::Tensor& ego2img, SamplingGeometry* geometry = nullptr);

  /// Which implementation of ops::msmv_sampling runs (SparseWorld::set_op_backend sets it on every layer).
  void set_backend(ops::OpBackend backend) { backend_ = backend; }

  torch::nn::Linear sampling_offset{nullptr}, scale_weights{nullptr};

 private:
  SamplingOptions o_;
  ops::OpBackend backend_ = ops::OpBackend::kAuto;
};
TORCH_MODULE(Sampling);

}  // namespace sw
