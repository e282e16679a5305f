// Where points land and how sure the classifier is there (eval/score_diagnostics.h), on hand-built points.
#include <gtest/gtest.h>
#include <torch/torch.h>

#include <array>
#include <cmath>
#include <utility>
#include <vector>

#include "core/error.h"
#include "core/occ_labels.h"
#include "eval/score_diagnostics.h"

namespace {

using sw::occ::kFree;

// normalised position of the centre of voxel (i, j, k) for the default range (80 x 80 x 6.4 m, 0.4 m voxels)
std::vector<float> voxel_centre_norm(int i, int j, int k) {
  return {static_cast<float>((i + 0.5) / 200.0), static_cast<float>((j + 0.5) / 200.0),
          static_cast<float>((k + 0.5) / 16.0)};
}

float logit(double p) { return static_cast<float>(std::log(p / (1 - p))); }

// one query whose points are the centres of the given voxels (i, j, k): (1, R, 3) normalised
torch::Tensor query_at_voxels(const std::vector<std::array<int, 3>>& voxels) {
  auto points = torch::zeros({1, static_cast<int64_t>(voxels.size()), 3});
  for (size_t r = 0; r < voxels.size(); ++r) {
    const auto c = voxel_centre_norm(voxels[r][0], voxels[r][1], voxels[r][2]);
    for (int a = 0; a < 3; ++a) points[0][static_cast<int64_t>(r)][a] = c[static_cast<size_t>(a)];
  }
  return points;
}

TEST(ScoreDiagnostics, SortsPointsByTheGtVoxelTheyLandInAndCountsWhatTheVoxelisationKeeps) {
  auto gt = torch::full({200, 200, 16}, kFree, torch::kUInt8);
  gt[100][100][2] = 4;   // car
  gt[101][100][2] = 11;  // driveable surface
  // one query, four points within 1 m of each other: on the car (car 0.91: right and kept), on the road (car 0.62:
  // wrong arg-max, kept), on the road again (road 0.31: right, below 0.35), on free space (road 0.8: kept)
  const auto points = query_at_voxels({{100, 100, 2}, {101, 100, 2}, {101, 100, 2}, {100, 101, 2}});
  auto logits = torch::full({1, 4, 17}, logit(0.01));
  logits[0][0][4] = logit(0.91);
  logits[0][1][4] = logit(0.62);
  logits[0][1][11] = logit(0.2);
  logits[0][2][11] = logit(0.31);
  logits[0][3][11] = logit(0.8);

  sw::ScoreDiagnostics d{sw::VoxelizeOptions{}};
  d.add(logits, points, gt);
  EXPECT_EQ(d.occupied().points, 3);
  EXPECT_EQ(d.occupied().kept, 2);
  EXPECT_EQ(d.occupied().above_thr, 2);
  EXPECT_EQ(d.free_space().points, 1);
  EXPECT_EQ(d.free_space().kept, 1);
  EXPECT_NEAR(d.occupied().max_score_sum, 0.91 + 0.62 + 0.31, 1e-5);
  // histogram bins of 0.05: 0.31 -> bin 6, 0.62 -> bin 12, 0.91 -> bin 18; the median is the 0.62 point's bin centre
  EXPECT_EQ(d.occupied().hist[6], 1);
  EXPECT_EQ(d.occupied().hist[12], 1);
  EXPECT_EQ(d.occupied().hist[18], 1);
  EXPECT_NEAR(d.occupied().quantile(0.5), 0.625, 1e-12);
  const auto& car = d.classes()[4];
  EXPECT_EQ(car.points, 1);
  EXPECT_NEAR(car.true_score_sum, 0.91, 1e-5);
  EXPECT_EQ(car.argmax_right, 1);
  EXPECT_EQ(car.kept_right, 1);
  const auto& road = d.classes()[11];
  EXPECT_EQ(road.points, 2);
  EXPECT_NEAR(road.true_score_sum, 0.2 + 0.31, 1e-5);
  EXPECT_EQ(road.argmax_right, 1);  // the 0.31 point: right class, not kept
  EXPECT_EQ(road.kept_right, 0);

  const auto s = d.scalars("diagnostics/scores/0s/");
  EXPECT_NEAR(s.at("diagnostics/scores/0s/occupied/share"), 0.75, 1e-12);
  EXPECT_NEAR(s.at("diagnostics/scores/0s/occupied/kept"), 2.0 / 3.0, 1e-12);
  EXPECT_NEAR(s.at("diagnostics/scores/0s/free/kept"), 1.0, 1e-12);
  EXPECT_NEAR(s.at("diagnostics/scores/0s/class/driveable_surface/true_score"), 0.255, 1e-6);
  EXPECT_NEAR(s.at("diagnostics/scores/0s/class/car/points"), 1.0, 0);
  EXPECT_EQ(s.count("diagnostics/scores/0s/class/bus/points"), 0u);  // classes without points are left out
  EXPECT_EQ(sw::score_diagnostics_unit("diagnostics/scores/0s/class/car/points"), "count");
  EXPECT_EQ(sw::score_diagnostics_unit("diagnostics/scores/2s/occupied/max_score_p50"), "probability");
  EXPECT_EQ(sw::score_diagnostics_unit("diagnostics/scores/2s/free/kept"), "percent");
  EXPECT_EQ(sw::score_diagnostics_unit("miou/0s"), "");
}

TEST(ScoreDiagnostics, CountsFromTheGtSideWhichVoxelsOfEachClassThePointsReach) {
  auto gt = torch::full({200, 200, 16}, kFree, torch::kUInt8);
  for (auto [i, j] : {std::pair{50, 50}, {50, 51}, {52, 50}, {60, 60}}) gt[i][j][4] = 4;  // four car voxels
  gt[10][10][4] = 16;  // vegetation that no point comes near
  // one query: a kept car point on car voxel (50,50), a road-scored point on car voxel (50,51), a car point on the
  // free voxel (51,50) next to car voxel (52,50); car voxels (52,50) and (60,60) hold no point
  const auto points = query_at_voxels({{50, 50, 4}, {50, 51, 4}, {51, 50, 4}});
  auto logits = torch::full({1, 3, 17}, logit(0.01));
  logits[0][0][4] = logit(0.9);
  logits[0][1][11] = logit(0.8);
  logits[0][2][4] = logit(0.9);
  sw::ScoreDiagnostics d{sw::VoxelizeOptions{}};
  d.add(logits, points, gt);
  const auto& car = d.classes()[4];
  EXPECT_EQ(car.gt_voxels, 4);
  EXPECT_EQ(car.gt_reached, 2);     // (50,50) and (50,51)
  EXPECT_EQ(car.gt_right_kept, 1);  // (50,50): its point is kept with arg-max car; (50,51)'s is road
  EXPECT_EQ(d.classes()[16].gt_voxels, 1);
  EXPECT_EQ(d.classes()[16].gt_reached, 0);
  EXPECT_EQ(d.classes()[11].gt_voxels, 0);
  d.add(logits, points, gt);  // a second sample: counts add up, shares stay
  EXPECT_EQ(d.classes()[4].gt_voxels, 8);
  const auto s = d.scalars("diagnostics/scores/0s/");
  EXPECT_NEAR(s.at("diagnostics/scores/0s/class/car/gt_voxels"), 8.0, 0);
  EXPECT_NEAR(s.at("diagnostics/scores/0s/class/car/gt_reached"), 0.5, 1e-12);
  EXPECT_NEAR(s.at("diagnostics/scores/0s/class/car/gt_right_kept"), 0.25, 1e-12);
  EXPECT_NEAR(s.at("diagnostics/scores/0s/class/vegetation/gt_reached"), 0.0, 0);
  EXPECT_EQ(s.count("diagnostics/scores/0s/class/vegetation/points"), 0u);  // GT but no points on it
  EXPECT_EQ(s.count("diagnostics/scores/0s/class/driveable_surface/gt_voxels"), 0u);  // no GT voxels: no gt_ keys
  EXPECT_EQ(sw::score_diagnostics_unit("diagnostics/scores/0s/class/car/gt_voxels"), "count");
  EXPECT_EQ(sw::score_diagnostics_unit("diagnostics/scores/0s/class/car/gt_reached"), "percent");
}

TEST(ScoreDiagnostics, TheCentroidRuleAndPointsOutsideTheGrid) {
  auto gt = torch::full({200, 200, 16}, kFree, torch::kUInt8);
  gt[0][0][0] = 16;  // vegetation in the corner voxel
  // two points 8 m apart (each 4 m from the centroid: both dropped by the 3 m rule although they score 0.95), one of
  // them on the vegetation voxel, the other below the grid (z < -1 m): free
  auto points = torch::zeros({1, 2, 3});
  auto c = voxel_centre_norm(0, 0, 0);
  for (int a = 0; a < 3; ++a) points[0][0][a] = c[a];
  points[0][1][0] = c[0] + 8.0f / 80.0f;
  points[0][1][1] = c[1];
  points[0][1][2] = -0.5f;
  auto logits = torch::full({1, 2, 17}, logit(0.01));
  logits[0][0][4] = logit(0.95);
  logits[0][1][4] = logit(0.95);
  sw::ScoreDiagnostics d{sw::VoxelizeOptions{}};
  d.add(logits, points, gt);
  EXPECT_EQ(d.occupied().points, 1);
  EXPECT_EQ(d.occupied().above_thr, 1);
  EXPECT_EQ(d.occupied().kept, 0);
  EXPECT_EQ(d.free_space().points, 1);
  EXPECT_EQ(d.free_space().kept, 0);
  EXPECT_EQ(d.classes()[16].argmax_right, 0);
  EXPECT_THROW(d.add(logits, points, torch::zeros({200, 200, 15}, torch::kUInt8)), sw::Error);
  EXPECT_THROW(d.add(logits.narrow(2, 0, 16), points, gt), sw::Error);
}

}  // namespace
