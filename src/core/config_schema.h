// Typed configuration schema: every config struct lists its keys once, in a visit() method,
//
//   template <class V> void visit(V& v) {
//     v.field("num_layers", num_layers, "decoder layers", cfg::between(1, 32));
//     v.choice("pairing", pairing, "level-weight pairing (docs/model.md §4.2 step 6)");  // an enum (core/choice.h)
//     v.section("decoder", decoder, "Range-Adaptive Perception decoder");
//   }
//
// and the same list drives decoding from YAML (type and range checks, unknown keys with "did you mean"),
// encoding back to YAML (the resolved config of a run and of every checkpoint) and docs/config.md.
// A struct may also define `void validate(const std::string& path) const` for cross-field checks; it is
// called after the struct is decoded and should throw with SW_THROW(sw::ConfigError, ...).
#pragma once
#include <yaml-cpp/yaml.h>

#include <cmath>
#include <cstdint>
#include <limits>
#include <map>
#include <string>
#include <type_traits>
#include <vector>

#include "core/choice.h"
#include "core/error.h"
#include "core/strings.h"

namespace sw::cfg {

/// Inclusive numeric bounds of a field (applied to every element of a list field).
struct Bounds {
  double lo = -std::numeric_limits<double>::infinity();
  double hi = std::numeric_limits<double>::infinity();
  bool any() const { return std::isfinite(lo) || std::isfinite(hi); }
};
inline Bounds between(double lo, double hi) { return {lo, hi}; }
inline Bounds at_least(double lo) { return {lo, std::numeric_limits<double>::infinity()}; }
inline Bounds positive() { return {std::numeric_limits<double>::min(), std::numeric_limits<double>::infinity()}; }

/// The bounds as a person reads them: "> 0", ">= 0", "<= 4", "[0, 1]" (positive()'s lower bound, the smallest
/// double, reads as an exclusive 0).
std::string bounds_text(Bounds b);

/// Where each dotted key of a merged YAML tree came from ("configs/tiny.yaml:12" or "--set").
using Origins = std::map<std::string, std::string>;

// ---- type names and scalar conversion ---------------------------------------------------------
template <class T> struct IsVector : std::false_type {};
template <class T> struct IsVector<std::vector<T>> : std::true_type {};

inline std::string type_name_of(const bool&) { return "bool"; }
inline std::string type_name_of(const int64_t&) { return "int"; }
inline std::string type_name_of(const int&) { return "int"; }
inline std::string type_name_of(const double&) { return "float"; }
inline std::string type_name_of(const std::string&) { return "string"; }
template <class T> std::string type_name_of(const std::vector<T>&) { return "list[" + type_name_of(T{}) + "]"; }
template <class T> std::string type_name() { return type_name_of(T{}); }

/// Parse one YAML scalar text strictly; false when the text is not a value of type T.
bool parse_scalar(const std::string& text, bool& out);
bool parse_scalar(const std::string& text, int64_t& out);
bool parse_scalar(const std::string& text, int& out);
bool parse_scalar(const std::string& text, double& out);
bool parse_scalar(const std::string& text, std::string& out);

std::string scalar_text(bool v);
std::string scalar_text(int64_t v);
std::string scalar_text(int v);
std::string scalar_text(double v);
std::string scalar_text(const std::string& v);

template <class T> std::string value_text(const T& v) { return scalar_text(v); }
template <class T> std::string value_text(const std::vector<T>& v) {
  std::vector<std::string> parts;
  for (const auto& x : v) parts.push_back(scalar_text(x));
  return "[" + join(parts, ", ") + "]";
}

template <class T> double as_number(const T& v) {
  if constexpr (std::is_arithmetic_v<T> && !std::is_same_v<T, bool>) return static_cast<double>(v);
  else return 0.0;
}

// detection of an optional validate(path) member
template <class S, class = void> struct HasValidate : std::false_type {};
template <class S>
struct HasValidate<S, std::void_t<decltype(std::declval<const S&>().validate(std::string()))>> : std::true_type {};

// ---- decoding ---------------------------------------------------------------------------------
/// One problem found while decoding: where the key came from ("configs/tiny.yaml:12", "--set k=v" or "") and
/// the message ("config key 'model.dropout': ...").
struct Issue {
  std::string origin, message;
};

/// Decodes a mapping into a struct. A bad key does not stop the decoding: every problem of the tree is collected
/// (sections whose keys failed skip their cross-field validate()), and throw_if_issues() reports them all at once.
class Decoder {
 public:
  /// `issues`: where nested decoders collect; null for a top-level decoder (it keeps its own list).
  Decoder(const YAML::Node& node, std::string prefix, const Origins& origins, std::vector<Issue>* issues = nullptr)
      : node_(node), prefix_(std::move(prefix)), origins_(origins), issues_(issues ? issues : &own_issues_) {}
  Decoder(const Decoder&) = delete;
  Decoder& operator=(const Decoder&) = delete;

  template <class T>
  void field(const char* key, T& value, const char* help, Bounds bounds = {}) {
    known_.emplace_back(key);
    const YAML::Node n = lookup(key);
    if (!n) return;
    try {
      T tmp = value;
      decode(n, tmp, full(key));
      check_bounds(tmp, bounds, full(key));
      value = std::move(tmp);
    } catch (const Rejected&) {
    }
  }

  /// A mode key: decoded into the enum E by its table of names (core/choice.h).
  template <class E>
  void choice(const char* key, E& value, const char* help) {
    known_.emplace_back(key);
    const YAML::Node n = lookup(key);
    if (!n) return;
    try {
      std::string tmp;
      decode(n, tmp, full(key));
      if (const auto v = choice_value<E>(tmp)) {
        value = *v;
        return;
      }
      const std::vector<std::string> choices = choice_names<E>();
      std::string hint = closest_match(tmp, choices);
      fail(full(key), "'" + tmp + "' is not one of {" + join(choices, ", ") + "}" +
                          (hint.empty() ? "" : "; did you mean '" + hint + "'?"));
    } catch (const Rejected&) {
    }
  }

