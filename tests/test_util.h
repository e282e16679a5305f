// Helpers shared by the test binaries.
#pragma once
#include <gtest/gtest.h>

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <random>
#include <string>

namespace sw::test {

namespace fs = std::filesystem;

/// ../shared next to the repository (real nuScenes / Occ3D fixtures), or "" when absent.
inline std::string shared_dir() {
  const char* env = std::getenv("SW_SHARED_DIR");
  fs::path p = env ? fs::path(env) : fs::path(SW_TEST_SHARED_DIR);
  return fs::exists(p / "realdata") ? p.string() : std::string();
}

#define SW_REQUIRE_REALDATA(var)                                                               \
  const std::string var = ::sw::test::shared_dir();                                           \
  if (var.empty()) GTEST_SKIP() << "../shared/realdata is absent (a fresh clone has no fixtures); skipping"

/// A fresh temporary folder, removed at destruction.
struct TempDir {
  fs::path path;
  TempDir() {
    std::random_device rd;
    path = fs::temp_directory_path() / ("sw_test_" + std::to_string(rd()) + std::to_string(rd()));
    fs::create_directories(path);
  }
  ~TempDir() {
    std::error_code ec;
    fs::remove_all(path, ec);
  }
  std::string operator/(const std::string& name) const { return (path / name).string(); }
};

inline void write_file(const std::string& path, const std::string& text) {
  fs::path p(path);
  if (p.has_parent_path()) fs::create_directories(p.parent_path());
  std::ofstream(path, std::ios::binary) << text;
}

inline std::string read_file(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(f), {});
}

/// The message of the E that `f` throws, or `none` when it throws nothing (another exception type propagates).
template <class E, class F>
std::string error_of(F&& f, const std::string& none = "") {
  try {
    f();
  } catch (const E& e) {
    return e.what();
  }
  return none;
}

/// Path of the built `sparseworld` program.
inline std::string sw_bin() {
  const char* env = std::getenv("SW_BIN");
  return env ? env : std::string(SW_BINARY_DIR) + "/sparseworld";
}

/// Skip the current test when the `sparseworld` program is not built (a partial build, e.g. one test target).
#define SW_REQUIRE_CLI()                                                                        \
  if (!::sw::test::fs::exists(::sw::test::sw_bin())) GTEST_SKIP() << "sparseworld binary not built: " << ::sw::test::sw_bin()

struct RunResult {
  int code;
  std::string output;  // stdout + stderr
};

/// Run a shell command, capturing stdout and stderr together.
inline RunResult run(const std::string& cmd) {
  RunResult r{0, {}};
  FILE* p = popen((cmd + " 2>&1").c_str(), "r");
  if (!p) return {-1, "popen failed"};
  char buf[4096];
  size_t n;
  while ((n = fread(buf, 1, sizeof(buf), p)) > 0) r.output.append(buf, n);
  int status = pclose(p);
  r.code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  return r;
}

/// Python with torch + numpy, or "" (tests then skip).
inline std::string python_with_torch() {
  static std::string cached = [] {
    std::string py = SW_PYTHON;
    if (py.empty()) return std::string();
    auto r = run(py + " -c 'import torch, numpy'");
    return r.code == 0 ? py : std::string();
  }();
  return cached;
}

}  // namespace sw::test
