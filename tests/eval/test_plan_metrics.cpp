// Planning L2 / collision (docs/data-eval.md §5.4) on hand-built trajectories and obstacle maps.
#include <gtest/gtest.h>
#include <torch/torch.h>

#include <cmath>
#include <set>

#include "core/error.h"
#include "eval/metric_tables.h"
#include "eval/plan_metrics.h"

namespace {

using sw::Pixel;

torch::Tensor empty_occ(int64_t steps = 6) { return torch::zeros({steps, 200, 200}, torch::kBool); }

TEST(PlanMetrics, EgoFootprintIs32Pixels) {
  // forward -1.542 .. 2.542 m -> rows (f + 49.75) / 0.5 = 96.416 .. 104.584 -> 97..104
  // left -0.925 .. 0.925 m -> cols 97.65 .. 101.35 -> 98..101
  const auto fp = sw::ego_footprint_pixels();
  ASSERT_EQ(fp.size(), 32u);
  std::set<Pixel> got(fp.begin(), fp.end()), want;
  for (int64_t r = 97; r <= 104; ++r)
    for (int64_t c = 98; c <= 101; ++c) want.insert({r, c});
  EXPECT_EQ(got, want);
}

TEST(PlanMetrics, PolygonPixelsLikeSkimage) {
  // triangle (0,0) (0,4) (4,0) in (row, col): integer points strictly inside or on the "lower-left" edges by the
  // crossing rule; skimage gives (0,0),(0,1),(0,2),(0,3),(1,0),(1,1),(1,2),(2,0),(2,1),(3,0) = 10 pixels
  const auto px = sw::polygon_pixels({0, 0, 4}, {0, 4, 0});
  std::set<Pixel> got(px.begin(), px.end());
  std::set<Pixel> want = {{0, 0}, {0, 1}, {0, 2}, {0, 3}, {1, 0}, {1, 1}, {1, 2}, {2, 0}, {2, 1}, {3, 0}};
  EXPECT_EQ(got, want);
}

TEST(PlanMetrics, LidarToBevMapping) {
  // LiDAR x right, y forward -> (forward, left) = (y, -x); AD-MLP PlanningMetric_3 mirrors: (y, x)
  auto b = sw::lidar_to_bev(1.f, 2.f);
  EXPECT_FLOAT_EQ(b[0], 2.f);
  EXPECT_FLOAT_EQ(b[1], -1.f);
  auto m = sw::lidar_to_bev(1.f, 2.f, true);
  EXPECT_FLOAT_EQ(m[1], 1.f);
}

TEST(PlanMetrics, FootprintCollisionPixelRule) {
  const auto fp = sw::ego_footprint_pixels();
  auto hit = [&](float f, float l, int64_t r, int64_t c) {
    torch::Tensor occ = torch::zeros({200, 200}, torch::kUInt8);
    occ[r][c] = 1;
    return sw::footprint_collides(f, l, fp, occ);
  };
  // at the origin: rows 97..104, cols 98..101
  EXPECT_TRUE(hit(0, 0, 97, 98));
  EXPECT_TRUE(hit(0, 0, 104, 101));
  EXPECT_FALSE(hit(0, 0, 96, 98));
  EXPECT_FALSE(hit(0, 0, 105, 100));
  EXPECT_FALSE(hit(0, 0, 100, 97));
  EXPECT_FALSE(hit(0, 0, 100, 102));
  // forward 1 m -> +2 rows (99..106); left 0.5 m -> +1 col (99..102)
  EXPECT_TRUE(hit(1, 0.5f, 106, 102));
  EXPECT_FALSE(hit(1, 0.5f, 98, 100));
  // truncation toward zero of forward/0.5 + rr: 0.74 m -> 1.48 -> rows int(98.48)..int(105.48) = 98..105
  EXPECT_TRUE(hit(0.74f, 0, 105, 100));
  EXPECT_FALSE(hit(0.74f, 0, 97, 100));
  // -0.3 m -> -0.6 -> rows int(96.4)..int(103.4) = 96..103
  EXPECT_TRUE(hit(-0.3f, 0, 96, 100));
  EXPECT_FALSE(hit(-0.3f, 0, 104, 100));
  // far away: rows 217..224 clip to 199 -> a row-199 obstacle in the footprint columns collides
  EXPECT_TRUE(hit(60, 0, 199, 99));
  EXPECT_FALSE(hit(60, 0, 198, 99));
}

TEST(PlanMetrics, PointCollisionPixelRule) {
  auto hit = [](float f, float l, int64_t r, int64_t c) {
    torch::Tensor occ = torch::zeros({200, 200}, torch::kUInt8);
    occ[r][c] = 1;
    return sw::point_collides(f, l, occ);
  };
  EXPECT_TRUE(hit(0, 0, 99, 99));        // (0 + 49.75) / 0.5 = 99.5 -> 99
  EXPECT_TRUE(hit(50.f, 0, 199, 99));    // 199.5 -> 199
  EXPECT_FALSE(hit(50.3f, 0, 199, 99));  // 200.1 -> out of the grid: not counted (no clipping)
  EXPECT_TRUE(hit(-49.9f, 0, 0, 99));    // -0.3 truncates to 0: inside
  EXPECT_FALSE(hit(-50.5f, 0, 0, 99));   // -1.5 -> -1: outside
}

// Sample 1: GT straight ahead x = 0, y = 1..6; prediction 1 m to the right (x = 1) -> L2 = 1 at every step.
//   step 1: obstacle (101, 96) is under the prediction (forward 2 -> rows 101..108; left -1 -> cols 96..99) but
//           not under the GT (cols 98..101): counted; plus (103, 97) = the predicted point's own pixel
//           (int((2 + 49.75) / 0.5) = 103, int((-1 + 49.75) / 0.5) = 97): obj_col.
//   step 3: obstacle (105, 98) is under both (GT rows 105..112, cols 98..101): GT collides -> not counted.
// Sample 2: perfect prediction, no obstacles.
struct TwoSamples {
  torch::Tensor gt = torch::zeros({6, 2});
  torch::Tensor pred;
  torch::Tensor occ = empty_occ();
  TwoSamples() {
    for (int t = 0; t < 6; ++t) gt[t][1] = static_cast<float>(t + 1);
    pred = gt.clone();
    pred.select(1, 0).fill_(1.f);
    occ[1][101][96] = true;
    occ[1][103][97] = true;
    occ[3][105][98] = true;
  }
};

TEST(PlanMetrics, BothProtocolsOnHandBuiltSamples) {
  TwoSamples s;
  sw::PlanningEvaluator ev;
  ev.add(s.pred, s.gt, s.occ);
  ev.add(s.gt, s.gt, empty_occ());
  const auto r = ev.result();
  ASSERT_EQ(r.num_samples, 2);
  ASSERT_EQ(r.horizons.size(), 3u);
  // per step over 2 samples: L2 0.5; box collisions: step 1 -> 1/2, others 0; step 3 excluded by the GT rule
  for (const auto& h : r.horizons) {
    EXPECT_NEAR(h.l2_stp3, 0.5, 1e-7);
    EXPECT_NEAR(h.l2_uniad, 0.5, 1e-7);
    ASSERT_EQ(static_cast<int64_t>(h.box_col_per_step.size()), h.steps);
    EXPECT_DOUBLE_EQ(h.box_col_per_step[1], 0.5);
    EXPECT_DOUBLE_EQ(h.obj_col_per_step[1], 0.5);
    if (h.steps > 3) EXPECT_DOUBLE_EQ(h.box_col_per_step[3], 0.0);
  }
  // ST-P3: mean over the first 2T steps; UniAD: value at step 2T
  EXPECT_DOUBLE_EQ(r.horizons[0].col_stp3, 0.25);      // (0 + 0.5) / 2
  EXPECT_DOUBLE_EQ(r.horizons[1].col_stp3, 0.125);     // 0.5 / 4
  EXPECT_DOUBLE_EQ(r.horizons[2].col_stp3, 0.5 / 6);
  EXPECT_DOUBLE_EQ(r.horizons[0].col_uniad, 0.5);      // step index 1
  EXPECT_DOUBLE_EQ(r.horizons[1].col_uniad, 0.0);      // step index 3: GT collides, not counted
  EXPECT_DOUBLE_EQ(r.horizons[2].col_uniad, 0.0);
  EXPECT_DOUBLE_EQ(r.horizons[0].obj_col_stp3, 0.25);
  EXPECT_DOUBLE_EQ(r.avg_col_stp3(), (0.25 + 0.125 + 0.5 / 6) / 3);
  EXPECT_DOUBLE_EQ(r.avg_col_uniad(), 0.5 / 3);

  const std::string md = sw::plan_table_markdown(r, {"", "val", "h", "c"});
  EXPECT_NE(md.find("| L2 (m), ST-P3: avg up to T | 0.50 | 0.50 | 0.50 | 0.50 |"), std::string::npos) << md;
  EXPECT_NE(md.find("| Col. (%), ST-P3: avg up to T | 25.00 | 12.50 | 8.33 | 15.28 |"), std::string::npos) << md;
  EXPECT_NE(md.find("| Col. (%), UniAD: at T | 50.00 | 0.00 | 0.00 | 16.67 |"), std::string::npos) << md;
  EXPECT_NE(md.find("PlanningMetric"), std::string::npos);
  const std::string csv = sw::plan_table_csv(r, {});
  EXPECT_NE(csv.find("metric,1s,2s,3s,avg\nl2_stp3_m,0.50,0.50,0.50,0.50\n"), std::string::npos) << csv;
}

TEST(PlanMetrics, AdMlpVariantMirrorsAndZeroes) {
  TwoSamples s;
  sw::PlanningOptions o;
  o.admlp_variant = true;
  sw::PlanningEvaluator ev(o);
  ev.add(s.pred, s.gt, s.occ);
  auto r = ev.result();
  // mirrored: the prediction reaches cols 100..103 and misses (101, 96); obj_col is always 0
  EXPECT_DOUBLE_EQ(r.horizons[0].col_stp3, 0.0);
  EXPECT_DOUBLE_EQ(r.horizons[0].obj_col_stp3, 0.0);
  EXPECT_NEAR(r.horizons[0].l2_stp3, 1.0, 1e-7);  // L2 is unaffected by the mirror

  // zeroing per evaluated slice: steps 0, 1 are 0.05 (|p| < 0.1), steps 2.. equal the GT
  torch::Tensor gt = s.gt;
  torch::Tensor pred = gt.clone();
  pred.narrow(0, 0, 2).fill_(0.05f);
  sw::PlanningEvaluator v(o), plain;
  v.add(pred, gt, empty_occ());
  plain.add(pred, gt, empty_occ());
  const double e0 = std::sqrt(0.05 * 0.05 + 0.95 * 0.95), e1 = std::sqrt(0.05 * 0.05 + 1.95 * 1.95);
  // 1 s slice (2 steps) has max |p| 0.05 -> zeroed: L2 = mean(|gt_0|, |gt_1|) = 1.5
  EXPECT_NEAR(v.result().horizons[0].l2_stp3, 1.5, 1e-6);
  EXPECT_NEAR(plain.result().horizons[0].l2_stp3, (e0 + e1) / 2, 1e-6);
  // 2 s slice contains step 2 (y = 3) -> not zeroed: same as the plain metric
  EXPECT_NEAR(v.result().horizons[1].l2_stp3, (e0 + e1) / 4, 1e-6);
  EXPECT_NEAR(v.result().horizons[1].l2_uniad, 0.0, 1e-7);
  EXPECT_NE(sw::plan_table_markdown(v.result(), {}).find("PlanningMetric_3"), std::string::npos);
}

TEST(PlanMetrics, RejectsBadInput) {
  sw::PlanningEvaluator ev;
  EXPECT_THROW(ev.add(torch::zeros({4, 2}), torch::zeros({6, 2}), empty_occ()), sw::DataError);
  EXPECT_THROW(ev.add(torch::zeros({6, 2}), torch::zeros({6, 2}), empty_occ(4)), sw::DataError);
  EXPECT_THROW(ev.add(torch::zeros({6, 2}), torch::zeros({6, 2}), torch::zeros({6, 100, 100})), sw::DataError);
  torch::Tensor nan = torch::zeros({6, 2});
  nan[2][0] = std::nanf("");
  EXPECT_THROW(ev.add(nan, torch::zeros({6, 2}), empty_occ()), sw::DataError);
  EXPECT_EQ(ev.num_samples(), 0);
  // (7, 3) GT rows with yaw are fine once row 0 is dropped by the caller; (6, 3) reads only x, y
  ev.add(torch::zeros({6, 2}), torch::zeros({6, 3}), empty_occ());
  EXPECT_EQ(ev.num_samples(), 1);
}

TEST(PlanMetrics, ObstacleRasterFromBoxes) {
  // axis-aligned: centre (10, -5), l 4 along x, w 2 along y -> corners x 8/12, y -6/-4
  // rows round((x + 50) / 0.5) = 116..124, cols round((y + 50) / 0.5) = 88..92, filled inclusive: 9 x 5 = 45
  torch::Tensor g = sw::rasterize_obstacles({{10, -5, 2, 4, 0}});
  ASSERT_EQ(g.sizes(), (std::vector<int64_t>{200, 200}));
  EXPECT_EQ(g.scalar_type(), torch::kBool);
  EXPECT_EQ(g.sum().item<int64_t>(), 45);
  EXPECT_TRUE(g.narrow(0, 116, 9).narrow(1, 88, 5).all().item<bool>());
  // yaw 90 deg: length along y -> rows 118..122, cols 86..94
  torch::Tensor r = sw::rasterize_obstacles({{10, -5, 2, 4, M_PI / 2}});
  EXPECT_EQ(r.sum().item<int64_t>(), 45);
  EXPECT_TRUE(r.narrow(0, 118, 5).narrow(1, 86, 9).all().item<bool>());
  // yaw 45 deg, 4 x 4 at the origin: a diamond with vertices 5.66 px away -> rounded to 6: |dr| + |dc| <= 6
  torch::Tensor d = sw::rasterize_obstacles({{0, 0, 4, 4, M_PI / 4}});
  EXPECT_EQ(d.sum().item<int64_t>(), 85);  // 2 * 6 * 7 + 1
  EXPECT_TRUE(d[94][100].item<bool>());
  EXPECT_FALSE(d[94][101].item<bool>());
  // a box reaching past +50 m is clipped like cv2.fillPoly: x 47..51 -> rows 194..202 -> 194..199 (6),
  // y -1..1 -> cols 98..102 (5); two boxes are OR-ed
  torch::Tensor edge = sw::rasterize_obstacles({{49, 0, 2, 4, 0}});
  EXPECT_EQ(edge.sum().item<int64_t>(), 30);
  EXPECT_TRUE(edge[199][102].item<bool>());
  EXPECT_EQ(sw::rasterize_obstacles({{10, -5, 2, 4, 0}, {-20, 20, 2, 4, 0}}).sum().item<int64_t>(), 90);
}

}  // namespace
