#include "train/train_hooks.h"

#include <spdlog/spdlog.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <optional>

#include "core/strings.h"
#include "io/json.h"
#include "io/json_writer.h"
#include "io/tensorboard.h"
#include "train/evaluator.h"
#include "train/progress.h"
#include "train/train_session.h"

namespace sw {
namespace fs = std::filesystem;

namespace {

class JsonlLog {
 public:
  explicit JsonlLog(const std::string& path) : out_(path, std::ios::app) {}
  /// `epoch` is 1-based, as the log's "epoch N/E" and the checkpoint names; `texts` are strings of the line;
  /// `units` (value name -> unit word), when given, becomes the line's "units" object.
  void write(const std::string& kind, int64_t step, int64_t epoch, const std::map<std::string, double>& values,
             const std::map<std::string, std::string>& texts = {},
             const std::map<std::string, std::string>& units = {}) {
    using Layout = json::Writer::Layout;
    json::Writer w;
    w.begin_object(Layout::kCompact).member("kind", kind).member("step", step).member("epoch", epoch);
    for (const auto& [k, v] : texts) w.member(k, v);
    if (!units.empty()) {
      w.key("units").begin_object();
      for (const auto& [k, u] : units) w.member(k, u);
      w.end_object();
    }
    for (const auto& [k, v] : values) w.key(k).number(v);
    out_ << w.end_object().str() << "\n";
    out_.flush();
  }

 private:
  std::ofstream out_;
};

bool eval_epoch(const Config& cfg, int64_t epoch) {  // epoch 0-based
  return cfg.train.eval_interval > 0 && ((epoch + 1) % cfg.train.eval_interval == 0 || epoch + 1 == cfg.train.epochs);
}

class TassHook final : public TrainHook {
 public:
  void before_epoch(TrainSession& s, LoopState& st) override {
    if (st.phase.reset_stats && st.start_iter == 0) s.sched->reset();
    st.stamps = st.resumed_stamps.empty() ? s.sched->assign() : st.resumed_stamps;
    st.resumed_stamps.clear();
  }
  void before_step(TrainSession& s, LoopState& st) override {
    if (st.phase.assign_every_iteration && st.iter > st.start_iter) st.stamps = s.sched->assign();
  }
};

class LogHook final : public TrainHook {
 public:
  LogHook(std::shared_ptr<RunLogs> logs, bool progress) : logs_(std::move(logs)), progress_on_(progress) {}
  void before_epoch(TrainSession& s, LoopState& st) override;
  void after_step(TrainSession& s, LoopState& st, const std::map<std::string, double>& terms) override;
  void after_epoch(TrainSession&, LoopState&) override { progress_->finish(); }
  void on_stop(TrainSession&, LoopState&) override { progress_->finish(); }

 private:
  std::shared_ptr<RunLogs> logs_;
  bool progress_on_;
  std::optional<Progress> progress_;
  std::map<std::string, double> window_;  // sums of the loss terms since the last log line
  int64_t window_n_ = 0;
};

}  // namespace

struct RunLogs {
  std::unique_ptr<TensorBoardWriter> tb;
  std::unique_ptr<JsonlLog> jsonl;
};

std::shared_ptr<RunLogs> open_run_logs(const std::string& work_dir, bool main_rank) {
  auto logs = std::make_shared<RunLogs>();
  if (main_rank) {
    logs->tb = std::make_unique<TensorBoardWriter>((fs::path(work_dir) / "tb").string());
    logs->jsonl = std::make_unique<JsonlLog>((fs::path(work_dir) / "metrics.jsonl").string());
  }
  return logs;
}

namespace {

void LogHook::before_epoch(TrainSession& s, LoopState& st) {
  const Config& cfg = s.cfg;
  spdlog::info("train: epoch {}/{} ({}), forecast steps {}, lr {:.3g}", st.epoch + 1, cfg.train.epochs,
               st.phase.pretrain ? "pretrain" : "finetune", st.phase.forecast_steps,
               scheduled_lr(s.lr_opts, st.epoch, st.global_step));
  // the phase of the steps after `step` (sparseworld plot marks where finetuning adds the forecast terms)
  if (s.main_rank)
    logs_->jsonl->write("epoch", st.global_step, st.epoch + 1,
                        {{"forecast_steps", static_cast<double>(st.phase.forecast_steps)},
                         {"traj_steps", static_cast<double>(st.phase.traj_steps)}},
                        {{"phase", st.phase.pretrain ? "pretrain" : "finetune"}});
  progress_.emplace("epoch " + std::to_string(st.epoch + 1) + "/" + std::to_string(cfg.train.epochs), st.iters,
                    cfg.train.log_interval, progress_on_ && s.main_rank);
  progress_->set_start(st.start_iter);
  progress_->set_after(st.iters * (cfg.train.epochs - st.epoch - 1));  // later epochs: the whole-run ETA
  window_.clear();
  window_n_ = 0;
}

void LogHook::after_step(TrainSession& s, LoopState& st, const std::map<std::string, double>& terms) {
  for (auto& [k, v] : terms) window_[k] += v;
  ++window_n_;
  progress_->update(st.iter + 1, {{"loss", terms.at("total")}, {"lr", st.lr}});
  if (st.global_step % s.cfg.train.log_interval != 0 && st.iter + 1 != st.iters) return;
  // every rank takes part: the logged values are the mean over ranks of the rank values
  std::vector<double> vals;
  for (auto& [k, v] : window_) vals.push_back(v / window_n_);
  s.reduce_values(vals);
  std::map<std::string, double> avg;
  size_t vi = 0;
  for (auto& [k, v] : window_)
    avg[k == kGradNormTerm ? "train/grad_norm" : "train/loss/" + k] = vals[vi++] / s.env.world_size;
  avg["train/lr"] = st.lr;
  if (s.main_rank) {
    for (auto& [k, v] : avg) logs_->tb->add_scalar(k, v, st.global_step);
    logs_->tb->flush();
    logs_->jsonl->write("train", st.global_step, st.epoch + 1, avg);
  }
  window_.clear();
  window_n_ = 0;
}

class CheckpointHook final : public TrainHook {
 public:
  void after_epoch(TrainSession& s, LoopState& st) override {
    const Config& cfg = s.cfg;
    const int64_t done = st.epoch + 1;
    // an evaluated epoch keeps its checkpoint when best.pt may become it
    if (done % cfg.train.checkpoint_interval == 0 || done == cfg.train.epochs ||
        (eval_epoch(cfg, st.epoch) && keeps_best_checkpoint(cfg))) {
      s.save(st, done, 0, s.ckpts.epoch_path(done));
      if (s.main_rank) s.ckpts.on_saved(done);
    }
  }
  void on_stop(TrainSession& s, LoopState& st) override {
    // resume continues with the next iteration of this epoch; the file is named after the epoch it is in
    const bool epoch_finished = st.iter + 1 == st.iters;
    s.save(st, epoch_finished ? st.epoch + 1 : st.epoch, epoch_finished ? 0 : st.iter + 1,
           s.ckpts.epoch_path(st.epoch + 1));
    if (s.main_rank) s.ckpts.on_saved(st.epoch + 1);
  }
};

class EvalHook final : public TrainHook {
 public:
  EvalHook(std::shared_ptr<RunLogs> logs, bool progress) : logs_(std::move(logs)), progress_(progress) {}
  void after_epoch(TrainSession& s, LoopState& st) override {
    if (!eval_epoch(s.cfg, st.epoch)) return;
    const torch::Tensor m = s.sched->assignment_counts();  // collective with allreduce statistics
    if (s.main_rank) evaluate(s, st, m);  // the other ranks wait at the barrier
    s.collective->barrier();
  }

