// End-to-end training on a tiny synthetic dataset: exact resume, learning signal, evaluation outputs.
#include "train/trainer.h"

#include <algorithm>
#include <cmath>
#include <numeric>
#include <sstream>

#include <spdlog/sinks/sink.h>
#include <spdlog/spdlog.h>
#include <torch/torch.h>

#include "config/config.h"
#include "core/strings.h"
#include "io/json.h"
#include "synth_fixture.h"
#include "train_fixtures.h"
#include "test_util.h"
#include "train/checkpoint.h"
#include "train/evaluator.h"
#include "train/plot.h"
#include "train/train_hooks.h"
#include "train/train_session.h"

namespace sw {
namespace {

/// One tiny dataset for the whole binary (2 scenes x 14 key frames = 2 training samples per scene).
const std::string& tiny_dataset() { return test::synth_dataset(2, 14, 1, 5); }

/// The --set overrides of tiny_config on top of configs/tiny.yaml, then `extra`.
std::vector<std::string> tiny_overrides(const std::string& work_dir, const std::vector<std::string>& extra = {}) {
  std::vector<std::string> o{"work_dir=" + work_dir, "data.dataroot=" + tiny_dataset(), "data.train_split=all",
                             "data.val_split=all"};
  for (const auto& m : test::micro_model_overrides()) o.push_back(m);
  for (const char* t : {"train.epochs=3", "train.finetune_epoch=1", "train.warmup_iters=2", "train.log_interval=1"})
    o.push_back(t);
  o.insert(o.end(), extra.begin(), extra.end());
  return o;
}

Config tiny_config(const std::string& work_dir, const std::string& overlay = "", const std::vector<std::string>& extra = {}) {
  std::vector<std::string> files{std::string(SW_SOURCE_DIR) + "/configs/tiny.yaml"};
  if (!overlay.empty()) files.push_back(overlay);
  return load_config(files, tiny_overrides(work_dir, extra));
}

/// `sparseworld train` on the config of tiny_config(work_dir, "", extra), then `args`.
test::RunResult train_cli(const std::string& work_dir, const std::vector<std::string>& extra, const std::string& args) {
  std::string cmd = test::sw_bin() + " train --config " + std::string(SW_SOURCE_DIR) + "/configs/tiny.yaml";
  for (const auto& o : tiny_overrides(work_dir, extra)) cmd += " --set '" + o + "'";
  return test::run(cmd + " --device cpu --no-progress " + args);
}

/// Every file under `dir` (relative path -> bytes): what a command must leave unchanged.
std::map<std::string, std::string> folder_snapshot(const std::string& dir) {
  std::map<std::string, std::string> out;
  for (const auto& e : test::fs::recursive_directory_iterator(dir))
    if (e.is_regular_file()) out[test::fs::relative(e.path(), dir).string()] = test::read_file(e.path().string());
  return out;
}

/// The program's info lines reach the run's log.txt (the tests log warnings only) but not the console.
struct InfoLinesToLogFile {
  spdlog::level::level_enum logger_level, console_level;
  InfoLinesToLogFile()
      : logger_level(spdlog::default_logger()->level()),
        console_level(spdlog::default_logger()->sinks().front()->level()) {
    spdlog::default_logger()->sinks().front()->set_level(std::max(logger_level, spdlog::level::warn));
    spdlog::default_logger()->set_level(spdlog::level::info);
  }
  ~InfoLinesToLogFile() {
    spdlog::default_logger()->set_level(logger_level);
    spdlog::default_logger()->sinks().front()->set_level(console_level);
  }
};

std::vector<std::string> lines_of(const std::string& text) {
  std::vector<std::string> out;
  std::istringstream in(text);
  for (std::string l; std::getline(in, l);) out.push_back(l);
  return out;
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

/// Records every call of the loop's hook points (train/train_hooks.h) with what the loop state says there.
class RecordingHook : public TrainHook {
 public:
  std::vector<std::string> events;
  std::vector<int64_t> steps;  // global_step after every step
  bool stamps_set = true, checkpoint_before_user_hook = true;
  void before_epoch(TrainSession&, LoopState& st) override {
    events.push_back("epoch " + std::to_string(st.epoch) + (st.phase.pretrain ? " pretrain" : " finetune") + " x" +
                     std::to_string(st.iters));
  }
  void before_step(TrainSession&, LoopState& st) override {
    stamps_set = stamps_set && !st.stamps.empty();
    events.push_back("step " + std::to_string(st.epoch) + "." + std::to_string(st.iter));
  }
  void after_step(TrainSession&, LoopState& st, const std::map<std::string, double>& terms) override {
    steps.push_back(st.global_step);
    if (!terms.count("total") || !std::isfinite(terms.at("total"))) events.push_back("no total");
  }
  void after_epoch(TrainSession& s, LoopState& st) override {
    // the built-in checkpoint hook runs first: the epoch's file is there
    checkpoint_before_user_hook = checkpoint_before_user_hook && test::fs::exists(s.ckpts.epoch_path(st.epoch + 1));
    events.push_back("end " + std::to_string(st.epoch));
  }
  void on_stop(TrainSession&, LoopState& st) override {
    events.push_back("stop " + std::to_string(st.epoch) + "." + std::to_string(st.iter) + " " +
                     test::fs::path(st.result.last_checkpoint).filename().string());
  }
};

TEST(Trainer, HooksSeeEveryPointOfTheLoopInOrder) {
  test::TempDir d;
  TrainOptions o;
  o.progress = false;
  o.device = "cpu";
  auto rec = std::make_shared<RecordingHook>();
  o.hooks.push_back(rec);
  const TrainResult r = train(tiny_config(d / "run"), o);
  ASSERT_EQ(r.global_step, 12);
  std::vector<std::string> want;
  for (int e = 0; e < 3; ++e) {
    want.push_back("epoch " + std::to_string(e) + (e == 0 ? " pretrain" : " finetune") + " x4");
    for (int i = 0; i < 4; ++i) want.push_back("step " + std::to_string(e) + "." + std::to_string(i));
    want.push_back("end " + std::to_string(e));
  }
  EXPECT_EQ(rec->events, want);
  std::vector<int64_t> want_steps(12);
  std::iota(want_steps.begin(), want_steps.end(), 1);
  EXPECT_EQ(rec->steps, want_steps);
  EXPECT_TRUE(rec->stamps_set) << "the TASS hook assigns the stamps before the caller's before_step";
  EXPECT_TRUE(rec->checkpoint_before_user_hook);

  // stopped after 5 steps (epoch 1, iteration 0): on_stop after the checkpoint hook wrote the mid-epoch file;
  // the resumed call starts with that epoch at iteration 1
  test::TempDir d2;
  auto rec2 = std::make_shared<RecordingHook>();
  o.hooks = {rec2};
  o.max_steps = 5;
  train(tiny_config(d2 / "run"), o);
  ASSERT_FALSE(rec2->events.empty());
  EXPECT_EQ(rec2->events.back(), "stop 1.0 epoch_2.pt");
  auto rec3 = std::make_shared<RecordingHook>();
  o.hooks = {rec3};
  o.max_steps = 0;
  o.resume = "auto";
  train(tiny_config(d2 / "run"), o);
  ASSERT_GE(rec3->events.size(), 2u);
  EXPECT_EQ(rec3->events[0], "epoch 1 finetune x4");
  EXPECT_EQ(rec3->events[1], "step 1.1");
  EXPECT_EQ(rec3->steps.front(), 6);
  EXPECT_EQ(rec3->steps.back(), 12);
}

/// After each step: the logged gradient norm and the L2 norm of the gradients the optimiser used (after clipping).
class GradNormHook : public TrainHook {
 public:
  std::vector<double> logged, applied;
  bool missing = false;
  void after_step(TrainSession& s, LoopState&, const std::map<std::string, double>& terms) override {
    double sq = 0;
    for (const auto& p : s.params)
      if (p.grad().defined()) sq += p.grad().to(torch::kDouble).pow(2).sum().item<double>();
    applied.push_back(std::sqrt(sq));
    const auto it = terms.find(kGradNormTerm);
    if (it == terms.end()) missing = true;
    else logged.push_back(it->second);
  }
};

// The global gradient norm before clipping is in every step's terms and in metrics.jsonl (train/grad_norm): with a
// limit no step reaches it equals the norm of the gradients the update used; with a limit every step exceeds, those
// gradients are scaled to the limit and the logged norm is larger; without clipping there is no such value.
TEST(Trainer, LogsTheGradientNormBeforeClipping) {
  for (double clip : {1e9, 1e-4, 0.0}) {
    SCOPED_TRACE("train.grad_clip " + std::to_string(clip));
    test::TempDir d;
    TrainOptions o;
    o.progress = false;
    o.device = "cpu";
    o.max_steps = 3;
    auto rec = std::make_shared<GradNormHook>();
    o.hooks.push_back(rec);
    train(tiny_config(d / "run", "", {"train.grad_clip=" + std::to_string(clip)}), o);
    ASSERT_EQ(rec->applied.size(), 3u);
    const std::string jsonl = test::read_file(d / "run/metrics.jsonl");
    if (clip == 0.0) {
      EXPECT_TRUE(rec->missing);
      EXPECT_EQ(jsonl.find("train/grad_norm"), std::string::npos);
      continue;
    }
    ASSERT_FALSE(rec->missing);
    ASSERT_EQ(rec->logged.size(), 3u);
    EXPECT_NE(jsonl.find("\"train/grad_norm\":"), std::string::npos);
    EXPECT_EQ(jsonl.find("train/loss/grad_norm"), std::string::npos) << "the norm is not a loss term";
    for (size_t i = 0; i < 3; ++i) {
      ASSERT_TRUE(std::isfinite(rec->logged[i]));
      if (clip > 1.0) {
        EXPECT_NEAR(rec->logged[i], rec->applied[i], 1e-5 * rec->applied[i]) << "step " << i;
      } else {
        EXPECT_GT(rec->logged[i], 100 * clip) << "step " << i;
        EXPECT_NEAR(rec->applied[i], clip, 1e-3 * clip) << "step " << i;
      }
    }
  }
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

// A resume refused for a changed config (here of a finished run, as `train --set train.lr=5e-4 --resume auto`)
// leaves every file of the run folder as it was: config.yaml still describes the checkpoints.
TEST(Trainer, RefusedResumeLeavesTheRunFolderUnchanged) {
  test::TempDir a;
  const std::string run = a / "run";
  const std::vector<std::string> two_steps{"train.epochs=2", "train.max_iters_per_epoch=1"};
  TrainOptions o;
  o.progress = false;
  o.device = "cpu";
  ASSERT_EQ(train(tiny_config(run, "", two_steps), o).global_step, 2);
  const std::string config_yaml = test::read_file(run + "/config.yaml");
  const auto before = folder_snapshot(run);
  std::vector<std::string> changed = two_steps;
  changed.push_back("train.lr=5e-4");
  o.resume = "auto";
  const std::string err = test::error_of<ConfigError>([&] { train(tiny_config(run, "", changed), o); }, "no error");
  EXPECT_NE(err.find("train.lr"), std::string::npos) << err;
  EXPECT_EQ(test::read_file(run + "/config.yaml"), config_yaml);
  EXPECT_EQ(folder_snapshot(run), before);
  SW_REQUIRE_CLI();
  auto r = train_cli(run, changed, "--resume auto");
  EXPECT_EQ(r.code, 2) << r.output;
  EXPECT_NE(r.output.find("train.lr"), std::string::npos) << r.output;
  EXPECT_EQ(test::read_file(run + "/config.yaml"), config_yaml);
  EXPECT_EQ(folder_snapshot(run), before);
}

// The checks that need no training come before the work dir is created.
TEST(Trainer, FailedUpFrontChecksCreateNoWorkDir) {
  test::TempDir a;
  TrainOptions o;
  o.progress = false;
  o.device = "cpu";
  const std::string run = a / "run";
  std::string err = test::error_of<DataError>(
      [&] { train(tiny_config(run, "", {"data.dataroot=" + (a / "no_such_root")}), o); }, "no error");
  EXPECT_NE(err.find("no_such_root"), std::string::npos) << err;
  EXPECT_FALSE(test::fs::exists(run));
  err = test::error_of<DataError>([&] { train(tiny_config(run, "", {"data.version=v1.0-nope"}), o); }, "no error");
  EXPECT_NE(err.find("v1.0-nope"), std::string::npos) << err;
  EXPECT_FALSE(test::fs::exists(run));
  err = test::error_of<DataError>(
      [&] { train(tiny_config(run, "", {"model.backbone.pretrained=" + (a / "r18.pt")}), o); }, "no error");
  EXPECT_NE(err.find("r18.pt"), std::string::npos) << err;
  EXPECT_FALSE(test::fs::exists(run));
  err = test::error_of<ConfigError>(
      [&] { train(tiny_config(run, "", {"train.eval_interval=1", "train.best_metric=miou/1sec"}), o); }, "no error");
  EXPECT_NE(err.find("train.best_metric"), std::string::npos) << err;
  EXPECT_NE(err.find("did you mean 'miou/1s'"), std::string::npos) << err;
  EXPECT_FALSE(test::fs::exists(run));
  // a resume of a folder whose data root has gone changes nothing there either
  ASSERT_EQ(train(tiny_config(run, "", {"train.epochs=2", "train.max_iters_per_epoch=1"}), o).global_step, 2);
  const auto before = folder_snapshot(run);
  o.resume = "auto";
  o.allow_config_change = true;  // a longer schedule
  EXPECT_THROW(train(tiny_config(run, "", {"train.epochs=3", "train.max_iters_per_epoch=1",
                                           "data.dataroot=" + (a / "no_such_root")}),
                     o),
               DataError);
  EXPECT_EQ(folder_snapshot(run), before);
}

// One epoch numbering: "epoch N/E" in the log, epoch_<N>.pt, "epoch": N in metrics.jsonl; latest.pt names the newest
// checkpoint; resuming the finished run trains nothing, writes nothing and names its last checkpoint.
TEST(Trainer, OneEpochNumberingLatestPtAndAFinishedRun) {
  test::TempDir a;
  const std::string run = a / "run";
  const std::vector<std::string> extra{"train.epochs=2", "train.max_iters_per_epoch=2"};
  const Config c = tiny_config(run, "", extra);
  TrainOptions o;
  o.progress = false;
  o.device = "cpu";
  TrainResult r;
  {
    InfoLinesToLogFile info;
    r = train(c, o);
  }
  ASSERT_EQ(r.global_step, 4);
  EXPECT_FALSE(r.already_complete);
  EXPECT_EQ(r.epochs_completed, 2);
  const std::string ck = run + "/checkpoints/";
  EXPECT_EQ(r.last_checkpoint, ck + "epoch_2.pt");
  EXPECT_TRUE(test::fs::exists(ck + "epoch_1.pt"));
  EXPECT_FALSE(test::fs::exists(ck + "epoch_0.pt"));
  EXPECT_FALSE(test::fs::exists(ck + "epoch_3.pt"));
  // latest.pt is the newest checkpoint and loads as one
  ASSERT_TRUE(test::fs::exists(ck + "latest.pt"));
  EXPECT_TRUE(test::fs::equivalent(ck + "latest.pt", ck + "epoch_2.pt"));
  EXPECT_EQ(CheckpointReader(ck + "latest.pt").integer("meta/epoch"), 2);
  auto pl = final_params(ck + "latest.pt", c), pe = final_params(r.last_checkpoint, c);
  for (auto& [k, v] : pe) EXPECT_TRUE(torch::equal(v, pl.at(k))) << k;
  // the log names each epoch and then its checkpoint with the same number
  const auto log = lines_of(test::read_file(run + "/log.txt"));
  for (int n = 1; n <= 2; ++n) {
    const std::string head = "train: epoch " + std::to_string(n) + "/2 (", saved = "train: checkpoint " + ck + "epoch_" +
                                                                                    std::to_string(n) + ".pt";
    size_t ih = log.size(), is = log.size();
    for (size_t i = 0; i < log.size(); ++i) {
      if (ih == log.size() && log[i].find(head) != std::string::npos) ih = i;
      if (is == log.size() && log[i].find(saved) != std::string::npos) is = i;
    }
    ASSERT_LT(ih, log.size()) << head << " not in the log";
    ASSERT_LT(is, log.size()) << saved << " not in the log";
    EXPECT_LT(ih, is);
    if (n == 1) {
      const std::string next = "train: epoch 2/2 (";
      for (size_t i = 0; i < is; ++i) EXPECT_EQ(log[i].find(next), std::string::npos) << "epoch_1.pt saved after " << next;
    }
  }
  EXPECT_NE(test::read_file(run + "/log.txt")
                .find("train: done: 2 epoch(s) in this run, 2/2 complete, 4 steps (0 skipped); last checkpoint " + ck +
                      "epoch_2.pt"),
            std::string::npos);
  // metrics.jsonl: the same epoch numbers, and where finetuning starts (finetune_epoch 1: after step 2)
  const std::string jsonl = test::read_file(run + "/metrics.jsonl");
  EXPECT_NE(jsonl.find("{\"kind\":\"train\",\"step\":2,\"epoch\":1,"), std::string::npos) << jsonl;
  EXPECT_NE(jsonl.find("{\"kind\":\"train\",\"step\":4,\"epoch\":2,"), std::string::npos) << jsonl;
  EXPECT_EQ(jsonl.find("\"epoch\":0,"), std::string::npos) << jsonl;
  const auto marks = read_phase_marks(run + "/metrics.jsonl");
  ASSERT_EQ(marks.size(), 1u);
  EXPECT_DOUBLE_EQ(marks[0].step, 2.0);
  EXPECT_TRUE(marks[0].major);

  // resuming the finished run
  const auto before = folder_snapshot(run);
  o.resume = "auto";
  auto again = train(c, o);
  EXPECT_TRUE(again.already_complete);
  EXPECT_EQ(again.global_step, 4);
  EXPECT_EQ(again.last_checkpoint, ck + "epoch_2.pt");
  const std::string msg = describe_result(again);
  EXPECT_NE(msg.find("complete"), std::string::npos) << msg;
  EXPECT_NE(msg.find(ck + "epoch_2.pt"), std::string::npos) << msg;
  EXPECT_EQ(folder_snapshot(run), before);
  SW_REQUIRE_CLI();
  auto cli = train_cli(run, extra, "--resume auto");
  EXPECT_EQ(cli.code, 0) << cli.output;
  EXPECT_NE(cli.output.find("the run is complete (2/2 epochs, 4 steps)"), std::string::npos) << cli.output;
  EXPECT_NE(cli.output.find("Last checkpoint: " + ck + "epoch_2.pt"), std::string::npos) << cli.output;
  EXPECT_EQ(folder_snapshot(run), before);
}

// With evaluation while training, checkpoints/best.pt is the evaluated checkpoint with the best train.best_metric
// (here a planning error: lower is better), also when checkpoint_interval would not have kept that epoch's file.
TEST(Trainer, KeepsTheBestCheckpointByTheConfiguredMetric) {
  test::TempDir a;
  const std::string run = a / "run";
  const Config c = tiny_config(run, "", {"train.epochs=2", "train.max_iters_per_epoch=1", "train.eval_interval=1",
                                         "train.eval_max_samples=1", "train.checkpoint_interval=5",
                                         "train.best_metric=plan/l2_stp3/3s"});
  TrainOptions o;
  o.progress = false;
  o.device = "cpu";
  auto r = train(c, o);
  const std::string ck = run + "/checkpoints/";
  ASSERT_TRUE(test::fs::exists(ck + "epoch_1.pt"));  // evaluated, so kept for best.pt
  const auto evals = read_log_curves(run + "/metrics.jsonl", "eval");
  ASSERT_EQ(evals.count("eval/plan/l2_stp3/3s"), 1u);
  const Curve& l2 = evals.at("eval/plan/l2_stp3/3s");
  ASSERT_EQ(l2.y.size(), 2u);
  const int64_t best_epoch = l2.y[1] < l2.y[0] ? 2 : 1;  // strictly better replaces
  EXPECT_EQ(r.best_checkpoint, ck + "best.pt");
  CheckpointManager m(ck, c.train.keep_last);
  auto b = m.best();
  ASSERT_TRUE(b.has_value());
  EXPECT_EQ(b->metric, "plan/l2_stp3/3s");
  EXPECT_FALSE(b->higher_is_better);
  EXPECT_EQ(b->epoch, best_epoch);
  EXPECT_DOUBLE_EQ(b->value, l2.y[static_cast<size_t>(best_epoch - 1)]);
  EXPECT_EQ(CheckpointReader(ck + "best.pt").integer("meta/epoch"), best_epoch);
  EXPECT_EQ(test::read_file(ck + "best.pt"), test::read_file(ck + "epoch_" + std::to_string(best_epoch) + ".pt"));
  EXPECT_NE(describe_result(r).find("best " + ck + "best.pt"), std::string::npos) << describe_result(r);
  EXPECT_NE(test::read_file(ck + "best.json").find("\"unit\": \"m\""), std::string::npos)
      << test::read_file(ck + "best.json");

  // one unit everywhere: every eval/<key> of metrics.jsonl (and TensorBoard) is metrics.json's <key> of that
  // epoch's evaluation, in its unit (scores and shares in percent, L2 in metres), named in the line's "units"
  int evaluated = 0;
  for (const auto& line : lines_of(test::read_file(run + "/metrics.jsonl"))) {
    if (line.find("\"kind\":\"eval\"") == std::string::npos) continue;
    ++evaluated;
    const auto doc = json::Document::from_string(line, "metrics.jsonl");
    const json::Value* units = doc.root().find("units");
    ASSERT_NE(units, nullptr) << line.substr(0, 300);
    ASSERT_EQ(units->type, json::Type::Object);
    const auto mdoc = json::Document::from_file(run + "/eval_epoch_" + std::to_string(evaluated) + "/metrics.json");
    const json::Value* metrics = mdoc.root().find("metrics");
    const json::Value* metric_units = mdoc.root().find("units");
    ASSERT_TRUE(metrics && metric_units);
    int compared = 0;
    for (const auto& [key, value] : metrics->members) {
      if (value.type != json::Type::Number) continue;  // non-finite: null in metrics.json, left out of the log
      const std::string name = "eval/" + std::string(key);
      const json::Value* logged = doc.root().find(name);
      const json::Value* unit = units->find(name);
      const json::Value* metric_unit = metric_units->find(key);
      ASSERT_TRUE(logged && unit && metric_unit) << name;
      EXPECT_NEAR(logged->number, value.number, 1e-7 * std::max(1.0, std::abs(value.number))) << name;
      EXPECT_EQ(unit->str, metric_unit->str) << name;
      ++compared;
    }
    EXPECT_GT(compared, 20);
    ASSERT_NE(units->find("eval/miou/avg"), nullptr);
    EXPECT_EQ(units->find("eval/miou/avg")->str, "percent");
    EXPECT_EQ(units->find("eval/plan/l2_stp3/3s")->str, "m");
  }
  EXPECT_EQ(evaluated, 2);
}

// best.json records the unit of its value (metrics.json's: percent for the scores). One written before the unit
// holds the scores as fractions; it is read in percent, so that a resumed run ranks its evaluations against it.
TEST(Trainer, BestJsonWithoutUnitIsReadInTheUnitsOfMetricsJson) {
  test::TempDir d;
  CheckpointManager m(d / "ckpt", 5);
  for (int e = 1; e <= 4; ++e) test::write_file(m.epoch_path(e), "checkpoint " + std::to_string(e));
  test::write_file(m.best_path(), "checkpoint 1");
  auto old_best = [&](const std::string& metric, double value, bool higher) {
    test::write_file(d / "ckpt/best.json", "{\"metric\": \"" + metric + "\", \"value\": " + format_double(value) +
                                               ", \"higher_is_better\": " + (higher ? "true" : "false") +
                                               ", \"epoch\": 1, \"checkpoint\": \"epoch_1.pt\"}\n");
  };
  old_best("miou/avg", 0.05, true);  // 5 %
  ASSERT_TRUE(m.best().has_value());
  EXPECT_NEAR(m.best()->value, 5.0, 1e-12);
  EXPECT_FALSE(m.update_best(2, "miou/avg", 4.0, true));  // 4 % does not beat 5 %
  EXPECT_TRUE(m.update_best(2, "miou/avg", 6.0, true));
  EXPECT_NE(test::read_file(d / "ckpt/best.json").find("\"unit\": \"percent\""), std::string::npos)
      << test::read_file(d / "ckpt/best.json");
  EXPECT_DOUBLE_EQ(m.best()->value, 6.0);
  EXPECT_EQ(m.best()->epoch, 2);
  // a rate, lower is better: 2 % recorded as 0.02
  old_best("plan/col_stp3/3s", 0.02, false);
  EXPECT_FALSE(m.update_best(3, "plan/col_stp3/3s", 2.5, false));
  EXPECT_TRUE(m.update_best(3, "plan/col_stp3/3s", 1.5, false));
  EXPECT_EQ(m.best()->epoch, 3);
  // metres were metres before too
  old_best("plan/l2_stp3/3s", 2.5, false);
  EXPECT_DOUBLE_EQ(m.best()->value, 2.5);
  EXPECT_FALSE(m.update_best(4, "plan/l2_stp3/3s", 2.6, false));
  EXPECT_TRUE(m.update_best(4, "plan/l2_stp3/3s", 2.4, false));
  // a unit the metric does not have: no best recorded yet
  test::write_file(d / "ckpt/best.json", "{\"metric\": \"miou/avg\", \"value\": 5.0, \"unit\": \"m\", "
                                         "\"higher_is_better\": true, \"epoch\": 1, \"checkpoint\": \"epoch_1.pt\"}\n");
  EXPECT_FALSE(m.best().has_value());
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
  // per height layer: 16 layers that add up to the totals; the synthetic ground plane z = 0 fills layer 2
  for (const char* who : {"pred", "gt"})
    for (const char* h : {"0s", "1s"}) {
      const std::string base = std::string("occupied_voxels/") + who + "/" + h;
      double layers = 0;
      for (int z = 0; z < 16; ++z) layers += s.scalars.at(base + "/z" + (z < 10 ? "0" : "") + std::to_string(z));
      EXPECT_NEAR(layers, s.scalars.at(base), 1e-9 * grid) << base;
      EXPECT_EQ(s.scalars.count(base + "/z16"), 0u);
    }
  EXPECT_GT(s.scalars.at("occupied_voxels/gt/0s/z02"), 0.3 * s.scalars.at("occupied_voxels/gt/0s"));
  EXPECT_LT(s.scalars.at("occupied_voxels/gt/0s/z00"), 0.01 * s.scalars.at("occupied_voxels/gt/0s"));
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

// The decoder-stage heights of `eval`: P_0 and every layer's current-frame points. With the last layer's offsets made
// a constant +2 m in z (regression weights 0, z biases 2 / reg_scale), that layer's points are its input centroids
// lifted by 2 m: its mean height is the previous stage's plus 2 m, and the earlier stages do not change.
TEST(Trainer, EvalDecoderStageHeightsFollowTheLayersOffsets) {
  RandomTinyEval e(1);
  auto& m = e.model;
  const auto live = e.run();
  const int64_t L = e.cfg.model.num_layers;
  ASSERT_GE(L, 2);
  auto stage = [](int64_t l) { return std::string("diagnostics/decoder/") + (l < 0 ? "init" : "layer" + std::to_string(l)); };
  for (int64_t l = -1; l < L; ++l) {
    ASSERT_EQ(live.scalars.count(stage(l) + "/z_mean"), 1u) << stage(l);
    EXPECT_GE(live.scalars.at(stage(l) + "/above_ground"), 0.0);
    EXPECT_LE(live.scalars.at(stage(l) + "/above_ground"), 1.0);
  }
  EXPECT_EQ(live.scalars.count(stage(L) + "/z_mean"), 0u);
  EXPECT_EQ(eval_metric_unit(stage(0) + "/z_mean"), "m");
  EXPECT_EQ(eval_metric_unit(stage(0) + "/above_ground"), "percent");
  {
    torch::NoGradGuard ng;
    auto& head = m->decoder_layers[L - 1]->as<DecoderLayer>()->reg_branch;
    auto* last = (*head)[4]->as<torch::nn::Linear>();
    last->weight.zero_();
    last->bias.zero_();
    for (int64_t j = 2; j < last->bias.size(0); j += 3) last->bias[j] = 2.0 / e.cfg.model.reg_scale;
  }
  const auto lifted = e.run();
  for (int64_t l = -1; l < L - 1; ++l)
    EXPECT_NEAR(lifted.scalars.at(stage(l) + "/z_mean"), live.scalars.at(stage(l) + "/z_mean"), 1e-9) << stage(l);
  EXPECT_NEAR(lifted.scalars.at(stage(L - 1) + "/z_mean"), lifted.scalars.at(stage(L - 2) + "/z_mean") + 2.0, 1e-4);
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
  // the score diagnostics of the same constant classifier: terrain at sigmoid(5) = 0.993 everywhere, so every point on
  // a terrain voxel has the right arg-max with that score, every other class none, and the maximum score of every
  // point falls in the top bin
  if (flat.scalars.count("diagnostics/scores/0s/class/terrain/true_score"))
    EXPECT_NEAR(flat.scalars.at("diagnostics/scores/0s/class/terrain/true_score"), 1.0 / (1.0 + std::exp(-5.0)), 1e-5);
  int other_classes = 0;
  for (const auto& [key, v] : flat.scalars) {
    const std::string prefix = "diagnostics/scores/0s/class/", suffix = "/argmax";
    if (key.rfind(prefix, 0) != 0 || key.size() < suffix.size() ||
        key.compare(key.size() - suffix.size(), suffix.size(), suffix) != 0)
      continue;
    const bool terrain = key == prefix + "terrain" + suffix;
    EXPECT_EQ(v, terrain ? 1.0 : 0.0) << key;
    other_classes += !terrain;
  }
  EXPECT_GT(other_classes, 0) << "no point landed on a class other than terrain: the test cannot tell right from constant";
  EXPECT_NEAR(flat.scalars.at("diagnostics/scores/0s/occupied/max_score_p10"), 0.975, 1e-12);
  EXPECT_NEAR(flat.scalars.at("diagnostics/scores/0s/free/max_score_p90"), 0.975, 1e-12);
  EXPECT_NEAR(flat.scalars.at("diagnostics/scores/0s/occupied/share") + flat.scalars.at("diagnostics/scores/0s/free/share"),
              1.0, 1e-12);
}

// `eval` scores without a visibility mask; a config that asks for one is refused instead of labelled as masked.
TEST(Trainer, ModelEvaluationRefusesAVisibilityMaskItDoesNotApply) {
  RandomTinyEval e(1);
  e.cfg.eval.mask = VisibilityMask::kCamera;
  try {
    e.run();
    FAIL() << "eval.mask = camera was accepted";
  } catch (const ConfigError& err) {
    EXPECT_NE(std::string(err.what()).find("eval-occ --mask camera"), std::string::npos) << err.what();
  }
  e.cfg.eval.mask = VisibilityMask::kNone;
  EXPECT_NO_THROW(check_model_eval_config(e.cfg));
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
    if (c.train.scheduling == SchedulingMode::kTass) continue;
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
