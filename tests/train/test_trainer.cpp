// End-to-end training on a tiny synthetic dataset: exact resume, learning signal, evaluation outputs.
#include "train/trainer.h"

#include <cmath>

#include <torch/torch.h>

#include "core/config.h"
#include "synth_fixture.h"
#include "train_fixtures.h"
#include "test_util.h"
#include "train/checkpoint.h"
#include "train/evaluator.h"

namespace sw {
namespace {

/// One tiny dataset for the whole binary (2 scenes x 14 key frames = 2 training samples per scene).
const std::string& tiny_dataset() { return test::synth_dataset(2, 14, 1, 5); }

Config tiny_config(const std::string& work_dir, const std::string& overlay = "") {
  const std::string root = tiny_dataset();
  std::vector<std::string> files{std::string(SW_SOURCE_DIR) + "/configs/tiny.yaml"};
  if (!overlay.empty()) files.push_back(overlay);
  std::vector<std::string> o{"work_dir=" + work_dir, "data.dataroot=" + root, "data.train_split=all",
                             "data.val_split=all"};
  for (const auto& m : test::micro_model_overrides()) o.push_back(m);
  for (const char* t : {"train.epochs=3", "train.finetune_epoch=1", "train.warmup_iters=2", "train.log_interval=1"})
    o.push_back(t);
  return load_config(files, o);
}

std::map<std::string, torch::Tensor> final_params(const std::string& ckpt, const Config& cfg) {
  SparseWorld m(cfg.model, cfg.data.input_size[0], cfg.data.input_size[1]);
  CheckpointReader r(ckpt);
  r.load_module("model/", *m);
  std::map<std::string, torch::Tensor> out;
  for (auto& p : m->named_parameters()) out[p.key()] = p.value().clone();
  out["num_stamps_all"] = m->num_stamps_all.clone();
  return out;
}

TEST(Trainer, ResumeIsBitExact) {
  test::TempDir a, b;
  TrainOptions o;
  o.progress = false;
  // bit-exact on the CPU; CUDA's atomic scatter-adds (focal-loss and sampling backward) are not associative, so a
  // resumed CUDA run matches only to float tolerance
  o.device = "cpu";
  // run A: the whole schedule (3 epochs x 4 samples = 12 steps, pretrain + finetune) in one go
  Config ca = tiny_config(a / "run");
  auto ra = train(ca, o);
  ASSERT_EQ(ra.global_step, 12);
  // run B: stop after 5 steps (mid-epoch), then resume to the end
  Config cb = tiny_config(b / "run");
  o.max_steps = 5;
  auto rb1 = train(cb, o);
  ASSERT_EQ(rb1.global_step, 5);
  o.max_steps = 0;
  o.resume = "auto";
  auto rb2 = train(cb, o);
  ASSERT_EQ(rb2.global_step, 12);
  auto pa = final_params(ra.last_checkpoint, ca), pb = final_params(rb2.last_checkpoint, cb);
  ASSERT_EQ(pa.size(), pb.size());
  for (auto& [k, v] : pa) EXPECT_TRUE(torch::equal(v, pb.at(k))) << k << " differs after resume";
}

TEST(Trainer, RefusesChangedConfigOnResume) {
  test::TempDir a;
  TrainOptions o;
  o.progress = false;
  o.max_steps = 1;
  Config c = tiny_config(a / "run");
  train(c, o);
  Config changed = c;
  changed.train.lr = 0.5;
  o.resume = "auto";
  try {
    train(changed, o);
    FAIL() << "expected a ConfigError";
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("train.lr"), std::string::npos) << e.what();
  }
  o.allow_config_change = true;
  EXPECT_NO_THROW(train(changed, o));
}

TEST(Trainer, WritesLogsAndEvaluates) {
  test::TempDir a;
  TrainOptions o;
  o.progress = false;
  Config c = tiny_config(a / "run");
  c.train.epochs = 2;
  auto r = train(c, o);
  EXPECT_TRUE(test::fs::exists(a / "run/config.yaml"));
  EXPECT_TRUE(test::fs::exists(a / "run/log.txt"));
  EXPECT_TRUE(test::fs::exists(a / "run/metrics.jsonl"));
  EXPECT_NE(test::read_file(a / "run/metrics.jsonl").find("train/loss/init.loss_pts"), std::string::npos);
  SparseWorld m(c.model, c.data.input_size[0], c.data.input_size[1]);
  CheckpointReader(r.last_checkpoint).load_module("model/", *m);
  EvalRunOptions eo;
  eo.out_dir = a / "eval";
  eo.progress = false;
  auto s = evaluate_model(m, c, eo);
  EXPECT_EQ(s.num_samples, 4);
  EXPECT_TRUE(test::fs::exists(a / "eval/metrics.json"));
  EXPECT_TRUE(test::fs::exists(a / "eval/forecast_table.md"));
  EXPECT_GE(s.scalars.at("iou/0s"), 0.0);
  EXPECT_LE(s.scalars.at("iou/0s"), 1.0);
  EXPECT_EQ(s.scalars.at("baseline_all_free/iou/0s"), 0.0);
  // the "most frequent class everywhere" IoU is the occupied fraction of the grid: both count the same GT voxels
  const double grid = 200.0 * 200.0 * 16.0;
  EXPECT_NEAR(s.scalars.at("occupied_voxels/gt/0s"), s.scalars.at("baseline_most_frequent/iou/0s") * grid, 1e-6 * grid);
  EXPECT_GT(s.scalars.at("occupied_voxels/gt/0s"), 0.0);
  EXPECT_GE(s.scalars.at("occupied_voxels/pred/1s"), 0.0);
  EXPECT_LE(s.scalars.at("occupied_voxels/pred/1s"), grid);
}

// A randomly initialised tiny model (seed 3) evaluated on the first `samples` samples of the test dataset.
struct RandomTinyEval {
  test::TempDir dir;
  Config cfg;
  SparseWorld model{nullptr};
  EvalRunOptions opts;
  explicit RandomTinyEval(int64_t samples) : cfg(tiny_config(dir / "run")) {
    torch::manual_seed(3);
    model = SparseWorld(cfg.model, cfg.data.input_size[0], cfg.data.input_size[1]);
    opts.progress = false;
    opts.max_samples = samples;
  }
  EvalSummary run() { return evaluate_model(model, cfg, opts); }
};

// The blank-camera diagnostic of `eval`: a model whose features depend on its images moves when the cameras go
// blank; one whose image features are constant (FPN weights all zero) gives exactly 0 for both figures.
TEST(Trainer, EvalBlankCameraDiagnosticSeesWhetherImagesMatter) {
  RandomTinyEval e(1);
  auto& m = e.model;
  auto live = e.run();
  EXPECT_GT(live.scalars.at("diagnostics/blank_cameras/score_change"), 1e-6);
  {
    torch::NoGradGuard ng;
    for (auto& p : m->img_neck->parameters()) p.zero_();
  }
  auto dead = e.run();
  EXPECT_EQ(dead.scalars.at("diagnostics/blank_cameras/score_change"), 0.0);
  EXPECT_EQ(dead.scalars.at("diagnostics/blank_cameras/voxel_change"), 0.0);
  EXPECT_GE(live.scalars.at("diagnostics/blank_cameras/voxel_change"), 0.0);
  EXPECT_LE(live.scalars.at("diagnostics/blank_cameras/voxel_change"), 1.0);
}

// The threshold-free class diagnostic of `eval`: with the last decoder layer's class logits made constant (weights 0,
// bias favouring one class), every point predicts that class, so the accuracy is that class's share of the nearest-GT
// targets and the mean recall is exactly 1 / (classes present).
TEST(Trainer, EvalPointClassDiagnosticOfAConstantClassifier) {
  RandomTinyEval e(2);
  auto& m = e.model;
  auto live = e.run();
  const double present = live.scalars.at("diagnostics/point_class/classes_present");
  EXPECT_GE(present, 2.0);
  for (const char* k : {"accuracy", "majority_share", "balanced_accuracy"}) {
    EXPECT_GE(live.scalars.at(std::string("diagnostics/point_class/") + k), 0.0) << k;
    EXPECT_LE(live.scalars.at(std::string("diagnostics/point_class/") + k), 1.0) << k;
  }
  {
    torch::NoGradGuard ng;
    auto& head = m->decoder_layers[m->decoder_layers->size() - 1]->as<DecoderLayer>()->cls_branch;
    auto* last = (*head)[6]->as<torch::nn::Linear>();
    last->weight.zero_();
    last->bias.fill_(-5.0);
    const int64_t r = last->bias.size(0) / 17;
    for (int64_t j = 0; j < r; ++j) last->bias[j * 17 + 14] = 5.0;  // terrain for every point
  }
  auto flat = e.run();
  const double k = flat.scalars.at("diagnostics/point_class/classes_present");
  ASSERT_GT(flat.scalars.at("diagnostics/point_class/accuracy"), 0.0) << "terrain is not among the targets";
  EXPECT_NEAR(flat.scalars.at("diagnostics/point_class/balanced_accuracy"), 1.0 / k, 1e-12)
      << "one class recalled fully, the others not at all";
  EXPECT_LE(flat.scalars.at("diagnostics/point_class/accuracy"), flat.scalars.at("diagnostics/point_class/majority_share"));
}

// Every ablation overlay of configs/ablations/ trains through both phases, and the scheduling ones evaluate (what
// scripts/ablate.sh runs); an overlay that cannot apply to this small model is refused by the config.
TEST(Trainer, EveryAblationOverlayTrainsAndEvaluates) {
  int ran = 0, evaluated = 0;
  for (const auto& e : test::fs::directory_iterator(std::string(SW_SOURCE_DIR) + "/configs/ablations")) {
    const std::string name = e.path().stem().string();
    test::TempDir a;
    Config c;
    try {
      c = tiny_config(a / "run", e.path().string());
    } catch (const ConfigError& err) {
      EXPECT_EQ(name, "refine_72pts") << err.what();
      continue;
    }
    c.train.epochs = 2;  // 2 pretraining + 2 finetuning iterations (forecast and trajectory losses on)
    c.train.max_iters_per_epoch = 2;
    TrainOptions o;
    o.progress = false;
    o.device = "cpu";
    auto r = train(c, o);
    EXPECT_EQ(r.global_step, 4) << name;  // max_iters_per_epoch counts optimizer steps (grad_accum included)
    ++ran;
    // training ran every overlay's forward, forecast and losses; evaluation differs by overlay only through the
    // stamps it assigns (train.scheduling), so the scheduling overlays are also evaluated
    if (c.train.scheduling == "tass") continue;
    SparseWorld m(c.model, c.data.input_size[0], c.data.input_size[1]);
    CheckpointReader(r.last_checkpoint).load_module("model/", *m);
    EvalRunOptions eo;
    eo.out_dir = a / "eval";
    eo.progress = false;
    eo.max_samples = 1;
    auto s = evaluate_model(m, c, eo);
    EXPECT_EQ(s.num_samples, 1) << name;
    EXPECT_TRUE(std::isfinite(s.scalars.at("plan/l2_stp3/3s"))) << name;
    ++evaluated;
  }
  EXPECT_GE(ran, 8);
  EXPECT_EQ(evaluated, 2);  // sched_manual, sched_none
}

}  // namespace
}  // namespace sw
