// The one typed configuration of a run: YAML files with `_base_` inheritance and dotted command-line
// overrides, decoded into these structs (schema in each area's *_config.h).
#pragma once
#include <string>
#include <vector>

#include "core/config_schema.h"
#include "data/data_config.h"
#include "eval/eval_config.h"
#include "models/model_config.h"
#include "config/train_config.h"

namespace sw {

struct Config {
  std::string work_dir = "work_dirs/default";  ///< run folder: log, resolved config, checkpoints
  int64_t seed = 17;
  ModelConfig model;
  DataConfig data;
  TrainConfig train;
  EvalConfig eval;

  template <class V> void visit(V& v) {
    v.field("work_dir", work_dir, "run folder (log.txt, config.yaml, checkpoints)");
    v.field("seed", seed, "random seed", cfg::at_least(0));
    v.section("model", model, "network (docs/model.md §2-§5)");
    v.section("data", data, "dataset and input pipeline (docs/data-eval.md §1-§4)");
    v.section("train", train, "optimisation, losses and scheduling (docs/model.md §6-§8)");
    v.section("eval", eval, "inference post-processing and metrics (docs/model.md §9, docs/data-eval.md §5)");
  }
};

/// A YAML tree merged from a file and its bases, with the origin of every key.
struct MergedYaml {
  YAML::Node root;
  cfg::Origins origins;
};

/// Load `path` and its `_base_` files (paths relative to the including file; a list merges in order,
/// later wins; the file itself wins over its bases). Throws ConfigError on a missing file, a cycle or
/// malformed YAML.
MergedYaml load_yaml_with_bases(const std::string& path);

/// Apply "a.b.c=value" overrides (value parsed as YAML: scalars and [lists]).
void apply_overrides(MergedYaml& merged, const std::vector<std::string>& overrides);

/// Decode a merged tree into a Config (type, range and unknown-key checks). Throws one ConfigError listing every
/// problem of the tree, each with its file:line (or --set), key and value, in file and line order.
Config decode_config(const MergedYaml& merged);

/// load_yaml_with_bases + apply_overrides + decode_config. `path` may be empty (pure defaults).
Config load_config(const std::string& path, const std::vector<std::string>& overrides = {});

/// Several files merged left to right (an overlay such as configs/variants/paper.yaml goes last).
Config load_config(const std::vector<std::string>& paths, const std::vector<std::string>& overrides = {});

/// Parse a resolved YAML text (e.g. the copy embedded in a checkpoint).
Config config_from_yaml_text(const std::string& text, const std::string& origin);

/// The resolved config as YAML text, in schema order.
std::string to_yaml(const Config& c);

/// Stable short hash of the resolved config (printed with every table of results).
std::string config_hash(const Config& c);

/// Every key with type, default and help, as a Markdown document (docs/config.md).
std::string config_reference_markdown();

}  // namespace sw
