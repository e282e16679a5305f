// Streaming JSON reader (see json.h). Recursive descent over a memory buffer; numbers via std::from_chars.
#include "io/json.h"

#include <cstdio>

#include <fcntl.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <unistd.h>

#include <charconv>
#include <cmath>
#include <deque>
#include <fstream>
#include <limits>

#include "core/error.h"

namespace sw::json {

const char* type_name(Type t) {
  switch (t) {
    case Type::Null: return "null";
    case Type::Bool: return "bool";
    case Type::Number: return "number";
    case Type::String: return "string";
    case Type::Array: return "array";
    case Type::Object: return "object";
  }
  return "?";
}

const Value* Value::find(std::string_view key) const {
  for (const auto& m : members)
    if (m.first == key) return &m.second;
  return nullptr;
}

std::string describe_offset(std::string_view text, size_t offset) {
  if (offset > text.size()) offset = text.size();
  size_t line = 1, col = 1;
  for (size_t i = 0; i < offset; ++i) {
    if (text[i] == '\n') {
      ++line;
      col = 1;
    } else {
      ++col;
    }
  }
  return detail::cat("line ", line, ", column ", col, " (byte ", offset, ")");
}

std::string read_text_file(const std::string& path) {
  std::ifstream f(path, std::ios::binary | std::ios::ate);
  if (!f) SW_THROW(DataError, path, ": cannot open file");
  std::streamoff size = f.tellg();
  if (size < 0) SW_THROW(DataError, path, ": cannot determine file size");
  std::string text(static_cast<size_t>(size), '\0');
  f.seekg(0);
  if (size > 0 && !f.read(text.data(), size)) SW_THROW(DataError, path, ": read failed");
  return text;
}

namespace {

constexpr int kMaxDepth = 256;

class Parser {
 public:
  Parser(std::string_view text, const std::string& name) : text_(text), name_(name), p_(text.data()),
      end_(text.data() + text.size()) {}

  [[noreturn]] void fail(const char* at, const std::string& what) const {
    SW_THROW(DataError, name_, ": ", describe_offset(text_, static_cast<size_t>(at - text_.data())), ": ", what);
  }

  void skip_ws() {
    while (p_ < end_ && (*p_ == ' ' || *p_ == '\n' || *p_ == '\r' || *p_ == '\t')) ++p_;
  }
  bool at_end() {
    skip_ws();
    return p_ >= end_;
  }
  char peek() {
    skip_ws();
    if (p_ >= end_) fail(p_, "unexpected end of file");
    return *p_;
  }
  void expect(char c) {
    if (peek() != c) fail(p_, detail::cat("expected '", c, "', found ", describe_char(*p_)));
    ++p_;
  }
  static std::string describe_char(char c) {
    if (c >= 32 && c < 127) return detail::cat("'", c, "'");
    return detail::cat("byte 0x", "0123456789abcdef"[(c >> 4) & 15], "0123456789abcdef"[c & 15]);
  }

  void parse_value(Value& v, int depth) {
    if (depth > kMaxDepth) fail(p_, "nesting deeper than 256 levels");
    char c = peek();
    v.offset = static_cast<size_t>(p_ - text_.data());
    // containers reuse the slots (and their nested vectors) of the previous record parsed into `v`: the
    // records of a table have the same shape, so streaming allocates almost nothing after the first one
    if (c != '{' && c != '[') {
      if (!v.items.empty()) v.items.clear();
      if (!v.members.empty()) v.members.clear();
    }
    switch (c) {
      case '{': parse_object(v, depth); return;
      case '[': parse_array(v, depth); return;
      case '"':
        v.type = Type::String;
        v.str = parse_string();
        return;
      case 't': literal("true", v, Type::Bool, true); return;
      case 'f': literal("false", v, Type::Bool, false); return;
      case 'n': literal("null", v, Type::Null, false); return;
      case 'N':
        literal("NaN", v, Type::Number, false);
        v.number = std::numeric_limits<double>::quiet_NaN();
        return;
      case 'I':
        literal("Infinity", v, Type::Number, false);
        v.number = std::numeric_limits<double>::infinity();
        return;
      default:
        if (c == '-' || (c >= '0' && c <= '9')) {
          parse_number(v);
          return;
        }
        fail(p_, detail::cat("unexpected ", describe_char(c), " where a value was expected"));
    }
  }

