// Occupancy point-set losses (docs/model.md §6.1, §6.2, §6.5): the bidirectional point ("Chamfer") loss and the
// sigmoid focal loss of predicted points against the voxel-centre GT points of their sample.
//
// Matching is per sample; averaging is over the batch: every per-point term of every sample is
// concatenated and divided by N_g (all GT points of the batch) or N_p (all predicted points of the batch,
// masked ones included), each plus float32 machine epsilon (mmdet avg_factor).
#pragma once
#include <torch/torch.h>

#include <vector>

#include "losses/loss_options.h"

namespace sw {

/// One sample's point sets; everything in metres, in the frame the GT lives in.
struct PointSetSample {
  torch::Tensor pred_points;  ///< (Np, 3) float, differentiable
  torch::Tensor pred_logits;  ///< (Np, C) float, differentiable; undefined = point loss only (init points)
  torch::Tensor gt_points;    ///< (Ng, 3) float, voxel centres
  torch::Tensor gt_labels;    ///< (Ng,) int64, Occ3D class 0..16
  torch::Tensor pred_mask;    ///< (Np,) bool/float m_i (forecast validity, docs/model.md §5.3); undefined = all ones
};

struct PointSetLossResult {
  torch::Tensor loss_pts;                 ///< scalar, weighted (pts_weight already applied)
  torch::Tensor loss_cls;                 ///< scalar, weighted; undefined when no sample has logits
  std::vector<torch::Tensor> pred_to_gt;  ///< per sample (Np,) int64: pi(i), nearest GT of prediction i
  std::vector<torch::Tensor> gt_to_pred;  ///< per sample (Ng,) int64: sigma(j), nearest prediction of GT j
};

/// SmoothL1 per element (mmdet): 0.5 d^2 / beta if |d| < beta, else |d| - 0.5 beta.
torch::Tensor smooth_l1(const torch::Tensor& diff, double beta);

/// GT-side point weights (Ng,): 1, or empty_weight when ||y_j - x_sigma(j)|| > empty_dist_thr; then times
/// half_weight for labels in half_weight_labels (11, 15, 16). gt_points, matched_pred: (Ng, 3) metres.
torch::Tensor gt_point_weights(const torch::Tensor& gt_points, const torch::Tensor& matched_pred,
                               const torch::Tensor& gt_labels, const PointSetLossOptions& opts);

/// The point loss (and focal loss where logits are given) of a batch (docs/model.md §6.1):
///   smooth_l1:  L_pts = w [ (1/(N_g+eps)) sum_j w_j sum_xyz SL1(y_j - x_sigma(j))
///                         + (1/(N_p+eps)) sum_i m_i sum_xyz SL1(x_i - y_pi(i)) ]
///   squared_l2 (paper): the same with ||.||^2 in place of sum_xyz SL1 and w_j = 1 [PAPER != CODE]; the
///               paper's sum is divided by the same point counts so the term keeps the scale of the others.
///   L_cls = cls_weight / (N_p+eps) sum_i sum_c omega_ic FL_ic, target class c*(i) = label(y_pi(i)).
/// Gradients reach pred_points (both directions: x_i and x_sigma(j)) and pred_logits. A sample with no GT
/// points or no predictions has nothing to match: it adds no terms but its points still count in N_g / N_p.
PointSetLossResult point_set_loss(const std::vector<PointSetSample>& batch, const PointSetLossOptions& opts);

}  // namespace sw
