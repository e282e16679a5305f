// AdaMixer-style adaptive mixing (docs/model.md §4.3).
#pragma once
#include <torch/torch.h>

namespace sw {

class AdaptiveMixingImpl : public torch::nn::Module {
 public:
  /// parameter_generator: Linear(D -> G*(C*C + P_in*P_out)), weight 0 (docs/model.md §8.1); out_proj
  /// Linear(G*P_out*C -> D).
  AdaptiveMixingImpl(int64_t embed_dims, int64_t in_points, int64_t groups, int64_t out_points);
  /// sampled (B, N, G, P_in, C = D/G), x (B, N, D) -> x + mixed (B, N, D)
  torch::Tensor forward(const torch::Tensor& sampled, const torch::Tensor& x);

  torch::nn::Linear parameter_generator{nullptr}, out_proj{nullptr};

 private:
  int64_t in_points_, groups_, out_points_, channels_;
};
TORCH_MODULE(AdaptiveMixing);

}  // namespace sw