  void literal(const char* word, Value& v, Type t, bool b) {
    size_t n = std::char_traits<char>::length(word);
    if (static_cast<size_t>(end_ - p_) < n || std::string_view(p_, n) != word)
      fail(p_, detail::cat("invalid literal (expected '", word, "')"));
    p_ += n;
    v.type = t;
    v.boolean = b;
  }

  void parse_number(Value& v) {
    const char* s = p_;
    const char* q = p_;
    if (*q == '-') {
      ++q;
      if (end_ - q >= 8 && std::string_view(q, 8) == "Infinity") {
        p_ = q + 8;
        v.type = Type::Number;
        v.number = -std::numeric_limits<double>::infinity();
        return;
      }
    }
    if (q >= end_ || !(*q >= '0' && *q <= '9')) fail(q, "invalid number: a digit must follow '-'");
    if (*q == '0') {
      ++q;
    } else {
      while (q < end_ && *q >= '0' && *q <= '9') ++q;
    }
    if (q < end_ && *q == '.') {
      ++q;
      if (q >= end_ || !(*q >= '0' && *q <= '9')) fail(q, "invalid number: a digit must follow '.'");
      while (q < end_ && *q >= '0' && *q <= '9') ++q;
    }
    if (q < end_ && (*q == 'e' || *q == 'E')) {
      ++q;
      if (q < end_ && (*q == '+' || *q == '-')) ++q;
      if (q >= end_ || !(*q >= '0' && *q <= '9')) fail(q, "invalid number: a digit must follow the exponent");
      while (q < end_ && *q >= '0' && *q <= '9') ++q;
    }
    double d = 0;
    auto r = std::from_chars(s, q, d);
    if (r.ec == std::errc::result_out_of_range) {
      // from_chars leaves d unchanged on overflow/underflow: use strtod semantics (inf or 0)
      d = std::strtod(std::string(s, q).c_str(), nullptr);
    } else if (r.ec != std::errc() || r.ptr != q) {
      fail(s, "invalid number");
    }
    v.type = Type::Number;
    v.number = d;
    p_ = q;
  }

  static int hex(char c) {
    if (c >= '0' && c <= '9') return c - '0';
    if (c >= 'a' && c <= 'f') return c - 'a' + 10;
    if (c >= 'A' && c <= 'F') return c - 'A' + 10;
    return -1;
  }

  unsigned read_u4(const char* q) {
    if (end_ - q < 4) fail(q, "truncated \\u escape");
    unsigned u = 0;
    for (int i = 0; i < 4; ++i) {
      int h = hex(q[i]);
      if (h < 0) fail(q, "invalid \\u escape");
      u = u * 16 + static_cast<unsigned>(h);
    }
    return u;
  }

  static void put_utf8(std::string& out, unsigned cp) {
    if (cp < 0x80) {
      out += static_cast<char>(cp);
    } else if (cp < 0x800) {
      out += static_cast<char>(0xC0 | (cp >> 6));
      out += static_cast<char>(0x80 | (cp & 0x3F));
    } else if (cp < 0x10000) {
      out += static_cast<char>(0xE0 | (cp >> 12));
      out += static_cast<char>(0x80 | ((cp >> 6) & 0x3F));
      out += static_cast<char>(0x80 | (cp & 0x3F));
    } else {
      out += static_cast<char>(0xF0 | (cp >> 18));
      out += static_cast<char>(0x80 | ((cp >> 12) & 0x3F));
      out += static_cast<char>(0x80 | ((cp >> 6) & 0x3F));
      out += static_cast<char>(0x80 | (cp & 0x3F));
    }
  }

