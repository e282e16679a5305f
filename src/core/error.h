// Two-tier errors: library code throws sw::Error (or a subclass) carrying the source location and the
// offending values; only main() catches, prints one message and exits non-zero (2 for config/usage).
#pragma once
#include <sstream>
#include <stdexcept>
#include <string>

namespace sw {

class Error : public std::runtime_error {
 public:
  Error(const std::string& what, const char* file, int line)
      : std::runtime_error(what), file_(file), line_(line) {}
  const char* file() const { return file_; }
  int line() const { return line_; }

 private:
  const char* file_;
  int line_;
};

/// Bad configuration or command-line usage; the CLI exits with code 2.
class ConfigError : public Error {
 public:
  using Error::Error;
};

/// Bad or corrupt input data (files, tables, tensors); names the file and record.
class DataError : public Error {
 public:
  using Error::Error;
};

namespace detail {
inline void append(std::ostringstream&) {}
template <class T, class... Rest>
void append(std::ostringstream& os, const T& v, const Rest&... rest) {
  os << v;
  append(os, rest...);
}
template <class... Args>
std::string cat(const Args&... args) {
  std::ostringstream os;
  append(os, args...);
  return os.str();
}
inline const char* basename(const char* path) {
  const char* b = path;
  for (const char* p = path; *p; ++p)
    if (*p == '/') b = p + 1;
  return b;
}
}  // namespace detail

}  // namespace sw

/// Throw an exception of type `Type` whose message is the concatenation of the arguments.
#define SW_THROW(Type, ...) throw Type(::sw::detail::cat(__VA_ARGS__), ::sw::detail::basename(__FILE__), __LINE__)

/// Check a condition; on failure throw sw::Error with the concatenated message.
#define SW_CHECK(cond, ...)                                                                   \
  do {                                                                                        \
    if (!(cond)) SW_THROW(::sw::Error, __VA_ARGS__);                                          \
  } while (0)

#define SW_CHECK_DATA(cond, ...)                                                              \
  do {                                                                                        \
    if (!(cond)) SW_THROW(::sw::DataError, __VA_ARGS__);                                      \
  } while (0)
