#include "models/self_attention.h"

#include "core/error.h"
#include "models/point_coder.h"

namespace sw {

namespace nn = torch::nn;

torch::Tensor build_temporal_mask(const torch::Tensor& stamps) {
  SW_CHECK(stamps.dim() == 1, "temporal mask: stamps must be (N,), got ", stamps.sizes());
  const auto later = stamps.unsqueeze(0) > stamps.unsqueeze(1);  // [i][j]: stamp(j) > stamp(i)
  // built on the stamps' device, without host constants (CUDA-graph capturable)
  return torch::zeros(later.sizes(), stamps.options().dtype(torch::kFloat32)).masked_fill_(later, -1e5);
}

SelfAttentionImpl::SelfAttentionImpl(int64_t embed_dims, int64_t num_heads, double dropout,
                                     std::vector<double> pc_range, DistanceBias distance_bias,
                                     TauConstraint tau_constraint)
    : num_heads_(num_heads), pc_range_(std::move(pc_range)) {
  squared_ = distance_bias == DistanceBias::kSquared;
  softplus_ = tau_constraint == TauConstraint::kSoftplus;
  attention = register_module("attention", AttentionWrapper(embed_dims, num_heads, dropout));
  gen_tau = register_module("gen_tau", nn::Linear(embed_dims, num_heads));
  torch::NoGradGuard ng;
  nn::init::zeros_(gen_tau->weight);
  nn::init::uniform_(gen_tau->bias, 0.0, 2.0);
}

torch::Tensor SelfAttentionImpl::forward(const torch::Tensor& points, const torch::Tensor& x,
                                         const torch::Tensor& mask) {
  torch::Tensor dist;
  {
    torch::NoGradGuard ng;  // the distance term carries no gradient (docs/model.md §4.7)
    const auto c = denormalise_points(points, pc_range_).mean(2);  // (B, N, 3) metres
    dist = (c.unsqueeze(2) - c.unsqueeze(1)).norm(2, -1);           // (B, N, N), plain Euclidean
    if (squared_) dist = dist * dist;
  }
  auto tau = gen_tau(x);  // (B, N, H): per attending query i and head [PAPER!=CODE: unconstrained]
  if (softplus_) tau = torch::softplus(tau);
  auto bias = -tau.permute({0, 2, 1}).unsqueeze(-1) * dist.unsqueeze(1);  // (B, H, N, N)
  if (mask.defined()) bias = bias + mask.to(bias.scalar_type());
  return attention(x, x, bias);
}

}  // namespace sw
