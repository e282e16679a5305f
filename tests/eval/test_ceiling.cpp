// The perfect-point ceiling (eval/ceiling.h): placement, query grouping and the score through the voxelisation.
#include <gtest/gtest.h>
#include <torch/torch.h>

#include "core/error.h"
#include "core/occ_labels.h"
#include "eval/ceiling.h"
#include "eval/occ_metrics.h"
#include "eval/voxelize.h"

namespace {

using sw::CeilingPlacement;
using sw::occ::kFree;

// a 40 x 40 voxel plane of driveable surface (11) at z = 5 plus a 6 x 6 x 6 car (4) standing on it
torch::Tensor plane_and_box() {
  auto g = torch::full({200, 200, 16}, static_cast<int64_t>(kFree), torch::kUInt8);
  g.slice(0, 80, 120).slice(1, 80, 120).select(2, 5).fill_(11);
  g.slice(0, 90, 96).slice(1, 90, 96).slice(2, 6, 12).fill_(4);
  return g;
}

double iou_of(const torch::Tensor& gt, const sw::CeilingPoints& cp, const sw::VoxelizeOptions& vox) {
  sw::OccConfusion c;
  c.add(gt, sw::voxelize_occupancy(cp.logits, cp.points_norm, vox));
  return c.geometric_iou();
}

TEST(Ceiling, EnoughPointsReproduceTheGridExactly) {
  const sw::VoxelizeOptions vox;
  const auto gt = plane_and_box();
  const int64_t occupied = 40 * 40 + 6 * 6 * 6;
  const auto cp = sw::ceiling_points(gt, /*queries=*/60, /*points=*/32, vox, CeilingPlacement::kCover, 3);
  EXPECT_EQ(cp.occupied, occupied);
  EXPECT_EQ(cp.placed, occupied);  // 1920 slots >= 1816 voxels
  ASSERT_EQ(cp.logits.sizes(), (std::vector<int64_t>{60, 32, 17}));
  ASSERT_EQ(cp.points_norm.sizes(), (std::vector<int64_t>{60, 32, 3}));
  const auto pred = sw::voxelize_occupancy(cp.logits, cp.points_norm, vox);
  EXPECT_TRUE(torch::equal(pred, gt)) << (pred != gt).sum().item<int64_t>() << " voxels differ";
}

TEST(Ceiling, PointsSitAtVoxelCentresWithTheirClassAndQueriesAreCompact) {
  const sw::VoxelizeOptions vox;
  const auto gt = plane_and_box();
  const auto cp = sw::ceiling_points(gt, 50, 32, vox, CeilingPlacement::kCover, 1);
  ASSERT_EQ(cp.placed, 1600);
  const auto pts = cp.points_norm.reshape({-1, 3}).slice(0, 0, cp.placed);
  const auto lab = cp.logits.reshape({-1, 17}).slice(0, 0, cp.placed).argmax(1);
  const auto range = torch::tensor({80.0f, 80.0f, 6.4f}), lo = torch::tensor({-40.0f, -40.0f, -1.0f});
  const auto idx = torch::floor((pts * range) / 0.4f + 1e-4f).to(torch::kLong);  // voxel of each point
  const auto frac = (pts * range) / 0.4f - idx.to(torch::kFloat);
  EXPECT_LT((frac - 0.5f).abs().max().item<float>(), 1e-3f);  // at the centre
  for (int64_t p = 0; p < cp.placed; ++p) {
    const auto i = idx[p];
    EXPECT_EQ(gt[i[0].item<int64_t>()][i[1].item<int64_t>()][i[2].item<int64_t>()].item<int64_t>(),
              lab[p].item<int64_t>());
  }
  // every point closer than the centroid filter's 3 m to its query's centroid (so none is dropped)
  const auto m = cp.points_norm * range + lo;  // (Q, R, 3) metres
  const auto d = (m - m.mean(1, true)).norm(2, -1);
  EXPECT_LT(d.max().item<float>(), 3.0f);
}

TEST(Ceiling, SpreadPlacementBeatsRandomOnAShortBudgetAndTheClosingFillsIt) {
  const sw::VoxelizeOptions vox;
  auto gt = torch::full({200, 200, 16}, static_cast<int64_t>(kFree), torch::kUInt8);
  gt.slice(0, 60, 140).slice(1, 60, 140).select(2, 4).fill_(11);  // 6,400 voxels of road
  const int64_t queries = 64, points = 32;                        // 2,048 points: a third of the voxels
  const auto cover = sw::ceiling_points(gt, queries, points, vox, CeilingPlacement::kCover, 7);
  const auto random = sw::ceiling_points(gt, queries, points, vox, CeilingPlacement::kRandom, 7);
  EXPECT_EQ(cover.placed, 2048);
  EXPECT_EQ(random.placed, 2048);
  const double ic = iou_of(gt, cover, vox), ir = iou_of(gt, random, vox);
  // every voxel is within one voxel of a cover point, so the closing restores all but the rim
  EXPECT_GT(ic, 0.9);
  EXPECT_GT(ic, ir + 0.1);
  // without the closing a short budget scores at most the share placed (a few points of the groups that reach
  // past the 3 m centroid filter are dropped)
  sw::VoxelizeOptions no_pad = vox;
  no_pad.padding = false;
  const double share = 2048.0 / 6400.0;
  for (const auto* cp : {&cover, &random}) {
    EXPECT_LE(iou_of(gt, *cp, no_pad), share + 1e-12);
    EXPECT_GT(iou_of(gt, *cp, no_pad), share - 0.01);
  }
}

TEST(Ceiling, PaddingQueriesPredictNothingAndBadInputsAreRejected) {
  const sw::VoxelizeOptions vox;
  auto gt = torch::full({200, 200, 16}, static_cast<int64_t>(kFree), torch::kUInt8);
  gt[100][100][3] = 15;  // one manmade voxel, 10 queries of 4 points
  const auto cp = sw::ceiling_points(gt, 10, 4, vox, CeilingPlacement::kRandom, 0);
  EXPECT_EQ(cp.placed, 1);
  EXPECT_TRUE(torch::equal(cp.points_norm[0][3], cp.points_norm[0][0]));  // slots repeat the first point
  const auto pred = sw::voxelize_occupancy(cp.logits, cp.points_norm, vox);
  EXPECT_EQ((pred != kFree).sum().item<int64_t>(), 1);
  EXPECT_EQ(pred[100][100][3].item<int64_t>(), 15);
  EXPECT_THROW(sw::ceiling_points(gt.slice(2, 0, 8), 10, 4, vox, CeilingPlacement::kCover, 0), sw::Error);
  EXPECT_THROW(sw::parse_ceiling_placement("grid"), sw::ConfigError);
  EXPECT_EQ(sw::parse_ceiling_placement("cover"), CeilingPlacement::kCover);
}

}  // namespace
