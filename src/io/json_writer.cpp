#include "io/json_writer.h"

#include <cmath>

#include "core/error.h"
#include "core/strings.h"
#include "io/json.h"

namespace sw::json {

namespace {
bool multi_line(Writer::Layout l) { return l == Writer::Layout::kBlock || l == Writer::Layout::kLines; }
const char* separator(Writer::Layout l) { return l == Writer::Layout::kInline ? ", " : ","; }
}  // namespace

// A new line for a member of container `l` at nesting `depth` (its closing bracket: depth - 1).
void Writer::newline_indent(const Level& l, size_t depth) {
  out_ += '\n';
  if (l.layout == Layout::kBlock) out_.append(2 * depth, ' ');
}

void Writer::before_value() {
  if (stack_.empty()) {
    SW_CHECK(out_.empty(), "json::Writer: a second top-level value");
    return;
  }
  Level& l = stack_.back();
  if (l.object) {
    SW_CHECK(l.keyed, "json::Writer: a value inside an object needs a key first");
    l.keyed = false;
    return;  // key() wrote the separator
  }
  start_member(l);
}

// The separator and, in a multi-line layout, the new line before the next member of `l` (the innermost level).
void Writer::start_member(Level& l) {
  if (l.count > 0) out_ += separator(l.layout);
  if (multi_line(l.layout)) newline_indent(l, stack_.size());
  ++l.count;
}

Writer& Writer::key(std::string_view k) {
  SW_CHECK(!stack_.empty() && stack_.back().object, "json::Writer: key '", std::string(k), "' outside an object");
  Level& l = stack_.back();
  SW_CHECK(!l.keyed, "json::Writer: key '", std::string(k), "' follows a key without a value");
  start_member(l);
  out_ += quote(k);
  out_ += l.layout == Layout::kCompact ? ":" : ": ";
  l.keyed = true;
  return *this;
}

void Writer::open(bool object, Layout layout) {
  before_value();
  if (stack_.empty()) top_block_ = multi_line(layout);
  else if (!multi_line(stack_.back().layout)) layout = stack_.back().layout;  // inherits inline / compact
  out_ += object ? '{' : '[';
  stack_.push_back({object, layout});
}

void Writer::close(bool object) {
  SW_CHECK(!stack_.empty() && stack_.back().object == object, "json::Writer: ", object ? "end_object" : "end_array",
           " without a matching begin");
  const Level l = stack_.back();
  SW_CHECK(!l.keyed, "json::Writer: an object ends after a key without a value");
  stack_.pop_back();
  if (multi_line(l.layout) && l.count > 0) newline_indent(l, stack_.size());
  out_ += object ? '}' : ']';
}

Writer& Writer::begin_object(Layout layout) {
  open(true, layout);
  return *this;
}
Writer& Writer::begin_array(Layout layout) {
  open(false, layout);
  return *this;
}
Writer& Writer::end_object() {
  close(true);
  return *this;
}
Writer& Writer::end_array() {
  close(false);
  return *this;
}

Writer& Writer::value(std::string_view s) { return raw(quote(s)); }
Writer& Writer::value(bool b) { return raw(b ? "true" : "false"); }
Writer& Writer::null() { return raw("null"); }

Writer& Writer::number(double v, int significant_digits) {
  return std::isfinite(v) ? raw(format_significant(v, significant_digits)) : null();
}

Writer& Writer::number(double v) { return std::isfinite(v) ? raw(format_double(v)) : null(); }

Writer& Writer::raw(std::string_view json) {
  before_value();
  out_.append(json);
  return *this;
}

std::string Writer::str() const {
  SW_CHECK(stack_.empty(), "json::Writer: ", stack_.size(), " container(s) still open");
  return top_block_ ? out_ + "\n" : out_;
}

}  // namespace sw::json
