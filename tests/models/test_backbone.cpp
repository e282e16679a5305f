// ResNet + FPN (docs/model.md §2).
#include <gtest/gtest.h>
#include <torch/torch.h>

#include <set>

#include "core/torch_compat.h"
#include "models/fpn.h"
#include "models/resnet.h"

namespace {

using namespace sw;
namespace F = torch::nn::functional;

int64_t count_params(const torch::nn::Module& m) {
  int64_t n = 0;
  for (const auto& p : m.parameters()) n += p.numel();
  return n;
}

TEST(ResNet, ShapesAndChannels) {
  torch::manual_seed(0);
  ResNet r18(ResNetOptions().depth(18));
  r18->eval();
  auto outs = r18(torch::randn({2, 3, 32, 88}));
  ASSERT_EQ(outs.size(), 4u);
  const std::vector<std::vector<int64_t>> want = {{2, 64, 8, 22}, {2, 128, 4, 11}, {2, 256, 2, 6}, {2, 512, 1, 3}};
  for (size_t i = 0; i < 4; ++i) EXPECT_EQ(outs[i].sizes().vec(), want[i]);
  ResNet r50(ResNetOptions().depth(50));
  EXPECT_EQ(r50->out_channels(), (std::vector<int64_t>{256, 512, 1024, 2048}));
}

TEST(ResNet, ParameterCountsAndNames) {
  // ResNet-50 as in the reference checkpoint (reference-state-dict.md: img_backbone 23,508,032 params)
  ResNet r50(ResNetOptions().depth(50));
  EXPECT_EQ(count_params(*r50), 23508032);
  std::set<std::string> names;
  for (const auto& p : r50->named_parameters()) names.insert(p.key());
  for (const auto& b : r50->named_buffers()) names.insert(b.key());
  for (const char* n : {"conv1.weight", "bn1.weight", "bn1.running_mean", "bn1.num_batches_tracked",
                        "layer1.0.conv1.weight", "layer1.0.conv3.weight", "layer1.0.bn3.running_var",
                        "layer1.0.downsample.0.weight", "layer1.0.downsample.1.running_mean",
                        "layer4.2.conv2.weight", "layer3.5.bn2.bias"})
    EXPECT_TRUE(names.count(n)) << n;
  EXPECT_FALSE(names.count("layer1.1.downsample.0.weight"));
  // 159 parameter tensors + 159 buffers (reference-state-dict.md)
  EXPECT_EQ(r50->parameters().size(), 159u);
  EXPECT_EQ(r50->buffers().size(), 159u);
  // ResNet-18 (torchvision: 11,176,512 conv/bn params without the fc layer)
  EXPECT_EQ(count_params(*ResNet(ResNetOptions().depth(18))), 11176512);
}

TEST(ResNet, FrozenStagesAndNormEval) {
  ResNet r(ResNetOptions().depth(18).frozen_stages(1).norm_eval(true));
  r->train();
  for (const auto& p : r->named_parameters()) {
    const bool frozen = p.key().rfind("conv1.", 0) == 0 || p.key().rfind("bn1.", 0) == 0 ||
                        p.key().rfind("layer1.", 0) == 0;
    EXPECT_EQ(p.value().requires_grad(), !frozen) << p.key();
  }
  for (const auto& m : r->named_modules()) {
    if (m.value()->as<torch::nn::BatchNorm2d>()) EXPECT_FALSE(m.value()->is_training()) << m.key();
    if (m.value()->as<torch::nn::Conv2d>() && m.key().rfind("layer2", 0) == 0) EXPECT_TRUE(m.value()->is_training());
  }
  // a training-mode forward leaves the BN statistics untouched
  auto before = r->named_buffers()["layer3.0.bn1.running_mean"].clone();
  r(torch::randn({2, 3, 32, 64}));
  EXPECT_TRUE(torch::equal(before, r->named_buffers()["layer3.0.bn1.running_mean"]));

  // norm_eval off: BNs of unfrozen stages train (and update their statistics)
  ResNet r2(ResNetOptions().depth(18).frozen_stages(0).norm_eval(false));
  r2->train();
  EXPECT_TRUE(r2->named_modules()["layer1.0.bn1"]->is_training());
  EXPECT_FALSE(r2->named_modules()["bn1"]->is_training());  // stem frozen
  for (const auto& p : r2->named_parameters())
    EXPECT_EQ(p.value().requires_grad(), !(p.key().rfind("conv1.", 0) == 0 || p.key().rfind("bn1.", 0) == 0));
}

TEST(ResNet, CheckpointingIsNumericallyIdentical) {
  torch::manual_seed(1);
  ResNet plain(ResNetOptions().depth(18).with_cp(false));
  ResNet cp(ResNetOptions().depth(18).with_cp(true));
  {
    torch::NoGradGuard ng;
    auto src = plain->named_parameters();
    for (auto& p : cp->named_parameters()) p.value().copy_(src[p.key()]);
    auto bsrc = plain->named_buffers();
    for (auto& b : cp->named_buffers()) b.value().copy_(bsrc[b.key()]);
  }
  plain->train();
  cp->train();
  auto x = torch::randn({2, 3, 32, 64});
  auto probe = [](const std::vector<torch::Tensor>& o) {
    torch::Tensor s = torch::zeros({});
    for (size_t i = 0; i < o.size(); ++i) s = s + (o[i] * (1.0 + i)).sin().sum();
    return s;
  };
  auto lp = probe(plain(x));
  auto lc = probe(cp(x));
  EXPECT_NEAR(lp.item<double>(), lc.item<double>(), 1e-4);
  lp.backward();
  lc.backward();
  auto gp = plain->named_parameters();
  int64_t compared = 0;
  for (auto& p : cp->named_parameters()) {
    if (!p.value().requires_grad()) {
      EXPECT_FALSE(p.value().grad().defined()) << p.key();
      continue;
    }
    ASSERT_TRUE(p.value().grad().defined()) << p.key();
    const auto& ref = gp[p.key()].grad();
    EXPECT_LE((p.value().grad() - ref).abs().max().item<double>(), 1e-5 * ref.abs().max().item<double>() + 1e-6)
        << p.key();
    ++compared;
  }
  EXPECT_GT(compared, 30);
}

// bf16 autocast on CUDA: the backward's recompute runs on an autograd thread (autocast off there) and must see the
// forward's autocast state, or its convolutions get bf16 inputs with fp32 weights.
TEST(ResNet, CheckpointingUnderCudaAutocastMatchesPlain) {
  if (!torch::cuda::is_available()) GTEST_SKIP() << "needs a CUDA device (autocast applies to CUDA only)";
  torch::manual_seed(1);
  ResNet plain(ResNetOptions().depth(18).with_cp(false));
  ResNet cp(ResNetOptions().depth(18).with_cp(true));
  plain->to(torch::kCUDA);
  cp->to(torch::kCUDA);
  {
    torch::NoGradGuard ng;
    auto src = plain->named_parameters();
    for (auto& p : cp->named_parameters()) p.value().copy_(src[p.key()]);
  }
  plain->train();
  cp->train();
  auto x = torch::randn({2, 3, 32, 64}, torch::kCUDA);
  auto loss = [&x](ResNet& m) {
    compat::CudaAutocast ac(true, at::kBFloat16);
    auto o = m(x);
    torch::Tensor s = torch::zeros({}, x.options());
    for (const auto& t : o) s = s + t.to(torch::kFloat).square().mean();
    return s;
  };
  auto lp = loss(plain);
  auto lc = loss(cp);
  EXPECT_NEAR(lp.item<double>(), lc.item<double>(), 1e-3 * std::abs(lp.item<double>()));
  lp.backward();
  ASSERT_NO_THROW(lc.backward());
  auto gp = plain->named_parameters();
  for (auto& p : cp->named_parameters()) {
    if (!p.value().requires_grad()) continue;
    ASSERT_TRUE(p.value().grad().defined()) << p.key();
    const auto& ref = gp[p.key()].grad();
    EXPECT_EQ(p.value().grad().scalar_type(), torch::kFloat) << p.key();
    EXPECT_LE((p.value().grad() - ref).abs().max().item<double>(), 2e-2 * ref.abs().max().item<double>() + 1e-5)
        << p.key();
  }
}

TEST(FPN, TopDownNearestToExactSizeAndInit) {
  torch::manual_seed(2);
  FPN fpn(std::vector<int64_t>{4, 6, 8, 10}, 5);
  // odd sizes: coarser maps are upsampled to the exact finer size (11 -> 21 is not a factor of 2)
  std::vector<torch::Tensor> in = {torch::randn({1, 4, 21, 43}), torch::randn({1, 6, 11, 22}),
                                   torch::randn({1, 8, 6, 11}), torch::randn({1, 10, 3, 6})};
  auto out = fpn(in);
  ASSERT_EQ(out.size(), 4u);
  // reference computation from the module's weights
  auto params = fpn->named_parameters();
  std::vector<torch::Tensor> lat;
  for (int i = 0; i < 4; ++i) {
    const auto p = "lateral_convs." + std::to_string(i) + ".conv.";
    lat.push_back(F::conv2d(in[i], params[p + "weight"], F::Conv2dFuncOptions().bias(params[p + "bias"])));
  }
  for (int i = 3; i > 0; --i) {
    // nearest: source index floor(dst * in / out)
    const int64_t ho = lat[i - 1].size(2), wo = lat[i - 1].size(3), hi = lat[i].size(2), wi = lat[i].size(3);
    auto ys = (torch::arange(ho) * hi).div(ho, "floor"), xs = (torch::arange(wo) * wi).div(wo, "floor");
    lat[i - 1] = lat[i - 1] + lat[i].index_select(2, ys).index_select(3, xs);
  }
  for (int i = 0; i < 4; ++i) {
    const auto p = "fpn_convs." + std::to_string(i) + ".conv.";
    auto ref = F::conv2d(lat[i], params[p + "weight"], F::Conv2dFuncOptions().bias(params[p + "bias"]).padding(1));
    EXPECT_EQ(out[i].sizes(), ref.sizes());
    EXPECT_TRUE(torch::allclose(out[i], ref, 1e-5, 1e-5)) << "level " << i;
    EXPECT_EQ(out[i].size(1), 5);
  }
  // init: zero biases, Kaiming-normal fan_out (std = sqrt(2 / (out * k * k)))
  FPN big(std::vector<int64_t>{256, 512, 1024, 2048}, 256);
  auto bp = big->named_parameters();
  EXPECT_EQ(bp["lateral_convs.3.conv.bias"].abs().max().item<float>(), 0.0f);
  EXPECT_NEAR(bp["fpn_convs.0.conv.weight"].std().item<double>(), std::sqrt(2.0 / (256 * 9)), 2e-3);
  EXPECT_NEAR(bp["lateral_convs.3.conv.weight"].std().item<double>(), std::sqrt(2.0 / 256), 2e-3);
  int64_t n = 0;
  for (const auto& p : big->parameters()) n += p.numel();
  EXPECT_EQ(n, 3344384);  // reference img_neck
}

}  // namespace
