// Occupancy GT point sets: single frame on the real Occ3D frame, stacked multi-frame GT priorities and filter.
#include "data/occ_gt.h"

#include <cmath>
#include <string>
#include <vector>

#include "core/error.h"
#include "test_util.h"

using namespace sw;

namespace {
torch::Tensor empty_grid() { return torch::full({200, 200, 16}, 17, torch::kUInt8); }
torch::Tensor translation(double x, double y, double z) {
  torch::Tensor m = torch::eye(4, torch::kFloat);
  m[0][3] = x;
  m[1][3] = y;
  m[2][3] = z;
  return m;
}
}  // namespace

TEST(OccGt, SingleFramePointsOfRealFrame) {
  SW_REQUIRE_REALDATA(shared);
  auto l = read_occ3d_labels(
      shared + "/realdata/CVPR2023-3D-Occupancy-Prediction/data/29796060110c4163b07f06eff4af0753/labels.npz", false);
  torch::Tensor sem = occ_to_tensor(l);
  OccPoints p = occ_points(sem);
  ASSERT_EQ(p.points.size(0), 640000 - 600908);
  EXPECT_EQ(p.labels[0].item<int64_t>(), 15);  // voxel (0, 29, 4)
  EXPECT_NEAR(p.points[0][0].item<float>(), -39.8f, 1e-5);
  EXPECT_NEAR(p.points[0][1].item<float>(), -28.2f, 1e-5);
  EXPECT_NEAR(p.points[0][2].item<float>(), 0.8f, 1e-5);
  EXPECT_EQ(p.labels.max().item<int64_t>(), 16);
  EXPECT_EQ((p.labels == 11).sum().item<int64_t>(), 8433);

  // stacked GT with F = 6 identical frames and identity transforms: every voxel maps onto one stacked voxel
  torch::Tensor occ = sem.unsqueeze(0).repeat({7, 1, 1, 1});
  torch::Tensor f2c = torch::eye(4).unsqueeze(0).repeat({6, 1, 1});
  OccPoints s = stacked_gt(occ, f2c);
  ASSERT_EQ(s.points.size(0), p.points.size(0));
  EXPECT_TRUE(torch::allclose(s.points, p.points, 1e-5, 1e-4));
  EXPECT_TRUE(torch::equal(s.labels, p.labels));
  EXPECT_EQ(s.stamps.sizes(), (std::vector<int64_t>{p.points.size(0), 7}));
  EXPECT_EQ(s.stamps.sum().item<int64_t>(), 7 * p.points.size(0));
}

