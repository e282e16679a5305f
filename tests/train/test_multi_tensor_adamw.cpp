// The multi-tensor AdamW and gradient clipping (train/multi_tensor_adamw.h): a hand-computed step, bit-for-bit
// equality with LibTorch's per-tensor AdamW on the CPU (two groups, a channels-last tensor, a parameter that has
// no gradient for the first steps), optimiser state that LibTorch's own save/load carries in both directions,
// clipping against torch::nn::utils::clip_grad_norm_, and on CUDA the multi-tensor kernels against the loop.
#include "train/multi_tensor_adamw.h"

#include <gtest/gtest.h>
#include <torch/nn/utils/clip_grad.h>
#include <torch/serialize.h>
#include <torch/torch.h>

#include <cmath>
#include <sstream>

#include "core/error.h"
#include "core/torch_compat.h"

namespace sw {
namespace {

namespace optim = torch::optim;

/// Parameters of assorted shapes (one channels-last convolution weight, one scalar), all leaves.
std::vector<torch::Tensor> make_params(uint64_t seed) {
  torch::manual_seed(seed);
  std::vector<torch::Tensor> p{torch::randn({7, 5}), torch::randn({3}),
                               torch::randn({4, 3, 3, 3}).contiguous(torch::MemoryFormat::ChannelsLast),
                               torch::randn({}), torch::randn({2, 6, 5})};
  for (auto& t : p) t.requires_grad_(true);
  return p;
}

std::vector<torch::Tensor> clone_params(const std::vector<torch::Tensor>& src) {
  std::vector<torch::Tensor> out;
  for (const auto& t : src) out.push_back(t.detach().clone(torch::MemoryFormat::Preserve).requires_grad_(true));
  return out;
}

/// Two groups: tensors {0, 1, 2} at lr 1e-2 / wd 0.05, tensors {3, 4} at lr 3e-3 / wd 0.
std::vector<optim::OptimizerParamGroup> two_groups(const std::vector<torch::Tensor>& p) {
  std::vector<optim::OptimizerParamGroup> g;
  g.emplace_back(std::vector<torch::Tensor>{p[0], p[1], p[2]},
                 std::make_unique<optim::AdamWOptions>(optim::AdamWOptions(1e-2).weight_decay(0.05)));
  g.emplace_back(std::vector<torch::Tensor>{p[3], p[4]},
                 std::make_unique<optim::AdamWOptions>(optim::AdamWOptions(3e-3).weight_decay(0.0)));
  return g;
}

/// The same pseudo-random gradient for step `k` on both sides; tensor 4 has none before step 2.
void set_grads(std::vector<torch::Tensor>& p, int k, torch::Device device = torch::kCPU) {
  torch::manual_seed(1000 + static_cast<uint64_t>(k));
  for (size_t i = 0; i < p.size(); ++i) {
    torch::Tensor g = torch::randn(p[i].sizes()) * (1.0 + static_cast<double>(i));
    if (i == 4 && k < 2) {
      p[i].mutable_grad() = torch::Tensor();
      continue;
    }
    p[i].mutable_grad() = g.to(device).contiguous(p[i].suggest_memory_format());
  }
}

void expect_bit_equal(const std::vector<torch::Tensor>& a, const std::vector<torch::Tensor>& b, const std::string& what) {
  ASSERT_EQ(a.size(), b.size());
  for (size_t i = 0; i < a.size(); ++i)
    EXPECT_TRUE(torch::equal(a[i], b[i])) << what << ": tensor " << i << " differs by "
                                          << (a[i] - b[i]).abs().max().item<double>();
}

const optim::AdamWParamState& adamw_state_of(optim::Optimizer& o, const torch::Tensor& p) {
  return static_cast<const optim::AdamWParamState&>(*o.state().at(compat::optimizer_state_key(o.state(), p)));
}

TEST(MultiTensorAdamW, OneStepEqualsTheHandComputedUpdate) {
  // p0 = 1, g = 0.5, lr 0.1, wd 0.01, betas (0.9, 0.999), eps 1e-8:
  // p <- 1 * (1 - 0.1 * 0.01) = 0.999; m = 0.05; v = 0.00025; bias corrections 0.1 and 0.001;
  // p <- 0.999 - (0.1 / 0.1) * 0.05 / (sqrt(0.00025) / sqrt(0.001) + 1e-8) = 0.999 - 0.05 / 0.50000001 = 0.899
  torch::Tensor p = torch::ones({1}).requires_grad_(true);
  MultiTensorAdamW o({p}, optim::AdamWOptions(0.1).weight_decay(0.01), OptimizerImpl::kMultiTensor);
  ASSERT_TRUE(o.multi_tensor());
  p.mutable_grad() = torch::full({1}, 0.5);
  o.step();
  EXPECT_NEAR(p.item<double>(), 0.899, 1e-6);
  EXPECT_EQ(adamw_state_of(o, p).step(), 1);
  EXPECT_NEAR(adamw_state_of(o, p).exp_avg().item<double>(), 0.05, 1e-8);
  EXPECT_NEAR(adamw_state_of(o, p).exp_avg_sq().item<double>(), 0.00025, 1e-10);
}

TEST(MultiTensorAdamW, EqualsLibTorchAdamWBitForBitOnTheCpu) {
  std::vector<torch::Tensor> pa = make_params(3), pb = clone_params(pa);
  MultiTensorAdamW mt(two_groups(pa), optim::AdamWOptions(1e-3), OptimizerImpl::kMultiTensor);
  optim::AdamW ref(two_groups(pb), optim::AdamWOptions(1e-3));
  ASSERT_TRUE(mt.multi_tensor());
  for (int k = 0; k < 6; ++k) {
    set_grads(pa, k);
    set_grads(pb, k);
    mt.step();
    ref.step();
    expect_bit_equal(pa, pb, "step " + std::to_string(k));
  }
  // same per-tensor state, including the step count of the tensor that had no gradient in steps 0 and 1
  ASSERT_EQ(mt.state().size(), ref.state().size());
  for (size_t i = 0; i < pa.size(); ++i) {
    const auto& sa = adamw_state_of(mt, pa[i]);
    const auto& sb = adamw_state_of(ref, pb[i]);
    EXPECT_EQ(sa.step(), sb.step()) << i;
    EXPECT_TRUE(torch::equal(sa.exp_avg(), sb.exp_avg())) << i;
    EXPECT_TRUE(torch::equal(sa.exp_avg_sq(), sb.exp_avg_sq())) << i;
  }
  EXPECT_EQ(adamw_state_of(mt, pa[4]).step(), 4);
  EXPECT_EQ(adamw_state_of(mt, pa[0]).step(), 6);
  EXPECT_TRUE(adamw_state_of(mt, pa[2]).exp_avg().is_contiguous(torch::MemoryFormat::ChannelsLast));
  // the parameters moved (the test would pass trivially on a no-op step otherwise)
  const std::vector<torch::Tensor> start = make_params(3);
  for (size_t i = 0; i < pa.size(); ++i) EXPECT_FALSE(torch::equal(pa[i], start[i])) << i;
}

TEST(MultiTensorAdamW, StateTravelsThroughLibTorchSaveAndLoadBothWays) {
  // uninterrupted multi-tensor run of 5 steps
  std::vector<torch::Tensor> full = make_params(5);
  {
    MultiTensorAdamW o(two_groups(full), optim::AdamWOptions(1e-3), OptimizerImpl::kMultiTensor);
    for (int k = 0; k < 5; ++k) {
      set_grads(full, k);
      o.step();
    }
  }
  // 3 multi-tensor steps, saved, loaded into LibTorch's AdamW for 1 step, saved, loaded into a multi-tensor one
  std::vector<torch::Tensor> p = make_params(5);
  std::stringstream first, second;
  {
    MultiTensorAdamW o(two_groups(p), optim::AdamWOptions(1e-3), OptimizerImpl::kMultiTensor);
    for (int k = 0; k < 3; ++k) {
      set_grads(p, k);
      o.step();
    }
    torch::serialize::OutputArchive a;
    o.save(a);
    a.save_to(first);
  }
  {
    optim::AdamW o(two_groups(p), optim::AdamWOptions(1e-3));
    torch::serialize::InputArchive a;
    a.load_from(first);
    o.load(a);
    ASSERT_EQ(o.state().size(), 5u);
    EXPECT_EQ(adamw_state_of(o, p[0]).step(), 3);
    set_grads(p, 3);
    o.step();
    torch::serialize::OutputArchive b;
    o.save(b);
    b.save_to(second);
  }
  {
    MultiTensorAdamW o(two_groups(p), optim::AdamWOptions(1e-3), OptimizerImpl::kMultiTensor);
    torch::serialize::InputArchive b;
    b.load_from(second);
    o.load(b);
    ASSERT_EQ(o.state().size(), 5u);
    EXPECT_EQ(adamw_state_of(o, p[0]).step(), 4);
    EXPECT_EQ(adamw_state_of(o, p[4]).step(), 2);
    set_grads(p, 4);
    o.step();
  }
  expect_bit_equal(p, full, "after the save/load round trips");
}

TEST(MultiTensorAdamW, AutoPicksThePerTensorLoopOnTheCpu) {
  std::vector<torch::Tensor> p = make_params(7);
  MultiTensorAdamW o(p, optim::AdamWOptions(1e-3));
  EXPECT_FALSE(o.multi_tensor());
  EXPECT_EQ(o.impl(), OptimizerImpl::kAuto);
  EXPECT_EQ(parse_choice<OptimizerImpl>("multi_tensor", "train.optimizer_impl"), OptimizerImpl::kMultiTensor);
  EXPECT_EQ(parse_choice<OptimizerImpl>("per_tensor", "train.optimizer_impl"), OptimizerImpl::kPerTensor);
  try {
    parse_choice<OptimizerImpl>("fused", "train.optimizer_impl");
    ADD_FAILURE() << "no error for an unknown implementation";
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("train.optimizer_impl"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("fused"), std::string::npos) << e.what();
  }
}

TEST(MultiTensorAdamW, AGroupKeepsItsOwnOptionsEvenWhereTheyEqualAdamWOptionsDefaults) {
  // Newer LibTorch (2.x) would replace the group's lr 1e-3 and wd 1e-2 (AdamWOptions' own defaults) by the
  // optimiser's defaults (lr 0.1, wd 0.05); the group's values must stand on every version, and a group without
  // options takes the optimiser's. (On 1.13 this passes with or without the re-applied options: it guards 2.x.)
  std::vector<torch::Tensor> p = make_params(5);
  std::vector<optim::OptimizerParamGroup> g;
  g.emplace_back(std::vector<torch::Tensor>{p[0], p[1]},
                 std::make_unique<optim::AdamWOptions>(optim::AdamWOptions(1e-3).weight_decay(1e-2)));
  g.emplace_back(std::vector<torch::Tensor>{p[2]});
  MultiTensorAdamW o(g, optim::AdamWOptions(0.1).weight_decay(0.05), OptimizerImpl::kMultiTensor);
  ASSERT_EQ(o.param_groups().size(), 2u);
  const auto& o0 = static_cast<const optim::AdamWOptions&>(o.param_groups()[0].options());
  const auto& o1 = static_cast<const optim::AdamWOptions&>(o.param_groups()[1].options());
  EXPECT_EQ(o0.lr(), 1e-3);
  EXPECT_EQ(o0.weight_decay(), 1e-2);
  EXPECT_EQ(o1.lr(), 0.1);
  EXPECT_EQ(o1.weight_decay(), 0.05);
  // and the step uses them: with a zero gradient only the decay moves p0, by the factor 1 - 1e-3 * 1e-2
  const torch::Tensor before = p[0].detach().clone();
  for (auto& t : p) t.mutable_grad() = torch::zeros_like(t);
  o.step();
  EXPECT_TRUE(torch::allclose(p[0], before * (1 - 1e-3 * 1e-2), 0, 1e-7));
}

TEST(MultiTensorAdamW, ZeroGradsKeepsGradientsDefinedSoUnusedParametersStillDecay) {
  for (OptimizerImpl impl : {OptimizerImpl::kMultiTensor, OptimizerImpl::kPerTensor}) {
    std::vector<torch::Tensor> p = make_params(9);
    MultiTensorAdamW o(p, optim::AdamWOptions(0.1).weight_decay(0.5), impl);
    set_grads(p, 3);  // all five have gradients
    o.step();
    o.zero_grads();
    for (size_t i = 0; i < p.size(); ++i) {
      ASSERT_TRUE(p[i].grad().defined()) << i;
      EXPECT_EQ(p[i].grad().abs().sum().item<double>(), 0.0) << i;
    }
    // a step on the zeroed gradients still decays and moves on the momentum: for the scalar tensor 3,
    // p <- p (1 - lr wd) - lr / bc1 * m / (sqrt(v / bc2) + eps) with m, v after step 2 (g = 0)
    const auto& st = adamw_state_of(o, p[3]);
    const double m = st.exp_avg().item<double>() * 0.9, v = st.exp_avg_sq().item<double>() * 0.999;
    const double bc1 = 1 - 0.9 * 0.9, bc2 = 1 - 0.999 * 0.999;
    const double expect = p[3].item<double>() * (1 - 0.1 * 0.5) - 0.1 / bc1 * m / (std::sqrt(v / bc2) + 1e-8);
    o.step();
    EXPECT_NEAR(p[3].item<double>(), expect, 1e-5 * std::abs(expect) + 1e-7);
    EXPECT_EQ(adamw_state_of(o, p[3]).step(), 2);
    // a gradient that carries autograd history is detached, as LibTorch 1.13's zero_grad does
    torch::Tensor w = torch::full({}, 2.0, torch::requires_grad());
    p[0].mutable_grad() = torch::ones_like(p[0]) * w;
    ASSERT_TRUE(p[0].grad().requires_grad());
    o.zero_grads();
    EXPECT_FALSE(p[0].grad().requires_grad());
    EXPECT_EQ(p[0].grad().abs().sum().item<double>(), 0.0);
  }
}

TEST(ClipGradNorm, MultiTensorMatchesLibTorchAndIgnoresMissingGradients) {
  for (double max_norm : {0.5, 1e6}) {  // clipped, and left alone (coefficient 1)
    std::vector<torch::Tensor> pa = make_params(11), pb = clone_params(pa);
    set_grads(pa, 0);  // tensor 4 has no gradient
    set_grads(pb, 0);
    const double ref = torch::nn::utils::clip_grad_norm_(pb, max_norm);
    const torch::Tensor got = clip_grad_norm(pa, max_norm, OptimizerImpl::kMultiTensor);
    // the norm of the four gradients, by hand: sqrt of the sum of squares
    double ss = 0;
    for (size_t i = 0; i < 4; ++i) ss += pb[i].grad().to(torch::kDouble).pow(2).sum().item<double>();
    EXPECT_NEAR(got.item<double>(), ref, 1e-5 * ref);
    if (max_norm > 1) EXPECT_NEAR(ref, std::sqrt(ss), 1e-5 * ref);
    EXPECT_FALSE(pa[4].grad().defined());
    for (size_t i = 0; i < 4; ++i)
      EXPECT_TRUE(torch::allclose(pa[i].grad(), pb[i].grad(), 1e-6, 1e-7)) << "max_norm " << max_norm << " tensor " << i;
    if (max_norm < 1) {
      double after = 0;
      for (size_t i = 0; i < 4; ++i) after += pa[i].grad().to(torch::kDouble).pow(2).sum().item<double>();
      EXPECT_NEAR(std::sqrt(after), max_norm, 1e-5);
    }
  }
  // per-tensor impl returns LibTorch's norm; no gradients at all: zero
  std::vector<torch::Tensor> p = make_params(12);
  EXPECT_EQ(clip_grad_norm(p, 1.0, OptimizerImpl::kMultiTensor).item<double>(), 0.0);
}

TEST(MultiTensorAdamWCuda, KernelsMatchThePerTensorLoop) {
  if (!torch::cuda::is_available()) GTEST_SKIP() << "no CUDA device";
  const torch::Device cuda(torch::kCUDA);
  std::vector<torch::Tensor> pa, pb;
  for (const auto& t : make_params(13)) {
    pa.push_back(t.detach().to(cuda).contiguous(t.suggest_memory_format()).requires_grad_(true));
    pb.push_back(t.detach().to(cuda).contiguous(t.suggest_memory_format()).requires_grad_(true));
  }
  MultiTensorAdamW mt(two_groups(pa), optim::AdamWOptions(1e-3));  // auto: multi-tensor on CUDA
  MultiTensorAdamW loop(two_groups(pb), optim::AdamWOptions(1e-3), OptimizerImpl::kPerTensor);
  ASSERT_TRUE(mt.multi_tensor());
  ASSERT_FALSE(loop.multi_tensor());
  for (int k = 0; k < 6; ++k) {
    set_grads(pa, k, cuda);
    set_grads(pb, k, cuda);
    clip_grad_norm(pa, 2.0);
    clip_grad_norm(pb, 2.0, OptimizerImpl::kPerTensor);
    mt.step();
    loop.step();
  }
  for (size_t i = 0; i < pa.size(); ++i)
    EXPECT_TRUE(torch::allclose(pa[i], pb[i], 1e-5, 1e-6))
        << i << ": " << (pa[i] - pb[i]).abs().max().item<double>();
}

}  // namespace
}  // namespace sw
