// Multi-head attention with an additive float bias (docs/model.md §4.4, §5.2). Parameters are laid out exactly
// like torch.nn.MultiheadAttention (packed in_proj_weight [3D, D] with rows q | k | v, in_proj_bias [3D],
// out_proj Linear) so that the reference's double wrapper `<owner>.attention.attn.*` maps 1:1.
#pragma once
#include <torch/torch.h>

namespace sw {

/// torch.nn.MultiheadAttention (batch-first here), float bias added to the logits q.k / sqrt(d_h),
/// dropout on the attention probabilities (training only), no output dropout. Init as PyTorch:
/// Xavier-uniform in_proj_weight, zero in_proj_bias and out_proj.bias, default Linear out_proj.weight.
class MultiheadAttentionImpl : public torch::nn::Module {
 public:
  MultiheadAttentionImpl(int64_t embed_dims, int64_t num_heads, double dropout);
  /// query (B, Lq, D), key/value (B, Lk, D); bias undefined or (B, H, Lq, Lk) (any broadcastable shape)
  /// -> (B, Lq, D)
  torch::Tensor forward(const torch::Tensor& query, const torch::Tensor& key, const torch::Tensor& value,
                        const torch::Tensor& bias = {});
  int64_t num_heads() const { return num_heads_; }

  torch::Tensor in_proj_weight, in_proj_bias;
  torch::nn::Linear out_proj{nullptr};

 private:
  int64_t embed_dims_, num_heads_;
  double dropout_;
};
TORCH_MODULE(MultiheadAttention);

/// The reference's wrapper (registered as "attention", holding "attn"): adds query_pos to the query and
/// key_pos to the key (the value is the key *without* key_pos), and returns identity (= query) + attention.
class AttentionWrapperImpl : public torch::nn::Module {
 public:
  AttentionWrapperImpl(int64_t embed_dims, int64_t num_heads, double dropout);
  torch::Tensor forward(const torch::Tensor& query, const torch::Tensor& key, const torch::Tensor& bias,
                        const torch::Tensor& query_pos = {}, const torch::Tensor& key_pos = {});
  MultiheadAttention attn{nullptr};
};
TORCH_MODULE(AttentionWrapper);

}  // namespace sw
