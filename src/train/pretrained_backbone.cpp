#include "train/pretrained_backbone.h"

#include <torch/torch.h>

#include <filesystem>
#include <map>
#include <sstream>
#include <vector>

#include "core/error.h"
#include "models/reference_names.h"
#include "io/checkpoint_file.h"

namespace sw {

namespace {

/// Backbone tensors by name (parameters and buffers), as the module names them.
std::map<std::string, torch::Tensor> backbone_tensors(ResNetImpl& m) {
  std::map<std::string, torch::Tensor> out;
  for (auto& p : m.named_parameters(true)) out[p.key()] = p.value();
  for (auto& b : m.named_buffers(true)) out[b.key()] = b.value();
  return out;
}

/// Copies `source` (backbone name -> tensor) into `dst` after checking all of them; throws listing every problem.
void copy_all(const std::map<std::string, torch::Tensor>& dst, const std::map<std::string, torch::Tensor>& source,
              const std::string& path) {
  std::vector<std::string> problems;
  for (const auto& [name, t] : dst) {
    auto it = source.find(name);
    if (it == source.end()) {
      problems.push_back("missing " + name);
    } else if (it->second.sizes() != t.sizes()) {
      std::ostringstream os;
      os << name << ": file shape " << it->second.sizes() << " vs backbone " << t.sizes();
      problems.push_back(os.str());
    }
  }
  if (!problems.empty()) {
    std::ostringstream os;
    for (size_t i = 0; i < problems.size() && i < 12; ++i) os << "\n  " << problems[i];
    if (problems.size() > 12) os << "\n  ... (" << problems.size() << " in all)";
    SW_THROW(DataError, "model.backbone.pretrained '", path, "': ", problems.size(),
             " backbone tensors do not fit (is model.backbone.depth the file's?):", os.str());
  }
  torch::NoGradGuard ng;
  for (const auto& [name, t] : dst) {
    torch::Tensor d = t;  // shares storage with the module's tensor
    d.copy_(source.at(name));
  }
}

}  // namespace

PretrainedBackboneReport load_pretrained_backbone(ResNetImpl& backbone, const std::string& path) {
  SW_CHECK_DATA(std::filesystem::exists(path), "model.backbone.pretrained: file '", path, "' does not exist");
  const auto dst = backbone_tensors(backbone);
  PretrainedBackboneReport rep;
  // a sparseworld checkpoint is a LibTorch archive; a torch.save'd dict is a pickle: try the archive first
  bool is_checkpoint = false;
  std::map<std::string, torch::Tensor> source;
  try {
    CheckpointReader r(path);
    is_checkpoint = true;
    for (const auto& [name, t] : dst) {
      const std::string key = "model/img_backbone." + name;
      if (r.has(key)) source[name] = r.tensor(key);
    }
    SW_CHECK_DATA(!source.empty(), "model.backbone.pretrained '", path,
                  "' is a sparseworld checkpoint without image-backbone tensors (model/img_backbone.*)");
    rep.format = "checkpoint";
  } catch (const DataError&) {
    if (is_checkpoint) throw;
  }
  if (!is_checkpoint) {
    const auto state = read_reference_state_file(path);  // throws DataError naming the file when it is neither
    rep.format = "state_dict";
    for (const auto& [raw, t] : state) {
      std::string name = raw;
      for (const char* prefix : {"img_backbone.", "backbone.", "module."})
        if (name.rfind(prefix, 0) == 0) name = name.substr(std::string(prefix).size());
      if (dst.count(name))
        source[name] = t;
      else
        ++rep.ignored;
    }
  }
  copy_all(dst, source, path);
  rep.loaded = static_cast<int64_t>(dst.size());
  return rep;
}

}  // namespace sw
