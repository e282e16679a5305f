// The training loop (docs/model.md §6-§8): phases and TASS per epoch, AdamW with warm-up + per-epoch cosine,
// gradient accumulation and clipping, optional bf16 autocast on CUDA, data-parallel processes on c10d,
// atomic checkpoints with exact resume, SIGINT/SIGTERM handling, progress display, TensorBoard + JSONL logs.
// train() is a short loop over parts: the set-up and the step (train/train_session.h) and the hooks between
// steps (train/train_hooks.h).
#pragma once
#include <memory>
#include <string>
#include <vector>

#include "config/config.h"

namespace sw {

class TrainHook;

struct TrainOptions {
  std::string resume;              ///< "" (fresh), "auto" (newest in <work_dir>/checkpoints) or a path
  bool allow_config_change = false;
  std::string device = "auto";     ///< cpu, cuda, auto
  int64_t max_steps = 0;           ///< stop after this many optimiser steps in this invocation (0 = no cap)
  bool progress = true;
  /// Called after the built-in hooks at every point of the loop (train/train_hooks.h); e.g. a test's recorder.
  std::vector<std::shared_ptr<TrainHook>> hooks;
};

struct TrainResult {
  int64_t epochs_done = 0;        ///< epochs completed by this call
  int64_t epochs_completed = 0;   ///< epochs of the schedule completed so far, earlier calls included
  int64_t epochs_total = 0;       ///< train.epochs
  int64_t global_step = 0;
  int64_t skipped_steps = 0;
  bool interrupted = false;
  bool already_complete = false;  ///< the resumed checkpoint had finished the schedule: nothing was trained
  std::string last_checkpoint;    ///< the newest checkpoint of the run (the resumed one when nothing was written)
  std::string best_checkpoint;    ///< <work_dir>/checkpoints/best.pt when evaluations picked one, else ""
};

/// Run (or resume) training of `cfg`; returns when the schedule is done, max_steps is reached, or a stop
/// signal arrived (after writing a checkpoint). Every check that needs no training (the config against the
/// checkpoint to resume, data.dataroot / data.version, model.backbone.pretrained, train.best_metric) comes
/// before anything in work_dir is created or changed, so a refused run leaves the run folder as it was.
/// Resuming a run that has finished its schedule trains nothing and returns already_complete.
TrainResult train(const Config& cfg, const TrainOptions& opts);

/// The line train() logs last: what the call did (or that the run was already complete) and where the newest
/// checkpoint is.
std::string describe_result(const TrainResult& r);

/// For train.best_metric: whether a larger value of the evaluation scalar is better (false for the planning
/// errors plan/...). Throws ConfigError naming the key and listing the valid names when `cfg` does not
/// evaluate that scalar (see sparseworld eval's metrics.json).
bool best_metric_higher_is_better(const Config& cfg);

/// Whether the run keeps best.pt: periodic evaluation is on (train.eval_interval > 0) and train.best_metric
/// names the score to rank the evaluations by.
bool keeps_best_checkpoint(const Config& cfg);

/// Configuration keys that may differ between a checkpoint and a resumed run without --allow-config-change.
bool config_change_allowed_on_resume(const std::string& dotted_key);

}  // namespace sw
