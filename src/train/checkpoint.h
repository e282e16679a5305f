// Checkpoint files: one LibTorch archive (zip) holding named tensors, integers and texts, written
// atomically (temporary file in the same folder, fsync, rename), so an interrupted write never replaces a
// good checkpoint. Layout of the keys a training checkpoint uses:
//   model/<param or buffer name>   tensors of the model's state dict
//   optim                          the optimiser state (nested archive)
//   meta/config_yaml               the fully resolved config (text)
//   meta/epoch, meta/iter          progress counters
//   meta/<anything>                further scalars / texts / tensors (RNG states, TASS matrix, stamps, ...)
// The archive is readable from Python with torch.jit.load(path) (attributes named after the keys with
// '/' replaced by '.' nesting is NOT done: keys are flat archive entries).
#pragma once
#include <torch/nn/module.h>
#include <torch/optim/optimizer.h>
#include <torch/serialize/input-archive.h>
#include <torch/serialize/output-archive.h>

#include <map>
#include <optional>
#include <string>
#include <vector>

namespace sw {

class CheckpointWriter {
 public:
  void put(const std::string& key, const torch::Tensor& t);
  void put(const std::string& key, int64_t v);
  void put(const std::string& key, double v);
  void put(const std::string& key, const std::string& text);
  /// Every parameter and buffer of `module` under `prefix` + name (e.g. "model/").
  void put_module(const std::string& prefix, const torch::nn::Module& module);
  void put_optimizer(const std::string& key, const torch::optim::Optimizer& opt);
  /// Write to `path` atomically. Throws sw::Error naming the path on failure; the old file stays intact.
  void commit(const std::string& path);

 private:
  torch::serialize::OutputArchive archive_;
};

class CheckpointReader {
 public:
  /// Throws sw::DataError naming the file when it is missing or not a checkpoint.
  explicit CheckpointReader(const std::string& path);
  bool has(const std::string& key);
  torch::Tensor tensor(const std::string& key);
  int64_t integer(const std::string& key);
  double real(const std::string& key);
  std::string text(const std::string& key);
  /// Load every parameter and buffer of `module` from `prefix` + name. With strict, a missing key or a
  /// shape mismatch is an error listing all mismatches.
  void load_module(const std::string& prefix, torch::nn::Module& module, bool strict = true);
  void load_optimizer(const std::string& key, torch::optim::Optimizer& opt);
  const std::string& path() const { return path_; }

 private:
  c10::IValue value(const std::string& key);
  std::string path_;
  torch::serialize::InputArchive archive_;
};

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