  // p_ at the opening quote. Returns a view into the buffer, or into the arena when escapes occur.
  std::string_view parse_string() {
    const char* open = p_;
    const char* s = ++p_;
    while (p_ < end_) {
      char c = *p_;
      if (c == '"') {
        std::string_view out(s, static_cast<size_t>(p_ - s));
        ++p_;
        return out;
      }
      if (c == '\\') break;
      if (static_cast<unsigned char>(c) < 0x20) fail(p_, "control character inside a string");
      ++p_;
    }
    if (p_ >= end_) fail(open, "unterminated string");
    // slow path with escapes
    std::string& out = arena_.emplace_back(s, static_cast<size_t>(p_ - s));
    while (true) {
      if (p_ >= end_) fail(open, "unterminated string");
      char c = *p_;
      if (c == '"') {
        ++p_;
        return out;
      }
      if (static_cast<unsigned char>(c) < 0x20) fail(p_, "control character inside a string");
      if (c != '\\') {
        out += c;
        ++p_;
        continue;
      }
      if (end_ - p_ < 2) fail(open, "unterminated string");
      char e = p_[1];
      p_ += 2;
      switch (e) {
        case '"': out += '"'; break;
        case '\\': out += '\\'; break;
        case '/': out += '/'; break;
        case 'b': out += '\b'; break;
        case 'f': out += '\f'; break;
        case 'n': out += '\n'; break;
        case 'r': out += '\r'; break;
        case 't': out += '\t'; break;
        case 'u': {
          unsigned cp = read_u4(p_);
          p_ += 4;
          if (cp >= 0xD800 && cp < 0xDC00 && end_ - p_ >= 6 && p_[0] == '\\' && p_[1] == 'u') {
            unsigned lo = read_u4(p_ + 2);
            if (lo >= 0xDC00 && lo < 0xE000) {
              cp = 0x10000 + ((cp - 0xD800) << 10) + (lo - 0xDC00);
              p_ += 6;
            }
          }
          put_utf8(out, cp);
          break;
        }
        default: fail(p_ - 2, detail::cat("invalid escape \\", describe_char(e)));
      }
    }
  }

  void parse_array(Value& v, int depth) {
    v.type = Type::Array;
    v.members.clear();
    ++p_;  // '['
    size_t n = 0;
    if (peek() == ']') {
      ++p_;
      v.items.clear();
      return;
    }
    while (true) {
      if (n == v.items.size()) v.items.emplace_back();
      parse_value(v.items[n++], depth + 1);
      char c = peek();
      if (c == ',') {
        ++p_;
        continue;
      }
      if (c == ']') {
        ++p_;
        if (n < v.items.size()) v.items.resize(n);
        return;
      }
      fail(p_, detail::cat("expected ',' or ']' in array, found ", describe_char(c)));
    }
  }

  void parse_object(Value& v, int depth) {
    v.type = Type::Object;
    v.items.clear();
    ++p_;  // '{'
    size_t n = 0;
    if (peek() == '}') {
      ++p_;
      v.members.clear();
      return;
    }
    while (true) {
      if (peek() != '"') fail(p_, detail::cat("expected a string key in object, found ", describe_char(*p_)));
      std::string_view key = parse_string();
      expect(':');
      if (n == v.members.size()) v.members.emplace_back();
      v.members[n].first = key;
      parse_value(v.members[n++].second, depth + 1);
      char c = peek();
      if (c == ',') {
        ++p_;
        continue;
      }
      if (c == '}') {
        ++p_;
        if (n < v.members.size()) v.members.resize(n);
        return;
      }
      fail(p_, detail::cat("expected ',' or '}' in object, found ", describe_char(c)));
    }
  }