TEST(OccGt, StackedPriorityAndTemporalFilter) {
  const int F = 3;
  torch::Tensor occ = empty_grid().unsqueeze(0).repeat({F + 1, 1, 1, 1});
  // one voxel seen by frames 0, 1, 2 with different labels: frame 1 wins, frame 0 lowest
  occ[0][100][100][5] = 4;
  occ[1][100][100][5] = 7;
  occ[2][100][100][5] = 9;
  occ[3][100][100][5] = 10;
  // voxel at x = 38.2 (i = 195) seen only by frame 1 -> kept (x > 30 and stamp_1)
  occ[1][195][10][5] = 3;
  // x = 36.2 (i = 190) only by frame 2 -> kept (x > 35 and stamp_2); x = 32.2 (i = 180) by frame 2 -> dropped
  occ[2][190][20][5] = 5;
  occ[2][180][20][5] = 6;
  // x = 38.2 only by frame 3: dropped in place, but kept after a +10 m shift (x = 48.2 > 40)
  occ[3][195][30][5] = 8;
  occ[3][195][40][5] = 8;
  torch::Tensor f2c = torch::eye(4).unsqueeze(0).repeat({F, 1, 1});
  OccPoints all = stacked_gt(occ, f2c, /*temporal_filter=*/false);
  EXPECT_EQ(all.points.size(0), 6);
  OccPoints s = stacked_gt(occ, f2c);
  ASSERT_EQ(s.points.size(0), 3);
  // C order of the stacked grid: (100+100, ...), (190+100, ...), (195+100, 10+50, ...)
  EXPECT_EQ(s.labels[0].item<int64_t>(), 7);
  EXPECT_EQ(s.stamps[0].sum().item<int64_t>(), 4);
  EXPECT_NEAR(s.points[0][0].item<float>(), 0.2f, 1e-5);
  EXPECT_NEAR(s.points[0][1].item<float>(), 0.2f, 1e-5);
  EXPECT_NEAR(s.points[0][2].item<float>(), 1.2f, 1e-5);
  EXPECT_EQ(s.labels[1].item<int64_t>(), 5);
  EXPECT_NEAR(s.points[1][0].item<float>(), 36.2f, 1e-4);
  EXPECT_EQ(s.labels[2].item<int64_t>(), 3);

  // frame 3 shifted 10 m forward in the current frame: its voxels move to x = 48.2 and survive the filter
  f2c[2] = translation(10, 0, 0);
  OccPoints t = stacked_gt(occ, f2c);
  int64_t n8 = (t.labels == 8).sum().item<int64_t>();
  EXPECT_EQ(n8, 2);
  torch::Tensor xs = t.points.index({t.labels == 8}).select(1, 0);
  EXPECT_NEAR(xs[0].item<float>(), 48.2f, 1e-4);
  // frame 3's copy of the shared voxel moved away: the (100,100,5) voxel now has stamps {0,1,2} only
  EXPECT_EQ(t.stamps[0].sum().item<int64_t>(), 3);
  // out of the extended range (x >= 80) is dropped
  f2c[2] = translation(45, 0, 0);
  EXPECT_EQ((stacked_gt(occ, f2c).labels == 8).sum().item<int64_t>(), 0);
}

namespace {
/// A random grid of `free_fraction` free voxels (17), the rest labels 0..16; contiguous runs of free columns too.
torch::Tensor random_grid(uint64_t seed, double free_fraction) {
  torch::manual_seed(static_cast<int64_t>(seed));
  torch::Tensor labels = torch::randint(0, 17, {200, 200, 16}, torch::kLong).to(torch::kUInt8);
  torch::Tensor is_free = torch::rand({200, 200, 16}) < free_fraction;
  torch::Tensor g = torch::where(is_free, torch::full_like(labels, 17), labels);
  g.slice(0, 20, 40).fill_(17);  // whole free slabs: the column skip
  return g;
}

/// T_{t->0}: yaw `yaw` and translation (x, y, z), float32 (rotations give non-integer voxel positions).
torch::Tensor pose(double yaw, double x, double y, double z) {
  torch::Tensor m = translation(x, y, z);
  m[0][0] = std::cos(yaw);
  m[0][1] = -std::sin(yaw);
  m[1][0] = std::sin(yaw);
  m[1][1] = std::cos(yaw);
  return m;
}

void expect_identical(const OccPoints& a, const OccPoints& b, const std::string& what) {
  ASSERT_EQ(a.points.sizes(), b.points.sizes()) << what;
  EXPECT_TRUE(torch::equal(a.points, b.points)) << what << ": points differ (bitwise)";
  EXPECT_TRUE(torch::equal(a.labels, b.labels)) << what << ": labels differ";
  EXPECT_EQ(a.labels.scalar_type(), b.labels.scalar_type()) << what;
  ASSERT_EQ(a.stamps.defined(), b.stamps.defined()) << what;
  if (a.stamps.defined()) {
    ASSERT_EQ(a.stamps.sizes(), b.stamps.sizes()) << what;
    EXPECT_TRUE(torch::equal(a.stamps, b.stamps)) << what << ": stamps differ";
  }
}
}  // namespace

