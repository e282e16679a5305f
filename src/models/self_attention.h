// TS-MHSA: decoder self-attention with distance bias and temporal mask (docs/model.md §4.4).
#pragma once
#include <torch/torch.h>

#include <string>
#include <vector>

#include "models/attention.h"
#include "models/model_modes.h"

namespace sw {

/// Temporal mask M (docs/model.md §4.4): stamps (N,) int64 -> (N, N) float32, M_ij = -1e5 if stamp(j) > stamp(i),
/// else 0.
torch::Tensor build_temporal_mask(const torch::Tensor& stamps);

class SelfAttentionImpl : public torch::nn::Module {
 public:
  /// distance_bias: unsquared (reference) | squared (paper); tau_constraint: none (reference) | softplus
  /// (models/model_modes.h). gen_tau init: weight 0, bias U(0, 2) (docs/model.md §8.1).
  SelfAttentionImpl(int64_t embed_dims, int64_t num_heads, double dropout, std::vector<double> pc_range,
                    DistanceBias distance_bias, TauConstraint tau_constraint);

  /// points (B, N, R, 3) normalised (input points of the layer), x (B, N, D), mask (N, N) float or undefined
  /// -> x + MHA(x, bias = -tau * dist(centres) + mask)   (B, N, D); the LayerNorm is the caller's.
  torch::Tensor forward(const torch::Tensor& points, const torch::Tensor& x, const torch::Tensor& mask = {});

  AttentionWrapper attention{nullptr};
  torch::nn::Linear gen_tau{nullptr};

 private:
  int64_t num_heads_;
  std::vector<double> pc_range_;
  bool squared_, softplus_;
};
TORCH_MODULE(SelfAttention);

}  // namespace sw
