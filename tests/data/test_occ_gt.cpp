// Occupancy GT point sets: single frame on the real Occ3D frame, stacked multi-frame GT priorities and filter.
#include "data/occ_gt.h"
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
