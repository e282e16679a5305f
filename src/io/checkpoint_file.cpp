#include "io/checkpoint_file.h"

#include <unistd.h>

#include <filesystem>
#include <sstream>
#include <vector>

#include "core/error.h"
#include "io/atomic_file.h"

namespace sw {
namespace fs = std::filesystem;

void CheckpointWriter::put(const std::string& key, const torch::Tensor& t) { archive_.write(key, t.detach().cpu()); }
void CheckpointWriter::put(const std::string& key, int64_t v) { archive_.write(key, c10::IValue(v)); }
void CheckpointWriter::put(const std::string& key, double v) { archive_.write(key, c10::IValue(v)); }
void CheckpointWriter::put(const std::string& key, const std::string& text) { archive_.write(key, c10::IValue(text)); }

void CheckpointWriter::put_module(const std::string& prefix, const torch::nn::Module& module) {
  for (const auto& p : module.named_parameters(true)) put(prefix + p.key(), p.value());
  for (const auto& b : module.named_buffers(true)) put(prefix + b.key(), b.value());
}

void CheckpointWriter::put_optimizer(const std::string& key, const torch::optim::Optimizer& opt) {
  torch::serialize::OutputArchive sub;
  opt.save(sub);
  archive_.write(key, sub);
}

void CheckpointWriter::commit(const std::string& path) {
  fs::path target(path);
  if (target.has_parent_path()) fs::create_directories(target.parent_path());
  const fs::path tmp = temporary_sibling(target);
  try {
    archive_.save_to(tmp.string());
  } catch (const std::exception& e) {
    std::error_code ec;
    fs::remove(tmp, ec);
    SW_THROW(Error, "cannot write checkpoint ", path, ": ", e.what());
  }
  fsync_path(tmp.string(), false);
  move_into_place(tmp, target, "checkpoint");
}

CheckpointReader::CheckpointReader(const std::string& path) : path_(path) {
  if (!fs::exists(path)) SW_THROW(DataError, "checkpoint not found: ", path);
  try {
    archive_.load_from(path);
  } catch (const std::exception& e) {
    std::string what = e.what();
    SW_THROW(DataError, "not a readable checkpoint: ", path, " (", what.substr(0, what.find('\n')), ")");
  }
}

c10::IValue CheckpointReader::value(const std::string& key) {
  c10::IValue v;
  if (!archive_.try_read(key, v)) SW_THROW(DataError, path_, ": checkpoint has no entry '", key, "'");
  return v;
}

bool CheckpointReader::has(const std::string& key) {
  c10::IValue v;
  return archive_.try_read(key, v);
}

torch::Tensor CheckpointReader::tensor(const std::string& key) {
  c10::IValue v = value(key);
  if (!v.isTensor()) SW_THROW(DataError, path_, ": entry '", key, "' is not a tensor");
  return v.toTensor();
}

int64_t CheckpointReader::integer(const std::string& key) {
  c10::IValue v = value(key);
  if (!v.isInt()) SW_THROW(DataError, path_, ": entry '", key, "' is not an integer");
  return v.toInt();
}

double CheckpointReader::real(const std::string& key) {
  c10::IValue v = value(key);
  if (!v.isDouble()) SW_THROW(DataError, path_, ": entry '", key, "' is not a float");
  return v.toDouble();
}

std::string CheckpointReader::text(const std::string& key) {
  c10::IValue v = value(key);
  if (!v.isString()) SW_THROW(DataError, path_, ": entry '", key, "' is not a text");
  return v.toStringRef();
}

void CheckpointReader::load_module(const std::string& prefix, torch::nn::Module& module, bool strict) {
  std::vector<std::string> problems;
  torch::NoGradGuard no_grad;
  auto load_one = [&](const std::string& name, torch::Tensor& dst) {
    c10::IValue v;
    if (!archive_.try_read(prefix + name, v) || !v.isTensor()) {
      problems.push_back("missing " + name);
      return;
    }
    torch::Tensor src = v.toTensor();
    if (src.sizes() != dst.sizes()) {
      std::ostringstream os;
      os << name << ": checkpoint shape " << src.sizes() << " vs model " << dst.sizes();
      problems.push_back(os.str());
      return;
    }
    dst.copy_(src);
  };
  for (auto& p : module.named_parameters(true)) load_one(p.key(), p.value());
  for (auto& b : module.named_buffers(true)) load_one(b.key(), b.value());
  if (strict && !problems.empty()) {
    std::ostringstream os;
    for (size_t i = 0; i < problems.size() && i < 20; ++i) os << "\n  " << problems[i];
    if (problems.size() > 20) os << "\n  ... and " << problems.size() - 20 << " more";
    SW_THROW(DataError, path_, ": checkpoint does not match the model (", problems.size(), " problems):", os.str());
  }
}

void CheckpointReader::load_optimizer(const std::string& key, torch::optim::Optimizer& opt) {
  torch::serialize::InputArchive sub;
  if (!archive_.try_read(key, sub)) SW_THROW(DataError, path_, ": checkpoint has no optimiser state '", key, "'");
  try {
    opt.load(sub);
  } catch (const c10::Error& e) {
    // e.g. a different number of parameter groups (train.lr_mult / decay_mult changed with --allow-config-change)
    SW_THROW(DataError, path_, ": the optimiser state '", key, "' does not fit this optimiser (", opt.param_groups().size(),
             " parameter groups; changed train.lr_mult / train.decay_mult or model?): ", e.what_without_backtrace());
  }
}

}  // namespace sw
