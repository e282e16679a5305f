#include "core/config_schema.h"

#include <algorithm>
#include <cerrno>
#include <charconv>
#include <cstdlib>

namespace sw::cfg {

bool parse_scalar(const std::string& text, bool& out) {
  if (text == "true" || text == "True" || text == "TRUE") return out = true, true;
  if (text == "false" || text == "False" || text == "FALSE") return out = false, true;
  return false;
}

bool parse_scalar(const std::string& text, int64_t& out) {
  if (text.empty()) return false;
  const char* b = text.data();
  const char* e = b + text.size();
  if (*b == '+') ++b;
  auto [p, ec] = std::from_chars(b, e, out);
  return ec == std::errc() && p == e;
}

bool parse_scalar(const std::string& text, int& out) {
  int64_t v = 0;
  if (!parse_scalar(text, v) || v < std::numeric_limits<int>::min() || v > std::numeric_limits<int>::max())
    return false;
  out = static_cast<int>(v);
  return true;
}

bool parse_scalar(const std::string& text, double& out) {
  if (text.empty()) return false;
  if (text == ".inf" || text == "inf") return out = std::numeric_limits<double>::infinity(), true;
  if (text == "-.inf" || text == "-inf") return out = -std::numeric_limits<double>::infinity(), true;
  char* end = nullptr;
  errno = 0;
  double v = std::strtod(text.c_str(), &end);
  if (end != text.c_str() + text.size() || errno == ERANGE || std::isnan(v)) return false;
  // reject hex floats and words strtod accepts ("nan", "infinity") that YAML would not read as numbers
  for (char c : text)
    if (!(std::isdigit(static_cast<unsigned char>(c)) || c == '.' || c == 'e' || c == 'E' || c == '-' || c == '+'))
      return false;
  out = v;
  return true;
}

bool parse_scalar(const std::string& text, std::string& out) {
  out = text;
  return true;
}

std::string scalar_text(bool v) { return v ? "true" : "false"; }
std::string scalar_text(int64_t v) { return std::to_string(v); }
std::string scalar_text(int v) { return std::to_string(v); }
std::string scalar_text(double v) { return format_double(v); }
std::string scalar_text(const std::string& v) {
  // quote so that YAML reads it back as the same string (empty, numeric-looking or special text)
  YAML::Emitter e;
  e << YAML::DoubleQuoted << v;
  return e.c_str();
}

std::string Decoder::describe(const YAML::Node& n) {
  if (!n || n.IsNull()) return "nothing (null)";
  if (n.IsScalar()) return "'" + n.Scalar() + "'";
  if (n.IsSequence()) return "a list";
  return "a mapping";
}

std::string bounds_text(Bounds b) {
  // positive() is bounded below by the smallest positive double: "> 0", not "[2.2e-308, ...]"
  const bool above_zero = b.lo > 0 && b.lo <= std::numeric_limits<double>::min();
  const bool has_lo = std::isfinite(b.lo), has_hi = std::isfinite(b.hi);
  if (has_lo && has_hi)
    return (above_zero ? "(0" : "[" + readable_number(b.lo)) + ", " + readable_number(b.hi) + "]";
  if (has_lo) return above_zero ? "> 0" : ">= " + readable_number(b.lo);
  if (has_hi) return "<= " + readable_number(b.hi);
  return "";
}

std::string Decoder::origin_of(const std::string& key) const {
  // the deepest recorded origin at or above the key ("model.num_refines[2]" -> "model.num_refines")
  std::string k = key.substr(0, key.find('['));
  while (true) {
    auto it = origins_.find(k);
    if (it != origins_.end()) return it->second;
    auto dot = k.rfind('.');
    if (dot == std::string::npos) return "";
    k = k.substr(0, dot);
  }
}

void Decoder::record(const std::string& key, const std::string& what) {
  issues_->push_back({origin_of(key), "config key '" + key + "': " + what});
}

void Decoder::record_message(const std::string& message) {
  static const std::string lead = "config key '";
  std::string origin;
  if (message.rfind(lead, 0) == 0) {
    const size_t end = message.find('\'', lead.size());
    if (end != std::string::npos) origin = origin_of(message.substr(lead.size(), end - lead.size()));
  }
  issues_->push_back({origin, message});
}

void Decoder::fail(const std::string& key, const std::string& what) {
  record(key, what);
  throw Rejected{};
}

void Decoder::check_one(double v, Bounds b, const std::string& key) {
  if (v < b.lo || v > b.hi) {
    const std::string range = bounds_text(b);
    fail(key, "value " + readable_number(v) + " is out of range: must be " +
                  (range[0] == '[' || range[0] == '(' ? "in " + range : range));
  }
}

void Decoder::finish() {
  if (!node_ || !node_.IsMap()) return;
  for (auto it = node_.begin(); it != node_.end(); ++it) {
    const std::string key = it->first.Scalar();
    bool found = false;
    for (const auto& k : known_) found = found || (k == key);
    if (found) continue;
    std::string hint = closest_match(key, known_);
    const std::string value = it->second.IsScalar() ? " (value " + describe(it->second) + ")" : std::string();
    record(full(key.c_str()),
           "unknown key" + value + (hint.empty() ? std::string() : "; did you mean '" + full(hint.c_str()) + "'?"));
  }
}

void Decoder::throw_if_issues() const {
  if (issues_->empty()) return;
  // order: file errors grouped by file (first file first) and sorted by line, then --set overrides as given,
  // then issues without an origin
  struct Key {
    int kind;  // 0 file:line, 1 --set, 2 none
    size_t file;
    long line;
  };
  std::vector<std::string> files;
  std::vector<Key> keys;
  for (const auto& is : *issues_) {
    Key k{2, 0, 0};
    if (is.origin.rfind("--set", 0) == 0) {
      k.kind = 1;
    } else if (!is.origin.empty()) {
      std::string file = is.origin;
      const size_t colon = is.origin.rfind(':');
      if (colon != std::string::npos && colon + 1 < is.origin.size() &&
          is.origin.find_first_not_of("0123456789", colon + 1) == std::string::npos) {
        file = is.origin.substr(0, colon);
        k.line = std::stol(is.origin.substr(colon + 1));
      }
      k.kind = 0;
      k.file = static_cast<size_t>(std::find(files.begin(), files.end(), file) - files.begin());
      if (k.file == files.size()) files.push_back(file);
    }
    keys.push_back(k);
  }
  std::vector<size_t> order(issues_->size());
  for (size_t i = 0; i < order.size(); ++i) order[i] = i;
  std::stable_sort(order.begin(), order.end(), [&](size_t a, size_t b) {
    const Key &x = keys[a], &y = keys[b];
    if (x.kind != y.kind) return x.kind < y.kind;
    if (x.kind != 0) return false;
    return x.file != y.file ? x.file < y.file : x.line < y.line;
  });
  auto line_of = [&](size_t i) {
    const Issue& is = (*issues_)[i];
    return is.origin.empty() ? is.message : is.origin + ": " + is.message;
  };
  if (order.size() == 1) SW_THROW(ConfigError, line_of(order[0]));
  std::string text = std::to_string(order.size()) + " errors in the configuration:";
  for (size_t i : order) text += "\n  " + line_of(i);
  SW_THROW(ConfigError, text);
}

}  // namespace sw::cfg
