#include "train/distributed.h"

#include <torch/torch.h>

#include <cstdlib>

#include "core/error.h"
#include "test_util.h"
#include "train/process_launch.h"

namespace sw {
namespace {

bool is_dist_worker() { return std::getenv("SW_DIST_WORKER") != nullptr; }

TEST(DistEnv, ReadsTorchrunVariables) {
  if (is_dist_worker()) GTEST_SKIP() << "parent-only test";
  setenv("WORLD_SIZE", "4", 1);
  setenv("RANK", "2", 1);
  setenv("LOCAL_RANK", "1", 1);
  setenv("MASTER_ADDR", "10.1.2.3", 1);
  setenv("MASTER_PORT", "1234", 1);
  DistEnv e = DistEnv::from_env();
  EXPECT_EQ(e.world_size, 4);
  EXPECT_EQ(e.rank, 2);
  EXPECT_EQ(e.local_rank, 1);
  EXPECT_EQ(e.master_addr, "10.1.2.3");
  EXPECT_EQ(e.master_port, 1234);
  setenv("RANK", "4", 1);
  EXPECT_THROW(DistEnv::from_env(), ConfigError);
  setenv("RANK", "x", 1);
  EXPECT_THROW(DistEnv::from_env(), ConfigError);
  for (const char* v : {"WORLD_SIZE", "RANK", "LOCAL_RANK", "MASTER_ADDR", "MASTER_PORT"}) unsetenv(v);
  EXPECT_FALSE(DistEnv::from_env().enabled());
}

// Runs inside each of two spawned processes.
TEST(DistributedWorker, GlooCollectives) {
  if (!is_dist_worker()) GTEST_SKIP() << "runs only inside the processes started by Distributed.TwoGlooProcesses";
  DistEnv env = DistEnv::from_env();
  auto c = make_collective(env, torch::kCPU, "gloo");
  ASSERT_EQ(c->world_size(), 2);
  std::vector<torch::Tensor> t{torch::full({3}, static_cast<float>(env.rank + 1))};
  c->allreduce_sum(t);
  EXPECT_TRUE(torch::equal(t[0], torch::full({3}, 3.0f)));  // 1 + 2

  torch::manual_seed(100 + env.rank);  // different initial weights per rank
  torch::nn::Linear lin(4, 3);
  broadcast_module(*c, *lin);
  std::vector<torch::Tensor> w{lin->weight.detach().clone()};
  c->allreduce_sum(w);
  EXPECT_TRUE(torch::allclose(w[0], 2 * lin->weight.detach()));  // identical on both ranks

  lin->weight.mutable_grad() = torch::full_like(lin->weight, static_cast<float>(env.rank));  // 0 and 1
  lin->bias.mutable_grad() = torch::full_like(lin->bias, static_cast<float>(2 * env.rank));
  allreduce_gradients(*c, *lin, /*bucket_bytes=*/16);  // tiny buckets: several rounds
  EXPECT_TRUE(torch::allclose(lin->weight.grad(), torch::full_like(lin->weight, 0.5f)));
  EXPECT_TRUE(torch::allclose(lin->bias.grad(), torch::full_like(lin->bias, 1.0f)));
  c->barrier();
}

TEST(Distributed, TwoGlooProcesses) {
  if (is_dist_worker()) GTEST_SKIP() << "parent-only test";
  bool gloo = false;
  for (const auto& b : available_backends()) gloo = gloo || b == "gloo";
  if (!gloo) GTEST_SKIP() << "this build has no Gloo backend";
  const std::string self = self_executable();
  int rc = launch_processes({self, "--gtest_filter=DistributedWorker.GlooCollectives", "--gtest_brief=1"}, 2,
                            free_tcp_port(), {{"SW_DIST_WORKER", "1"}});
  EXPECT_EQ(rc, 0) << "a worker process failed (see its output above)";
}

TEST(Distributed, SingleProcessIsLocal) {
  DistEnv env;
  auto c = make_collective(env, torch::kCPU);
  EXPECT_EQ(c->backend(), "none");
  std::vector<torch::Tensor> t{torch::ones({2})};
  c->allreduce_sum(t);
  EXPECT_TRUE(torch::equal(t[0], torch::ones({2})));
}

}  // namespace
}  // namespace sw