// The loader's implementation (per-column scan, stamp bit masks, one scan per grid) against the tensor
// implementation it replaced, bit for bit: random grids, rotated and shifted future frames (points leaving the
// extended range, several frames on one voxel), both filter settings, 7 frames (8-bit masks) and 10 (32-bit).
TEST(OccGt, LoaderImplementationIsBitIdenticalToTheTensorReference) {
  for (int S : {1, 2, 7, 10}) {
    torch::Tensor occ = torch::empty({S, 200, 200, 16}, torch::kUInt8);
    for (int t = 0; t < S; ++t) occ[t].copy_(random_grid(100 + static_cast<uint64_t>(S) * 10 + t, 0.9));
    torch::Tensor f2c = torch::empty({S - 1, 4, 4});
    for (int t = 1; t < S; ++t) f2c[t - 1] = pose(0.07 * t, 4.3 * t, -1.7 * t, 0.05 * t);
    if (S == 10) f2c[8] = pose(0.3, 45.0, 0, 0);  // frame 9 mostly beyond x = 80: dropped points
    for (int t = 0; t < S; ++t) {
      const OccPoints a = occ_points(occ[t]), b = reference::occ_points(occ[t]);
      expect_identical(a, b, "frame " + std::to_string(t) + " of S = " + std::to_string(S));
    }
    for (bool filter : {false, true}) {
      const std::string what = "stacked, S = " + std::to_string(S) + (filter ? ", filtered" : ", unfiltered");
      const OccPoints fast = stacked_gt(occ, f2c, filter);
      expect_identical(fast, reference::stacked_gt(occ, f2c, filter), what);
      // every occupied voxel of frame 0 is its own stacked voxel with stamp 0, which the filter keeps
      EXPECT_GE(fast.points.size(0), occ_points(occ[0]).points.size(0)) << what;
      EXPECT_GT(fast.points.size(0), 50000) << what;
      // the overload of precomputed frames (what attach_gt_points uses) is the same function
      std::vector<OccPoints> frames;
      for (int t = 0; t < S; ++t) frames.push_back(occ_points(occ[t]));
      expect_identical(stacked_gt(frames, f2c, filter), fast, what + " (from frames)");
    }
  }
  // an all-free grid and a full one
  torch::Tensor none = empty_grid(), full = torch::full({200, 200, 16}, 4, torch::kUInt8);
  EXPECT_EQ(occ_points(none).points.size(0), 0);
  expect_identical(occ_points(full), reference::occ_points(full), "full grid");
  EXPECT_EQ(occ_points(full).points.size(0), 640000);
}

TEST(OccGt, LoaderImplementationOnTheRealFramesAndErrors) {
  SW_REQUIRE_REALDATA(shared);
  // the one real frame of the fixtures as all 7 frames, moved by different ego motions
  const torch::Tensor real = occ_to_tensor(read_occ3d_labels(
      shared + "/realdata/CVPR2023-3D-Occupancy-Prediction/data/29796060110c4163b07f06eff4af0753/labels.npz", false));
  torch::Tensor occ = torch::empty({7, 200, 200, 16}, torch::kUInt8);
  for (int t = 0; t < 7; ++t) occ[t].copy_(real);
  torch::Tensor f2c = torch::empty({6, 4, 4});
  for (int t = 1; t <= 6; ++t) f2c[t - 1] = pose(0.01 * t, 2.5 * t, 0.3 * t, 0);
  expect_identical(occ_points(occ[0]), reference::occ_points(occ[0]), "real frame");
  expect_identical(stacked_gt(occ, f2c, true), reference::stacked_gt(occ, f2c, true), "real stacked");

  std::vector<OccPoints> frames = {occ_points(occ[0]), occ_points(occ[1])};
  EXPECT_NE(test::error_of<Error>([&] { stacked_gt(frames, f2c); }).find("fut2cur must be (1, 4, 4)"), std::string::npos);
  frames[1].labels = torch::zeros({3}, torch::kLong);
  EXPECT_NE(test::error_of<Error>([&] { stacked_gt(frames, f2c.slice(0, 0, 1)); }).find("frame 1 is not"),
            std::string::npos);
  EXPECT_NE(test::error_of<Error>([&] { occ_points(torch::zeros({200, 200, 8}, torch::kUInt8)); }).find("(200, 200, 16)"),
            std::string::npos);
}
