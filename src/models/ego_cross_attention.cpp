#include "models/ego_cross_attention.h"

#include "core/error.h"
#include "models/point_coder.h"

namespace sw {

namespace nn = torch::nn;

EgoCrossAttentionImpl::EgoCrossAttentionImpl(const EgoCrossAttentionOptions& o) : o_(o) {
  attention = register_module("attention", AttentionWrapper(o.embed_dims(), o.num_heads(), o.dropout()));
  gen_tau = register_module("gen_tau", nn::Linear(o.embed_dims(), o.num_heads()));
  pos_embed = register_module("pos_embed", nn::Linear(3, o.embed_dims()));
}

torch::Tensor EgoCrossAttentionImpl::forward(const torch::Tensor& query, const torch::Tensor& query_point,
                                             const torch::Tensor& keys, const torch::Tensor& key_points) {
  SW_CHECK(query.dim() == 3 && query.size(1) == 1, "ego cross-attention: query must be (B, 1, D), got ", query.sizes());
  SW_CHECK(keys.dim() == 3 && key_points.dim() == 4 && key_points.size(1) == keys.size(1),
           "ego cross-attention: keys ", keys.sizes(), " and key points ", key_points.sizes(), " disagree");
  const int64_t b = query.size(0), m = keys.size(1);
  const auto centres = denormalise_points(key_points, o_.pc_range()).mean(2);  // (B, M, 3) metres
  torch::Tensor bias;
  if (o_.spatial()) {
    torch::Tensor dist;
    {
      torch::NoGradGuard ng;
      const auto pe = denormalise_points(query_point.to(centres.options()).view({1, 1, 3}), o_.pc_range());
      dist = (centres - pe).norm(2, -1);  // (B, M)
    }
    const auto tau = torch::softplus(gen_tau(keys)).permute({0, 2, 1});  // (B, H, M): per key and head
    if (o_.bias() == EgoCrossBias::kReference)
      bias = tau * torch::exp(-dist / 40.0).unsqueeze(1);
    else
      bias = -tau * (dist * dist).unsqueeze(1);
    bias = bias.view({b, o_.num_heads(), 1, m});
  }
  // query-side positional term is pos_embed(0) (just its bias); key side pos_embed(centre in metres)
  const auto query_pos = pos_embed(torch::zeros({b, 1, 3}, query.options()));
  const auto key_pos = pos_embed(centres);
  return attention(query, keys, bias, query_pos, key_pos);
}

}  // namespace sw
