// The CUDA nearest-neighbour kernel against the CPU reference: identical indices and distances (ties included).
#include <torch/torch.h>

#include <cmath>
#include <string>

#include "ops/nearest_neighbor.h"
#include "ops/cuda_ops.h"
#include "test_util.h"

namespace sw {
namespace {

TEST(NearestNeighborCuda, BitIdenticalToCpu) {
  if (!ops::cuda_kernels_compiled() || !torch::cuda::is_available())
    GTEST_SKIP() << "no CUDA kernels in this build or no GPU on this machine (CPU CI); runs on the GPU machine";
  torch::manual_seed(11);
  // voxel-centre-like GT on a 0.4 m grid gives many exact ties
  auto ref = (torch::randint(-100, 100, {20000, 3}) * 0.4 + 0.2).to(torch::kFloat);
  auto query = torch::randn({7000, 3}) * 20;
  query.narrow(0, 0, 100).copy_(ref.narrow(0, 5000, 100));  // exact hits
  auto cpu = nearest_neighbor_cpu(query, ref);
  auto [idx, dist] = ops::nearest_neighbor_cuda(query.cuda(), ref.cuda());
  EXPECT_TRUE(torch::equal(idx.cpu(), cpu.index));
  EXPECT_TRUE(torch::equal(dist.cpu(), cpu.dist2));
}

// The device grid search against the brute-force kernel and the CPU reference on the cases that stress it: the
// paper's sizes (50k predicted x 100k GT, both directions), voxel-centre ties, a flat set (2-D grid), queries far
// outside the reference box, a single reference point, and non-finite coordinates (brute-force rule).
TEST(NearestNeighborCuda, GridSearchEqualsBruteForce) {
  if (!ops::cuda_kernels_compiled() || !torch::cuda::is_available())
    GTEST_SKIP() << "no CUDA kernels in this build or no GPU on this machine (CPU CI); runs on the GPU machine";
  torch::manual_seed(12);
  auto check = [](const torch::Tensor& query, const torch::Tensor& ref, const std::string& what) {
    SCOPED_TRACE(what);
    auto [gi, gd] = ops::nearest_neighbor_grid_cuda(query.cuda(), ref.cuda());
    auto [bi, bd] = ops::nearest_neighbor_cuda(query.cuda(), ref.cuda());
    EXPECT_EQ((gi != bi).sum().item<int64_t>(), 0);
    EXPECT_TRUE(torch::equal(gd, bd));
    return std::make_pair(gi.cpu(), gd.cpu());
  };
  // GT: voxel centres of a ground layer over 80 x 80 m plus boxes (many exact ties at 0.4 m spacing)
  const auto ground = torch::stack({torch::randint(0, 200, {70000}, torch::kFloat) * 0.4 - 39.8,
                                    torch::randint(0, 200, {70000}, torch::kFloat) * 0.4 - 39.8,
                                    torch::full({70000}, -0.8, torch::kFloat)}, 1);
  const auto boxes = (torch::randint(-100, 100, {30000, 3}, torch::kFloat) * 0.4 + 0.2) *
                     torch::tensor({1.0f, 1.0f, 0.1f});
  const auto gt = torch::cat({ground, boxes});
  // predictions: 1,040 queries x 48 points around random centres, 2 % far outside the scene
  const auto centres = torch::rand({1040, 1, 3}) * torch::tensor({80.0f, 80.0f, 6.4f}) - torch::tensor({40.0f, 40.0f, 1.0f});
  auto pred = (centres + torch::randn({1040, 48, 3}) * 0.8).reshape({-1, 3}).contiguous();
  pred.narrow(0, 0, 1000).mul_(20);
  const auto a = check(pred, gt, "predicted -> GT, 49,920 x 100,000");
  const auto cpu = nearest_neighbor_grid(pred, gt);
  EXPECT_TRUE(torch::equal(a.first, cpu.index));
  EXPECT_TRUE(torch::equal(a.second, cpu.dist2));
  check(gt, pred, "GT -> predicted, 100,000 x 49,920");
  check(pred, ground, "flat reference set (2-D grid)");
  check(pred.narrow(0, 0, 5000), gt.narrow(0, 7, 1), "one reference point");
  // exact hits and duplicates: ties go to the lowest row
  auto dup = torch::cat({gt.narrow(0, 0, 5000), gt.narrow(0, 0, 5000)});
  const auto t = check(gt.narrow(0, 0, 5000), dup, "duplicated reference rows");
  EXPECT_TRUE(torch::equal(t.first, torch::arange(5000)));
  // non-finite: a NaN query row gets (0, +inf) as in the brute-force kernel; a NaN reference row switches every
  // query to the brute-force rule
  auto qn = pred.narrow(0, 0, 20000).clone();
  qn[3][1] = std::nanf("");
  const auto n1 = check(qn, gt, "a NaN query");
  EXPECT_EQ(n1.first[3].item<int64_t>(), 0);
  EXPECT_TRUE(std::isinf(n1.second[3].item<float>()));
  auto rn = gt.clone();
  rn[11][2] = std::nanf("");
  check(pred.narrow(0, 0, 20000), rn, "a NaN reference point");
  // the dispatcher: large CUDA sets take the grid search unless the options say brute force, with identical results
  const auto brute = nearest_neighbor(pred.cuda(), gt.cuda(), NearestNeighborOptions().grid(false));
  const auto grid = nearest_neighbor(pred.cuda(), gt.cuda());
  EXPECT_TRUE(torch::equal(brute.index, grid.index));
  EXPECT_TRUE(torch::equal(brute.dist2, grid.dist2));
}

}  // namespace
}  // namespace sw
