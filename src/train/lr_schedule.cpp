#include "train/lr_schedule.h"

#include <cmath>

namespace sw {

double scheduled_lr(const LrScheduleOptions& o, int64_t epoch, int64_t iter) {
  const double lr_min = o.min_lr_ratio * o.base_lr;
  const double e = static_cast<double>(epoch) / static_cast<double>(o.epochs);
  double lr = lr_min + 0.5 * (o.base_lr - lr_min) * (1.0 + std::cos(M_PI * e));
  if (o.warmup_iters > 0 && iter < o.warmup_iters) {
    const double k = (1.0 - static_cast<double>(iter) / static_cast<double>(o.warmup_iters)) * (1.0 - o.warmup_ratio);
    lr *= 1.0 - k;
  }
  return lr;
}

}  // namespace sw
