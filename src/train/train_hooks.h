// What train() (train/trainer.h) does between optimiser steps, as hooks in the manner of detectron2's HookBase:
// each hook sees the session (train/train_session.h) and the loop's position, and the loop calls them in a fixed
// order (docs/architecture.md, "The trainer"):
//   before_epoch   TassHook (reset of M, the epoch's stamps), LogHook (the epoch line, the progress display)
//   before_step    TassHook (pretraining: stamps from the live M)
//   after_step     LogHook (progress, the window means every train.log_interval steps)
//   after_epoch    LogHook, CheckpointHook (train.checkpoint_interval), EvalHook (train.eval_interval, best.pt)
//   on_stop        LogHook, CheckpointHook (a signal or --max-steps: the mid-epoch checkpoint)
// Extra hooks (TrainOptions::hooks) run after these at every point.
#pragma once
#include <map>
#include <memory>
#include <string>

namespace sw {

class TrainSession;
struct LoopState;

class TrainHook {
 public:
  virtual ~TrainHook() = default;
  virtual void before_epoch(TrainSession&, LoopState&) {}
  virtual void before_step(TrainSession&, LoopState&) {}
  /// After a step that updated the weights (skipped steps call nothing); `terms` are its mean loss terms and,
  /// with gradient clipping on, kGradNormTerm (train/train_session.h).
  virtual void after_step(TrainSession&, LoopState&, const std::map<std::string, double>& /*terms*/) {}
  virtual void after_epoch(TrainSession&, LoopState&) {}
  /// The loop stops mid-schedule (a signal, or TrainOptions::max_steps) after `state.iter`.
  virtual void on_stop(TrainSession&, LoopState&) {}
};

/// The run folder's TensorBoard events and metrics.jsonl (main rank only).
struct RunLogs;

/// Query timestamp scheduling (docs/model.md §7.3): M reset at a pretraining epoch's start, stamps assigned
/// from M once per epoch (finetuning) or before every step (pretraining); a mid-epoch checkpoint's stamps first.
std::unique_ptr<TrainHook> make_tass_hook();
/// Progress display, the "epoch" line of metrics.jsonl, the train/loss/* means over each train.log_interval
/// window (mean over ranks) to TensorBoard and metrics.jsonl.
std::unique_ptr<TrainHook> make_log_hook(std::shared_ptr<RunLogs> logs, bool progress);
/// epoch_<N>.pt every train.checkpoint_interval epochs, after the last, after an epoch that may become best.pt,
/// and when the loop stops early; latest.pt follows.
std::unique_ptr<TrainHook> make_checkpoint_hook();
/// Every train.eval_interval epochs and after the last: the held-out split with the test settings
/// (train/evaluator.h), eval/* scalars to TensorBoard and metrics.jsonl, best.pt by train.best_metric.
std::unique_ptr<TrainHook> make_eval_hook(std::shared_ptr<RunLogs> logs, bool progress);
/// The TensorBoard writer and metrics.jsonl of `work_dir` (nothing is opened off the main rank).
std::shared_ptr<RunLogs> open_run_logs(const std::string& work_dir, bool main_rank);

}  // namespace sw
