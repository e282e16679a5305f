// Decoder pieces (docs/model.md §4): sampling, adaptive mixing, TS-MHSA, one decoder layer.
#include <gtest/gtest.h>
#include <torch/torch.h>

#include <cmath>

#include "model_test_util.h"
#include "models/adaptive_mixing.h"
#include "models/decoder_layer.h"
#include "models/point_coder.h"
#include "models/sampling.h"
#include "models/self_attention.h"

namespace {

using namespace sw;
using sw::test::pinhole;
namespace F = torch::nn::functional;

const std::vector<double> kPc = {-40, -40, -1, 40, 40, 5.4};

torch::Tensor norm_pts(std::vector<double> xyz_m, int64_t r = 1) {
  return normalise_points(torch::tensor(xyz_m, torch::kFloat32).view({1, 1, r, 3}), kPc);
}

// One level (8 x 22), 2 views; channel 0 = x_pix + 10 y_pix + 100 view (bilinear-exact), channel 1 = 1.
std::vector<torch::Tensor> ramp_feats(int64_t bk) {
  auto y = torch::arange(8, torch::kFloat32).view({1, 1, 8, 1});
  auto x = torch::arange(22, torch::kFloat32).view({1, 1, 1, 22});
  auto v = torch::arange(2, torch::kFloat32).view({1, 2, 1, 1});
  auto c0 = (x + 10 * y + 100 * v).expand({bk, 2, 8, 22});
  return {torch::stack({c0, torch::ones_like(c0)}, -1).contiguous()};
}

Sampling one_point_sampler(int64_t frames = 1) {
  return Sampling(SamplingOptions().embed_dims(2).num_frames(frames).num_views(2).num_groups(1).num_points(1)
                      .num_levels(1).image_h(32).image_w(88).pc_range(kPc));
}

TEST(Sampling, ProjectionFirstValidViewAndBilinear) {
  auto s = one_point_sampler();
  auto x = torch::randn({1, 1, 2});
  auto pts = norm_pts({10, 2, 1});
  // view 0 looks backward (point invalid there), view 1 forward
  auto back_front = torch::stack({pinhole(M_PI, 0, 32, 88), pinhole(0, 0, 32, 88)}).unsqueeze(0);
  SamplingGeometry geo;
  auto out = s(pts, x, ramp_feats(1), back_front, &geo);
  ASSERT_EQ(out.sizes(), (std::vector<int64_t>{1, 1, 1, 1, 2}));
  // hand computation: x_cam = -2, y_cam = 0.5, z = 10 -> u_pix = 35.2, v_pix = 18.2 on the 88 x 32 image
  const double u = 35.2 / 88, v = 18.2 / 32;
  EXPECT_NEAR(geo.locations[0][0][0][0].item<double>(), u, 1e-5);
  EXPECT_NEAR(geo.locations[0][0][0][1].item<double>(), v, 1e-5);
  EXPECT_EQ(geo.locations[0][0][0][2].item<double>(), 1.0);  // view 1 of 2
  EXPECT_TRUE(geo.valid.all().item<bool>());
  EXPECT_NEAR(out[0][0][0][0][0].item<double>(), u * 21 + 10 * v * 7 + 100, 1e-3);
  EXPECT_NEAR(out[0][0][0][0][1].item<double>(), 1.0, 1e-5);

  // both views forward: the first valid one (view 0) is used
  auto front_front = torch::stack({pinhole(0, 0, 32, 88), pinhole(0, 0, 32, 88)}).unsqueeze(0);
  out = s(pts, x, ramp_feats(1), front_front);
  EXPECT_NEAR(out[0][0][0][0][0].item<double>(), u * 21 + 10 * v * 7, 1e-3);

  // invisible everywhere (far below the image): view 0 at its out-of-image coordinates -> zeros [QUIRK]
  out = s(norm_pts({10, 0, -30}), x, ramp_feats(1), back_front, &geo);
  EXPECT_FALSE(geo.valid.any().item<bool>());
  EXPECT_EQ(geo.locations[0][0][0][2].item<double>(), 0.0);
  EXPECT_EQ(out.abs().max().item<double>(), 0.0);
}

TEST(Sampling, UnbiasedSpreadAndOffsets) {
  auto s = one_point_sampler();
  {
    torch::NoGradGuard ng;
    s->sampling_offset->bias.copy_(torch::tensor({1.0f, 0.0f, 0.0f}));
  }
  // 4 points with x = 8, 10, 12, 14 m: centre 11, unbiased std sqrt(20/3); y, z constant (spread 0)
  auto pts = norm_pts({8, 2, 1, 10, 2, 1, 12, 2, 1, 14, 2, 1}, 4);
  auto cams = torch::stack({pinhole(0, 0, 32, 88), pinhole(0, 0, 32, 88)}).unsqueeze(0);
  SamplingGeometry geo;
  s(pts, torch::randn({1, 1, 2}), ramp_feats(1), cams, &geo);
  const double xs = 11 + std::sqrt(20.0 / 3.0);
  EXPECT_NEAR(geo.locations[0][0][0][0].item<double>(), (44 * (-2 / xs) + 44) / 88, 1e-5);
  EXPECT_NEAR(geo.locations[0][0][0][1].item<double>(), (44 * (0.5 / xs) + 16) / 32, 1e-5);
  // a single point has zero spread: offsets are ignored
  s(norm_pts({11, 2, 1}), torch::randn({1, 1, 2}), ramp_feats(1), cams, &geo);
  EXPECT_NEAR(geo.locations[0][0][0][0].item<double>(), (44 * (-2 / 11.0) + 44) / 88, 1e-5);
}

TEST(Sampling, LevelWeightPairing) {
  const int64_t t = 3, g = 2, p = 2, l = 4, n = 5;
  for (const LevelWeightPairing pairing : {LevelWeightPairing::kReference, LevelWeightPairing::kPaper}) {
    torch::manual_seed(4);
    Sampling s(SamplingOptions().embed_dims(8).num_frames(t).num_views(2).num_groups(g).num_points(p).num_levels(l)
                   .image_h(32).image_w(88).pc_range(kPc).level_weight_pairing(pairing));
    auto x = torch::randn({1, n, 8});
    std::vector<torch::Tensor> feats;
    for (int64_t i = 0; i < l; ++i) feats.push_back(torch::randn({t * g, 2, 4, 6, 4}));
    auto cams = test::ring_cameras(1, t, 2, 32, 88);
    SamplingGeometry geo;
    auto out = s(torch::rand({1, n, 1, 3}), x, feats, cams, &geo);
    EXPECT_EQ(out.sizes(), (std::vector<int64_t>{1, n, g, t * p, 4}));
    auto omega = torch::softmax(s->scale_weights(x).view({1, n, g, p, l}), -1);
    for (int64_t it = 0; it < t; ++it)
      for (int64_t ig = 0; ig < g; ++ig) {
        const int64_t src = pairing == LevelWeightPairing::kReference ? (it * g + ig) / t : ig;
        EXPECT_TRUE(torch::allclose(geo.weights[it * g + ig], omega[0].select(1, src)))
            << choice_name(pairing) << " t=" << it << " g=" << ig;
      }
  }
}

TEST(AdaptiveMixing, MatchesPerQueryLoop) {
  torch::manual_seed(6);
  const int64_t d = 8, g = 2, pin = 3, pout = 5, c = d / g;
  AdaptiveMixing mix(d, pin, g, pout);
  EXPECT_EQ(mix->parameter_generator->weight.abs().max().item<float>(), 0.0f);  // docs/model.md §8.1
  {
    torch::NoGradGuard ng;
    mix->parameter_generator->weight.normal_();
  }
  auto x = torch::randn({2, 3, d});
  auto sampled = torch::randn({2, 3, g, pin, c});
  auto got = mix(sampled, x);
  auto params = mix->parameter_generator(x);
  for (int64_t b = 0; b < 2; ++b)
    for (int64_t q = 0; q < 3; ++q) {
      std::vector<torch::Tensor> groups;
      for (int64_t ig = 0; ig < g; ++ig) {
        auto pg = params[b][q].narrow(0, ig * (c * c + pin * pout), c * c + pin * pout);
        auto m = pg.narrow(0, 0, c * c).view({c, c});
        auto sm = pg.narrow(0, c * c, pin * pout).view({pout, pin});
        auto y = torch::matmul(sampled[b][q][ig], m);
        y = torch::relu((y - y.mean()) / torch::sqrt(y.var(false) + 1e-5));
        auto z = torch::matmul(sm, y);
        z = torch::relu((z - z.mean()) / torch::sqrt(z.var(false) + 1e-5));
        groups.push_back(z.flatten());
      }
      auto ref = x[b][q] + mix->out_proj(torch::cat(groups));
      EXPECT_TRUE(torch::allclose(got[b][q], ref, 1e-4, 1e-5)) << b << " " << q;
    }
}

TEST(SelfAttention, TemporalMaskValues) {
  auto m = build_temporal_mask(torch::tensor({0, 1, 0, 2}, torch::kLong));
  EXPECT_EQ(m[0][1].item<float>(), -1e5f);
  EXPECT_EQ(m[0][3].item<float>(), -1e5f);
  EXPECT_EQ(m[1][3].item<float>(), -1e5f);
  EXPECT_EQ(m[1][0].item<float>(), 0.0f);
  EXPECT_EQ(m[0][2].item<float>(), 0.0f);
  EXPECT_EQ(m[3].abs().sum().item<float>(), 0.0f);
  EXPECT_EQ(m.diagonal().abs().sum().item<float>(), 0.0f);
}

TEST(SelfAttention, MatchesManualBiasedAttention) {
  const int64_t d = 8, h = 2, n = 5, dh = d / h;
  for (const DistanceBias dist_mode : {DistanceBias::kUnsquared, DistanceBias::kSquared})
    for (const TauConstraint tau_mode : {TauConstraint::kNone, TauConstraint::kSoftplus}) {
      torch::manual_seed(8);
      SelfAttention sa(d, h, 0.0, kPc, dist_mode, tau_mode);
      {
        torch::NoGradGuard ng;
        sa->gen_tau->weight.normal_(0, 0.3);  // make tau query-dependent and sometimes negative
      }
      sa->eval();
      auto pts = torch::rand({1, n, 3, 3}) * 0.2 + 0.4;
      auto x = torch::randn({1, n, d});
      auto mask = build_temporal_mask(torch::tensor({0, 0, 1, 1, 2}, torch::kLong));
      auto got = sa(pts, x, mask);
      // manual
      auto c = denormalise_points(pts, kPc).mean(2)[0];  // (n, 3)
      auto dist = torch::cdist(c, c);
      if (dist_mode == DistanceBias::kSquared) dist = dist * dist;
      auto tau = sa->gen_tau(x)[0];  // (n, h)
      if (tau_mode == TauConstraint::kSoftplus) tau = torch::softplus(tau);
      auto& mha = sa->attention->attn;
      auto qkv = F::linear(x[0], mha->in_proj_weight, mha->in_proj_bias).chunk(3, -1);
      std::vector<torch::Tensor> heads;
      for (int64_t ih = 0; ih < h; ++ih) {
        auto q = qkv[0].narrow(1, ih * dh, dh), k = qkv[1].narrow(1, ih * dh, dh), v = qkv[2].narrow(1, ih * dh, dh);
        auto logits = torch::matmul(q, k.t()) / std::sqrt(double(dh)) - tau.select(1, ih).unsqueeze(1) * dist + mask;
        heads.push_back(torch::matmul(torch::softmax(logits, -1), v));
      }
      auto ref = x[0] + mha->out_proj(torch::cat(heads, 1));
      EXPECT_TRUE(torch::allclose(got[0], ref, 1e-4, 1e-5)) << choice_name(dist_mode) << "/" << choice_name(tau_mode);
    }
}

TEST(DecoderLayer, InitShapesAndRefinement) {
  auto cfg = test::tiny_config();
  torch::manual_seed(9);
  DecoderLayer layer(cfg, 4, 6, test::kTinyH, test::kTinyW);
  layer->eval();
  auto np = layer->named_parameters();
  EXPECT_EQ(np["position_encoder.0.weight"].sizes(), (std::vector<int64_t>{cfg.embed_dims, 12}));
  EXPECT_EQ(np["cls_branch.6.weight"].size(0), 17 * 6);
  EXPECT_EQ(np["reg_branch.4.weight"].size(0), 3 * 6);
  EXPECT_NEAR(np["cls_branch.6.bias"].mean().item<double>(), -4.59512, 1e-4);
  EXPECT_EQ(np["sampling.sampling_offset.weight"].abs().max().item<float>(), 0.0f);
  EXPECT_LE(np["sampling.sampling_offset.bias"].abs().max().item<float>(), 0.5f);
  EXPECT_EQ(np["self_attn.gen_tau.weight"].abs().max().item<float>(), 0.0f);
  EXPECT_GE(np["self_attn.gen_tau.bias"].min().item<float>(), 0.0f);
  EXPECT_LE(np["self_attn.gen_tau.bias"].max().item<float>(), 2.0f);
  EXPECT_EQ(np["mixing.parameter_generator.weight"].size(0), cfg.num_groups * (16 * 16 + 4 * 4));
  EXPECT_TRUE(np.contains("ffn.layers.0.0.weight"));
  EXPECT_TRUE(np.contains("ffn.layers.1.weight"));
  EXPECT_TRUE(np.contains("self_attn.attention.attn.in_proj_weight"));
  EXPECT_TRUE(np.contains("self_attn.attention.attn.out_proj.weight"));

  const int64_t b = 2, n = 7;
  auto pts = torch::rand({b, n, 4, 3});
  auto x = torch::randn({b, n, cfg.embed_dims});
  auto feats = test::random_feats(cfg, b, test::kTinyH, test::kTinyW);
  auto cams = test::ring_cameras(b, cfg.num_frames, cfg.num_views, test::kTinyH, test::kTinyW);
  auto out = layer(pts, x, feats, cams);
  EXPECT_EQ(out.x.sizes(), (std::vector<int64_t>{b, n, cfg.embed_dims}));
  EXPECT_EQ(out.logits.sizes(), (std::vector<int64_t>{b, n, 6, 17}));
  EXPECT_EQ(out.points.sizes(), (std::vector<int64_t>{b, n, 6, 3}));
  // new points: n(mean_r d(points) + 0.5 * REG(x)) (docs/model.md §4.6)
  auto delta = 0.5 * layer->reg_branch->forward(out.x).view({b, n, 6, 3});
  auto ref = normalise_points(denormalise_points(pts, cfg.pc_range).mean(2, true) + delta, cfg.pc_range);
  EXPECT_TRUE(torch::allclose(out.points, ref, 1e-5, 1e-6));
  EXPECT_TRUE(torch::allclose(out.logits, layer->cls_branch->forward(out.x).view({b, n, 6, 17})));
  // post-norm: the output is LayerNorm3's
  EXPECT_LT(out.x.mean(-1).abs().max().item<double>(), 1e-4);
}

}  // namespace
