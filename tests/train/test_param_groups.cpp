// Parameter groups (train.lr_mult / train.decay_mult): parsing, longest-match rule, the AdamW step each group
// takes against single-group optimisers, config errors, and a training run with a frozen backbone.
#include "train/param_groups.h"

#include <torch/torch.h>

#include "config/config.h"
#include "models/sparse_world.h"
#include "synth_fixture.h"
#include "test_util.h"
#include "train/checkpoint.h"
#include "train/trainer.h"
#include "train_fixtures.h"

namespace sw {
namespace {

std::string config_error_of(const std::vector<std::string>& entries) {
  try {
    parse_mult_rules(entries, "train.lr_mult");
  } catch (const ConfigError& e) {
    return e.what();
  }
  return "";
}

TEST(ParamGroups, ParsesRulesAndRejectsBadEntries) {
  const auto r = parse_mult_rules({"img_backbone=0.1", "cls_branch=3", "a=b=2"}, "train.lr_mult");
  ASSERT_EQ(r.size(), 3u);
  EXPECT_EQ(r[0].key, "img_backbone");
  EXPECT_DOUBLE_EQ(r[0].factor, 0.1);
  EXPECT_EQ(r[2].key, "a=b");  // the last '=' separates the factor
  EXPECT_DOUBLE_EQ(r[2].factor, 2.0);
  for (const std::vector<std::string>& bad :
       {std::vector<std::string>{"img_backbone"}, {"=0.5"}, {"^=1"}, {"x=-1"}, {"x=fast"}, {"x=nan"}, {"x=1", "x=2"}}) {
    const std::string msg = config_error_of(bad);
    EXPECT_NE(msg.find("train.lr_mult"), std::string::npos) << bad.back() << ": " << msg;
    EXPECT_NE(msg.find(bad.back()), std::string::npos) << msg;
  }
}

TEST(ParamGroups, LongestContainedKeyWins) {
  const auto r = parse_mult_rules({"cls_branch=2", "decoder_layers.0.cls_branch=0.5", "layers=7"}, "k");
  EXPECT_DOUBLE_EQ(mult_for("decoder_layers.0.cls_branch.2.weight", r), 0.5);
  EXPECT_DOUBLE_EQ(mult_for("decoder_layers.1.cls_branch.2.weight", r), 2.0);  // "cls_branch" (10) > "layers" (6)
  EXPECT_DOUBLE_EQ(mult_for("decoder_layers.1.ffn.0.weight", r), 7.0);
  EXPECT_DOUBLE_EQ(mult_for("img_neck.fpn_convs.0.conv.weight", r), 1.0);
  EXPECT_EQ(mult_rule_index("img_neck.fpn_convs.0.conv.weight", r), -1);
  // '^' anchors at the start: the forecasting head, not the decoder layers' classifiers
  const auto a = parse_mult_rules({"^cls_branch=5"}, "k");
  EXPECT_DOUBLE_EQ(mult_for("cls_branch.2.bias", a), 5.0);
  EXPECT_DOUBLE_EQ(mult_for("decoder_layers.1.cls_branch.2.bias", a), 1.0);
  EXPECT_DOUBLE_EQ(mult_for("cls_branc", a), 1.0);  // shorter than the prefix
  EXPECT_NE(config_error_of({"^=2"}).find("empty"), std::string::npos);
}

struct TwoLinear : torch::nn::Module {
  TwoLinear() {
    a = register_module("a", torch::nn::Linear(3, 4));
    b = register_module("b", torch::nn::Linear(4, 2));
  }
  torch::Tensor forward(const torch::Tensor& x) { return b(torch::tanh(a(x))); }
  torch::nn::Linear a{nullptr}, b{nullptr};
};

/// One AdamW step of `m` on a fixed loss.
void one_step(TwoLinear& m, torch::optim::Optimizer& opt) {
  torch::manual_seed(3);
  const torch::Tensor x = torch::randn({5, 3});
  opt.zero_grad();
  m.forward(x).pow(2).sum().backward();
  opt.step();
}

std::vector<torch::Tensor> snapshot(TwoLinear& m) {
  std::vector<torch::Tensor> v;
  for (auto& p : m.parameters()) v.push_back(p.detach().clone());
  return v;
}

TEST(ParamGroups, EachGroupStepsLikeASingleGroupAdamWWithItsFactors) {
  torch::manual_seed(0);
  TwoLinear m;
  TwoLinear ref_a, ref_b;  // single-group optimisers with the factors applied by hand
  for (TwoLinear* r : {&ref_a, &ref_b}) {
    torch::NoGradGuard ng;
    auto src = m.parameters(), dst = r->parameters();
    for (size_t i = 0; i < src.size(); ++i) dst[i].copy_(src[i]);
  }
  const double lr = 0.05, wd = 0.3;
  const ParamGroups g = make_param_groups(m, parse_mult_rules({"a.=0.25", "b.bias=4"}, "train.lr_mult"),
                                          parse_mult_rules({"b.=0"}, "train.decay_mult"), lr, wd);
  // groups in order of first appearance: a.* (0.25, 1), b.weight (1, 0), b.bias (4, 0)
  ASSERT_EQ(g.groups.size(), 3u);
  EXPECT_EQ(g.lr_mult, (std::vector<double>{0.25, 1.0, 4.0}));
  EXPECT_EQ(g.decay_mult, (std::vector<double>{1.0, 0.0, 0.0}));
  EXPECT_EQ(g.num_tensors, (std::vector<int64_t>{2, 1, 1}));
  EXPECT_EQ(g.num_elements, (std::vector<int64_t>{16, 8, 2}));
  torch::optim::AdamW opt(g.groups, torch::optim::AdamWOptions(lr).weight_decay(wd));
  set_group_lrs(opt, g, lr);  // what the trainer does every iteration
  EXPECT_DOUBLE_EQ(static_cast<torch::optim::AdamWOptions&>(opt.param_groups()[2].options()).lr(), 4 * lr);
  EXPECT_DOUBLE_EQ(static_cast<torch::optim::AdamWOptions&>(opt.param_groups()[1].options()).weight_decay(), 0.0);
  const auto before = snapshot(m);
  one_step(m, opt);
  // reference: the a-module with lr/4 and the full decay; the b-module without decay (weight at lr, bias at 4 lr)
  torch::optim::AdamW opt_a(ref_a.a->parameters(), torch::optim::AdamWOptions(0.25 * lr).weight_decay(wd));
  torch::optim::AdamW opt_bw(std::vector<torch::Tensor>{ref_b.b->weight}, torch::optim::AdamWOptions(lr).weight_decay(0));
  torch::optim::AdamW opt_bb(std::vector<torch::Tensor>{ref_b.b->bias}, torch::optim::AdamWOptions(4 * lr).weight_decay(0));
  {
    torch::manual_seed(3);
    const torch::Tensor x = torch::randn({5, 3});
    ref_a.forward(x).pow(2).sum().backward();
    opt_a.step();
    ref_b.forward(x).pow(2).sum().backward();
    opt_bw.step();
    opt_bb.step();
  }
  EXPECT_TRUE(torch::equal(m.a->weight, ref_a.a->weight));
  EXPECT_TRUE(torch::equal(m.a->bias, ref_a.a->bias));
  EXPECT_TRUE(torch::equal(m.b->weight, ref_b.b->weight));
  EXPECT_TRUE(torch::equal(m.b->bias, ref_b.b->bias));
  // and the step really depends on the factors: every tensor moved, by different amounts
  const auto after = snapshot(m);
  for (size_t i = 0; i < after.size(); ++i) EXPECT_FALSE(torch::equal(after[i], before[i])) << i;
}

TEST(ParamGroups, ARuleMatchingNoParameterIsAConfigError) {
  TwoLinear m;
  try {
    make_param_groups(m, parse_mult_rules({"cls_brnach=2"}, "train.lr_mult"), {}, 1e-3, 0.0);
    FAIL() << "expected a ConfigError";
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("train.lr_mult"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("cls_brnach"), std::string::npos) << e.what();
  }
  // a frozen parameter does not count as a match
  for (auto& p : m.b->parameters()) p.set_requires_grad(false);
  EXPECT_THROW(make_param_groups(m, parse_mult_rules({"b.=2"}, "train.lr_mult"), {}, 1e-3, 0.0), ConfigError);
}

TEST(ParamGroups, ConfigLoadRejectsAMalformedEntryNamingTheKey) {
  try {
    load_config({std::string(SW_SOURCE_DIR) + "/configs/tiny.yaml"}, {"train.lr_mult=[img_backbone]"});
    FAIL() << "expected a ConfigError";
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("train.lr_mult"), std::string::npos) << e.what();
  }
  const Config c = load_config({std::string(SW_SOURCE_DIR) + "/configs/tiny.yaml"},
                               {"train.lr_mult=[img_backbone=0, cls_branch=3]"});
  EXPECT_EQ(c.train.lr_mult, (std::vector<std::string>{"img_backbone=0", "cls_branch=3"}));
}

// lr_mult 0 on the image backbone: training moves every other tensor and leaves the backbone bit-identical.
TEST(ParamGroups, TrainingWithAZeroBackboneFactorLeavesTheBackboneUntouched) {
  test::TempDir dir;
  const std::string root = test::synth_dataset(2, 14, 1, 5);
  std::vector<std::string> sets{"work_dir=" + dir / "run", "data.dataroot=" + root, "data.train_split=all",
                                "data.val_split=all"};
  for (const auto& m : test::micro_model_overrides()) sets.push_back(m);
  for (const char* t : {"train.epochs=2", "train.finetune_epoch=1", "train.warmup_iters=2", "train.weight_decay=0.01",
                        "train.lr_mult=[img_backbone=0]"})
    sets.push_back(t);
  const Config c = load_config({std::string(SW_SOURCE_DIR) + "/configs/tiny.yaml"}, sets);
  torch::manual_seed(static_cast<uint64_t>(c.seed));
  SparseWorld init(c.model, c.data.input_size[0], c.data.input_size[1]);  // the trainer's initialisation
  TrainOptions o;
  o.progress = false;
  o.device = "cpu";
  const auto r = train(c, o);
  SparseWorld trained(c.model, c.data.input_size[0], c.data.input_size[1]);
  CheckpointReader(r.last_checkpoint).load_module("model/", *trained);
  const auto p0 = init->named_parameters(true), p1 = trained->named_parameters(true);
  int64_t backbone = 0, moved = 0;
  for (const auto& kv : p0) {
    if (!kv.value().requires_grad()) continue;
    const bool same = torch::equal(kv.value(), p1[kv.key()]);
    if (kv.key().rfind("img_backbone.", 0) == 0) {
      ++backbone;
      // lr 0 for the group: also no decoupled weight decay (AdamW decays by lr * wd)
      EXPECT_TRUE(same) << kv.key() << " changed with lr_mult 0";
    } else if (!same) {
      ++moved;
    }
  }
  EXPECT_GT(backbone, 10);
  EXPECT_GT(moved, 20);
}

}  // namespace
}  // namespace sw
