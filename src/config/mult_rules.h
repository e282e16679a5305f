// "substring=factor" rules of `train.lr_mult` / `train.decay_mult` (parameter groups, train/param_groups.h).
// Header-only and free of LibTorch: the config schema validates them when a config is loaded.
#pragma once
#include <cmath>
#include <set>
#include <string>
#include <vector>

#include "core/config_schema.h"
#include "core/error.h"

namespace sw {

/// One rule.
struct MultRule {
  std::string key;      ///< matched against the parameter name: a substring, as in mmcv's custom_keys, or, when it
                        ///< starts with '^', a prefix ("^cls_branch" is the forecasting head, not the decoder's)
  double factor = 1.0;  ///< >= 0
};

/// Parse "substring=factor" entries; `config_key` names the list in errors ("train.lr_mult").
/// Throws ConfigError on a missing '=', an empty substring, a factor that is not a non-negative number, or a
/// substring given twice.
inline std::vector<MultRule> parse_mult_rules(const std::vector<std::string>& entries, const std::string& config_key) {
  std::vector<MultRule> out;
  std::set<std::string> seen;
  for (size_t i = 0; i < entries.size(); ++i) {
    const std::string& e = entries[i];
    const auto where = [&] { return "config key '" + config_key + "' element " + std::to_string(i) + " '" + e + "'"; };
    const size_t eq = e.rfind('=');
    if (eq == std::string::npos) SW_THROW(ConfigError, where(), ": expected 'substring=factor'");
    MultRule r;
    r.key = e.substr(0, eq);
    if (r.key.empty() || r.key == "^") SW_THROW(ConfigError, where(), ": the parameter-name substring is empty");
    if (!cfg::parse_scalar(e.substr(eq + 1), r.factor) || !std::isfinite(r.factor) || r.factor < 0)
      SW_THROW(ConfigError, where(), ": the factor must be a non-negative number");
    if (!seen.insert(r.key).second) SW_THROW(ConfigError, where(), ": '", r.key, "' is given twice");
    out.push_back(std::move(r));
  }
  return out;
}

/// Whether rule key `key` matches parameter name `name` (substring, or prefix for a leading '^').
inline bool mult_rule_matches(const std::string& key, const std::string& name) {
  if (!key.empty() && key[0] == '^') return name.compare(0, key.size() - 1, key, 1, std::string::npos) == 0;
  return name.find(key) != std::string::npos;
}

/// Index of the longest rule key matching `name`, or -1 when none does; equal lengths go to the rule listed
/// first.
inline int mult_rule_index(const std::string& name, const std::vector<MultRule>& rules) {
  int best = -1;
  for (size_t i = 0; i < rules.size(); ++i)
    if (mult_rule_matches(rules[i].key, name) &&
        (best < 0 || rules[i].key.size() > rules[static_cast<size_t>(best)].key.size()))
      best = static_cast<int>(i);
  return best;
}

/// The factor of that rule (1 when none matches).
inline double mult_for(const std::string& name, const std::vector<MultRule>& rules) {
  const int i = mult_rule_index(name, rules);
  return i < 0 ? 1.0 : rules[static_cast<size_t>(i)].factor;
}

}  // namespace sw
