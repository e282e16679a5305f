// Exact 1-NN matching (docs/model.md §6.1): hand-built ties, brute-force agreement, CPU vs tensor path.
#include <gtest/gtest.h>
#include <torch/torch.h>

#include <chrono>
#include <cmath>
#include <limits>

#include "core/error.h"
#include "ops/nearest_neighbor.h"

namespace sw {
namespace {

torch::Tensor pts(std::initializer_list<std::array<float, 3>> rows) {
  torch::Tensor t = torch::empty({static_cast<int64_t>(rows.size()), 3});
  int64_t i = 0;
  for (const auto& r : rows) {
    for (int k = 0; k < 3; ++k) t[i][k] = r[k];
    ++i;
  }
  return t;
}

// Plain scalar brute force with the kernel's float formula and strict replacement.
void brute_force(const torch::Tensor& q, const torch::Tensor& r, std::vector<int64_t>& idx, std::vector<float>& dist) {
  auto qa = q.accessor<float, 2>();
  auto ra = r.accessor<float, 2>();
  idx.assign(q.size(0), 0);
  dist.assign(q.size(0), std::numeric_limits<float>::infinity());
  for (int64_t i = 0; i < q.size(0); ++i) {
    for (int64_t j = 0; j < r.size(0); ++j) {
      const float dx = qa[i][0] - ra[j][0], dy = qa[i][1] - ra[j][1], dz = qa[i][2] - ra[j][2];
      const float d = (dx * dx + dy * dy) + dz * dz;
      if (d < dist[i]) {
        dist[i] = d;
        idx[i] = j;
      }
    }
  }
}

void expect_matches_brute_force(const torch::Tensor& q, const torch::Tensor& r, int64_t chunk) {
  std::vector<int64_t> bi;
  std::vector<float> bd;
  brute_force(q, r, bi, bd);
  for (const auto& nn :
       {nearest_neighbor_cpu(q, r, chunk), nearest_neighbor_blocked(q, r, chunk), nearest_neighbor_grid(q, r, chunk)}) {
    ASSERT_EQ(nn.index.size(0), q.size(0));
    auto ia = nn.index.accessor<int64_t, 1>();
    auto da = nn.dist2.accessor<float, 1>();
    for (int64_t i = 0; i < q.size(0); ++i) {
      ASSERT_EQ(ia[i], bi[i]) << "query " << i;
      ASSERT_EQ(da[i], bd[i]) << "query " << i;  // bit-identical float32 distance
    }
  }
}

TEST(NearestNeighbor, HandBuiltTiesPickLowestIndex) {
  // refs: 0 (3,0,0)  1 (0,1,0)  2 (1,0,0)  3 (0,0,-1)  4 (0.5,0,0)
  const torch::Tensor ref = pts({{3, 0, 0}, {0, 1, 0}, {1, 0, 0}, {0, 0, -1}, {0.5f, 0, 0}});
  // q0 (0,0,0): d = 9, 1, 1, 1, 0.25          -> 4 (unique minimum 0.25)
  // q1 (0,0.5,0): d = 9.25, 0.25, 1.25, 1.25, 0.5 -> 1
  // q2 (0.75,0,0): d = 5.0625, 1.5625, 0.0625, 1.5625, 0.0625 -> tie 2 vs 4 -> 2
  // q3 (0,0,-0.5): d = 9.25, 1.25, 1.25, 0.25, 0.5 -> 3
  // q4 (0,0,0) with ref 4 removed below: d = 9, 1, 1, 1 -> three-way tie -> 1
  const torch::Tensor q = pts({{0, 0, 0}, {0, 0.5f, 0}, {0.75f, 0, 0}, {0, 0, -0.5f}});
  for (const auto& nn : {nearest_neighbor_cpu(q, ref), nearest_neighbor_blocked(q, ref), nearest_neighbor(q, ref),
                         nearest_neighbor_grid(q, ref)}) {
    EXPECT_EQ(nn.index[0].item<int64_t>(), 4);
    EXPECT_EQ(nn.index[1].item<int64_t>(), 1);
    EXPECT_EQ(nn.index[2].item<int64_t>(), 2);
    EXPECT_EQ(nn.index[3].item<int64_t>(), 3);
    EXPECT_FLOAT_EQ(nn.dist2[0].item<float>(), 0.25f);
    EXPECT_FLOAT_EQ(nn.dist2[2].item<float>(), 0.0625f);
  }
  const torch::Tensor ref4 = ref.slice(0, 0, 4);
  const torch::Tensor origin = pts({{0, 0, 0}});
  EXPECT_EQ(nearest_neighbor_cpu(origin, ref4).index[0].item<int64_t>(), 1);
  EXPECT_EQ(nearest_neighbor_blocked(origin, ref4).index[0].item<int64_t>(), 1);
  EXPECT_EQ(nearest_neighbor_grid(origin, ref4).index[0].item<int64_t>(), 1);
}

TEST(NearestNeighbor, TieAcrossFarApartIndicesInLongReference) {
  // 1000 reference points far away, with two equidistant ones at indices 700 and 300 (of 1000): 300 wins,
  // also when the query sits in a padded SIMD group (37 queries = 2 groups of 16 + 5).
  torch::Tensor ref = torch::full({1000, 3}, 100.0f);
  ref[700] = torch::tensor({1.0f, 0.0f, 0.0f});
  ref[300] = torch::tensor({-1.0f, 0.0f, 0.0f});
  torch::Tensor q = torch::full({37, 3}, 50.0f);
  q[36] = torch::tensor({0.0f, 0.0f, 0.0f});
  for (const auto& nn : {nearest_neighbor_cpu(q, ref, 1), nearest_neighbor_blocked(q, ref, 7), nearest_neighbor_grid(q, ref)}) {
    EXPECT_EQ(nn.index[36].item<int64_t>(), 300);
    EXPECT_EQ(nn.dist2[36].item<float>(), 1.0f);
  }
}

TEST(NearestNeighbor, RandomSetsMatchBruteForce) {
  torch::manual_seed(3);
  for (int64_t n : {1, 15, 16, 17, 203}) {
    for (int64_t m : {1, 2, 64, 517}) {
      const torch::Tensor q = torch::rand({n, 3}) * 80 - 40;
      const torch::Tensor r = torch::rand({m, 3}) * 80 - 40;
      expect_matches_brute_force(q, r, 32);
    }
  }
}

TEST(NearestNeighbor, VoxelGridSetsWithManyTiesMatchBruteForce) {
  // Coordinates on a 0.5 m lattice: differences, squares and sums are exact in float32, so exact ties are
  // common (e.g. a query midway between voxel centres); the lowest index must win every time.
  torch::manual_seed(5);
  const torch::Tensor q = torch::randint(-8, 8, {300, 3}).to(torch::kFloat) * 0.5f;
  const torch::Tensor r = torch::randint(-8, 8, {400, 3}).to(torch::kFloat) * 0.5f + 0.25f;
  expect_matches_brute_force(q, r, 5);
  // duplicated reference points: the first copy wins
  const torch::Tensor rr = torch::cat({r, r});
  const auto nn = nearest_neighbor_cpu(q, rr, 64);
  EXPECT_TRUE(nn.index.lt(400).all().item<bool>());
  EXPECT_TRUE(torch::equal(nn.index, nearest_neighbor_cpu(q, r).index));
}

TEST(NearestNeighbor, EmptyAndInvalidInputs) {
  const torch::Tensor r = torch::rand({4, 3});
  const auto nn = nearest_neighbor(torch::zeros({0, 3}), r);
  EXPECT_EQ(nn.index.size(0), 0);
  EXPECT_EQ(nn.index.scalar_type(), torch::kLong);
  EXPECT_THROW(nearest_neighbor(torch::rand({2, 3}), torch::zeros({0, 3})), Error);
  EXPECT_THROW(nearest_neighbor(torch::rand({2, 2}), r), Error);
  EXPECT_THROW(nearest_neighbor(torch::rand({2, 3}), r, NearestNeighborOptions().chunk(0)), Error);
}

TEST(NearestNeighbor, NanQueryGetsIndexZeroOnBothPaths) {
  torch::Tensor q = torch::zeros({2, 3});
  q[0][1] = std::numeric_limits<float>::quiet_NaN();
  const torch::Tensor r = pts({{5, 0, 0}, {0.5f, 0, 0}});
  for (const auto& nn : {nearest_neighbor_cpu(q, r), nearest_neighbor_blocked(q, r), nearest_neighbor_grid(q, r)}) {
    EXPECT_EQ(nn.index[0].item<int64_t>(), 0);
    EXPECT_EQ(nn.index[1].item<int64_t>(), 1);
  }
}

// The grid search against the brute-force kernel on the shapes the losses see and on awkward geometry: a
// surface-like lattice of Occ3D voxel centres (ties everywhere) with predicted points around it, a flat set
// (degenerate z), queries far outside the reference box, every reference point identical, a dense cluster with
// far outliers, and a reference set large enough that nearest_neighbor() itself takes the grid path.
TEST(NearestNeighbor, GridSearchMatchesBruteForceKernel) {
  auto same = [](const torch::Tensor& q, const torch::Tensor& r, const char* what) {
    const auto a = nearest_neighbor_cpu(q, r), b = nearest_neighbor_grid(q, r);
    ASSERT_TRUE(torch::equal(a.index, b.index)) << what;
    ASSERT_TRUE(torch::equal(a.dist2, b.dist2)) << what;  // bit-identical
  };
  torch::manual_seed(11);
  // ground + walls of 0.4 m voxel centres, 30k of them; predictions jittered around them and some on exact
  // midpoints between centres
  torch::Tensor ij = torch::randint(0, 200, {30000, 2}).to(torch::kFloat);
  torch::Tensor zc = torch::randint(0, 4, {30000, 1}).to(torch::kFloat);
  const torch::Tensor gt = torch::cat({ij, zc}, 1) * 0.4f + torch::tensor({-39.8f, -39.8f, -0.8f});
  torch::Tensor pred = gt.index_select(0, torch::randint(0, 30000, {4000})) + torch::randn({4000, 3}) * 0.5f;
  pred = torch::cat({pred, gt.slice(0, 0, 500) + 0.2f});
  same(pred, gt, "voxel surface: pred -> gt");
  same(gt.slice(0, 0, 6000), pred, "voxel surface: gt -> pred");
  const torch::Tensor flat = torch::cat({torch::rand({5000, 2}) * 80 - 40, torch::zeros({5000, 1})}, 1);
  same(torch::rand({800, 3}) * 80 - 40, flat, "flat reference set");
  same(torch::rand({300, 3}) * 1000 + 500, torch::rand({2000, 3}), "queries far outside the box");
  same(torch::rand({300, 3}), torch::full({700, 3}, 0.5f), "identical reference points");
  const torch::Tensor cluster = torch::cat({torch::rand({3000, 3}) * 0.01f, torch::tensor({{50.f, 50.f, 50.f}, {-70.f, 3.f, 0.f}})});
  same(torch::rand({500, 3}) * 140 - 70, cluster, "cluster with outliers");
  // nearest_neighbor() dispatches N x M >= 2^22 to the grid
  const auto d = nearest_neighbor(pred, gt), c = nearest_neighbor_cpu(pred, gt);
  EXPECT_TRUE(torch::equal(d.index, c.index));
  EXPECT_TRUE(torch::equal(d.dist2, c.dist2));
}

TEST(NearestNeighbor, DoublePrecisionInputIsEvaluatedInFloat32) {
  const torch::Tensor q = torch::rand({20, 3}, torch::kDouble);
  const torch::Tensor r = torch::rand({30, 3}, torch::kDouble);
  const auto a = nearest_neighbor(q, r);
  const auto b = nearest_neighbor(q.to(torch::kFloat), r.to(torch::kFloat));
  EXPECT_TRUE(torch::equal(a.index, b.index));
  EXPECT_EQ(a.dist2.scalar_type(), torch::kFloat);
}

// Benchmark (not run by default): ./test_ops --gtest_also_run_disabled_tests --gtest_filter='NearestNeighbor*Benchmark*'
TEST(NearestNeighbor, DISABLED_Benchmark50kx100k) {
  torch::manual_seed(0);
  const torch::Tensor pred = torch::rand({50000, 3}) * torch::tensor({80.0f, 80.0f, 6.4f}) - torch::tensor({40.0f, 40.0f, 1.0f});
  const torch::Tensor gt = torch::rand({100000, 3}) * torch::tensor({80.0f, 80.0f, 6.4f}) - torch::tensor({40.0f, 40.0f, 1.0f});
  auto time = [](auto&& f) {
    const auto t0 = std::chrono::steady_clock::now();
    f();
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  };
  NearestNeighbor a, b;
  const double t_cpu = time([&] { a = nearest_neighbor_cpu(pred, gt); });
  const double t_rev = time([&] { b = nearest_neighbor_cpu(gt, pred); });
  std::printf("threads=%d  cpu pred->gt 50k x 100k: %.3f s  cpu gt->pred 100k x 50k: %.3f s\n", at::get_num_threads(),
              t_cpu, t_rev);
  NearestNeighbor c, d;
  const double t_grid = time([&] { c = nearest_neighbor_grid(pred, gt); });
  const double t_grid_rev = time([&] { d = nearest_neighbor_grid(gt, pred); });
  EXPECT_TRUE(torch::equal(a.index, c.index) && torch::equal(a.dist2, c.dist2));
  EXPECT_TRUE(torch::equal(b.index, d.index) && torch::equal(b.dist2, d.dist2));
  std::printf("grid pred->gt: %.3f s  grid gt->pred: %.3f s (same results)\n", t_grid, t_grid_rev);
  // the ATen path is meant for accelerators; on the CPU it is far slower, so it checks a slice only
  const torch::Tensor some = pred.slice(0, 0, 256);
  const double t_blk = time([&] { EXPECT_TRUE(torch::equal(nearest_neighbor_blocked(some, gt).index, a.index.slice(0, 0, 256))); });
  std::printf("blocked (ATen) pred->gt 256 x 100k: %.3f s\n", t_blk);
}

}  // namespace
}  // namespace sw
