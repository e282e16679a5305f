// The checkpoints folder of a training run: epoch files, latest.pt, best.pt + best.json (the file format itself:
// io/checkpoint_file.h).
#pragma once
#include <optional>
#include <string>
#include <vector>

#include "io/checkpoint_file.h"

namespace sw {

/// The best checkpoint so far by an evaluation score (<dir>/best.json, next to best.pt).
struct BestRecord {
  std::string metric;             ///< evaluation scalar, e.g. "miou/avg" (sparseworld eval's names)
  double value = 0;               ///< in the unit of eval_metric_unit(metric), best.json's "unit"
  bool higher_is_better = true;
  int64_t epoch = 0;              ///< 1-based epoch whose checkpoint best.pt is
};

/// The checkpoints folder of a run: epoch_<N>.pt (N the 1-based epoch, the number the log prints), the last
/// `keep_last` of them kept; latest.pt naming the newest one written; best.pt + best.json when the trainer
/// evaluates. latest.pt is a relative symbolic link (a hard link, else a copy, where the file system has no
/// symbolic links); best.pt is a hard link (else a copy), so pruning its epoch file keeps it. Both are
/// replaced atomically (made under a temporary name, then renamed over the old one).
class CheckpointManager {
 public:
  CheckpointManager(std::string dir, int64_t keep_last);
  /// Path of the checkpoint of 1-based epoch `epoch` (epoch_<N>.pt).
  std::string epoch_path(int64_t epoch) const;
  /// Call after writing epoch_path(epoch): prunes the oldest other epoch files beyond keep_last (never this
  /// one) and points latest.pt at it.
  void on_saved(int64_t epoch);
  std::string latest_path() const;  ///< <dir>/latest.pt
  std::string best_path() const;    ///< <dir>/best.pt
  /// Newest complete checkpoint in dir ("" when none): the file latest.pt links to, else (folders written
  /// before latest.pt, or without symbolic links) the highest epoch number on disk, epoch_0.pt included.
  std::string latest() const;
  /// After evaluating the checkpoint of `epoch` (written by on_saved): when `value` beats best.json's value
  /// of the same metric (strictly; a different or no recorded metric counts as no best yet), best.pt becomes
  /// epoch_path(epoch) and best.json records it. Returns whether it did. A non-finite value never wins.
  bool update_best(int64_t epoch, const std::string& metric, double value, bool higher_is_better);
  /// best.json, or nothing when absent or unreadable.
  std::optional<BestRecord> best() const;

 private:
  std::vector<int64_t> epochs_on_disk() const;
  std::string dir_;
  int64_t keep_last_;
};

}  // namespace sw
