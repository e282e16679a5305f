// Spatial cross-attention of the ego query over the scene queries (CA_ego, docs/model.md §5.1-§5.2).
// Names: attention.attn.*, gen_tau, pos_embed (reference `ego_cross_attn.*`).
#pragma once
#include <torch/torch.h>

#include <string>
#include <vector>

#include "models/attention.h"
#include "models/model_modes.h"

namespace sw {

struct EgoCrossAttentionOptions {
  TORCH_ARG(int64_t, embed_dims) = 256;
  TORCH_ARG(int64_t, num_heads) = 8;
  TORCH_ARG(double, dropout) = 0.1;
  TORCH_ARG(std::vector<double>, pc_range) = std::vector<double>{-40, -40, -1, 40, 40, 5.4};
  /// ablation: false = plain MHA (no distance bias; positional embeddings kept)
  TORCH_ARG(bool, spatial) = true;
  /// [compat] reference: bias_h(j) = +softplus(gen_tau(K_j))_h * exp(-||p_e - c_j|| / 40);
  /// paper: bias_h(j) = -softplus(gen_tau(K_j))_h * ||p_e - c_j||^2 (tau kept positive, docs/model.md §13 item 3)
  TORCH_ARG(EgoCrossBias, bias) = EgoCrossBias::kReference;
};

class EgoCrossAttentionImpl : public torch::nn::Module {
 public:
  /// PyTorch default init everywhere (its init_weights is never called in the reference, docs/model.md §5.1).
  explicit EgoCrossAttentionImpl(const EgoCrossAttentionOptions& o);

  /// query (B, 1, D) ego feature; query_point (3,) normalised (reference: (0.5, 0.5, 0.5) = (0, 0, 2.2) m);
  /// keys (B, M, D) scene features; key_points (B, M, R, 3) normalised.
  /// Returns query + MHA(query + pos_embed(0), keys + pos_embed(c_j in metres), values = keys)   (B, 1, D).
  torch::Tensor forward(const torch::Tensor& query, const torch::Tensor& query_point, const torch::Tensor& keys,
                        const torch::Tensor& key_points);

  AttentionWrapper attention{nullptr};
  torch::nn::Linear gen_tau{nullptr}, pos_embed{nullptr};

 private:
  EgoCrossAttentionOptions o_;
};
TORCH_MODULE(EgoCrossAttention);

}  // namespace sw