  size_t stream_array(const std::function<void(const Value&, size_t)>& fn) {
    if (at_end()) fail(p_, "empty file (expected a JSON array)");
    if (*p_ != '[') fail(p_, detail::cat("expected a top-level JSON array '[', found ", describe_char(*p_)));
    ++p_;
    size_t n = 0;
    Value v;
    if (peek() == ']') {
      ++p_;
    } else {
      while (true) {
        parse_value(v, 1);
        fn(v, n++);
        arena_.clear();
        char c = peek();
        if (c == ',') {
          ++p_;
          continue;
        }
        if (c == ']') {
          ++p_;
          break;
        }
        fail(p_, detail::cat("expected ',' or ']' after array element ", n - 1, ", found ", describe_char(c)));
      }
    }
    if (!at_end()) fail(p_, "trailing characters after the top-level array");
    return n;
  }

  void parse_document(Value& root) {
    parse_value(root, 0);
    if (!at_end()) fail(p_, "trailing characters after the top-level value");
  }

  std::deque<std::string> take_arena() { return std::move(arena_); }

 private:
  std::string_view text_;
  const std::string& name_;
  const char* p_;
  const char* end_;
  std::deque<std::string> arena_;
};

}  // namespace

std::string Document::where(size_t offset) const { return describe_offset(*text_, offset); }

Document Document::from_file(const std::string& path) { return from_string(read_text_file(path), path); }

Document Document::from_string(std::string text, const std::string& name) {
  Document d;
  d.name_ = name;
  d.text_ = std::make_shared<std::string>(std::move(text));
  Parser p(*d.text_, d.name_);
  p.parse_document(d.root_);
  // deque move keeps the element addresses, so views into the arena stay valid
  d.arena_ = std::make_shared<std::deque<std::string>>(p.take_arena());
  return d;
}

size_t for_each_element_in(std::string& text, const std::string& name,
                           const std::function<void(const Value&, size_t)>& fn) {
  Parser p(text, name);
  return p.stream_array(fn);
}

MappedFile::MappedFile(const std::string& path) {
  fd_ = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd_ < 0) SW_THROW(DataError, path, ": cannot open file");
  struct stat st {};
  if (::fstat(fd_, &st) != 0 || !S_ISREG(st.st_mode)) {
    ::close(fd_);
    fd_ = -1;
    fallback_ = read_text_file(path);  // not a regular file: read it
    view_ = fallback_;
    return;
  }
  size_ = static_cast<size_t>(st.st_size);
  if (size_ > 0) {
    void* p = ::mmap(nullptr, size_, PROT_READ, MAP_PRIVATE, fd_, 0);
    if (p == MAP_FAILED) {
      ::close(fd_);
      fd_ = -1;
      fallback_ = read_text_file(path);
      view_ = fallback_;
      size_ = 0;
      return;
    }
    ::madvise(p, size_, MADV_SEQUENTIAL);
    map_ = p;
    view_ = std::string_view(static_cast<const char*>(p), size_);
  }
}

MappedFile::~MappedFile() {
  if (map_) ::munmap(map_, size_);
  if (fd_ >= 0) ::close(fd_);
}

size_t for_each_element_view(std::string_view text, const std::string& name,
                             const std::function<void(const Value&, size_t)>& fn) {
  Parser p(text, name);
  return p.stream_array(fn);
}

size_t for_each_element(const std::string& path, const std::function<void(const Value&, size_t)>& fn) {
  MappedFile f(path);
  return for_each_element_view(f.view(), path, fn);
}

std::string quote(std::string_view s) {
  std::string out;
  out.reserve(s.size() + 2);
  out += '"';
  for (char c : s) {
    switch (c) {
      case '"': out += "\\\""; break;
      case '\\': out += "\\\\"; break;
      case '\n': out += "\\n"; break;
      case '\t': out += "\\t"; break;
      case '\r': out += "\\r"; break;
      case '\b': out += "\\b"; break;
      case '\f': out += "\\f"; break;
      default:
        if (static_cast<unsigned char>(c) < 0x20) {
          char buf[8];
          std::snprintf(buf, sizeof(buf), "\\u%04x", static_cast<unsigned>(static_cast<unsigned char>(c)));
          out += buf;
        } else {
          out += c;
        }
    }
  }
  out += '"';
  return out;
}

}  // namespace sw::json
