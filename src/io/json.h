// A small, fast JSON reader for the nuScenes v1.0 tables (docs/data-eval.md §1.3, §7).
//
// The trainval tables are large (sample_data.json and ego_pose.json hold ~2.6 M records each), so the main
// entry point streams the elements of a top-level array one record at a time: the file is mapped read-only
// (mmap, no copy), each element is parsed into a reusable `json::Value`, handed to a callback, and dropped.
// Strings are views into the file buffer (escapes are decoded in place), so they stay valid for the
// lifetime of the `Document` (or, when streaming, only during the callback).
//
// Accepted grammar: RFC 8259 JSON, plus the Python json extensions NaN, Infinity and -Infinity (so a table
// written by Python with a NaN pose parses and the table checks can name the record). Errors throw
// sw::DataError "<file>: line L, column C (byte B): <what>".
#pragma once
#include <cstdint>
#include <deque>
#include <functional>
#include <memory>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

namespace sw::json {

enum class Type : uint8_t { Null, Bool, Number, String, Array, Object };

const char* type_name(Type t);

struct Value {
  Type type = Type::Null;
  bool boolean = false;
  double number = 0;
  std::string_view str;                                     ///< Type::String (decoded)
  std::vector<Value> items;                                 ///< Type::Array
  std::vector<std::pair<std::string_view, Value>> members;  ///< Type::Object, file order
  size_t offset = 0;                                        ///< byte offset of the value in the file

  bool is_null() const { return type == Type::Null; }
  /// Member `key` of an object, or nullptr (linear scan; records have ~10 keys).
  const Value* find(std::string_view key) const;
};

/// A parsed document owning its text buffer.
class Document {
 public:
  /// Parse a whole file (any JSON value at top level). `name` is used in error messages.
  static Document from_file(const std::string& path);
  static Document from_string(std::string text, const std::string& name = "<string>");

  const Value& root() const { return root_; }
  const std::string& name() const { return name_; }
  /// "line L, column C (byte B)" for a byte offset into the buffer.
  std::string where(size_t offset) const;

 private:
  std::string name_;
  std::shared_ptr<std::string> text_;               // heap-held so views survive moves of the Document
  std::shared_ptr<std::deque<std::string>> arena_;  // decoded strings that had escapes
  Value root_;
};

/// Stream the elements of the top-level array of `path`: calls `fn(record, index)` for each element.
/// Returns the number of elements. Throws DataError when the file is missing, not an array, or malformed.
size_t for_each_element(const std::string& path, const std::function<void(const Value&, size_t)>& fn);

/// Same on an in-memory text (not modified; strings with escapes are decoded into a per-record arena).
size_t for_each_element_in(std::string& text, const std::string& name,
                           const std::function<void(const Value&, size_t)>& fn);
size_t for_each_element_view(std::string_view text, const std::string& name,
                             const std::function<void(const Value&, size_t)>& fn);

/// A whole file mapped read-only (mmap; a read copy for non-regular files): no copy into a heap buffer and no
/// zero-fill, which was most of the time of a trainval table load. The view lives as long as the object.
class MappedFile {
 public:
  explicit MappedFile(const std::string& path);  ///< DataError naming the file when it cannot be opened
  ~MappedFile();
  MappedFile(const MappedFile&) = delete;
  MappedFile& operator=(const MappedFile&) = delete;
  std::string_view view() const { return view_; }

 private:
  int fd_ = -1;
  void* map_ = nullptr;
  size_t size_ = 0;
  std::string fallback_;
  std::string_view view_;
};

/// Read a whole file into a string; DataError naming the file when it cannot be read.
std::string read_text_file(const std::string& path);

/// `s` as a JSON string literal, quotes included: '"' and '\\' escaped, control characters as \\n, \\t, \\r, \\b,
/// \\f or \\u00XX (RFC 8259 §7); every JSON text the program writes quotes its strings with it.
std::string quote(std::string_view s);

/// "line L, column C (byte B)" of byte `offset` in `text`.
std::string describe_offset(std::string_view text, size_t offset);

}  // namespace sw::json
