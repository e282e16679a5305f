// AdamW and global-norm gradient clipping over whole parameter lists (multi-tensor "foreach" kernels).
//
// LibTorch's torch::optim::AdamW::step runs nine element-wise operations per parameter tensor and
// torch::nn::utils::clip_grad_norm_ two more: for the paper model's few hundred trainable tensors that is
// thousands of tiny CUDA launches per training step, each paying the host's dispatch cost while the GPU idles.
// The multi-tensor path issues the same operations once per list (ATen's _foreach_* ops: on CUDA a few fused
// launches per list, on the CPU a loop over the same per-tensor ops). The optimiser state (step, exp_avg,
// exp_avg_sq per parameter) is torch::optim::AdamW's own, so checkpoints are interchangeable in both directions.
#pragma once
#include <torch/optim/adamw.h>

#include <string>
#include <vector>

#include "config/train_modes.h"  // OptimizerImpl: which implementation runs

namespace sw {

/// torch::optim::AdamW whose step() uses the multi-tensor path (same update, same state).
/// Per parameter and group, exactly LibTorch 1.13's AdamW: decoupled decay p *= 1 - lr * wd; m = b1 m + (1 - b1) g;
/// v = b2 v + (1 - b2) g^2; p -= lr / (1 - b1^t) * m / (sqrt(v) / sqrt(1 - b2^t) + eps). Parameters without a
/// gradient are skipped (their step count stays), so bias corrections may differ between tensors of one group.
/// amsgrad falls back to LibTorch's loop. On the CPU the multi-tensor path equals the per-tensor one bit for bit.
class MultiTensorAdamW : public torch::optim::AdamW {
 public:
  MultiTensorAdamW(std::vector<torch::optim::OptimizerParamGroup> groups, torch::optim::AdamWOptions defaults,
                   OptimizerImpl impl = OptimizerImpl::kAuto);
  MultiTensorAdamW(std::vector<torch::Tensor> params, torch::optim::AdamWOptions defaults,
                   OptimizerImpl impl = OptimizerImpl::kAuto);

  torch::Tensor step(LossClosure closure = nullptr) override;

  /// Zero every defined gradient in place (one multi-tensor call, or a loop over the tensors), keeping it defined.
  /// This is LibTorch 1.13's zero_grad() on every version: LibTorch 2.x's zero_grad() defaults to set_to_none,
  /// and a tensor whose gradient is undefined is skipped by step(), so a parameter that receives no gradient in
  /// one step (an unused branch) would keep its weight instead of decaying and moving on its momentum as the
  /// reference's PyTorch-1.x training does. A gradient with autograd history is detached first.
  void zero_grads();

  /// Whether the next step() runs the multi-tensor path (auto: the first parameter is on CUDA).
  bool multi_tensor() const;
  OptimizerImpl impl() const { return impl_; }

 private:
  OptimizerImpl impl_;
};

/// Scale all gradients so that their global L2 norm is at most `max_norm` (torch::nn::utils::clip_grad_norm_
/// semantics: coefficient min(1, max_norm / (norm + 1e-6)), parameters without a gradient ignored). Returns the
/// norm before clipping as a 0-dim tensor: multi-tensor, on the gradients' device (nothing waits for the device);
/// per-tensor, on the CPU (LibTorch's loop has read it back already). `impl` as above.
torch::Tensor clip_grad_norm(const std::vector<torch::Tensor>& params, double max_norm,
                             OptimizerImpl impl = OptimizerImpl::kAuto);

}  // namespace sw
