// Top-level SparseWorld (docs/model.md §3, §5): shape contract, gradient flow, temporal mask, Adaptive Scaling,
// determinism, and that every ablation / compatibility switch changes the computation.
#include <gtest/gtest.h>
#include <torch/torch.h>

#include <functional>

#include "model_test_util.h"
#include "models/point_coder.h"
#include "models/sparse_world.h"

namespace {

using namespace sw;
using namespace sw::test;

using Shape = std::vector<int64_t>;

TEST(SparseWorld, ForwardShapeContractWithImages) {
  auto cfg = tiny_config();
  auto model = tiny_model(cfg);
  const int64_t b = 2, tv = cfg.num_frames * cfg.num_views, n = cfg.total_queries(), r = 4;
  auto in = tiny_inputs(cfg, b);
  in.images = torch::randn({b, tv, 3, kTinyH, kTinyW});
  torch::NoGradGuard ng;
  auto out = model(in);
  EXPECT_EQ(out.ego_feat.sizes(), (Shape{b, 1, cfg.embed_dims}));
  EXPECT_EQ(out.gamma.sizes(), (Shape{b, 1, 3}));
  EXPECT_EQ(out.init_points.sizes(), (Shape{b, n, 1, 3}));
  ASSERT_EQ(out.layer_logits.size(), 2u);
  EXPECT_EQ(out.layer_logits[0].sizes(), (Shape{b, n, 1, 17}));
  EXPECT_EQ(out.layer_points[0].sizes(), (Shape{b, n, 1, 3}));
  EXPECT_EQ(out.layer_logits[1].sizes(), (Shape{b, n, r, 17}));
  EXPECT_EQ(out.layer_points[1].sizes(), (Shape{b, n, r, 3}));
  EXPECT_EQ(out.query_feat.sizes(), (Shape{b, n, cfg.embed_dims}));
  ASSERT_EQ(out.forecasts.size(), 2u);
  EXPECT_EQ(out.forecasts[0].logits.sizes(), (Shape{b, 20, r, 17}));
  EXPECT_EQ(out.forecasts[0].points.sizes(), (Shape{b, 20, r, 3}));
  EXPECT_EQ(out.forecasts[1].points.sizes(), (Shape{b, 24, r, 3}));
  EXPECT_TRUE(torch::equal(out.forecasts[1].query_index, torch::arange(24)));
  EXPECT_EQ(out.forecasts[0].traj.sizes(), (Shape{b, 1, 2}));
  EXPECT_EQ(out.traj.sizes(), (Shape{b, 2, 2}));
  EXPECT_FALSE(out.traj_extra.defined());
  EXPECT_TRUE(torch::isfinite(out.forecasts[1].points).all().item<bool>());
  // image features matter: a different image changes the decoder output
  in.images = torch::randn({b, tv, 3, kTinyH, kTinyW});
  EXPECT_FALSE(torch::allclose(model(in).layer_logits[1], out.layer_logits[1]));
}

TEST(SparseWorld, PerFrameFeaturesEqualBatchedExtraction) {
  auto cfg = tiny_config();
  auto model = tiny_model(cfg);
  const int64_t b = 2, t = cfg.num_frames, v = cfg.num_views;
  auto images = torch::randn({b, t * v, 3, kTinyH, kTinyW});
  torch::NoGradGuard ng;
  auto batched = model->extract_features(images);
  // a cache would hold each frame's V images' levels; reassemble frame-major per sample
  std::vector<std::vector<torch::Tensor>> per_image;  // [b*T*V][level]
  for (int64_t i = 0; i < b * t; ++i) {
    auto lv = model->image_levels(images.flatten(0, 1).narrow(0, i * v, v));
    for (int64_t k = 0; k < v; ++k) {
      std::vector<torch::Tensor> one;
      for (auto& l : lv) one.push_back(l.narrow(0, k, 1));
      per_image.push_back(one);
    }
  }
  std::vector<torch::Tensor> levels;
  for (int64_t l = 0; l < cfg.num_levels; ++l) {
    std::vector<torch::Tensor> parts;
    for (auto& pi : per_image) parts.push_back(pi[l]);
    levels.push_back(torch::cat(parts));
  }
  auto rebuilt = model->to_kernel_layout(levels, b);
  ASSERT_EQ(rebuilt.size(), batched.size());
  for (size_t l = 0; l < rebuilt.size(); ++l) {
    EXPECT_EQ(rebuilt[l].sizes(), batched[l].sizes());
    EXPECT_TRUE(torch::allclose(rebuilt[l], batched[l], 1e-5, 1e-5)) << "level " << l;
  }
  // kernel layout: batch index b*T*G + t*G + g holds channels g*C..(g+1)*C of image (t, view)
  const int64_t g = cfg.num_groups, c = cfg.embed_dims / g;
  auto lv0 = model->image_levels(images.flatten(0, 1)).front();  // (B*T*V, D, H, W)
  auto expect = lv0[(1 * t + 1) * v + 0].narrow(0, 1 * c, c).permute({1, 2, 0});  // sample 1, frame 1, view 0, group 1
  EXPECT_TRUE(torch::allclose(batched[0][(1 * t + 1) * g + 1][0], expect, 1e-5, 1e-5));
}

TEST(SparseWorld, QueryIndexFollowsStampsInAscendingOrder) {
  auto cfg = tiny_config();
  auto model = tiny_model(cfg);
  auto in = tiny_inputs(cfg, 1);
  // move stamps around: queries 0..3 get stamp 2, 20..23 stamp 0
  auto stamps = block_stamps(cfg);
  stamps.narrow(0, 0, 4).fill_(2);
  stamps.narrow(0, 20, 4).fill_(0);
  in.stamps = stamps;
  torch::NoGradGuard ng;
  auto out = model->forward_head(random_feats(cfg, 1, kTinyH, kTinyW), in);
  auto idx = out.forecasts[1].query_index;
  EXPECT_TRUE(torch::equal(idx.narrow(0, 0, 16), torch::cat({torch::arange(4, 16), torch::arange(20, 24)})));
  EXPECT_TRUE(torch::equal(idx.narrow(0, 16, 4), torch::arange(16, 20)));
  EXPECT_TRUE(torch::equal(idx.narrow(0, 20, 4), torch::arange(0, 4)));
  // a schedule with the wrong count per stamp is refused
  in.stamps = block_stamps(cfg);
  in.stamps.narrow(0, 0, 1).fill_(1);
  EXPECT_THROW(model->forward_head(random_feats(cfg, 1, kTinyH, kTinyW), in), sw::Error);
  // all queries stamped 0 (train.scheduling: none): every step forecasts from all N queries
  in.stamps = torch::zeros({cfg.total_queries()}, torch::kLong);
  out = model->forward_head(random_feats(cfg, 1, kTinyH, kTinyW), in);
  ASSERT_EQ(static_cast<int64_t>(out.forecasts.size()), in.forecast_steps);
  for (const auto& step : out.forecasts) {
    EXPECT_TRUE(torch::equal(step.query_index, torch::arange(cfg.total_queries())));
    EXPECT_EQ(step.points.size(1), cfg.total_queries());
  }
}

TEST(SparseWorld, BatchSamplesAreIndependent) {
  auto cfg = tiny_config();
  auto model = tiny_model(cfg);
  auto in2 = tiny_inputs(cfg, 2);
  auto feats2 = random_feats(cfg, 2, kTinyH, kTinyW);
  torch::NoGradGuard ng;
  auto out2 = model->forward_head(feats2, in2);
  // sample 1 alone
  auto in1 = in2;
  in1.ego2img = in2.ego2img.narrow(0, 1, 1);
  in1.ego_state = in2.ego_state.narrow(0, 1, 1);
  const int64_t tg = cfg.num_frames * cfg.num_groups;
  std::vector<torch::Tensor> feats1;
  for (auto& f : feats2) feats1.push_back(f.narrow(0, tg, tg));
  auto out1 = model->forward_head(feats1, in1);
  EXPECT_TRUE(torch::allclose(out1.layer_points[1][0], out2.layer_points[1][1], 1e-5, 1e-6));
  EXPECT_TRUE(torch::allclose(out1.forecasts[1].logits[0], out2.forecasts[1].logits[1], 1e-4, 1e-5));
  EXPECT_TRUE(torch::allclose(out1.traj[0], out2.traj[1], 1e-5, 1e-6));
}

TEST(SparseWorld, ExtraPlanStep) {
  auto cfg = tiny_config();
  auto model = tiny_model(cfg);
  auto in = tiny_inputs(cfg, 2);
  auto feats = random_feats(cfg, 2, kTinyH, kTinyW);
  torch::NoGradGuard ng;
  in.forecast_steps = 1;
  in.extra_plan_step = true;
  auto out = model->forward_head(feats, in);
  ASSERT_TRUE(out.traj_extra.defined());
  EXPECT_EQ(out.traj_extra.sizes(), (Shape{2, 1, 2}));
  EXPECT_EQ(out.traj.size(1), 1);
  EXPECT_FALSE(torch::allclose(out.traj_extra, out.traj));  // different query point -> different bias
  in.forecast_steps = 2;  // K = F: no extra step
  EXPECT_FALSE(model->forward_head(feats, in).traj_extra.defined());
  auto cfg2 = cfg;
  cfg2.extra_plan_step = false;
  in.forecast_steps = 1;
  EXPECT_FALSE(tiny_model(cfg2)->forward_head(feats, in).traj_extra.defined());
}

bool has_grad(const torch::Tensor& p) { return p.grad().defined() && p.grad().abs().max().item<double>() > 0; }

TEST(SparseWorld, GradientFlow) {
  auto cfg = tiny_config();
  cfg.dropout = 0;
  auto model = tiny_model(cfg);
  model->train();
  auto in = tiny_inputs(cfg, 2);
  auto feats = random_feats(cfg, 2, kTinyH, kTinyW);
  auto params = model->named_parameters();
  auto zero = [&] { model->zero_grad(); };
  auto any_grad = [&](const std::string& prefix) {
    for (auto& p : params)
      if (p.key().rfind(prefix, 0) == 0 && has_grad(p.value())) return true;
    return false;
  };

  // decoder losses (docs/model.md §4.7): never reach P_init, MLP_scale or MLP_plan; positions detached between layers
  zero();
  auto out = model->forward_head(feats, in);
  (out.layer_logits[0].sum() + out.layer_logits[1].sum() + out.layer_points[1].sum() * 10).backward();
  EXPECT_FALSE(any_grad("init_points."));
  EXPECT_FALSE(any_grad("points_scale_branch."));
  EXPECT_FALSE(any_grad("plan_head."));
  EXPECT_TRUE(any_grad("decoder_layers.0.mixing."));
  EXPECT_TRUE(any_grad("decoder_layers.1.reg_branch."));
  EXPECT_TRUE(any_grad("decoder_layers.1.sampling.scale_weights."));  // level weights, through the kernel
  // layers 0 and 1 have one input point, hence zero spread: the offsets get no gradient there (docs/model.md §4.2)
  EXPECT_FALSE(any_grad("decoder_layers.1.sampling.sampling_offset."));

  zero();
  out = model->forward_head(feats, in);
  out.layer_points[1].sum().backward();  // layer 1's points: layer 0's regression gets nothing through positions
  EXPECT_FALSE(any_grad("decoder_layers.0.reg_branch."));
  EXPECT_TRUE(any_grad("decoder_layers.0.norm3."));  // features are not detached

  // init-point loss: the only path into P_init and MLP_scale (docs/model.md §3.3)
  zero();
  out = model->forward_head(feats, in);
  out.init_points.sum().backward();
  EXPECT_TRUE(any_grad("init_points."));
  EXPECT_TRUE(any_grad("points_scale_branch."));
  EXPECT_TRUE(any_grad("plan_head."));
  EXPECT_FALSE(any_grad("decoder_layers."));

  // first trajectory step: attends to detached keys -> no gradient into the decoder (docs/model.md §5.3)
  zero();
  out = model->forward_head(feats, in);
  out.traj.select(1, 0).sum().backward();
  EXPECT_TRUE(any_grad("traj_head."));
  EXPECT_TRUE(any_grad("plan_head."));
  EXPECT_TRUE(any_grad("ego_cross_attn."));
  EXPECT_FALSE(any_grad("decoder_layers."));

  // forecast loss: reaches the decoder features but not the decoder positions (concat detaches them)
  zero();
  out = model->forward_head(feats, in);
  (out.forecasts[1].logits.sum() + out.forecasts[1].points.sum()).backward();
  EXPECT_TRUE(any_grad("decoder_layers.1.norm3."));
  EXPECT_FALSE(any_grad("decoder_layers.1.reg_branch."));
  EXPECT_TRUE(any_grad("reg_branch."));
  EXPECT_TRUE(any_grad("position_encoder."));
  EXPECT_TRUE(any_grad("plan_head."));  // via the state condition

  // with several input points the offsets are trained through the projection and the kernel's u/v gradient
  torch::manual_seed(3);
  DecoderLayer layer(cfg, 4, 4, kTinyH, kTinyW);
  auto o = layer(torch::rand({2, 5, 4, 3}) * 0.3 + 0.35, torch::randn({2, 5, cfg.embed_dims}), feats, in.ego2img);
  o.x.pow(2).sum().backward();
  EXPECT_TRUE(has_grad(layer->sampling->sampling_offset->weight));
}

TEST(SparseWorld, TemporalMaskHidesLaterQueries) {
  auto cfg = tiny_config();
  auto in = tiny_inputs(cfg, 1);
  auto feats = random_feats(cfg, 1, kTinyH, kTinyW);
  auto run = [&](bool mask, int64_t perturbed_row) {
    auto model = tiny_model(cfg);
    torch::NoGradGuard ng;
    // tau = 0: no distance suppression, so that every allowed pair visibly interacts
    for (auto& p : model->named_parameters())
      if (p.key().find("self_attn.gen_tau.") != std::string::npos) p.value().zero_();
    if (perturbed_row >= 0) model->init_points->weight[perturbed_row].add_(0.2);
    in.temporal_mask = mask;
    return model->forward_head(feats, in);
  };
  const int64_t future = 17;  // stamp 1 under block_stamps; rows 0..15 are current-stamped
  for (bool mask : {true, false}) {
    auto base = run(mask, -1), moved = run(mask, future);
    bool same_current = true;
    for (size_t l = 0; l < base.layer_logits.size(); ++l)
      same_current &= torch::allclose(base.layer_logits[l].narrow(1, 0, 16), moved.layer_logits[l].narrow(1, 0, 16),
                                      1e-6, 1e-7) &&
                      torch::allclose(base.layer_points[l].narrow(1, 0, 16), moved.layer_points[l].narrow(1, 0, 16),
                                      1e-6, 1e-7);
    EXPECT_EQ(same_current, mask) << "mask " << mask;
    // the perturbed query's own output changes either way
    EXPECT_FALSE(torch::allclose(base.layer_logits[1][0][future], moved.layer_logits[1][0][future]));
  }
  // with the mask, a stamp-1 query still sees the current ones
  auto base = run(true, -1), moved = run(true, 0);
  EXPECT_FALSE(torch::allclose(base.layer_logits[1][0][future], moved.layer_logits[1][0][future], 1e-6, 1e-7));
  // stamp 2 queries (20..23) are invisible to stamp 1 queries (16..19)
  auto moved2 = run(true, 21);
  EXPECT_TRUE(torch::allclose(base.layer_logits[1].narrow(1, 0, 20), moved2.layer_logits[1].narrow(1, 0, 20), 1e-6,
                              1e-7));
}

TEST(SparseWorld, AdaptiveScalingRangeAndApplication) {
  auto cfg = tiny_config();
  auto model = tiny_model(cfg);
  torch::NoGradGuard ng;
  auto ego = model->plan_head->forward(torch::randn({64, 1, cfg.ego_state_dim}) * 100);
  auto [p0, gamma] = model->initial_points(ego);
  EXPECT_GT(gamma.min().item<double>(), 0.8 - 1e-6);
  EXPECT_LT(gamma.max().item<double>(), 1.5 + 1e-6);
  EXPECT_GT(gamma.std().item<double>(), 0.0);
  auto table = model->init_points->weight.view({1, -1, 1, 3});
  EXPECT_TRUE(torch::allclose(p0, table * gamma.view({64, 1, 1, 3})));  // about the range corner
  // saturated extremes: tanh -> +-1 gives exactly 1.5 and 0.8
  auto* last = model->points_scale_branch[4]->as<torch::nn::Linear>();
  last->weight.zero_();
  last->bias.copy_(torch::tensor({100.0f, -100.0f, 0.0f}));
  gamma = model->initial_points(ego).second;
  EXPECT_NEAR(gamma[0][0][0].item<double>(), 1.5, 1e-6);
  EXPECT_NEAR(gamma[0][0][1].item<double>(), 0.8, 1e-6);
  EXPECT_NEAR(gamma[0][0][2].item<double>(), 1.15, 1e-6);
  // init table ranges (docs/model.md §3.1)
  EXPECT_GE(table.min().item<double>(), 0.0);
  EXPECT_LE(table.select(-1, 0).max().item<double>(), 1.1);
  EXPECT_GT(table.select(-1, 0).max().item<double>(), 1.0);  // x reaches beyond 1 (with 24 rows, very likely)
  EXPECT_LE(table.select(-1, 1).max().item<double>(), 1.0);

  // scaling about the ego: metric coordinates are multiplied by gamma
  auto cfg2 = cfg;
  cfg2.scaling_origin = ScalingOrigin::kEgo;
  auto m2 = tiny_model(cfg2);
  auto [q0, g2] = m2->initial_points(ego);
  auto t2 = m2->init_points->weight.view({1, -1, 1, 3});
  EXPECT_TRUE(torch::allclose(denormalise_points(q0, cfg.pc_range),
                              denormalise_points(t2, cfg.pc_range) * g2.view({64, 1, 1, 3}), 1e-4, 1e-4));
  // disabled: gamma = 1
  auto cfg3 = cfg;
  cfg3.adaptive_scaling = false;
  auto m3 = tiny_model(cfg3);
  EXPECT_TRUE(torch::equal(m3->initial_points(ego).second, torch::ones({64, 1, 3})));
}

TEST(SparseWorld, DeterministicWithFixedSeed) {
  auto cfg = tiny_config();
  auto a = tiny_model(cfg, 11), b = tiny_model(cfg, 11), c = tiny_model(cfg, 12);
  auto pa = a->named_parameters(), pc = c->named_parameters();
  bool all_equal = true, any_diff_c = false;
  for (auto& p : b->named_parameters()) {
    all_equal &= torch::equal(p.value(), pa[p.key()]);
    any_diff_c |= !torch::equal(p.value(), pc[p.key()]);
  }
  EXPECT_TRUE(all_equal);
  EXPECT_TRUE(any_diff_c);
  auto in = tiny_inputs(cfg, 1);
  auto feats = random_feats(cfg, 1, kTinyH, kTinyW);
  torch::NoGradGuard ng;
  auto oa = a->forward_head(feats, in), ob = b->forward_head(feats, in);
  EXPECT_TRUE(torch::equal(oa.forecasts[1].points, ob.forecasts[1].points));
  EXPECT_TRUE(torch::equal(oa.traj, ob.traj));
}

TEST(SparseWorld, EgoStateZeroedIgnoresTheEgoState) {
  auto cfg = tiny_config();
  cfg.ego_state_input = EgoStateInput::kZeroed;
  auto model = tiny_model(cfg);
  auto in = tiny_inputs(cfg, 1);
  auto feats = random_feats(cfg, 1, kTinyH, kTinyW);
  torch::NoGradGuard ng;
  auto o1 = model->forward_head(feats, in);
  in.ego_state = torch::randn_like(in.ego_state) * 10;
  auto o2 = model->forward_head(feats, in);
  EXPECT_TRUE(torch::equal(o1.traj, o2.traj));
  EXPECT_TRUE(torch::equal(o1.layer_points[1], o2.layer_points[1]));
}

// ego_state_scale s: the same weights give with input e exactly what the unscaled model gives with s * e.
TEST(SparseWorld, EgoStateScaleMultipliesTheInput) {
  auto cfg = tiny_config();
  auto scaled_cfg = cfg;
  scaled_cfg.ego_state_scale = 0.25;  // a power of two: s * e is exact in float, so the outputs must be equal
  auto plain = tiny_model(cfg, 7), scaled = tiny_model(scaled_cfg, 7);
  auto in = tiny_inputs(cfg, 1);
  in.ego_state = torch::randn_like(in.ego_state) * 10;
  auto feats = random_feats(cfg, 1, kTinyH, kTinyW);
  torch::NoGradGuard ng;
  auto os = scaled->forward_head(feats, in);
  auto op_same = plain->forward_head(feats, in);
  in.ego_state = in.ego_state * 0.25;
  auto op = plain->forward_head(feats, in);
  EXPECT_TRUE(torch::equal(os.ego_feat, op.ego_feat));
  EXPECT_TRUE(torch::equal(os.traj, op.traj));
  EXPECT_TRUE(torch::equal(os.forecasts[0].points, op.forecasts[0].points));
  EXPECT_FALSE(torch::allclose(os.traj, op_same.traj));  // and the scale is not a no-op
}

// Every switch, flipped alone from the defaults, changes the output of the same weights on the same inputs.
TEST(SparseWorld, EverySwitchChangesTheComputation) {
  const auto base_cfg = tiny_config();
  auto feats = random_feats(base_cfg, 1, kTinyH, kTinyW);
  auto signature = [&](const ModelConfig& cfg, int64_t steps, bool extra) {
    auto model = tiny_model(cfg, 21);
    auto in = tiny_inputs(cfg, 1);
    in.forecast_steps = steps;
    in.extra_plan_step = extra;
    torch::NoGradGuard ng;
    auto o = model->forward_head(feats, in);
    std::vector<torch::Tensor> parts;
    for (auto& t : o.layer_logits) parts.push_back(t.flatten());
    for (auto& t : o.layer_points) parts.push_back(t.flatten());
    for (auto& f : o.forecasts) {
      parts.push_back(f.logits.flatten());
      parts.push_back(f.points.flatten());
    }
    parts.push_back(o.traj.flatten());
    if (o.traj_extra.defined()) parts.push_back(o.traj_extra.flatten());
    return torch::cat(parts);
  };
  const auto base = signature(base_cfg, 2, false);
  const std::vector<std::pair<std::string, std::function<void(ModelConfig&)>>> switches = {
      {"adaptive_scaling", [](ModelConfig& c) { c.adaptive_scaling = false; }},
      {"temporal_mask", [](ModelConfig& c) { c.temporal_mask = false; }},
      {"pe_4d", [](ModelConfig& c) { c.pe_4d = false; }},
      {"state_condition", [](ModelConfig& c) { c.state_condition = false; }},
      {"spatial_cross_attn", [](ModelConfig& c) { c.spatial_cross_attn = false; }},
      {"ego_state_input", [](ModelConfig& c) { c.ego_state_input = EgoStateInput::kZeroed; }},
      {"level_weight_pairing", [](ModelConfig& c) { c.level_weight_pairing = LevelWeightPairing::kPaper; }},
      {"distance_bias", [](ModelConfig& c) { c.distance_bias = DistanceBias::kSquared; }},
      {"tau_constraint", [](ModelConfig& c) { c.tau_constraint = TauConstraint::kSoftplus; }},
      {"scaling_origin", [](ModelConfig& c) { c.scaling_origin = ScalingOrigin::kEgo; }},
      {"ego_cross_bias", [](ModelConfig& c) { c.ego_cross_bias = EgoCrossBias::kPaper; }},
      {"ego_query_recurrence", [](ModelConfig& c) { c.ego_query_recurrence = true; }},
      {"scf_time", [](ModelConfig& c) { c.scf_time = ScfTime::kFrameTime; }},
      {"velocity_term", [](ModelConfig& c) { c.velocity_term = false; }},
  };
  for (const auto& [name, mutate] : switches) {
    auto cfg = base_cfg;
    mutate(cfg);
    auto sig = signature(cfg, 2, false);
    ASSERT_EQ(sig.sizes(), base.sizes()) << name;
    EXPECT_FALSE(torch::allclose(sig, base, 1e-6, 1e-7)) << name << " does not change the output";
  }
  // extra_plan_step only acts when K < F
  auto cfg = base_cfg;
  cfg.extra_plan_step = false;
  EXPECT_NE(signature(base_cfg, 1, true).numel(), signature(cfg, 1, true).numel());
}

}  // namespace
