// Occupancy point-set losses (docs/model.md §6.1).
#include "losses/point_set_loss.h"

#include <limits>

#include "core/error.h"
#include "losses/focal_loss.h"

namespace sw {
namespace {

constexpr double kFloatEps = std::numeric_limits<float>::epsilon();  // mmdet adds this to every avg_factor

// Loss arithmetic in float32, or float64 when given float64 (gradient checks); half types are promoted.
torch::Tensor loss_dtype(const torch::Tensor& t) {
  return t.scalar_type() == torch::kDouble ? t : t.to(torch::kFloat);
}

NearestNeighbor match(const torch::Tensor& query, const torch::Tensor& ref, const PointSetLossOptions& o) {
  return o.matcher ? o.matcher(query, ref) : nearest_neighbor(query, ref, o.nn);
}

void check_sample(const PointSetSample& s, size_t b, const PointSetLossOptions& o) {
  SW_CHECK(s.pred_points.defined() && s.pred_points.dim() == 2 && s.pred_points.size(1) == 3, "point_set_loss: sample ",
           b, ": pred_points must be (Np, 3), got ", s.pred_points.defined() ? s.pred_points.sizes() : at::IntArrayRef{});
  SW_CHECK(s.gt_points.defined() && s.gt_points.dim() == 2 && s.gt_points.size(1) == 3, "point_set_loss: sample ", b,
           ": gt_points must be (Ng, 3), got ", s.gt_points.defined() ? s.gt_points.sizes() : at::IntArrayRef{});
  SW_CHECK(s.gt_labels.defined() && s.gt_labels.dim() == 1 && s.gt_labels.size(0) == s.gt_points.size(0),
           "point_set_loss: sample ", b, ": gt_labels must be (", s.gt_points.size(0), ")");
  const int64_t np = s.pred_points.size(0);
  if (s.pred_logits.defined())
    SW_CHECK(s.pred_logits.dim() == 2 && s.pred_logits.size(0) == np &&
                 s.pred_logits.size(1) == static_cast<int64_t>(o.cls_weights.size()),
             "point_set_loss: sample ", b, ": pred_logits must be (", np, ", ", o.cls_weights.size(), "), got ",
             s.pred_logits.sizes());
  if (s.pred_mask.defined())
    SW_CHECK(s.pred_mask.dim() == 1 && s.pred_mask.size(0) == np, "point_set_loss: sample ", b, ": pred_mask must be (",
             np, "), got ", s.pred_mask.sizes());
}

}  // namespace

torch::Tensor smooth_l1(const torch::Tensor& diff, double beta) {
  SW_CHECK(beta > 0, "smooth_l1: beta must be > 0, got ", beta);
  const torch::Tensor a = diff.abs();
  return torch::where(a < beta, 0.5 * a * a / beta, a - 0.5 * beta);
}

torch::Tensor gt_point_weights(const torch::Tensor& gt_points, const torch::Tensor& matched_pred,
                               const torch::Tensor& gt_labels, const PointSetLossOptions& o) {
  torch::NoGradGuard no_grad;
  const torch::Tensor dist = (gt_points.detach() - matched_pred.detach().to(gt_points.scalar_type())).norm(2, 1);
  torch::Tensor w = torch::ones_like(dist).masked_fill_(dist > o.empty_dist_thr, o.empty_weight);
  torch::Tensor half = torch::zeros_like(gt_labels, torch::kBool);
  for (int64_t c : o.half_weight_labels) half = half.logical_or(gt_labels.eq(c));
  return torch::where(half, w * o.half_weight, w);
}

PointSetLossResult point_set_loss(const std::vector<PointSetSample>& batch, const PointSetLossOptions& o) {
  SW_CHECK(!batch.empty(), "point_set_loss: empty batch");
  const bool sl1 = o.chamfer == PointLoss::kSmoothL1;
  const bool with_cls = batch.front().pred_logits.defined();
  PointSetLossResult r;
  std::vector<torch::Tensor> gt_terms, pred_terms, cls_terms;
  int64_t n_gt = 0, n_pred = 0;
  for (size_t b = 0; b < batch.size(); ++b) {
    const PointSetSample& s = batch[b];
    check_sample(s, b, o);
    SW_CHECK(s.pred_logits.defined() == with_cls, "point_set_loss: sample ", b, (with_cls ? " lacks" : " has"),
             " pred_logits while sample 0 ", (with_cls ? "has them" : "does not"));
    const torch::Tensor x = loss_dtype(s.pred_points);  // keeps the graph
    const torch::Tensor y = s.gt_points.detach().to(x.scalar_type());
    const torch::Tensor labels = s.gt_labels.to(torch::kLong);
    n_pred += x.size(0);
    n_gt += y.size(0);
    const auto lopts = torch::TensorOptions().dtype(torch::kLong).device(x.device());
    if (x.size(0) == 0 || y.size(0) == 0) {
      r.pred_to_gt.push_back(torch::zeros({x.size(0)}, lopts));
      r.gt_to_pred.push_back(torch::zeros({y.size(0)}, lopts));
      continue;
    }
    const torch::Tensor pi = match(x.detach(), y, o).index;     // (Np,)
    const torch::Tensor sigma = match(y, x.detach(), o).index;  // (Ng,)
    r.pred_to_gt.push_back(pi);
    r.gt_to_pred.push_back(sigma);

    // GT -> prediction: gradient flows into the matched predictions x_sigma(j)
    const torch::Tensor x_sigma = x.index_select(0, sigma);
    const torch::Tensor d_gt = y - x_sigma;
    if (sl1) gt_terms.push_back(smooth_l1(d_gt, o.pts_beta).sum(1) * gt_point_weights(y, x_sigma, labels, o));
    else gt_terms.push_back(d_gt.pow(2).sum(1));

    // prediction -> GT, masked by m_i
    const torch::Tensor y_pi = y.index_select(0, pi);
    const torch::Tensor d_pred = x - y_pi;
    torch::Tensor per_pred = sl1 ? smooth_l1(d_pred, o.pts_beta).sum(1) : d_pred.pow(2).sum(1);
    if (s.pred_mask.defined()) per_pred = per_pred * s.pred_mask.to(x.scalar_type());
    pred_terms.push_back(per_pred);

    if (with_cls) {
      const torch::Tensor target = labels.index_select(0, pi);
      const torch::Tensor fl = sigmoid_focal_loss_elementwise(s.pred_logits, target, o.focal_gamma, o.focal_alpha);
      cls_terms.push_back((fl * focal_point_weights(x, y_pi, s.pred_mask, o)).sum(1));
    }
  }
  // Zero that stays attached to the graph when no sample produced a term.
  auto zero_like_graph = [&](const torch::Tensor& t) { return (loss_dtype(t) * 0).sum(); };
  const torch::Tensor gt_sum = gt_terms.empty() ? zero_like_graph(batch.front().pred_points) : torch::cat(gt_terms).sum();
  const torch::Tensor pred_sum =
      pred_terms.empty() ? zero_like_graph(batch.front().pred_points) : torch::cat(pred_terms).sum();
  r.loss_pts = o.pts_weight * (gt_sum / (static_cast<double>(n_gt) + kFloatEps) +
                               pred_sum / (static_cast<double>(n_pred) + kFloatEps));
  if (with_cls) {
    const torch::Tensor cls_sum =
        cls_terms.empty() ? zero_like_graph(batch.front().pred_logits) : torch::cat(cls_terms).sum();
    r.loss_cls = o.cls_weight * cls_sum / (static_cast<double>(n_pred) + kFloatEps);
  }
  return r;
}

}  // namespace sw
