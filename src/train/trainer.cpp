#include "train/trainer.h"

#include <spdlog/spdlog.h>

#include <algorithm>
#include <filesystem>
#include <sstream>

#include "core/error.h"
#include "core/strings.h"
#include "eval/occ_metrics.h"
#include "train/lr_schedule.h"
#include "train/param_groups.h"
#include "train/stop_signal.h"
#include "train/train_hooks.h"
#include "train/train_session.h"

namespace sw {
namespace fs = std::filesystem;

bool config_change_allowed_on_resume(const std::string& key) {
  // bookkeeping that does not change what is computed
  static const char* kAllowed[] = {"work_dir", "data.num_workers", "data.prefetch", "train.log_interval",
                                   "train.eval_interval", "train.eval_max_samples", "train.best_metric",
                                   "train.checkpoint_interval", "train.keep_last",
                                   "data.dataroot", "data.occ_root", "data.cache_index"};
  for (const char* a : kAllowed)
    if (key == a) return true;
  return false;
}

bool best_metric_higher_is_better(const Config& cfg) {
  const std::string& m = cfg.train.best_metric;
  std::vector<std::string> valid;
  bool future = false;
  for (auto h : cfg.eval.horizons) {
    valid.push_back("miou/" + horizon_key(h));
    valid.push_back("iou/" + horizon_key(h));
    future = future || h > 0;
  }
  if (future) {  // the averages are over the forecast horizons
    valid.push_back("miou/avg");
    valid.push_back("iou/avg");
  }
  const size_t occupancy_scores = valid.size();
  for (const char* protocol : {"l2_stp3", "l2_uniad", "col_stp3", "col_uniad"})
    for (const char* t : {"1s", "2s", "3s"}) valid.push_back(std::string("plan/") + protocol + "/" + t);
  const auto it = std::find(valid.begin(), valid.end(), m);
  if (it == valid.end()) {
    const std::string hint = closest_match(m, valid);
    SW_THROW(ConfigError, "config key 'train.best_metric': '", m, "' is not a score the evaluation reports",
             hint.empty() ? std::string() : " (did you mean '" + hint + "'?)", "; one of: ", join(valid, ", "));
  }
  return static_cast<size_t>(it - valid.begin()) < occupancy_scores;
}

bool keeps_best_checkpoint(const Config& cfg) {
  return cfg.train.eval_interval > 0 && !cfg.train.best_metric.empty();
}

std::string describe_result(const TrainResult& r) {
  std::ostringstream os;
  const std::string last = r.last_checkpoint.empty() ? std::string("none") : r.last_checkpoint;
  if (r.already_complete) {
    os << "train: the run is complete (" << r.epochs_completed << "/" << r.epochs_total << " epochs, " << r.global_step
       << " steps); nothing to train. Last checkpoint: " << last
       << " (to train on, raise train.epochs and pass --allow-config-change)";
  } else if (r.epochs_completed < r.epochs_total) {
    os << "train: stopped in epoch " << r.epochs_completed + 1 << "/" << r.epochs_total << " after " << r.global_step
       << " steps (" << r.skipped_steps << " skipped); last checkpoint " << last << "; continue with --resume auto";
  } else {
    os << "train: done: " << r.epochs_done << " epoch(s) in this run, " << r.epochs_completed << "/" << r.epochs_total
       << " complete, " << r.global_step << " steps (" << r.skipped_steps << " skipped); last checkpoint " << last;
  }
  if (!r.best_checkpoint.empty()) os << "; best " << r.best_checkpoint;
  return os.str();
}

namespace {

/// The built-in hooks in their order (train/train_hooks.h), then the caller's.
std::vector<std::shared_ptr<TrainHook>> run_hooks(const TrainSession& s) {
  auto logs = open_run_logs(s.cfg.work_dir, s.main_rank);
  std::vector<std::shared_ptr<TrainHook>> hooks;
  hooks.push_back(make_tass_hook());
  hooks.push_back(make_log_hook(logs, s.opts.progress));
  hooks.push_back(make_checkpoint_hook());
  hooks.push_back(make_eval_hook(logs, s.opts.progress));
  hooks.insert(hooks.end(), s.opts.hooks.begin(), s.opts.hooks.end());
  return hooks;
}

/// Whether to stop after this step: a signal or TrainOptions::max_steps, on any rank (a signal may reach one
/// rank only: all stop together).
bool stop_now(TrainSession& s, const LoopState& st) {
  bool stop = stop_requested() || (s.opts.max_steps > 0 && st.steps_this_run >= s.opts.max_steps);
  if (s.env.enabled()) {
    std::vector<double> flag{stop ? 1.0 : 0.0};
    s.reduce_values(flag);
    stop = flag[0] > 0;
  }
  return stop;
}

void count_skipped_step(TrainSession& s, LoopState& st) {
  ++st.result.skipped_steps;
  const int64_t bad_in_row = ++st.bad_in_row;
  spdlog::warn("train: non-finite loss in epoch {} iteration {}: step skipped ({} in a row)", st.epoch + 1,
               st.iter + 1, bad_in_row);
  SW_CHECK(bad_in_row < s.cfg.train.max_bad_steps, "stopping: ", bad_in_row,
           " consecutive non-finite losses (train.max_bad_steps); last checkpoint: ", st.result.last_checkpoint);
}

/// The iterations of one epoch; false when the loop stopped early (the hooks' on_stop has run).
bool run_epoch(TrainSession& s, LoopState& st, const std::vector<std::shared_ptr<TrainHook>>& hooks) {
  for (st.iter = st.start_iter; st.iter < st.iters; ++st.iter) {
    st.lr = scheduled_lr(s.lr_opts, st.epoch, st.global_step);
    set_group_lrs(*s.optimizer, s.groups, st.lr);
    for (auto& h : hooks) h->before_step(s, st);
    std::map<std::string, double> terms;
    if (!s.step(st, terms)) {
      count_skipped_step(s, st);
      continue;
    }
    st.bad_in_row = 0;
    ++st.global_step;
    ++st.steps_this_run;
    st.result.global_step = st.global_step;
    for (auto& h : hooks) h->after_step(s, st, terms);
    if (stop_now(s, st)) {
      st.result.interrupted = stop_requested();
      for (auto& h : hooks) h->on_stop(s, st);
      st.result.epochs_completed = st.iter + 1 == st.iters ? st.epoch + 1 : st.epoch;
      st.result.epochs_done = st.result.epochs_completed - st.start_epoch;
      return false;
    }
  }
  return true;
}

}  // namespace

TrainResult train(const Config& cfg, const TrainOptions& opts) {
  TrainSession s(cfg, opts, DistEnv::from_env());
  ResumePlan resume = plan_resume(cfg, opts, s.ckpts);
  const bool track_best = keeps_best_checkpoint(cfg);
  const auto best_of = [&](TrainResult& r) {
    if (track_best && s.main_rank && fs::exists(s.ckpts.best_path())) r.best_checkpoint = s.ckpts.best_path();
  };
  if (resume.schedule_done) {  // nothing to train or write
    TrainResult done;
    done.already_complete = true;
    done.epochs_completed = done.epochs_total = cfg.train.epochs;
    done.global_step = resume.global_step;
    done.last_checkpoint = resume.path;
    if (fs::exists(s.ckpts.best_path())) done.best_checkpoint = s.ckpts.best_path();
    spdlog::info("{}", describe_result(done));  // before log.txt is opened: the folder stays as it was
    return done;
  }
  LoopState st;
  st.start_epoch = resume.start_epoch;
  st.start_iter = resume.start_iter;
  st.global_step = resume.global_step;
  s.start(resume, st);
  st.result.global_step = st.global_step;
  st.result.epochs_total = cfg.train.epochs;
  st.result.epochs_completed = st.start_epoch;
  const auto hooks = run_hooks(s);
  install_stop_handlers();

  for (st.epoch = st.start_epoch; st.epoch < cfg.train.epochs; ++st.epoch) {
    st.phase = train_phase(st.epoch, cfg.train.finetune_epoch, cfg.train.epochs, cfg.model.num_future_frames(),
                           cfg.model.extra_plan_step, cfg.model.num_layers);
    st.iters = s.iterations(st.epoch);
    SW_CHECK(st.start_iter < st.iters, "the checkpoint resumes after iteration ", st.start_iter, " of epoch ",
             st.epoch + 1, ", which has only ", st.iters, " iterations");
    for (auto& h : hooks) h->before_epoch(s, st);
    // micro-batches [start_iter * accum, iters * accum) of this epoch, prefetched in order by the loader
    s.loader->start_epoch(st.epoch, static_cast<size_t>(st.start_iter * cfg.train.grad_accum),
                          static_cast<size_t>(st.iters * cfg.train.grad_accum));
    s.model->train();
    if (!run_epoch(s, st, hooks)) {
      best_of(st.result);
      if (st.result.interrupted) spdlog::warn("train: stopped by signal {}", stop_signal());
      spdlog::info("{}", describe_result(st.result));
      return st.result;
    }
    st.start_iter = 0;
    st.result.epochs_done = st.epoch + 1 - st.start_epoch;
    st.result.epochs_completed = st.epoch + 1;
    for (auto& h : hooks) h->after_epoch(s, st);
  }
  s.collective->barrier();
  best_of(st.result);
  spdlog::info("{}", describe_result(st.result));
  return st.result;
}

}  // namespace sw
