// Point (Chamfer) and focal losses of docs/model.md §6.1 against hand-computed values.
#include <gtest/gtest.h>
#include <torch/torch.h>

#include <cmath>
#include <limits>

#include "core/error.h"
#include "losses/focal_loss.h"
#include "losses/point_set_loss.h"

namespace sw {
namespace {

constexpr double kEps = std::numeric_limits<float>::epsilon();

torch::Tensor t2(std::vector<std::vector<double>> rows, torch::Dtype dt = torch::kFloat) {
  torch::Tensor t = torch::empty({static_cast<int64_t>(rows.size()), static_cast<int64_t>(rows[0].size())}, torch::kDouble);
  for (size_t i = 0; i < rows.size(); ++i)
    for (size_t k = 0; k < rows[i].size(); ++k) t[i][k] = rows[i][k];
  return t.to(dt);
}
torch::Tensor labels(std::vector<int64_t> v) { return torch::tensor(v, torch::kLong); }

// Sample A (used by several tests):
//   predictions x0 = (0,0,0), x1 = (1,0,0), x2 = (3,0,0)
//   GT          y0 = (0.1,0,0) label 4,  y1 = (1,0.3,0) label 11,  y2 = (2,0,0) label 7
// squared distances (rows x, columns y):  x0: 0.01 1.09 4   x1: 0.81 0.09 1   x2: 8.41 4.09 1
//   pi    (pred -> GT) = [0, 1, 2]
//   sigma (GT -> pred) = [0, 1, 1]   (y2 is at distance 1 from both x1 and x2: the tie goes to x1)
PointSetSample sample_a(torch::Dtype dt = torch::kFloat) {
  PointSetSample s;
  s.pred_points = t2({{0, 0, 0}, {1, 0, 0}, {3, 0, 0}}, dt).requires_grad_(true);
  s.gt_points = t2({{0.1, 0, 0}, {1, 0.3, 0}, {2, 0, 0}}, dt);
  s.gt_labels = labels({4, 11, 7});
  return s;
}

TEST(PointSetLoss, SmoothL1Elementwise) {
  // beta 0.2: |d| < 0.2 -> 0.5 d^2 / 0.2 = 2.5 d^2; else |d| - 0.1
  const torch::Tensor d = torch::tensor({0.0, 0.1, -0.1, 0.2, -0.3, 1.0}, torch::kDouble);
  const torch::Tensor e = torch::tensor({0.0, 0.025, 0.025, 0.1, 0.2, 0.9}, torch::kDouble);
  EXPECT_TRUE(torch::allclose(smooth_l1(d, 0.2), e, 0, 1e-12));
}

TEST(PointSetLoss, HandComputedSingleSample) {
  // GT side (w_j, SL1 summed over xyz):
  //   j0: y0 - x0 = (0.1,0,0)  -> 0.025; ||.|| = 0.1 <= 0.2 -> w 1; label 4        -> 0.025
  //   j1: y1 - x1 = (0,0.3,0)  -> 0.2;   ||.|| = 0.3 > 0.2  -> w 3; label 11 -> 1.5 -> 0.3
  //   j2: y2 - x1 = (1,0,0)    -> 0.9;   ||.|| = 1 > 0.2    -> w 3; label 7        -> 2.7
  //   sum 3.025
  // prediction side: x0 - y0 -> 0.025, x1 - y1 -> 0.2, x2 - y2 = (1,0,0) -> 0.9; sum 1.125
  // L_pts = 0.5 * (3.025 / (3 + eps) + 1.125 / (3 + eps)) = 0.691666...
  PointSetSample s = sample_a();
  const PointSetLossResult r = point_set_loss({s}, PointSetLossOptions{});
  EXPECT_NEAR(r.loss_pts.item<double>(), 0.5 * (3.025 / (3 + kEps) + 1.125 / (3 + kEps)), 1e-6);
  EXPECT_FALSE(r.loss_cls.defined());
  EXPECT_TRUE(torch::equal(r.pred_to_gt[0], labels({0, 1, 2})));
  EXPECT_TRUE(torch::equal(r.gt_to_pred[0], labels({0, 1, 1})));

  // Gradients (every |d| that matters is >= beta, so dSL1/dd = sign(d), except j0/i0 where it is d / 0.2):
  //   x0: pred side d(0.5/3 * 2.5 * (x0x - 0.1)^2) = 0.5/3 * 5 * (-0.1) = -1/12; GT side j0 (w 1):
  //       d/dx0x of 0.5/3 * 2.5 (0.1 - x0x)^2 = 0.5/3 * (-5 * 0.1) = -1/12  -> x0 = (-1/6, 0, 0)
  //   x1: pred side y: sign(-0.3) * 0.5/3 = -1/6; GT j1 (w 1.5): -1.5 * 0.5/3 = -1/4 (y);
  //       GT j2 (w 3): -3 * 0.5/3 = -1/2 (x)                               -> x1 = (-1/2, -5/12, 0)
  //   x2: only its own pred-side term: +0.5/3                               -> x2 = (1/6, 0, 0)
  r.loss_pts.backward();
  const torch::Tensor g = s.pred_points.grad().to(torch::kDouble);
  const torch::Tensor e = t2({{-1.0 / 6, 0, 0}, {-0.5, -5.0 / 12, 0}, {1.0 / 6, 0, 0}}, torch::kDouble);
  EXPECT_TRUE(torch::allclose(g, e, 0, 1e-5)) << g;
}

TEST(PointSetLoss, MaskMultipliesOnlyThePredictionSide) {
  // m = [1, 0, 1]: the prediction side loses x1's 0.2 -> 0.925; the GT side (3.025) is unmasked.
  PointSetSample s = sample_a();
  s.pred_mask = torch::tensor({true, false, true});
  const PointSetLossResult r = point_set_loss({s}, PointSetLossOptions{});
  EXPECT_NEAR(r.loss_pts.item<double>(), 0.5 * (3.025 / (3 + kEps) + 0.925 / (3 + kEps)), 1e-6);
}

TEST(PointSetLoss, BatchConcatenatesForAveraging) {
  // Sample B: prediction (0,0,0); GT (0,0,0.5) label 16 and (10,0,0) label 0.
  //   pi = [0]; sigma = [0, 0]
  //   GT side: (0,0,0.5) -> 0.4, dist 0.5 -> w 3, label 16 -> 1.5 -> 0.6;  (10,0,0) -> 9.9 * 3 = 29.7
  //   prediction side: (0,0,-0.5) -> 0.4
  // Batch: N_g = 5, N_p = 4:
  //   L = 0.5 * ((3.025 + 30.3) / 5 + (1.125 + 0.4) / 4) = 0.5 * (6.665 + 0.38125) = 3.523125
  // (per-sample averaging would give 0.5 * (4.15/3 + 30.7/2 ... ) instead)
  PointSetSample b;
  b.pred_points = t2({{0, 0, 0}}).requires_grad_(true);
  b.gt_points = t2({{0, 0, 0.5}, {10, 0, 0}});
  b.gt_labels = labels({16, 0});
  const PointSetLossResult r = point_set_loss({sample_a(), b}, PointSetLossOptions{});
  EXPECT_NEAR(r.loss_pts.item<double>(), 0.5 * (33.325 / (5 + kEps) + 1.525 / (4 + kEps)), 1e-5);
  EXPECT_TRUE(torch::equal(r.gt_to_pred[1], labels({0, 0})));
}

TEST(PointSetLoss, SquaredL2PaperVariant) {
  // ||.||^2 of the matched differences, no GT-side weights:
  //   GT side 0.01 + 0.09 + 1 = 1.1; prediction side 0.01 + 0.09 + 1 = 1.1
  //   L = 0.5 * (1.1 / 3 + 1.1 / 3) = 0.366666...
  PointSetLossOptions o;
  o.chamfer = PointLoss::kSquaredL2;
  const PointSetLossResult r = point_set_loss({sample_a()}, o);
  EXPECT_NEAR(r.loss_pts.item<double>(), 0.5 * (1.1 / (3 + kEps) + 1.1 / (3 + kEps)), 1e-6);
}

TEST(PointSetLoss, GtPointWeights) {
  // dist > 0.2 -> 3; labels 11, 15, 16 halve; 0.2 exactly is not "> 0.2"
  const torch::Tensor gt = t2({{0, 0, 0}, {0, 0, 0}, {0, 0, 0}, {0, 0, 0}, {0, 0, 0}}, torch::kDouble);
  const torch::Tensor pred = t2({{0.2, 0, 0}, {0.3, 0, 0}, {0, 0, 0.1}, {0, 1, 0}, {0, 1, 0}}, torch::kDouble);
  const torch::Tensor w = gt_point_weights(gt, pred, labels({4, 4, 15, 16, 12}), PointSetLossOptions{});
  EXPECT_TRUE(torch::allclose(w, torch::tensor({1.0, 3.0, 0.5, 1.5, 3.0}, torch::kDouble))) << w;
}

TEST(PointSetLoss, GtPointWeightsConfigurableLabels) {
  // train.loss.half_weight_labels = [4], half_weight = 2: only the car points are scaled, by 2; 15 and 16 keep 1 / 3
  const torch::Tensor gt = t2({{0, 0, 0}, {0, 0, 0}, {0, 0, 0}, {0, 0, 0}, {0, 0, 0}}, torch::kDouble);
  const torch::Tensor pred = t2({{0.2, 0, 0}, {0.3, 0, 0}, {0, 0, 0.1}, {0, 1, 0}, {0, 1, 0}}, torch::kDouble);
  PointSetLossOptions o;
  o.half_weight_labels = {4};
  o.half_weight = 2.0;
  const torch::Tensor w = gt_point_weights(gt, pred, labels({4, 4, 15, 16, 12}), o);
  EXPECT_TRUE(torch::allclose(w, torch::tensor({2.0, 6.0, 1.0, 3.0, 3.0}, torch::kDouble))) << w;
  o.half_weight_labels.clear();  // none scaled
  const torch::Tensor w0 = gt_point_weights(gt, pred, labels({4, 4, 15, 16, 12}), o);
  EXPECT_TRUE(torch::allclose(w0, torch::tensor({1.0, 3.0, 1.0, 3.0, 3.0}, torch::kDouble))) << w0;
}

TEST(PointSetLoss, FiniteDifferenceGradient) {
  // Random sets in float64; a perturbation of 1e-6 m changes no match and crosses no weight threshold
  // (checked: the matches are recomputed and must be unchanged).
  torch::manual_seed(11);
  PointSetSample s;
  s.pred_points = (torch::rand({12, 3}, torch::kDouble) * 4 - 2).requires_grad_(true);
  s.gt_points = torch::rand({9, 3}, torch::kDouble) * 4 - 2;
  s.gt_labels = torch::randint(0, 17, {9}, torch::kLong);
  s.pred_logits = torch::randn({12, 17}, torch::kDouble).requires_grad_(true);
  s.pred_mask = torch::tensor({1, 1, 0, 1, 1, 1, 0, 1, 1, 1, 1, 1}, torch::kDouble);
  const PointSetLossOptions o;
  const PointSetLossResult r = point_set_loss({s}, o);
  (r.loss_pts + r.loss_cls).backward();
  const torch::Tensor gp = s.pred_points.grad().clone(), gl = s.pred_logits.grad().clone();
  const double h = 1e-6;
  auto eval = [&](const torch::Tensor& p, const torch::Tensor& l) {
    PointSetSample t = s;
    t.pred_points = p;
    t.pred_logits = l;
    const PointSetLossResult q = point_set_loss({t}, o);
    EXPECT_TRUE(torch::equal(q.pred_to_gt[0], r.pred_to_gt[0]));
    EXPECT_TRUE(torch::equal(q.gt_to_pred[0], r.gt_to_pred[0]));
    return (q.loss_pts + q.loss_cls).item<double>();
  };
  torch::NoGradGuard ng;
  const torch::Tensor p0 = s.pred_points.detach(), l0 = s.pred_logits.detach();
  for (int64_t i = 0; i < 12; ++i) {
    for (int64_t k = 0; k < 3; ++k) {
      torch::Tensor pp = p0.clone(), pm = p0.clone();
      pp[i][k] += h;
      pm[i][k] -= h;
      // the focal weight's proximity factor depends on the points too; autograd treats it as a constant
      // (no_grad in the reference), so the finite difference is taken of the point loss only here
      PointSetLossOptions only_pts = o;
      PointSetSample a = s, b = s;
      a.pred_points = pp;
      b.pred_points = pm;
      a.pred_logits = b.pred_logits = torch::Tensor();
      const double fd = (point_set_loss({a}, only_pts).loss_pts.item<double>() -
                         point_set_loss({b}, only_pts).loss_pts.item<double>()) / (2 * h);
      EXPECT_NEAR(gp[i][k].item<double>(), fd, 1e-6) << "point " << i << " axis " << k;
    }
  }
  for (int64_t i = 0; i < 12; i += 5) {
    for (int64_t c = 0; c < 17; c += 4) {
      torch::Tensor lp = l0.clone(), lm = l0.clone();
      lp[i][c] += h;
      lm[i][c] -= h;
      const double fd = (eval(p0, lp) - eval(p0, lm)) / (2 * h);
      EXPECT_NEAR(gl[i][c].item<double>(), fd, 1e-6) << "logit " << i << "," << c;
    }
  }
}

TEST(FocalLoss, MatchesDirectFormula) {
  torch::manual_seed(2);
  const torch::Tensor z = torch::randn({50, 17}) * 4;
  const torch::Tensor tgt = torch::randint(0, 18, {50}, torch::kLong);  // 17 = a row with no positive
  const torch::Tensor fl = sigmoid_focal_loss_elementwise(z, tgt, 2.0, 0.25);
  auto za = z.accessor<float, 2>();
  for (int64_t i = 0; i < 50; ++i) {
    for (int64_t c = 0; c < 17; ++c) {
      const double p = 1.0 / (1.0 + std::exp(-static_cast<double>(za[i][c])));
      const double e = tgt[i].item<int64_t>() == c ? -0.25 * std::pow(1 - p, 2) * std::log(p)
                                                   : -0.75 * std::pow(p, 2) * std::log(1 - p);
      ASSERT_NEAR(fl[i][c].item<double>(), e, 1e-5 * std::max(1.0, e)) << i << "," << c;
    }
  }
}

TEST(FocalLoss, HandComputedWithWeights) {
  // Three classes, cls_weights [1, 2, 0.5] (indexed by logit column).
  //   predictions x0 = (0,0,0), x1 = (3,4,0); GT y0 = (0.5,0,0) label 2, y1 = (3,4,2) label 0
  //   pi = [0, 1] (x1: 22.25 to y0 vs 4 to y1)
  //   logits: x0 = [0, ln 3, -ln 3] -> p = [0.5, 0.75, 0.25]; x1 = [ln 3, 0, 0] -> p = [0.75, 0.5, 0.5]
  // x0 (target 2):  c0 neg -0.75*0.5^2*ln(0.5)    = 0.1299651
  //                 c1 neg -0.75*0.75^2*ln(0.25)  = 0.5848429
  //                 c2 pos -0.25*0.75^2*ln(0.25)  = 0.1949476
  //   weights: (1 + 0.5/113.137085) = 1.0044194, clamp(1/0.5) = 1
  //   sum = (0.1299651 + 2*0.5848429 + 0.5*0.1949476) * 1.0044194 = 1.3971248 * 1.0044194 = 1.4032993
  // x1 (target 0):  c0 pos -0.25*0.25^2*ln(0.75)  = 0.0044950
  //                 c1, c2 neg -0.75*0.25*ln(0.5) = 0.1299651 each
  //   weights: (1 + 5/113.137085) = 1.0441942, clamp(1/2) = 0.5 -> 0.5220971
  //   sum = (0.0044950 + 2*0.1299651 + 0.5*0.1299651) * 0.5220971 = 0.3294078 * 0.5220971 = 0.1719828
  // L_cls = 2.0 * (1.4032993 + 0.1719828) / 2 = 1.5752821
  PointSetLossOptions o;
  o.cls_weights = {1, 2, 0.5};
  PointSetSample s;
  s.pred_points = t2({{0, 0, 0}, {3, 4, 0}});
  s.gt_points = t2({{0.5, 0, 0}, {3, 4, 2}});
  s.gt_labels = labels({2, 0});
  const double l3 = std::log(3.0);
  s.pred_logits = t2({{0, l3, -l3}, {l3, 0, 0}}).requires_grad_(true);
  const PointSetLossResult r = point_set_loss({s}, o);
  EXPECT_NEAR(r.loss_cls.item<double>(), 1.5752821, 2e-6);
  r.loss_cls.backward();
  EXPECT_TRUE(s.pred_logits.grad().abs().sum().item<double>() > 0);
  // with x1 masked out only x0 contributes, still divided by N_p = 2: 2.0 * 1.4032993 / 2
  s.pred_mask = torch::tensor({1.0f, 0.0f});
  EXPECT_NEAR(point_set_loss({s}, o).loss_cls.item<double>(), 1.4032993, 2e-6);
}

TEST(FocalLoss, ProximityFactorClampsAtPointFourAndOne) {
  PointSetLossOptions o;
  o.cls_weights = {1};
  // distances 0 (1/0 -> 1), 0.5 (2 -> 1), 2 (0.5), 2.5 (0.4), 10 (0.1 -> 0.4); GT at the origin
  const torch::Tensor x = t2({{0, 0, 0}, {0, 0, 0.5}, {0, 0, 2}, {0, 0, 2.5}, {0, 0, 10}});
  const torch::Tensor y = torch::zeros({5, 3});
  const torch::Tensor w = focal_point_weights(x, y, torch::Tensor(), o);
  EXPECT_TRUE(torch::allclose(w.squeeze(1), torch::tensor({1.0f, 1.0f, 0.5f, 0.4f, 0.4f}))) << w;
}

TEST(PointSetLoss, EmptySampleAddsNothingButCounts) {
  // Sample A plus a sample with 2 predictions and no GT: N_p = 5, N_g = 3
  PointSetSample e;
  e.pred_points = torch::zeros({2, 3}).requires_grad_(true);
  e.gt_points = torch::zeros({0, 3});
  e.gt_labels = torch::zeros({0}, torch::kLong);
  const PointSetLossResult r = point_set_loss({sample_a(), e}, PointSetLossOptions{});
  EXPECT_NEAR(r.loss_pts.item<double>(), 0.5 * (3.025 / (3 + kEps) + 1.125 / (5 + kEps)), 1e-6);
  const PointSetLossResult only = point_set_loss({e}, PointSetLossOptions{});
  EXPECT_EQ(only.loss_pts.item<double>(), 0.0);
  only.loss_pts.backward();  // still attached to the graph
  EXPECT_TRUE(e.pred_points.grad().defined());
}

TEST(PointSetLoss, ShapeErrorsNameTheSample) {
  PointSetSample s = sample_a();
  s.pred_logits = torch::zeros({3, 5});
  try {
    point_set_loss({sample_a(), s}, PointSetLossOptions{});
    FAIL() << "expected an error";
  } catch (const Error& err) {
    EXPECT_NE(std::string(err.what()).find("sample 1"), std::string::npos) << err.what();
  }
}

}  // namespace
}  // namespace sw
