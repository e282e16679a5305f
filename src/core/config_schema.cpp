#include "core/config_schema.h"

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

void Decoder::fail(const std::string& key, const std::string& what) const {
  std::string origin;
  // the deepest recorded origin at or above the key
  std::string k = key;
  while (true) {
    auto it = origins_.find(k);
    if (it != origins_.end()) {
      origin = it->second;
      break;
    }
    auto dot = k.rfind('.');
    if (dot == std::string::npos) break;
    k = k.substr(0, dot);
  }
  SW_THROW(ConfigError, origin.empty() ? "" : origin + ": ", "config key '", key, "': ", what);
}

void Decoder::check_one(double v, Bounds b, const std::string& key) const {
  if (v < b.lo || v > b.hi) {
    fail(key, "value " + format_double(v) + " is out of range [" +
                  (std::isfinite(b.lo) ? format_double(b.lo) : std::string("-inf")) + ", " +
                  (std::isfinite(b.hi) ? format_double(b.hi) : std::string("inf")) + "]");
  }
}

void Decoder::finish() const {
  if (!node_ || !node_.IsMap()) return;
  for (auto it = node_.begin(); it != node_.end(); ++it) {
    const std::string key = it->first.Scalar();
    bool found = false;
    for (const auto& k : known_) found = found || (k == key);
    if (found) continue;
    std::string hint = closest_match(key, known_);
    fail(full(key.c_str()), "unknown key" + (hint.empty() ? std::string() : "; did you mean '" + full(hint.c_str()) + "'?"));
  }
}

}  // namespace sw::cfg
