// CUDA kernels against their ATen references on fresh random inputs (values and gradients). Skips where
// the build or the machine has no CUDA.
#include <torch/torch.h>

#include "ops/cuda_ops.h"
#include "ops/msmv_sampling.h"
#include "test_util.h"

namespace sw::ops {
namespace {

#define SW_REQUIRE_CUDA()                                                                          \
  if (!cuda_kernels_compiled() || !torch::cuda::is_available())                                       \
  GTEST_SKIP() << "no CUDA kernels in this build or no GPU on this machine (CPU CI); runs on the GPU machine"

TEST(CudaOps, MsmvSamplingMatchesReferenceValuesAndGradients) {
  SW_REQUIRE_CUDA();
  torch::manual_seed(3);
  const int64_t bk = 6, nv = 6, q = 37, p = 8, c = 16;
  const std::vector<std::pair<int64_t, int64_t>> hw{{16, 44}, {8, 22}, {4, 11}, {2, 6}};
  auto opt = torch::TensorOptions().dtype(torch::kFloat).device(torch::kCUDA);
  std::vector<torch::Tensor> feats, feats_ref;
  for (auto [h, w] : hw) {
    auto f = torch::randn({bk, nv, h, w, c}, opt);
    feats.push_back(f.clone().requires_grad_(true));
    feats_ref.push_back(f.clone().to(torch::kDouble).requires_grad_(true));
  }
  // u, v in [-0.1, 1.1] (exercises the 1-pixel border rule), view index exact
  auto uv = torch::rand({bk, q, p, 2}, opt) * 1.2 - 0.1;
  auto view = torch::randint(0, nv, {bk, q, p, 1}, opt) / static_cast<double>(nv - 1);
  auto loc = torch::cat({uv, view}, -1).detach().requires_grad_(true);
  auto loc_ref = loc.detach().to(torch::kDouble).requires_grad_(true);
  auto w = torch::softmax(torch::randn({bk, q, p, 4}, opt), -1).detach().requires_grad_(true);
  auto w_ref = w.detach().to(torch::kDouble).requires_grad_(true);

  auto out = msmv_sampling_cuda(feats, loc, w);
  auto ref = msmv_sampling(feats_ref, loc_ref, w_ref);
  ASSERT_EQ(out.sizes(), ref.sizes());
  EXPECT_LT((out.to(torch::kDouble) - ref).abs().max().item<double>(), 1e-4);

  auto g = torch::randn_like(ref);
  out.backward(g.to(torch::kFloat));
  ref.backward(g);
  for (size_t l = 0; l < feats.size(); ++l)
    EXPECT_LT((feats[l].grad().to(torch::kDouble) - feats_ref[l].grad()).abs().max().item<double>(), 1e-3) << "level " << l;
  EXPECT_LT((w.grad().to(torch::kDouble) - w_ref.grad()).abs().max().item<double>(), 1e-3);
  auto guv = loc.grad().narrow(-1, 0, 2).to(torch::kDouble), guv_ref = loc_ref.grad().narrow(-1, 0, 2);
  EXPECT_LT((guv - guv_ref).abs().max().item<double>(), 1e-2 * (1 + guv_ref.abs().max().item<double>()));
}

}  // namespace
}  // namespace sw::ops
