// Sigmoid focal loss (docs/model.md §6.1).
#include "losses/focal_loss.h"

#include "core/error.h"

namespace sw {

torch::Tensor sigmoid_focal_loss_elementwise(const torch::Tensor& logits, const torch::Tensor& target, double gamma,
                                             double alpha) {
  SW_CHECK(logits.dim() == 2, "sigmoid_focal_loss: logits must be (N, C), got ", logits.sizes());
  SW_CHECK(target.dim() == 1 && target.size(0) == logits.size(0), "sigmoid_focal_loss: target must be (",
           logits.size(0), "), got ", target.sizes());
  const torch::Tensor z = logits.scalar_type() == torch::kDouble ? logits : logits.to(torch::kFloat);
  const int64_t c = z.size(1);
  const torch::Tensor cols = torch::arange(c, torch::TensorOptions().dtype(torch::kLong).device(z.device()));
  const torch::Tensor pos = target.to(torch::kLong).unsqueeze(1).eq(cols.unsqueeze(0));  // (N, C) bool
  const torch::Tensor p = torch::sigmoid(z);
  const torch::Tensor q = torch::sigmoid(-z);  // 1 - p without cancellation
  const torch::Tensor fl_pos = -alpha * q.pow(gamma) * torch::log_sigmoid(z);
  const torch::Tensor fl_neg = -(1.0 - alpha) * p.pow(gamma) * torch::log_sigmoid(-z);
  return torch::where(pos, fl_pos, fl_neg);
}

torch::Tensor focal_point_weights(const torch::Tensor& pred_points, const torch::Tensor& matched_gt,
                                  const torch::Tensor& mask, const PointSetLossOptions& opts) {
  torch::NoGradGuard no_grad;
  SW_CHECK(pred_points.dim() == 2 && pred_points.size(1) == 3, "focal_point_weights: pred_points must be (N, 3), got ",
           pred_points.sizes());
  SW_CHECK(matched_gt.sizes() == pred_points.sizes(), "focal_point_weights: matched_gt ", matched_gt.sizes(),
           " does not match pred_points ", pred_points.sizes());
  const auto fopts = torch::TensorOptions().dtype(torch::kFloat).device(pred_points.device());
  const auto dt = pred_points.scalar_type() == torch::kDouble ? torch::kDouble : torch::kFloat;
  const torch::Tensor x = pred_points.detach().to(dt), y = matched_gt.detach().to(dt);
  const torch::Tensor cw = 
      torch::tensor(opts.cls_weights, torch::kDouble).to(fopts.device(), dt);
  // (1 + ||y_xy|| / 113.137): distance of the matched GT point from the ego origin in xy
  const torch::Tensor dist_factor = 1.0 + y.slice(1, 0, 2).norm(2, 1) / opts.dist_norm;
  // clamp(1 / ||x - y||, 0.4, 1): a prediction on its GT point (distance 0) gets 1/0 = inf -> 1
  const torch::Tensor prox = (1.0 / (x - y).norm(2, 1)).clamp(opts.prox_min, opts.prox_max);
  torch::Tensor w = dist_factor * prox;
  if (mask.defined()) {
    SW_CHECK(mask.dim() == 1 && mask.size(0) == x.size(0), "focal_point_weights: mask must be (", x.size(0), "), got ",
             mask.sizes());
    w = w * mask.to(dt);
  }
  return cw.unsqueeze(0) * w.unsqueeze(1);
}

}  // namespace sw
