// Planning loss (docs/model.md §6.6).
#include "losses/trajectory_loss.h"

#include "core/error.h"

namespace sw {

torch::Tensor trajectory_losses(const torch::Tensor& pred, const torch::Tensor& target, double weight) {
  SW_CHECK(pred.dim() == 3 && pred.size(2) == 2, "trajectory_losses: pred must be (B, K, 2), got ", pred.sizes());
  SW_CHECK(target.sizes() == pred.sizes(), "trajectory_losses: target ", target.sizes(), " does not match pred ",
           pred.sizes());
  SW_CHECK(pred.size(0) > 0, "trajectory_losses: empty batch");
  const torch::Tensor d = pred.to(torch::kFloat) - target.detach().to(torch::kFloat);
  return weight * d.pow(2).mean(0).sum(1);  // mean over the batch, sum over x and y
}

torch::Tensor trajectory_loss(const torch::Tensor& pred, const torch::Tensor& target, double weight) {
  SW_CHECK((pred.dim() == 2 || pred.dim() == 3) && pred.size(-1) == 2 && pred.numel() == pred.size(0) * 2,
           "trajectory_loss: pred must be (B, 2) or (B, 1, 2), got ", pred.sizes());
  SW_CHECK((target.dim() == 2 || target.dim() == 3) && target.size(0) == pred.size(0) && target.size(-1) == 2 &&
               target.numel() == pred.numel(),
           "trajectory_loss: target ", target.sizes(), " does not match pred ", pred.sizes());
  return trajectory_losses(pred.reshape({pred.size(0), 1, 2}), target.reshape({pred.size(0), 1, 2}), weight).squeeze(0);
}

}  // namespace sw
