#include "train/multi_tensor_adamw.h"

#include <ATen/ops/_foreach_add.h>
#include <ATen/ops/_foreach_addcdiv.h>
#include <ATen/ops/_foreach_addcmul.h>
#include <ATen/ops/_foreach_div.h>
#include <ATen/ops/_foreach_mul.h>
#include <ATen/ops/_foreach_norm.h>
#include <ATen/ops/_foreach_sqrt.h>
#include <ATen/ops/_foreach_zero.h>
#include <torch/nn/utils/clip_grad.h>
#include <torch/torch.h>

#include <cmath>

#include "core/error.h"
#include "core/torch_compat.h"

namespace sw {
namespace {

// elements per multi-tensor call: bounds the temporary sqrt(v) lists to 64 MB of float32
constexpr int64_t kChunkElements = int64_t{1} << 24;

bool resolve(OptimizerImpl impl, const torch::Tensor& first) {
  if (impl == OptimizerImpl::kAuto) return first.defined() && first.is_cuda();
  return impl == OptimizerImpl::kMultiTensor;
}

}  // namespace

MultiTensorAdamW::MultiTensorAdamW(std::vector<torch::optim::OptimizerParamGroup> groups,
                                   torch::optim::AdamWOptions defaults, OptimizerImpl impl)
    : torch::optim::AdamW(groups, defaults), impl_(impl) {
  // Newer LibTorch (2.x) add_param_group merges a group's options into the defaults field by field, replacing
  // every field that equals AdamWOptions' own default (lr 1e-3, weight decay 1e-2, ...) by the optimiser's
  // default: a group that asks for exactly wd 1e-2 would silently get `defaults`' decay. 1.13 keeps a group's
  // options whole; so do we, on every version.
  SW_CHECK(param_groups_.size() == groups.size(), "MultiTensorAdamW: ", groups.size(), " groups given, ",
           param_groups_.size(), " built");
  for (size_t i = 0; i < groups.size(); ++i)
    if (groups[i].has_options()) param_groups_[i].set_options(groups[i].options().clone());
}

MultiTensorAdamW::MultiTensorAdamW(std::vector<torch::Tensor> params, torch::optim::AdamWOptions defaults,
                                   OptimizerImpl impl)
    : torch::optim::AdamW(std::move(params), defaults), impl_(impl) {}

void MultiTensorAdamW::zero_grads() {
  std::vector<torch::Tensor> grads;
  for (auto& g : param_groups_)
    for (auto& p : g.params())
      if (p.grad().defined()) {
        // as PyTorch's zero_grad(set_to_none=False): a gradient with history is cut loose (in place, so that
        // p.grad() is the zeroed tensor), one that merely requires grad stops requiring it
        if (p.grad().grad_fn()) p.mutable_grad().detach_();
        else if (p.grad().requires_grad()) p.mutable_grad().requires_grad_(false);
        grads.push_back(p.grad());
      }
  if (grads.empty()) return;
  torch::NoGradGuard no_grad;
  if (multi_tensor()) {
    at::_foreach_zero_(grads);
    return;
  }
  for (auto& g : grads) g.zero_();
}

bool MultiTensorAdamW::multi_tensor() const {
  for (const auto& g : param_groups_)
    if (!g.params().empty()) return resolve(impl_, g.params().front());
  return false;
}

torch::Tensor MultiTensorAdamW::step(LossClosure closure) {
  bool amsgrad = false;
  for (const auto& g : param_groups_) amsgrad |= static_cast<const torch::optim::AdamWOptions&>(g.options()).amsgrad();
  if (!multi_tensor() || amsgrad) return torch::optim::AdamW::step(std::move(closure));

  torch::NoGradGuard no_grad;
  torch::Tensor loss;
  if (closure) {
    at::AutoGradMode enable_grad(true);
    loss = closure();
  }
  for (auto& group : param_groups_) {
    const auto& o = static_cast<const torch::optim::AdamWOptions&>(group.options());
    const double beta1 = std::get<0>(o.betas()), beta2 = std::get<1>(o.betas());
    std::vector<torch::Tensor> ps, gs, m1, m2;
    std::vector<at::Scalar> bc2_sqrt, neg_step;
    int64_t elements = 0;
    auto flush = [&]() {
      if (ps.empty()) return;
      // the per-tensor loop's operations, in its order, on whole lists
      if (o.weight_decay() != 0) at::_foreach_mul_(ps, 1 - o.lr() * o.weight_decay());
      at::_foreach_mul_(m1, beta1);
      at::_foreach_add_(m1, gs, 1 - beta1);
      at::_foreach_mul_(m2, beta2);
      at::_foreach_addcmul_(m2, gs, gs, 1 - beta2);
      std::vector<torch::Tensor> denom = at::_foreach_sqrt(m2);
      at::_foreach_div_(denom, bc2_sqrt);
      at::_foreach_add_(denom, o.eps());
      at::_foreach_addcdiv_(ps, m1, denom, neg_step);
      ps.clear(), gs.clear(), m1.clear(), m2.clear(), bc2_sqrt.clear(), neg_step.clear();
      elements = 0;
    };
    for (auto& p : group.params()) {
      if (!p.grad().defined()) continue;
      SW_CHECK(!p.grad().is_sparse(), "MultiTensorAdamW: sparse gradients are not supported");
      const auto key = compat::optimizer_state_key(state_, p);
      auto it = state_.find(key);
      if (it == state_.end()) {
        auto st = std::make_unique<torch::optim::AdamWParamState>();
        st->step(0);
        st->exp_avg(torch::zeros_like(p, torch::MemoryFormat::Preserve));
        st->exp_avg_sq(torch::zeros_like(p, torch::MemoryFormat::Preserve));
        it = state_.emplace(key, std::move(st)).first;
      }
      auto& st = static_cast<torch::optim::AdamWParamState&>(*it->second);
      st.step(st.step() + 1);
      const double t = static_cast<double>(st.step());
      const double bc1 = 1 - std::pow(beta1, t), bc2 = 1 - std::pow(beta2, t);
      ps.push_back(p);
      gs.push_back(p.grad());
      m1.push_back(st.exp_avg());
      m2.push_back(st.exp_avg_sq());
      bc2_sqrt.emplace_back(std::sqrt(bc2));
      neg_step.emplace_back(-(o.lr() / bc1));
      elements += p.numel();
      if (elements >= kChunkElements) flush();
    }
    flush();
  }
  return loss;
}

torch::Tensor clip_grad_norm(const std::vector<torch::Tensor>& params, double max_norm, OptimizerImpl impl) {
  std::vector<torch::Tensor> grads;
  for (const auto& p : params)
    if (p.grad().defined()) grads.push_back(p.grad());
  if (grads.empty()) return torch::zeros({});
  if (!resolve(impl, grads.front())) {
    return torch::scalar_tensor(torch::nn::utils::clip_grad_norm_(params, max_norm), torch::kDouble);
  }
  torch::NoGradGuard no_grad;
  const std::vector<torch::Tensor> norms = at::_foreach_norm(grads, 2);
  const torch::Tensor total = norms.size() == 1 ? norms[0] : torch::stack(norms).norm(2);
  const torch::Tensor coef = torch::clamp_max(max_norm / (total + 1e-6), 1.0);
  compat::foreach_mul_(grads, coef);
  return total;
}

}  // namespace sw
