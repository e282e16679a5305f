// Writing JSON texts: every JSON file the program writes goes through json::Writer (reading is io/json.h).
//
// The layout of a container is chosen when it is opened:
//   kBlock    one member per line, indented two spaces a level:  {\n  "a": 1,\n  "b": [1, 2]\n}
//   kInline   members on one line with ", " and ": ":            {"a": 1, "b": [1, 2]}
//   kCompact  members on one line with "," and ":" (JSON Lines):  {"a":1,"b":[1,2]}
//   kLines    one member per line, not indented (a table of one record a line):  [\n{"a": 1},\n{"a": 2}\n]
// A container inside an inline or compact one takes its parent's layout. A text whose outermost container is a
// block or lines ends with a newline. Strings are quoted by json::quote; doubles are written with a given number of
// significant digits or as the shortest text that reads back to the same double, non-finite ones as null.
#pragma once
#include <cstdint>
#include <string>
#include <string_view>
#include <type_traits>
#include <vector>

namespace sw::json {

class Writer {
 public:
  enum class Layout { kBlock, kInline, kCompact, kLines };

  Writer& begin_object(Layout layout = Layout::kBlock);
  Writer& begin_array(Layout layout = Layout::kInline);
  Writer& end_object();
  Writer& end_array();

  /// The key of the next member; only inside an object, once before each value.
  Writer& key(std::string_view k);

  Writer& value(std::string_view s);
  Writer& value(const char* s) { return value(std::string_view(s)); }
  Writer& value(const std::string& s) { return value(std::string_view(s)); }
  Writer& value(bool b);
  Writer& value(double) = delete;  ///< doubles say how they are written: number()
  Writer& value(float) = delete;
  template <class I, std::enable_if_t<std::is_integral_v<I> && !std::is_same_v<I, bool>, int> = 0>
  Writer& value(I v) {
    return raw(std::to_string(v));
  }
  /// A double with `significant_digits` (as std::ostream's precision), null when not finite.
  Writer& number(double v, int significant_digits);
  /// A double as the shortest text that reads back to it (format_double, core/strings.h), null when not finite.
  Writer& number(double v);
  Writer& null();
  /// An already written JSON value, inserted as it is (e.g. a section another function writes).
  Writer& raw(std::string_view json);

  /// key(k) then the value.
  template <class T>
  Writer& member(std::string_view k, const T& v) {
    key(k);
    return value(v);
  }

  /// The text so far; throws when a container is still open.
  std::string str() const;

 private:
  struct Level {
    bool object;
    Layout layout;
    size_t count = 0;
    bool keyed = false;  ///< a key was written and waits for its value
  };
  void before_value();
  void start_member(Level& l);
  void open(bool object, Layout layout);
  void close(bool object);
  void newline_indent(const Level& l, size_t depth);

  std::string out_;
  std::vector<Level> stack_;
  bool top_block_ = false;
};

}  // namespace sw::json
