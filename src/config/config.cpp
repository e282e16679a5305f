#include "config/config.h"

#include <filesystem>
#include <fstream>
#include <functional>
#include <sstream>

namespace sw {
namespace fs = std::filesystem;

namespace {

std::string mark_text(const std::string& file, const YAML::Mark& m) {
  if (m.line < 0) return file;
  return file + ":" + std::to_string(m.line + 1);
}

/// Record the origin of every key of `node` (recursively) under `prefix`.
void record_origins(const YAML::Node& node, const std::string& prefix, const std::string& file,
                    cfg::Origins& origins) {
  if (!node.IsMap()) return;
  for (auto it = node.begin(); it != node.end(); ++it) {
    const std::string key = prefix.empty() ? it->first.Scalar() : prefix + "." + it->first.Scalar();
    origins[key] = mark_text(file, it->first.Mark());
    record_origins(it->second, key, file, origins);
  }
}

/// Deep merge: mappings merge key by key, anything else replaces.
void merge_into(YAML::Node dst, const YAML::Node& src) {
  for (auto it = src.begin(); it != src.end(); ++it) {
    const std::string key = it->first.Scalar();
    YAML::Node existing = dst[key];
    if (existing && existing.IsMap() && it->second.IsMap()) {
      merge_into(existing, it->second);
    } else {
      dst[key] = YAML::Clone(it->second);
    }
  }
}

MergedYaml load_recursive(const fs::path& path, std::vector<fs::path>& stack, const std::string& included_from) {
  std::error_code ec;
  if (!fs::exists(path, ec)) {
    SW_THROW(ConfigError, included_from.empty() ? "" : included_from + ": ", "config file not found: ", path.string());
  }
  const fs::path canon = fs::canonical(path);
  for (const auto& p : stack) {
    if (p == canon) {
      std::string chain;
      for (const auto& q : stack) chain += q.string() + " -> ";
      SW_THROW(ConfigError, "cyclic _base_ chain: ", chain, canon.string());
    }
  }
  YAML::Node node;
  try {
    node = YAML::LoadFile(path.string());
  } catch (const YAML::Exception& e) {
    SW_THROW(ConfigError, mark_text(path.string(), e.mark), ": malformed YAML: ", e.msg);
  }
  if (node.IsNull()) node = YAML::Node(YAML::NodeType::Map);
  if (!node.IsMap()) SW_THROW(ConfigError, path.string(), ": the top level of a config file must be a mapping");

  stack.push_back(canon);
  MergedYaml merged{YAML::Node(YAML::NodeType::Map), {}};
  if (YAML::Node bases = node["_base_"]) {
    std::vector<std::string> list;
    if (bases.IsScalar()) {
      list.push_back(bases.Scalar());
    } else if (bases.IsSequence()) {
      for (const auto& b : bases) {
        if (!b.IsScalar()) SW_THROW(ConfigError, mark_text(path.string(), b.Mark()), ": _base_ entries must be file names");
        list.push_back(b.Scalar());
      }
    } else {
      SW_THROW(ConfigError, mark_text(path.string(), bases.Mark()), ": _base_ must be a file name or a list of them");
    }
    for (const auto& b : list) {
      MergedYaml base = load_recursive(path.parent_path() / b, stack, mark_text(path.string(), bases.Mark()));
      merge_into(merged.root, base.root);
      for (auto& [k, v] : base.origins) merged.origins[k] = v;
    }
    node.remove("_base_");
  }
  stack.pop_back();
  merge_into(merged.root, node);
  record_origins(node, "", path.string(), merged.origins);
  return merged;
}

}  // namespace

MergedYaml load_yaml_with_bases(const std::string& path) {
  std::vector<fs::path> stack;
  return load_recursive(path, stack, "");
}

void apply_overrides(MergedYaml& merged, const std::vector<std::string>& overrides) {
  for (const auto& ov : overrides) {
    const auto eq = ov.find('=');
    if (eq == std::string::npos || eq == 0)
      SW_THROW(ConfigError, "--set ", ov, ": expected key.path=value");
    const std::string key = ov.substr(0, eq);
    const std::string text = ov.substr(eq + 1);
    YAML::Node value;
    try {
      value = YAML::Load(text);
    } catch (const YAML::Exception& e) {
      SW_THROW(ConfigError, "--set ", ov, ": value is not valid YAML: ", e.msg);
    }
    if (text.empty() || value.IsNull()) SW_THROW(ConfigError, "--set ", ov, ": empty value");
    const auto parts = split(key, '.');
    YAML::Node cur = merged.root;
    std::string path;
    for (size_t i = 0; i < parts.size(); ++i) {
      if (parts[i].empty()) SW_THROW(ConfigError, "--set ", ov, ": empty key component");
      path = path.empty() ? parts[i] : path + "." + parts[i];
      if (i + 1 == parts.size()) {
        cur[parts[i]] = value;
      } else {
        YAML::Node next = cur[parts[i]];
        if (!next || next.IsNull()) {
          cur[parts[i]] = YAML::Node(YAML::NodeType::Map);
          next = cur[parts[i]];
        } else if (!next.IsMap()) {
          SW_THROW(ConfigError, "--set ", ov, ": '", path, "' is a value, not a section");
        }
        cur.reset(next);
      }
      merged.origins[path] = "--set " + ov;
    }
  }
}

Config decode_config(const MergedYaml& merged) {
  Config c;
  cfg::Decoder d(merged.root, "", merged.origins);
  c.visit(d);
  d.finish();
  d.throw_if_issues();  // every problem of the tree in one message
  return c;
}

Config load_config(const std::vector<std::string>& paths, const std::vector<std::string>& overrides) {
  MergedYaml merged{YAML::Node(YAML::NodeType::Map), {}};
  for (const auto& path : paths) {
    if (path.empty()) continue;
    MergedYaml layer = load_yaml_with_bases(path);
    merge_into(merged.root, layer.root);
    for (auto& [k, v] : layer.origins) merged.origins[k] = v;
  }
  apply_overrides(merged, overrides);
  return decode_config(merged);
}

Config load_config(const std::string& path, const std::vector<std::string>& overrides) {
  return load_config(std::vector<std::string>{path}, overrides);
}

Config config_from_yaml_text(const std::string& text, const std::string& origin) {
  MergedYaml merged;
  try {
    merged.root = YAML::Load(text);
  } catch (const YAML::Exception& e) {
    SW_THROW(ConfigError, mark_text(origin, e.mark), ": malformed YAML: ", e.msg);
  }
  if (merged.root.IsNull()) merged.root = YAML::Node(YAML::NodeType::Map);
  record_origins(merged.root, "", origin, merged.origins);
  return decode_config(merged);
}

std::string to_yaml(const Config& c) {
  YAML::Node root(YAML::NodeType::Map);
  cfg::Encoder e(root);
  const_cast<Config&>(c).visit(e);
  YAML::Emitter out;
  out << root;
  return std::string(out.c_str()) + "\n";
}

std::string config_hash(const Config& c) { return fnv1a_hex(to_yaml(c)).substr(0, 12); }

std::string config_reference_markdown() {
  Config c;
  std::vector<cfg::KeyDoc> docs;
  cfg::Documenter d(docs);
  c.visit(d);
  std::ostringstream md;
  md << "# Configuration reference\n\n"
     << "Generated by `sparseworld config docs` from the schema in `src/*/*_config.h`; a test keeps this file in\n"
     << "sync. Defaults are the paper's main configuration (the authors' `sparseworld-traj-finetune.py`).\n"
     << "Keys marked [compat] switch between the authors' released code (default) and the paper's formulation;\n"
     << "`configs/variants/paper.yaml` switches all of them to the paper.\n\n"
     << "Files may inherit with `_base_: [a.yaml, b.yaml]` (relative paths, deep merge, later wins) and any key can\n"
     << "be overridden on the command line with `--set section.key=value` (lists as `[1,2,3]`).\n";
  for (const auto& k : docs) {
    if (k.is_section) {
      md << "\n## `" << k.key << "`\n\n" << k.help << "\n\n| key | type | default | allowed | meaning |\n|---|---|---|---|---|\n";
      continue;
    }
    if (k.key.find('.') == std::string::npos && &k == &docs.front())
      md << "\n## top level\n\n| key | type | default | allowed | meaning |\n|---|---|---|---|---|\n";
    std::string def = k.default_value;
    md << "| `" << k.key << "` | " << k.type << " | `" << def << "` | " << k.constraint << " | " << k.help << " |\n";
  }
  return md.str();
}

}  // namespace sw
