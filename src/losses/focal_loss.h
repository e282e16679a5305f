// Sigmoid focal loss and its per-point weights (docs/model.md §6.1, "Classification loss").
#pragma once
#include <torch/torch.h>

#include "losses/loss_options.h"

namespace sw {

/// Element-wise sigmoid focal loss, mmcv `sigmoid_focal_loss` semantics (no reduction):
///   p = sigmoid(z[i,c]);  FL = -alpha (1-p)^gamma log p        if c == target[i]
///                              -(1-alpha) p^gamma log(1-p)     otherwise
/// log p and log(1-p) are evaluated as log_sigmoid(+-z) (mmcv clamps p at FLT_MIN instead; the two agree
/// for |z| < 87). A target outside [0, C) makes the whole row negative, as in mmcv.
/// logits: (N, C) float; target: (N,) int64. Returns (N, C) float32, differentiable in logits.
torch::Tensor sigmoid_focal_loss_elementwise(const torch::Tensor& logits, const torch::Tensor& target, double gamma,
                                             double alpha);

/// Focal-loss weights omega[i,c] = cls_weights[c] * (1 + ||y_xy|| / dist_norm) * clamp(1/||x - y||, prox_min,
/// prox_max) * mask[i], with y = the matched GT point of prediction x (docs/model.md §6.1). cls_weights is
/// indexed by the logit column c, not by the target class (inherited from OPUS).
/// pred_points, matched_gt: (N, 3) metres; mask: (N,) bool/float or undefined (= 1). Returns (N, C) float32,
/// C = opts.cls_weights.size(); no gradient.
torch::Tensor focal_point_weights(const torch::Tensor& pred_points, const torch::Tensor& matched_gt,
                                  const torch::Tensor& mask, const PointSetLossOptions& opts);

}  // namespace sw
