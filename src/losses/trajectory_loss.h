// Planning (trajectory) loss, docs/model.md §6.6.
#pragma once
#include <torch/torch.h>

namespace sw {

/// loss_traj_k = weight * sum_{d in {x, y}} mean_b (pred[b, d] - target[b, d])^2 for one step k.
/// pred, target: (B, 2) or (B, 1, 2) per-step displacements (m, current LiDAR frame). Scalar float32,
/// differentiable in pred. [PAPER != CODE]: the paper's related-work section mentions L1; the code uses this.
torch::Tensor trajectory_loss(const torch::Tensor& pred, const torch::Tensor& target, double weight = 1.0);

/// All steps at once: pred, target (B, K, 2) -> (K,) losses, element k = trajectory_loss of step k + 1.
torch::Tensor trajectory_losses(const torch::Tensor& pred, const torch::Tensor& target, double weight = 1.0);

}  // namespace sw