  template <class S>
  void section(const char* key, S& sub, const char* help) {
    known_.emplace_back(key);
    const YAML::Node n = lookup(key);
    const size_t before = issues_->size();
    if (n && !n.IsNull()) {
      if (!n.IsMap()) {
        record(full(key), "expected a mapping (section), got " + describe(n));
        return;
      }
      Decoder d(n, full(key), origins_, issues_);
      sub.visit(d);
      d.finish();
    }
    // cross-field checks only on a section whose keys all decoded (else they report the defaults kept)
    if constexpr (HasValidate<S>::value) {
      if (issues_->size() == before) {
        try {
          sub.validate(full(key));
        } catch (const ConfigError& e) {
          record_message(e.what());
        }
      }
    }
  }

  /// Record keys of this mapping that the schema does not know.
  void finish();

  /// Throw one ConfigError listing every collected issue (in file and line order), if there are any.
  void throw_if_issues() const;

  const std::vector<Issue>& issues() const { return *issues_; }

  /// Record a ConfigError naming the origin (file:line or --set), the key and the problem, and abandon the key
  /// being decoded.
  [[noreturn]] void fail(const std::string& key, const std::string& what);

 private:
  struct Rejected {};  ///< thrown by fail() to abandon one key; caught in field() and choice()

  void record(const std::string& key, const std::string& what);
  /// A message of the form "config key 'a.b': ..." (as validate() throws it), with the origin of a.b.
  void record_message(const std::string& message);
  std::string origin_of(const std::string& key) const;

  /// The value under `key`, or an invalid node (operator! true) when absent; never inserts.
  YAML::Node lookup(const char* key) const {
    if (node_ && node_.IsMap())
      for (auto it = node_.begin(); it != node_.end(); ++it)
        if (it->first.Scalar() == key) return it->second;
    static const YAML::Node empty(YAML::NodeType::Map);
    return empty["absent"];
  }
  std::string full(const char* key) const { return prefix_.empty() ? key : prefix_ + "." + key; }
  static std::string describe(const YAML::Node& n);

  template <class T>
  void decode(const YAML::Node& n, T& out, const std::string& key) {
    if constexpr (IsVector<T>::value) {
      if (!n.IsSequence()) fail(key, "expected " + type_name<T>() + ", got " + describe(n));
      T tmp;
      for (size_t i = 0; i < n.size(); ++i) {
        typename T::value_type x{};
        if (!n[i].IsScalar() || !parse_scalar(n[i].Scalar(), x))
          fail(key, "element " + std::to_string(i) + ": expected " + type_name<typename T::value_type>() +
                        ", got " + describe(n[i]));
        tmp.push_back(x);
      }
      out = std::move(tmp);
    } else {
      T tmp{};
      if (!n.IsScalar() || !parse_scalar(n.Scalar(), tmp))
        fail(key, "expected " + type_name<T>() + ", got " + describe(n));
      out = std::move(tmp);
    }
  }

  template <class T>
  void check_bounds(const T& value, Bounds b, const std::string& key) {
    if (!b.any()) return;
    if constexpr (IsVector<T>::value) {
      for (size_t i = 0; i < value.size(); ++i) check_one(as_number(value[i]), b, key + "[" + std::to_string(i) + "]");
    } else {
      check_one(as_number(value), b, key);
    }
  }
  void check_one(double v, Bounds b, const std::string& key);

  YAML::Node node_;
  std::string prefix_;
  const Origins& origins_;
  std::vector<Issue> own_issues_;
  std::vector<Issue>* issues_;
  std::vector<std::string> known_;
};

// ---- encoding ---------------------------------------------------------------------------------
/// Builds an ordered YAML tree of the current values (schema order).
class Encoder {
 public:
  explicit Encoder(YAML::Node node) : node_(std::move(node)) {}
  template <class T>
  void field(const char* key, const T& value, const char* help, Bounds = {}) {
    node_[key] = YAML::Load(value_text(value));
  }
  template <class E>
  void choice(const char* key, const E& value, const char*) {
    node_[key] = choice_name(value);
  }
  template <class S>
  void section(const char* key, S& sub, const char* help) {
    YAML::Node child(YAML::NodeType::Map);
    Encoder e(child);
    sub.visit(e);
    node_[key] = child;
  }

 private:
  YAML::Node node_;
};

// ---- documentation ----------------------------------------------------------------------------
struct KeyDoc {
  std::string key, type, default_value, help, constraint;
  bool is_section = false;
};

class Documenter {
 public:
  explicit Documenter(std::vector<KeyDoc>& out, std::string prefix = "") : out_(out), prefix_(std::move(prefix)) {}
  template <class T>
  void field(const char* key, const T& value, const char* help, Bounds b = {}) {
    out_.push_back({full(key), type_name<T>(), value_text(value), help, b.any() ? bounds_text(b) : std::string()});
  }
  template <class E>
  void choice(const char* key, const E& value, const char* help) {
    out_.push_back({full(key), "choice", choice_name(value), help, "{" + join(choice_names<E>(), ", ") + "}"});
  }
  template <class S>
  void section(const char* key, S& sub, const char* help) {
    out_.push_back({full(key), "section", "", help, "", true});
    Documenter d(out_, full(key));
    sub.visit(d);
  }

 private:
  std::string full(const char* key) const { return prefix_.empty() ? key : prefix_ + "." + key; }
  std::vector<KeyDoc>& out_;
  std::string prefix_;
};

}  // namespace sw::cfg
