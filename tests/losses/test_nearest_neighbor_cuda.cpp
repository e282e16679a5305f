// The CUDA nearest-neighbour kernel against the CPU reference: identical indices and distances (ties included).
#include <torch/torch.h>

#include "losses/nearest_neighbor.h"
#include "ops/cuda_ops.h"
#include "test_util.h"

namespace sw {
namespace {

TEST(NearestNeighborCuda, BitIdenticalToCpu) {
  if (!ops::cuda_ops_available() || !torch::cuda::is_available())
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

}  // namespace
}  // namespace sw
