// The mode keys of the configuration as enums (docs/config.md lists them as "choice"). Each enum is declared
// once, next to the module that acts on it, with one table of its YAML spellings:
//
//   enum class DistanceBias { kUnsquared, kSquared };
//   template <> struct ChoiceNames<DistanceBias> {
//     static constexpr Named<DistanceBias> list[] = {{DistanceBias::kUnsquared, "unsquared"},
//                                                    {DistanceBias::kSquared, "squared"}};
//   };
//
// The schema (core/config_schema.h) decodes, encodes and documents the key from that table, so a module
// receives a value that is valid by construction and never compares strings.
#pragma once
#include <optional>
#include <ostream>
#include <string>
#include <vector>

#include "core/error.h"
#include "core/strings.h"

namespace sw {

template <class E>
struct Named {
  E value;
  const char* name;
};

/// Specialised next to each mode enum: `static constexpr Named<E> list[]`, in the order the docs list them.
template <class E>
struct ChoiceNames;

/// The YAML spelling of `value` ("?" for a value outside the table).
template <class E>
const char* choice_name(E value) {
  for (const auto& n : ChoiceNames<E>::list)
    if (n.value == value) return n.name;
  return "?";
}

/// The value spelt `name`, or nullopt.
template <class E>
std::optional<E> choice_value(const std::string& name) {
  for (const auto& n : ChoiceNames<E>::list)
    if (name == n.name) return n.value;
  return std::nullopt;
}

/// Every spelling, in table order.
template <class E>
std::vector<std::string> choice_names() {
  std::vector<std::string> out;
  for (const auto& n : ChoiceNames<E>::list) out.emplace_back(n.name);
  return out;
}

/// The value spelt `name`; otherwise throws ConfigError "<what>: 'x' is not one of {a, b}; did you mean 'a'?"
/// (`what` names the key or option, e.g. "train.scheduling" or "--mode").
template <class E>
E parse_choice(const std::string& name, const std::string& what) {
  if (const auto v = choice_value<E>(name)) return *v;
  const std::vector<std::string> names = choice_names<E>();
  const std::string hint = closest_match(name, names);
  SW_THROW(ConfigError, what, ": '", name, "' is not one of {", join(names, ", "), "}",
           hint.empty() ? std::string() : "; did you mean '" + hint + "'?");
}

}  // namespace sw
