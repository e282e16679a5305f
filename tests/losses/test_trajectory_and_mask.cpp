// Trajectory loss (docs/model.md §6.6) and forecast validity mask (§5.3).
#include <gtest/gtest.h>
#include <torch/torch.h>

#include <cmath>

#include "core/error.h"
#include "losses/forecast_mask.h"
#include "losses/trajectory_loss.h"

namespace sw {
namespace {

TEST(TrajectoryLoss, SumOverXyOfBatchMean) {
  // pred [[1,2],[3,4]], target [[0,0],[1,1]] -> squared diffs [[1,4],[4,9]]
  // mean over the batch: x 2.5, y 6.5 -> 9.0
  const torch::Tensor pred = torch::tensor({1.0f, 2.0f, 3.0f, 4.0f}).reshape({2, 2}).requires_grad_(true);
  const torch::Tensor target = torch::tensor({0.0f, 0.0f, 1.0f, 1.0f}).reshape({2, 2});
  const torch::Tensor l = trajectory_loss(pred, target);
  EXPECT_FLOAT_EQ(l.item<float>(), 9.0f);
  EXPECT_EQ(l.dim(), 0);
  l.backward();  // d/dpred = 2 (pred - target) / B
  EXPECT_TRUE(torch::allclose(pred.grad(), torch::tensor({1.0f, 2.0f, 2.0f, 3.0f}).reshape({2, 2})));
  EXPECT_FLOAT_EQ(trajectory_loss(pred.reshape({2, 1, 2}), target, 2.0).item<float>(), 18.0f);
  EXPECT_THROW(trajectory_loss(pred, target.reshape({4})), Error);
}

TEST(TrajectoryLoss, AllStepsAtOnce) {
  torch::manual_seed(1);
  const torch::Tensor p = torch::randn({3, 6, 2}), t = torch::randn({3, 6, 2});
  const torch::Tensor all = trajectory_losses(p, t);
  ASSERT_EQ(all.size(0), 6);
  for (int64_t k = 0; k < 6; ++k)
    EXPECT_FLOAT_EQ(all[k].item<float>(), trajectory_loss(p.select(1, k), t.select(1, k)).item<float>());
}

TEST(ForecastMask, IdentityRotationShiftsByTauX) {
  // R = I, tau = (2, 3): p'_x = p_x - 2, keep iff p_x >= -38
  const torch::Tensor pts = torch::tensor({-37.9f, 0.f, 0.f, -38.f, 5.f, 1.f, -38.1f, 0.f, 0.f}).reshape({3, 3});
  const torch::Tensor m = forecast_validity_mask(pts, torch::eye(4), torch::tensor({2.0f, 3.0f}));
  EXPECT_TRUE(torch::equal(m, torch::tensor({true, true, false})));
}

TEST(ForecastMask, RotationMapsLidarStepIntoEgo) {
  // R_lidar->ego = 90 deg about z: [[0,-1,0],[1,0,0],[0,0,1]]; tau = (2, 3)
  // R [2, 3, 0] = (-3, 2, 0): p'_x = p_x + 3, keep iff p_x >= -43
  const torch::Tensor r = torch::tensor({0.f, -1.f, 0.f, 1.f, 0.f, 0.f, 0.f, 0.f, 1.f}).reshape({3, 3});
  const torch::Tensor pts = torch::tensor({-42.9f, 0.f, 0.f, -43.f, 0.f, 0.f, -43.1f, 0.f, 0.f}).reshape({3, 3});
  EXPECT_TRUE(torch::equal(forecast_validity_mask(pts, r, torch::tensor({2.0f, 3.0f})), torch::tensor({true, true, false})));
  // batched: sample 0 with this R, sample 1 with identity and tau (-5, 0) -> keep iff p_x >= -45
  const torch::Tensor rb = torch::stack({r, torch::eye(3)});
  const torch::Tensor tb = torch::tensor({2.0f, 3.0f, -5.0f, 0.0f}).reshape({2, 2});
  const torch::Tensor pb = torch::stack({pts, pts}).reshape({2, 3, 1, 3});  // (B, N, R, 3)
  const torch::Tensor mb = forecast_validity_mask(pb, rb, tb);
  ASSERT_EQ(mb.sizes(), (std::vector<int64_t>{2, 3, 1}));
  EXPECT_TRUE(torch::equal(mb.flatten(), torch::tensor({true, true, false, true, true, true})));
  EXPECT_THROW(forecast_validity_mask(pb, rb, torch::zeros({3, 2})), Error);
}

}  // namespace
}  // namespace sw
