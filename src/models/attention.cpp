#include "models/attention.h"

#include <cmath>

#include "core/error.h"

namespace sw {

namespace nn = torch::nn;

MultiheadAttentionImpl::MultiheadAttentionImpl(int64_t embed_dims, int64_t num_heads, double dropout)
    : embed_dims_(embed_dims), num_heads_(num_heads), dropout_(dropout) {
  SW_CHECK(embed_dims % num_heads == 0, "attention: embed_dims ", embed_dims, " not divisible by ", num_heads);
  in_proj_weight = register_parameter("in_proj_weight", torch::empty({3 * embed_dims, embed_dims}));
  in_proj_bias = register_parameter("in_proj_bias", torch::zeros({3 * embed_dims}));
  out_proj = register_module("out_proj", nn::Linear(embed_dims, embed_dims));
  torch::NoGradGuard ng;
  nn::init::xavier_uniform_(in_proj_weight);
  nn::init::zeros_(out_proj->bias);
}

torch::Tensor MultiheadAttentionImpl::forward(const torch::Tensor& query, const torch::Tensor& key,
                                              const torch::Tensor& value, const torch::Tensor& bias) {
  const int64_t b = query.size(0), lq = query.size(1), lk = key.size(1), h = num_heads_, dh = embed_dims_ / h;
  using torch::indexing::Slice;
  auto w = in_proj_weight.chunk(3, 0);
  auto bb = in_proj_bias.chunk(3, 0);
  auto q = torch::nn::functional::linear(query, w[0], bb[0]).view({b, lq, h, dh}).transpose(1, 2);
  auto k = torch::nn::functional::linear(key, w[1], bb[1]).view({b, lk, h, dh}).transpose(1, 2);
  auto v = torch::nn::functional::linear(value, w[2], bb[2]).view({b, lk, h, dh}).transpose(1, 2);
  auto logits = torch::matmul(q * (1.0 / std::sqrt(static_cast<double>(dh))), k.transpose(-2, -1));  // (B,H,Lq,Lk)
  if (bias.defined()) logits = logits + bias;
  auto attn = torch::softmax(logits, -1);
  if (dropout_ > 0 && is_training()) attn = torch::dropout(attn, dropout_, true);
  auto out = torch::matmul(attn, v).transpose(1, 2).reshape({b, lq, embed_dims_});
  return out_proj(out);
}

AttentionWrapperImpl::AttentionWrapperImpl(int64_t embed_dims, int64_t num_heads, double dropout) {
  attn = register_module("attn", MultiheadAttention(embed_dims, num_heads, dropout));
}

torch::Tensor AttentionWrapperImpl::forward(const torch::Tensor& query, const torch::Tensor& key,
                                            const torch::Tensor& bias, const torch::Tensor& query_pos,
                                            const torch::Tensor& key_pos) {
  auto q = query_pos.defined() ? query + query_pos : query;
  auto k = key_pos.defined() ? key + key_pos : key;
  return query + attn(q, k, key, bias);
}

}  // namespace sw
