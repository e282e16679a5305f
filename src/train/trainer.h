// The training loop (model-spec 6-8): phases and TASS per epoch, AdamW with warm-up + per-epoch cosine,
// gradient accumulation and clipping, optional bf16 autocast on CUDA, data-parallel processes on c10d,
// atomic checkpoints with exact resume, SIGINT/SIGTERM handling, progress display, TensorBoard + JSONL logs.
#pragma once
#include <string>

#include "core/config.h"

namespace sw {

struct TrainOptions {
  std::string resume;              ///< "" (fresh), "auto" (newest in <work_dir>/checkpoints) or a path
  bool allow_config_change = false;
  std::string device = "auto";     ///< cpu, cuda, auto
  int64_t max_steps = 0;           ///< stop after this many optimiser steps in this invocation (0 = no cap)
  bool progress = true;
};

struct TrainResult {
  int64_t epochs_done = 0;
  int64_t global_step = 0;
  int64_t skipped_steps = 0;
  bool interrupted = false;
  std::string last_checkpoint;
};

/// Run (or resume) training of `cfg`; returns when the schedule is done, max_steps is reached, or a stop
/// signal arrived (after writing a checkpoint).
TrainResult train(const Config& cfg, const TrainOptions& opts);

/// Configuration keys that may differ between a checkpoint and a resumed run without --allow-config-change.
bool config_change_allowed_on_resume(const std::string& dotted_key);

}  // namespace sw
