// The parts of a training run that train() (train/trainer.h) loops over (docs/architecture.md, "The trainer"):
//   ResumePlan      what the run folder's checkpoint says, checked before anything is written;
//   TrainSession    what is set up once: process group, data, model, optimiser, TASS scheduler, loss options;
//   StepResult      one optimiser step (gradient accumulation, non-finite skip, clipping, TASS statistics).
// The hooks that act between steps (train/train_hooks.h) work on a TrainSession and a LoopState.
#pragma once
#include <torch/torch.h>

#include <filesystem>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "config/config.h"
#include "data/loader.h"
#include "io/checkpoint_file.h"
#include "losses/loss_options.h"
#include "models/sparse_world.h"
#include "models/tass.h"
#include "train/checkpoint.h"
#include "train/distributed.h"
#include "train/lr_schedule.h"
#include "train/multi_tensor_adamw.h"
#include "train/param_groups.h"
#include "train/sparse_world_loss.h"
#include "train/trainer.h"

namespace sw {

/// Where a run continues: read from the checkpoint that --resume names (or the newest one for "auto"), with the
/// config compared against the checkpoint's. Nothing is written.
struct ResumePlan {
  std::string path;                        ///< "" for a fresh run
  std::optional<CheckpointReader> reader;  ///< the open checkpoint (released once restored)
  int64_t start_epoch = 0;                 ///< 0-based index of the next epoch
  int64_t start_iter = 0;                  ///< iterations of that epoch already done
  int64_t global_step = 0;
  bool schedule_done = false;              ///< the checkpoint finished the schedule: nothing to train
};

/// Throws ConfigError when the config differs from the checkpoint's in a key that changes what is computed and
/// `opts.allow_config_change` is off (the list names every such key with both values).
ResumePlan plan_resume(const Config& cfg, const TrainOptions& opts, const CheckpointManager& ckpts);

/// The key of the gradient norm in a step's terms (TrainSession::step); logged as train/grad_norm.
inline constexpr const char* kGradNormTerm = "grad_norm";

/// The loop's position, shared by the loop and its hooks.
struct LoopState {
  int64_t epoch = 0;             ///< 0-based
  int64_t iter = 0;              ///< 0-based iteration within the epoch
  int64_t iters = 0;             ///< iterations of this epoch
  int64_t start_epoch = 0;       ///< first epoch of this call
  int64_t start_iter = 0;        ///< first iteration of this epoch in this call (> 0 in a resumed epoch)
  int64_t global_step = 0;       ///< optimiser steps of the run, earlier calls included
  int64_t steps_this_run = 0;
  TrainPhase phase;
  std::vector<int64_t> stamps;   ///< the query stamps in use
  std::vector<int64_t> resumed_stamps;  ///< the stamps of a mid-epoch checkpoint, used for its epoch's first step
  double lr = 0;                 ///< the learning rate of the current step
  int64_t bad_in_row = 0;        ///< consecutive skipped (non-finite) steps, across epochs
  TrainResult result;
};

/// Everything a run sets up once, in the order the reference does (the seed before the model's init).
class TrainSession {
 public:
  /// Device (--device; CUDA device LOCAL_RANK), its seed, the process group and the checkpoint folder's name;
  /// nothing is read or written yet.
  TrainSession(const Config& cfg, const TrainOptions& opts, const DistEnv& env);
  ~TrainSession();
  TrainSession(const TrainSession&) = delete;
  TrainSession& operator=(const TrainSession&) = delete;

  /// The checks that need no training (data set, model.backbone.pretrained, the evaluation settings), then the
  /// run folder (log.txt), the loader, the model, optimiser and TASS scheduler; with a checkpoint in `resume`,
  /// restores model, optimiser, M, the CPU RNG and a mid-epoch checkpoint's stamps (into `state`) and releases
  /// the reader, else loads model.backbone.pretrained. Writes config.yaml.
  void start(ResumePlan& resume, LoopState& state);

  /// One optimiser step over train.grad_accum micro-batches with `state.stamps`. Returns false when a loss
  /// was not finite on any rank (the step is skipped everywhere; the TASS statistics still count the forward
  /// passes); on success `terms` holds the step's mean loss terms ("total" and the named ones) and, with
  /// train.grad_clip > 0, kGradNormTerm: the global L2 norm of the gradients before clipping.
  bool step(const LoopState& state, std::map<std::string, double>& terms);

  /// Sum over ranks of CPU values (every rank calls it).
  void reduce_values(std::vector<double>& v);

  /// Write a checkpoint of the model, optimiser, M and RNG at (epoch, iter_in_epoch) to `path` and record it as
  /// state.result.last_checkpoint (main rank; every rank calls it: M is a collective with allreduce statistics).
  void save(LoopState& state, int64_t epoch, int64_t iter_in_epoch, const std::string& path);

  /// Iterations of epoch `epoch` (the loader's full steps, capped by train.max_iters_per_epoch).
  int64_t iterations(int64_t epoch) const;

  const Config& cfg;
  const TrainOptions& opts;
  const DistEnv env;
  const torch::Device device;
  const bool main_rank;
  const std::filesystem::path work;
  std::unique_ptr<Collective> collective;
  CheckpointManager ckpts;

 private:
  class RunLogFile;
  std::unique_ptr<RunLogFile> log_file_;  // declared before the loader: its threads are joined before the sink goes

 public:
  std::shared_ptr<const OccDataset> dataset;
  std::unique_ptr<DataLoader> loader;
  SparseWorld model{nullptr};
  std::vector<torch::Tensor> params;  ///< every trainable parameter, in module order (gradient clipping)
  ParamGroups groups;
  OptimizerImpl optim_impl = OptimizerImpl::kAuto;
  std::unique_ptr<MultiTensorAdamW> optimizer;
  std::unique_ptr<TemporalScheduler> sched;
  GlobalNormalizer normalizer;  ///< loss averages over the global batch (docs/model.md §6.1 avg factors, all ranks)
  PointSetLossOptions loss_opts;
  LrScheduleOptions lr_opts;

 private:
  void build_model_and_optimizer();
  void restore(ResumePlan& resume, LoopState& state);
  void init_backbone();
};

}  // namespace sw