 private:
  void evaluate(TrainSession& s, LoopState& st, const torch::Tensor& m);
  void update_best(TrainSession& s, int64_t epoch, const EvalSummary& es);
  std::shared_ptr<RunLogs> logs_;
  bool progress_;
};

void EvalHook::evaluate(TrainSession& s, LoopState& st, const torch::Tensor& m) {
  // the held-out split with the test settings (evaluator.h)
  const Config& cfg = s.cfg;
  s.model->num_stamps_all.copy_(m.to(s.model->num_stamps_all.device()));
  EvalRunOptions eo;
  eo.out_dir = (s.work / ("eval_epoch_" + std::to_string(st.epoch + 1))).string();
  eo.checkpoint_name = "epoch " + std::to_string(st.epoch + 1) + " of " + cfg.work_dir;
  eo.progress = progress_;
  eo.max_samples = cfg.train.eval_max_samples;
  EvalSummary es = evaluate_model(s.model, cfg, eo);
  // the units of metrics.json (scores and shares in percent, L2 in metres), named in the line's "units"
  std::map<std::string, double> vals;
  std::map<std::string, std::string> units;
  for (const auto& [k, v] : es.scalars) {
    if (!std::isfinite(v)) continue;
    vals["eval/" + k] = eval_metric_in_report_units(k, v);
    units["eval/" + k] = eval_metric_unit(k);
  }
  for (auto& [k, v] : vals) logs_->tb->add_scalar(k, v, st.global_step);
  logs_->tb->flush();
  logs_->jsonl->write("eval", st.global_step, st.epoch + 1, vals, {}, units);
  if (keeps_best_checkpoint(cfg)) update_best(s, st.epoch + 1, es);
  s.model->train();
}

void EvalHook::update_best(TrainSession& s, int64_t epoch, const EvalSummary& es) {
  const std::string& bm = s.cfg.train.best_metric;
  const auto it = es.scalars.find(bm);
  if (it == es.scalars.end() || !std::isfinite(it->second)) {
    spdlog::warn("train: the evaluation of epoch {} gave no finite {}; best.pt unchanged", epoch, bm);
    return;
  }
  const double value = eval_metric_in_report_units(bm, it->second);  // best.json: metrics.json's unit
  if (s.ckpts.update_best(epoch, bm, value, best_metric_higher_is_better(s.cfg)))
    spdlog::info("train: best {} so far: {:.4g} {} (epoch {}): {} is {}", bm, value,
                 eval_metric_unit(bm) == "percent" ? "%" : eval_metric_unit(bm), epoch, s.ckpts.best_path(),
                 s.ckpts.epoch_path(epoch));
}

}  // namespace

std::unique_ptr<TrainHook> make_tass_hook() { return std::make_unique<TassHook>(); }
std::unique_ptr<TrainHook> make_log_hook(std::shared_ptr<RunLogs> logs, bool progress) {
  return std::make_unique<LogHook>(std::move(logs), progress);
}
std::unique_ptr<TrainHook> make_checkpoint_hook() { return std::make_unique<CheckpointHook>(); }
std::unique_ptr<TrainHook> make_eval_hook(std::shared_ptr<RunLogs> logs, bool progress) {
  return std::make_unique<EvalHook>(std::move(logs), progress);
}

}  // namespace sw
