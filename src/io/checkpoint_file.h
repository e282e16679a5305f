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

}  // namespace sw
