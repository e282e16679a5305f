#include "models/reference_names.h"

#include <fstream>
#include <iterator>
#include <set>

#include "core/error.h"

namespace sw {

namespace {
const std::string kDecoderOurs = "decoder_layers.";
const std::string kDecoderRef = "pts_bbox_head.transformer.decoder.decoder_layers.";
const std::string kHead = "pts_bbox_head.";
const std::set<std::string>& head_entries() {
  static const std::set<std::string> s = {"init_points.weight", "num_stamps_all", "pc_range",
                                          "scene_size",         "voxel_size",     "voxel_num"};
  return s;
}
bool starts_with(const std::string& s, const std::string& p) { return s.compare(0, p.size(), p) == 0; }
std::string shape_str(const torch::Tensor& t) {
  std::ostringstream os;
  os << t.sizes();
  return os.str();
}
}  // namespace

std::string to_reference_name(const std::string& ours) {
  if (starts_with(ours, kDecoderOurs)) return kDecoderRef + ours.substr(kDecoderOurs.size());
  if (head_entries().count(ours)) return kHead + ours;
  return ours;
}

std::string from_reference_name(const std::string& reference) {
  for (const auto& ign : ignored_reference_names())
    if (reference == ign) return "";
  if (starts_with(reference, kDecoderRef)) return kDecoderOurs + reference.substr(kDecoderRef.size());
  if (starts_with(reference, kHead)) {
    const auto rest = reference.substr(kHead.size());
    if (head_entries().count(rest)) return rest;
    SW_THROW(DataError, "reference checkpoint entry '", reference, "' has no counterpart in the model");
  }
  return reference;
}

const std::vector<std::string>& ignored_reference_names() {
  static const std::vector<std::string> v = {"semantic_loss.weight"};
  return v;
}

std::vector<std::pair<std::string, torch::Tensor>> named_state(const torch::nn::Module& module) {
  std::vector<std::pair<std::string, torch::Tensor>> out;
  for (const auto& p : module.named_parameters(true)) out.emplace_back(p.key(), p.value());
  for (const auto& b : module.named_buffers(true)) out.emplace_back(b.key(), b.value());
  return out;
}

std::map<std::string, torch::Tensor> read_tensor_dict_file(const std::string& path, const std::string& kind,
                                                           const std::string& expected) {
  std::ifstream f(path, std::ios::binary);
  if (!f) SW_THROW(DataError, "cannot open ", kind, " '", path, "'");
  std::vector<char> bytes((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
  torch::IValue v;
  try {
    v = torch::pickle_load(bytes);
  } catch (const std::exception& e) {
    SW_THROW(DataError, "'", path, "' is not ", expected, ": ", e.what());
  }
  if (!v.isGenericDict()) SW_THROW(DataError, "'", path, "' does not hold a {name: tensor} dict");
  std::map<std::string, torch::Tensor> out;
  for (const auto& kv : v.toGenericDict()) {
    if (!kv.key().isString() || !kv.value().isTensor())
      SW_THROW(DataError, "'", path, "': every entry must be name -> tensor");
    out[kv.key().toStringRef()] = kv.value().toTensor();
  }
  return out;
}

std::map<std::string, torch::Tensor> read_reference_state_file(const std::string& path) {
  return read_tensor_dict_file(path, "reference state file",
                               "a converted reference state (see scripts/convert_reference_checkpoint.py)");
}

ImportReport import_reference_state(torch::nn::Module& module, const std::map<std::string, torch::Tensor>& state) {
  std::map<std::string, torch::Tensor> ours;
  for (auto& [name, t] : named_state(module)) ours[name] = t;
  ImportReport report;
  std::set<std::string> seen;
  torch::NoGradGuard ng;
  for (const auto& [ref, src] : state) {
    const auto name = from_reference_name(ref);
    if (name.empty()) {
      report.ignored.push_back(ref);
      continue;
    }
    auto it = ours.find(name);
    if (it == ours.end())
      SW_THROW(DataError, "reference checkpoint entry '", ref, "' (our name '", name, "') does not exist in the model");
    auto& dst = it->second;
    if (dst.sizes() != src.sizes())
      SW_THROW(DataError, "reference checkpoint entry '", ref, "' has shape ", shape_str(src), ", the model's '", name,
               "' has ", shape_str(dst), " (different model config?)");
    dst.copy_(src.to(dst.device(), dst.scalar_type()));
    seen.insert(name);
    ++report.loaded;
  }
  for (const auto& [name, t] : ours)
    if (!seen.count(name)) report.missing.push_back(name);
  return report;
}

}  // namespace sw
