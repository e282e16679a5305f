#include "models/adaptive_mixing.h"

#include "core/error.h"

namespace sw {

namespace nn = torch::nn;
namespace F = torch::nn::functional;

AdaptiveMixingImpl::AdaptiveMixingImpl(int64_t embed_dims, int64_t in_points, int64_t groups, int64_t out_points)
    : in_points_(in_points), groups_(groups), out_points_(out_points), channels_(embed_dims / groups) {
  const int64_t per_group = channels_ * channels_ + in_points * out_points;
  parameter_generator = register_module("parameter_generator", nn::Linear(embed_dims, groups * per_group));
  out_proj = register_module("out_proj", nn::Linear(groups * out_points * channels_, embed_dims));
  torch::NoGradGuard ng;
  nn::init::zeros_(parameter_generator->weight);
}

torch::Tensor AdaptiveMixingImpl::forward(const torch::Tensor& sampled, const torch::Tensor& x) {
  const int64_t b = sampled.size(0), n = sampled.size(1);
  SW_CHECK(sampled.dim() == 5 && sampled.size(2) == groups_ && sampled.size(3) == in_points_ &&
               sampled.size(4) == channels_,
           "adaptive mixing: sampled features must be (B, N, ", groups_, ", ", in_points_, ", ", channels_,
           "), got ", sampled.sizes());
  auto params = parameter_generator(x).view({b, n, groups_, -1});
  const int64_t m_size = channels_ * channels_;
  auto m = params.narrow(-1, 0, m_size).view({b, n, groups_, channels_, channels_});                  // [in][out]
  auto s = params.narrow(-1, m_size, in_points_ * out_points_).view({b, n, groups_, out_points_, in_points_});
  auto y = torch::matmul(sampled, m);                                                                  // (.., P_in, C)
  y = torch::relu(F::layer_norm(y, F::LayerNormFuncOptions({in_points_, channels_})));
  y = torch::matmul(s, y);                                                                             // (.., P_out, C)
  y = torch::relu(F::layer_norm(y, F::LayerNormFuncOptions({out_points_, channels_})));
  return x + out_proj(y.reshape({b, n, -1}));
}

}  // namespace sw
