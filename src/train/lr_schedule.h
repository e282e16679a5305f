// Learning-rate schedule of the reference (docs/model.md §8): mmcv CosineAnnealing updated per epoch, with a
// linear warm-up over the first iterations that starts at `warmup_ratio` of the scheduled rate.
#pragma once
#include <cstdint>

namespace sw {

struct LrScheduleOptions {
  double base_lr = 2e-4;
  double min_lr_ratio = 1e-3;   ///< lr_min = min_lr_ratio * base_lr
  int64_t epochs = 64;          ///< cosine period (epochs)
  int64_t warmup_iters = 500;   ///< global iterations of linear warm-up (0 = none)
  double warmup_ratio = 1.0 / 3.0;
};

/// lr for a global iteration `iter` inside epoch `epoch` (both 0-based):
///   lr_e = lr_min + ½(lr_0 − lr_min)(1 + cos(π e / E));  during warm-up lr = lr_e (1 − (1 − i/W)(1 − ratio)).
double scheduled_lr(const LrScheduleOptions& o, int64_t epoch, int64_t iter);

}  // namespace sw
