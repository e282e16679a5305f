// get_occ voxelisation (docs/model.md §9): every step on hand-built inputs, then the whole routine.
#include <gtest/gtest.h>
#include <torch/torch.h>

#include <cmath>

#include "core/error.h"
#include "eval/eval_config.h"
#include "eval/voxelize.h"
#include "ops/cuda_ops.h"

namespace {

using sw::VoxelizeOptions;

torch::Tensor probs_to_logits(const torch::Tensor& p) { return torch::log(p / (1 - p)); }

// (Q, R, 17) scores filled with `base`, then one value per (q, r) set on class `cls`
torch::Tensor scores_with(int64_t q, int64_t r, float base) { return torch::full({q, r, 17}, base); }

TEST(Voxelize, OptionsFromConfigAndGridDims) {
  sw::EvalConfig e;
  e.ctr_dist_thr = 2.5;
  auto o = VoxelizeOptions::from_config({-40, -40, -1, 40, 40, 5.4}, 0.4, e);  // the default model.pc_range
  EXPECT_EQ(o.grid_dims(), (std::array<int64_t, 3>{200, 200, 16}));  // 80/0.4, 80/0.4, 6.4/0.4
  EXPECT_EQ(o.num_classes(), 17);
  EXPECT_DOUBLE_EQ(o.ctr_dist_thr, 2.5);
  EXPECT_DOUBLE_EQ(o.score_thr[15], 0.25);
  EXPECT_DOUBLE_EQ(o.score_thr[16], 0.30);
  o.pc_range[3] = o.pc_range[0];
  EXPECT_THROW(o.validate(), sw::ConfigError);
}

TEST(Voxelize, SpreadSuppressionManmadeThenVegetation) {
  // one query, 4 points; normalised positions (0.5,.5,.5), (0.9,.5,.5), (0.7,.5,.5), (0.7,.5,.5)
  // centroid (0.7, 0.5, 0.5): rho = 0.2, 0.2, 0, 0
  torch::Tensor pts = torch::tensor({0.5f, 0.5f, 0.5f, 0.9f, 0.5f, 0.5f, 0.7f, 0.5f, 0.5f, 0.7f, 0.5f, 0.5f})
                          .view({1, 4, 3});
  torch::Tensor s = scores_with(1, 4, 0.1f);
  s[0][0][15] = 0.8f;  // argmax 15, rho 0.2 -> factor 0.1/0.2 = 0.5, applied once: 0.4 (and 16 stays 0.35)
  s[0][0][16] = 0.7f;
  s[0][1][16] = 0.6f;  // argmax 16, rho 0.2 -> 0.3, others 0.05
  s[0][2][15] = 0.9f;  // rho 0 -> factor min(1, inf) = 1: unchanged
  s[0][3][4] = 0.9f;   // argmax 4: untouched
  torch::Tensor out = sw::spread_suppress(s, pts, 0.1);
  EXPECT_NEAR(out[0][0][15].item<float>(), 0.4f, 1e-6);
  EXPECT_NEAR(out[0][0][16].item<float>(), 0.35f, 1e-6);  // not suppressed a second time by the 16 pass
  EXPECT_NEAR(out[0][0][0].item<float>(), 0.05f, 1e-6);   // all 17 scores scaled
  EXPECT_NEAR(out[0][1][16].item<float>(), 0.3f, 1e-6);
  EXPECT_NEAR(out[0][1][3].item<float>(), 0.05f, 1e-6);
  EXPECT_NEAR(out[0][2][15].item<float>(), 0.9f, 1e-7);
  EXPECT_TRUE(torch::equal(out[0][3], s[0][3]));
}

TEST(Voxelize, SpreadSuppressionUsesNormalisedDistance) {
  // two points 0.4 normalised apart in z (2.56 m): rho = 0.2 -> factor 0.5, although each is only 1.28 m from
  // the centroid (the same offset in x would be 16 m)
  torch::Tensor pts = torch::tensor({0.5f, 0.5f, 0.3f, 0.5f, 0.5f, 0.7f}).view({1, 2, 3});
  torch::Tensor s = scores_with(1, 2, 0.0f);
  s[0][0][15] = 0.8f;
  s[0][1][15] = 0.8f;
  torch::Tensor out = sw::spread_suppress(s, pts, 0.1);
  EXPECT_NEAR(out[0][0][15].item<float>(), 0.4f, 1e-6);
  EXPECT_NEAR(out[0][1][15].item<float>(), 0.4f, 1e-6);
}

TEST(Voxelize, DecodePoints) {
  std::array<double, 6> r = {-40, -40, -1, 40, 40, 5.4};
  torch::Tensor n = torch::tensor({0.f, 0.f, 0.f, 1.f, 1.f, 1.f, 0.5f, 0.25f, 0.5f}).view({3, 3});
  torch::Tensor m = sw::decode_points(n, r);
  // (0,0,0) -> (-40,-40,-1); (1,1,1) -> (40,40,5.4); (0.5,0.25,0.5) -> (0,-20,2.2)
  torch::Tensor want = torch::tensor({-40.f, -40.f, -1.f, 40.f, 40.f, 5.4f, 0.f, -20.f, 2.2f}).view({3, 3});
  EXPECT_TRUE(torch::allclose(m, want, 0, 1e-5));
}

TEST(Voxelize, KeepMaskDistanceAndPerClassThreshold) {
  // query 0 (metres): x = 0, 2, 7, 3 -> centroid x = 3 -> distances 3, 1, 4, 0; strict < 3 keeps points 1 and 3
  // query 1: all points at one place (distance 0); per-class thresholds, strict >:
  //   p0 argmax 15 at 0.25 (thr 0.25) -> drop; p1 argmax 15 at 0.26 -> keep;
  //   p2 argmax 0 at 0.30 (thr 0.35) -> drop; p3 argmax 16 at 0.31 (thr 0.30) -> keep
  torch::Tensor pts = torch::zeros({2, 4, 3});
  pts[0][1][0] = 2;
  pts[0][2][0] = 7;
  pts[0][3][0] = 3;
  torch::Tensor s = torch::full({2, 4, 17}, 0.01f);
  for (int r = 0; r < 4; ++r) s[0][r][4] = 0.9f;
  s[1][0][15] = 0.25f;
  s[1][1][15] = 0.26f;
  s[1][2][0] = 0.30f;
  s[1][3][16] = 0.31f;
  VoxelizeOptions o;
  torch::Tensor keep = sw::point_keep_mask(s, pts, sw::threshold_tensor(o, torch::kCPU), 3.0);
  torch::Tensor want = torch::tensor({0, 1, 0, 1, 0, 1, 0, 1}, torch::kBool).view({2, 4});
  EXPECT_TRUE(torch::equal(keep, want)) << keep;
}

TEST(Voxelize, ScatterMaxIndexRangeAndKeep) {
  VoxelizeOptions o;  // 200 x 200 x 16, 0.4 m from (-40, -40, -1)
  // p0 (-40,-40,-1) -> voxel (0,0,0); p1 (-39.61,-40,-1) -> (0,0,0) as well (0.39 / 0.4 floors to 0)
  // p2 (0.1,0.1,0.1) -> (100,100,2): 40.1/0.4 = 100.25, 1.1/0.4 = 2.75; p3 (40.01,0.1,0.1) -> x 200: out of range
  // p4 (-40.01, 0.1, 0.1) -> x index -1: out of range; p5 at p2's voxel but keep = false: ignored
  // p6 (0.1,0.1,5.39) -> z index floor(6.39/0.4) = 15 (last layer)
  torch::Tensor pts = torch::tensor({-40.f, -40.f, -1.f, -39.61f, -40.f, -1.f, 0.1f, 0.1f, 0.1f, 40.01f, 0.1f, 0.1f,
                                     -40.01f, 0.1f, 0.1f, 0.1f, 0.1f, 0.1f, 0.1f, 0.1f, 5.39f})
                          .view({7, 3});
  torch::Tensor s = torch::tensor({0.2f, 0.9f, 0.1f, 0.5f, 0.3f, 0.4f, 0.6f, 0.7f, 0.8f, 0.9f, 0.9f, 0.9f,
                                   0.9f, 0.9f, 0.9f, 0.99f, 0.99f, 0.99f, 0.3f, 0.2f, 0.1f})
                        .view({7, 3});
  torch::Tensor keep = torch::tensor({1, 1, 1, 1, 1, 0, 1}, torch::kBool);
  torch::Tensor occ = sw::scatter_max_voxels(pts, s, o, keep);
  ASSERT_EQ(occ.sizes(), (std::vector<int64_t>{200, 200, 16, 3}));
  // (0,0,0) = elementwise max of p0 and p1 = (0.5, 0.9, 0.4)
  EXPECT_TRUE(torch::allclose(occ[0][0][0], torch::tensor({0.5f, 0.9f, 0.4f})));
  EXPECT_TRUE(torch::allclose(occ[100][100][2], torch::tensor({0.6f, 0.7f, 0.8f})));
  EXPECT_TRUE(torch::allclose(occ[100][100][15], torch::tensor({0.3f, 0.2f, 0.1f})));
  EXPECT_EQ((occ.amax(-1) > 0).sum().item<int64_t>(), 3);  // nothing else was written
  // without the keep mask p5 raises (100,100,2) to 0.99
  torch::Tensor occ2 = sw::scatter_max_voxels(pts, s, o);
  EXPECT_NEAR(occ2[100][100][2][0].item<float>(), 0.99f, 1e-7);
}

TEST(Voxelize, VoxelRowsIndexRuleAndDumpRow) {
  // the same seven points as above: rows x * 3200 + y * 16 + z, 640000 (the dump row) outside the grid
  VoxelizeOptions o;
  torch::Tensor pts = torch::tensor({-40.f, -40.f, -1.f, -39.61f, -40.f, -1.f, 0.1f, 0.1f, 0.1f, 40.01f, 0.1f, 0.1f,
                                     -40.01f, 0.1f, 0.1f, 0.f, 0.f, 0.f, 0.1f, 0.1f, 5.39f, 40.f, 0.f, 0.f})
                          .view({8, 3});
  const torch::Tensor rows = sw::voxel_rows(pts, o);
  ASSERT_EQ(rows.scalar_type(), torch::kLong);
  const std::vector<int64_t> want{0, 0, 100 * 3200 + 100 * 16 + 2, 640000, 640000, 99 * 3200 + 99 * 16 + 2,
                                  100 * 3200 + 100 * 16 + 15, 199 * 3200 + 99 * 16 + 2};  // [QUIRK] 0 -> 99, 40 -> 199
  EXPECT_EQ(std::vector<int64_t>(rows.data_ptr<int64_t>(), rows.data_ptr<int64_t>() + 8), want);
  EXPECT_THROW(sw::voxel_rows(pts.view({4, 6}), o), sw::Error);
}

TEST(Voxelize, ScatterIndexIsFloat32FloorDivisionLikeReference) {
  // [QUIRK] the reference computes ((p - p_min) // voxel_size) on float32 tensors: 40 // 0.4f = 99 (fmod-based
  // floor division; Python's 40 // 0.4 is 99.0 too), so a point exactly on the boundary x = 0 falls in voxel 99,
  // and x = 40 (the far edge) in voxel 199 instead of being dropped.
  VoxelizeOptions o;
  torch::Tensor pts = torch::tensor({0.f, 0.f, 0.f, 40.f, 0.f, 0.f}).view({2, 3});
  torch::Tensor s = torch::tensor({0.5f, 0.6f}).view({2, 1});
  torch::Tensor occ = sw::scatter_max_voxels(pts, s, o);
  // z: 1 // 0.4f = 2
  EXPECT_FLOAT_EQ(occ[99][99][2][0].item<float>(), 0.5f);
  EXPECT_FLOAT_EQ(occ[199][99][2][0].item<float>(), 0.6f);
}

TEST(Voxelize, ClosingFillsGapsAndIgnoresOutOfGrid) {
  // 5x5x5 grid, 2 classes, thr (0.5, 0.5). Voxels (1,2,2) and (3,2,2) have (0.8, 0); (2,2,2) is empty.
  // dilation: 0.8 on the union of the two 3x3x3 cubes = x 0..4, y 1..3, z 1..3.
  // erosion (min over in-grid neighbours): (2,2,2), (1,2,2), (3,2,2) -> 0.8; (0,2,2) and (4,2,2) -> 0.8 too,
  // because their out-of-grid neighbours (x = -1, 5) are ignored; (2,1,2) -> 0 (its neighbour y = 0 is 0).
  torch::Tensor occ = torch::zeros({5, 5, 5, 2});
  occ[1][2][2][0] = 0.8f;
  occ[3][2][2][0] = 0.8f;
  torch::Tensor thr = torch::tensor({0.5f, 0.5f});
  torch::Tensor out = sw::close_and_restore(occ, thr);
  for (int x = 0; x < 5; ++x) EXPECT_NEAR(out[x][2][2][0].item<float>(), 0.8f, 1e-7) << "x=" << x;
  EXPECT_EQ(out[2][1][2][0].item<float>(), 0.f);
  EXPECT_EQ(out[2][2][1][0].item<float>(), 0.f);
  EXPECT_EQ((out.select(3, 0) > 0).sum().item<int64_t>(), 5);
  EXPECT_EQ((out.select(3, 1) > 0).sum().item<int64_t>(), 0);
  // a single isolated voxel is its own closing
  torch::Tensor one = torch::zeros({5, 5, 5, 2});
  one[2][2][2][1] = 0.9f;
  EXPECT_TRUE(torch::equal(sw::close_and_restore(one, thr), one));
}

// The separable closing equals the reference's two max_pool3d calls exactly, on a random volume with ties
// (values on a coarse grid), odd sizes and a size-1 axis.
TEST(Voxelize, SeparableClosingEqualsMaxPool3d) {
  torch::manual_seed(2);
  for (const auto& dims : {std::vector<int64_t>{13, 9, 5, 3}, std::vector<int64_t>{7, 6, 1, 2}}) {
    const torch::Tensor occ = torch::randint(0, 6, dims).to(torch::kFloat) / 5.0f;
    const torch::Tensor vol = occ.permute({3, 0, 1, 2}).unsqueeze(0);
    const torch::Tensor dil = torch::max_pool3d(vol, {3, 3, 3}, {1, 1, 1}, {1, 1, 1});
    const torch::Tensor ero = -torch::max_pool3d(-dil, {3, 3, 3}, {1, 1, 1}, {1, 1, 1});
    const torch::Tensor want = ero.squeeze(0).permute({1, 2, 3, 0});
    const torch::Tensor never = torch::full({dims[3]}, 2.0f);  // no voxel is confident: the closing everywhere
    EXPECT_TRUE(torch::equal(sw::close_and_restore(occ, never), want));
  }
}

TEST(Voxelize, ClosingRestoresConfidentVoxelsOnly) {
  // neighbours (1,2,2), (3,2,2) = (0.8, 0). Centre voxel cases:
  //  a) centre (0.3, 0.45): max 0.45 !> 0.5 -> keeps the closed values (0.8, 0.45)
  //     (ch1: 0.45 dilates over [1..3]^3 and erodes back to 0.45 at the centre)
  //  b) centre (0.1, 0.6): max 0.6 > thr[1] -> original (0.1, 0.6) restored although closing gives 0.8 on ch0
  //  c) thr (0.5, 0.25), centre (0.1, 0.3): argmax 1, 0.3 > 0.25 -> restored (per-class threshold of the argmax)
  auto run = [](float c0, float c1, torch::Tensor thr) {
    torch::Tensor occ = torch::zeros({5, 5, 5, 2});
    occ[1][2][2][0] = 0.8f;
    occ[3][2][2][0] = 0.8f;
    occ[2][2][2][0] = c0;
    occ[2][2][2][1] = c1;
    return sw::close_and_restore(occ, thr)[2][2][2];
  };
  torch::Tensor t55 = torch::tensor({0.5f, 0.5f});
  EXPECT_TRUE(torch::allclose(run(0.3f, 0.45f, t55), torch::tensor({0.8f, 0.45f})));
  EXPECT_TRUE(torch::allclose(run(0.1f, 0.6f, t55), torch::tensor({0.1f, 0.6f})));
  EXPECT_TRUE(torch::allclose(run(0.1f, 0.3f, torch::tensor({0.5f, 0.25f})), torch::tensor({0.1f, 0.3f})));
  EXPECT_TRUE(torch::allclose(run(0.1f, 0.3f, t55), torch::tensor({0.8f, 0.3f})));
}

TEST(Voxelize, LabelsAnyClassAboveItsThresholdThenArgmax) {
  // thr (0.5, 0.3, 0.9); free label = 3
  //  v0 (0.6, 0.1, 0.1)  -> class 0 above -> argmax 0
  //  v1 (0.4, 0.35, 0.1) -> only class 1 above its threshold, but the label is the argmax = 0
  //  v2 (0.2, 0.2, 0.85) -> nothing above -> free (3)
  //  v3 (0.5, 0.3, 0.9)  -> all exactly at threshold (strict >) -> free
  //  v4 (0.7, 0.7, 0)    -> tie -> first index 0
  //  v5 (0.1, 0.2, 0.95) -> 2
  torch::Tensor occ = torch::tensor({0.6f, 0.1f, 0.1f, 0.4f, 0.35f, 0.1f, 0.2f, 0.2f, 0.85f, 0.5f, 0.3f, 0.9f,
                                     0.7f, 0.7f, 0.f, 0.1f, 0.2f, 0.95f})
                          .view({1, 2, 3, 3});
  torch::Tensor lab = sw::label_voxels(occ, torch::tensor({0.5f, 0.3f, 0.9f}));
  EXPECT_EQ(lab.scalar_type(), torch::kUInt8);
  EXPECT_TRUE(torch::equal(lab, torch::tensor({0, 0, 3, 3, 0, 2}, torch::kUInt8).view({1, 2, 3})));
}

TEST(Voxelize, EndToEnd) {
  // a small range keeps the test fast: [-4, 4] x [-4, 4] x [-1, 1.4] at 0.4 m -> 20 x 20 x 6 voxels
  VoxelizeOptions o;
  o.pc_range = {-4, -4, -1, 4, 4, 1.4};
  ASSERT_EQ(o.grid_dims(), (std::array<int64_t, 3>{20, 20, 6}));
  // query 0: 2 points of class 4 (p 0.9) at (0.1, 0.1, 0.1) and (0.9, 0.1, 0.1) m -> voxels (10,10,2) and
  //   (12,10,2) (4.1/0.4 = 10.25, 4.9/0.4 = 12.25, 1.1/0.4 = 2.75): a gap at (11,10,2)
  //   centroid distance 0.4 m < 3; class 4 is not spread-suppressed
  // query 1: 2 points of class 11 with p 0.3 (< 0.35) at (-1.9, 2.1, 0.5): dropped -> nothing
  auto nx = [](float x) { return (x + 4.f) / 8.f; };
  auto nz = [](float z) { return (z + 1.f) / 2.4f; };
  torch::Tensor pts = torch::tensor({nx(0.1f), nx(0.1f), nz(0.1f), nx(0.9f), nx(0.1f), nz(0.1f),
                                     nx(-1.9f), nx(2.1f), nz(0.5f), nx(-1.9f), nx(2.1f), nz(0.5f)})
                          .view({2, 2, 3});
  torch::Tensor p = torch::full({2, 2, 17}, 0.01f);
  p[0][0][4] = 0.9f;
  p[0][1][4] = 0.9f;
  p[1][0][11] = 0.3f;
  p[1][1][11] = 0.3f;
  torch::Tensor lab = sw::voxelize_occupancy(probs_to_logits(p), pts, o);
  ASSERT_EQ(lab.sizes(), (std::vector<int64_t>{20, 20, 6}));
  EXPECT_EQ(lab.scalar_type(), torch::kUInt8);
  EXPECT_EQ(lab[10][10][2].item<int>(), 4);
  EXPECT_EQ(lab[12][10][2].item<int>(), 4);
  EXPECT_EQ(lab[11][10][2].item<int>(), 4);  // filled by the closing
  EXPECT_EQ((lab != 17).sum().item<int64_t>(), 3);
  o.padding = false;
  torch::Tensor raw = sw::voxelize_occupancy(probs_to_logits(p), pts, o);
  EXPECT_EQ(raw[11][10][2].item<int>(), 17);
  EXPECT_EQ((raw != 17).sum().item<int64_t>(), 2);
  // query 1 above threshold -> its voxel (floor(2.1/0.4) = 5, floor(6.1/0.4) = 15, floor(1.5/0.4) = 3) is class 11
  p[1][0][11] = 0.5f;
  EXPECT_EQ(sw::voxelize_occupancy(probs_to_logits(p), pts, o)[5][15][3].item<int>(), 11);
  // all below threshold -> every voxel free
  torch::Tensor none = sw::voxelize_occupancy(probs_to_logits(torch::full({2, 2, 17}, 0.2f)), pts, o);
  EXPECT_EQ((none == 17).all().item<bool>(), true);
}

TEST(Voxelize, RejectsBadShapes) {
  VoxelizeOptions o;
  EXPECT_THROW(sw::voxelize_occupancy(torch::zeros({2, 3, 16}), torch::zeros({2, 3, 3}), o), sw::Error);
  EXPECT_THROW(sw::voxelize_occupancy(torch::zeros({2, 3, 17}), torch::zeros({2, 4, 3}), o), sw::Error);
}

// ---- the fused CUDA kernels (ops/voxelize_kernel.cu) against the ATen path, on the GPU machine -------------

// Random predictions shaped like the model's: Q queries of R points scattered around a centre (some queries
// partly outside the grid, some points beyond the centroid distance), logits such that every class wins
// somewhere, manmade / vegetation often (the spread rule), a quarter of the points above their threshold.
std::pair<torch::Tensor, torch::Tensor> random_prediction(int64_t q, int64_t r, int64_t c, uint64_t seed) {
  torch::manual_seed(seed);
  const auto centre = torch::rand({q, 1, 3}) * 1.1 - 0.05;
  const auto spread = torch::tensor({0.02f, 0.02f, 0.2f}).view({1, 1, 3}) * (torch::rand({q, 1, 1}) * 2);
  auto pts = centre + torch::randn({q, r, 3}) * spread;
  // a few points exactly on voxel faces (normalised k / 200 in x and y): the floor division's edge
  pts.index_put_({torch::indexing::Slice(0, 20), 0, torch::indexing::Slice(0, 2)},
                 torch::randint(0, 200, {20, 2}, torch::kFloat) / 200.0);
  auto logits = torch::randn({q, r, c}) * 1.5 - 2.0;
  const auto winner = torch::randint(0, c, {q, 1, 1}, torch::kLong);
  const auto spread_cls = torch::full({q, 1, 1}, std::min<int64_t>(15, c - 1), torch::kLong) +
                          torch::randint(0, 2, {q, 1, 1}, torch::kLong);
  const auto cls = torch::where(torch::rand({q, 1, 1}) < 0.4, spread_cls.clamp_max(c - 1), winner);
  logits.scatter_add_(2, cls.expand({q, r, 1}), torch::randn({q, r, 1}) + 2.0);
  logits[3][5][2] = std::nanf("");  // a NaN logit drops its point in both paths
  return {logits, pts};
}

// The parity test below is only as good as its inputs: on the CPU path, check that they exercise every rule
// (many occupied voxels of most classes; the spread rule, the centroid distance and the closing each change
// the result; points outside the grid).
TEST(Voxelize, RandomPredictionsExerciseEveryRule) {
  VoxelizeOptions o;
  auto [logits, pts] = random_prediction(1040, 48, 17, 1);
  const auto base = sw::voxelize_occupancy(logits, pts, o);
  const int64_t occupied = (base != 17).sum().item<int64_t>();
  EXPECT_GT(occupied, 2000);
  EXPECT_GE(std::get<0>(at::_unique(base.flatten())).numel(), 15);
  auto changed = [&](VoxelizeOptions v) { return (sw::voxelize_occupancy(logits, pts, v) != base).sum().item<int64_t>(); };
  VoxelizeOptions v = o;
  v.spread_thr = 1e9;  // factor 1: no suppression
  EXPECT_GT(changed(v), 50);
  v = o;
  v.ctr_dist_thr = 1e9;  // keep far points
  EXPECT_GT(changed(v), 50);
  v = o;
  v.padding = false;
  EXPECT_GT(changed(v), 50);
  // some points lie outside the grid on some axis (dropped by the scatter)
  EXPECT_GT((pts.lt(0).logical_or(pts.ge(1))).any(-1).sum().item<int64_t>(), 500);
}

TEST(VoxelizeCuda, FusedKernelsEqualAtenPathBitForBit) {
  if (!sw::ops::cuda_kernels_compiled() || !torch::cuda::is_available())
    GTEST_SKIP() << "no CUDA kernels in this build or no GPU on this machine (CPU CI); runs on the GPU machine";
  struct Case {
    int64_t q, r, c;
    bool padding;
    uint64_t seed;
  };
  // the paper config's shape (1,040 x 48 x 17) with and without the closing, a non-default point count, and
  // 5 classes (no spread rule)
  for (const Case& k : {Case{1040, 48, 17, true, 1}, Case{1040, 48, 17, false, 2}, Case{300, 100, 17, true, 3},
                        Case{500, 48, 5, true, 4}}) {
    SCOPED_TRACE("q=" + std::to_string(k.q) + " r=" + std::to_string(k.r) + " c=" + std::to_string(k.c) +
                 " padding=" + std::to_string(k.padding));
    VoxelizeOptions o;
    o.score_thr.resize(static_cast<size_t>(k.c));
    o.padding = k.padding;
    auto [logits, pts] = random_prediction(k.q, k.r, k.c, k.seed);
    const auto lg = logits.cuda(), pg = pts.cuda();
    const auto fused = sw::voxelize_occupancy(lg, pg, o).cpu();
    VoxelizeOptions ref = o;
    ref.backend = sw::ops::OpBackend::kReference;
    const auto aten_cuda = sw::voxelize_occupancy(lg, pg, ref).cpu();
    const auto cpu = sw::voxelize_occupancy(logits, pts, o);
    // the comparison is not vacuous: thousands of occupied voxels, most classes, and the closing acts
    const int64_t occupied = (cpu != k.c).sum().item<int64_t>();
    EXPECT_GT(occupied, 2000);
    EXPECT_GE(std::get<0>(at::_unique(cpu.flatten())).numel(), std::min<int64_t>(k.c, 10));
    EXPECT_EQ((fused != aten_cuda).sum().item<int64_t>(), 0) << "of " << occupied << " occupied voxels";
    EXPECT_EQ((fused != cpu).sum().item<int64_t>(), 0) << "of " << occupied << " occupied voxels";
    // bf16 logits (the autocast head) read as float32, as the ATen path converts them
    const auto lb = lg.to(torch::kBFloat16);
    EXPECT_TRUE(torch::equal(sw::voxelize_occupancy(lb, pg, o).cpu(), sw::voxelize_occupancy(lb.cpu(), pts, o)));
  }
  // an empty prediction and one whose every point is outside the grid: all free
  VoxelizeOptions o;
  const auto none = sw::voxelize_occupancy(torch::zeros({0, 48, 17}).cuda(), torch::zeros({0, 48, 3}).cuda(), o);
  EXPECT_TRUE((none == 17).all().item<bool>());
  const auto out = sw::voxelize_occupancy(torch::full({4, 8, 17}, 3.0).cuda(), torch::full({4, 8, 3}, 1.5).cuda(), o);
  EXPECT_TRUE((out == 17).all().item<bool>());
}

}  // namespace
