#include "core/blas.h"

#include <dlfcn.h>
#include <spdlog/spdlog.h>

#include <filesystem>

namespace sw {
namespace {

bool contains(const std::string& s, const char* part) { return s.find(part) != std::string::npos; }

/// OpenBLAS's own description ("OpenBLAS 0.3.21 DYNAMIC_ARCH NO_AFFINITY Zen MAX_THREADS=64") and threading, asked
/// of the library already loaded from `path`; "" when it does not answer.
std::string openblas_config(const std::string& path) {
  void* h = dlopen(path.c_str(), RTLD_LAZY | RTLD_NOLOAD);
  if (h == nullptr) return "";
  std::string out;
  using ConfigFn = char* (*)();
  using ParallelFn = int (*)();
  if (auto cfg = reinterpret_cast<ConfigFn>(dlsym(h, "openblas_get_config"))) out = cfg();
  if (auto par = reinterpret_cast<ParallelFn>(dlsym(h, "openblas_get_parallel"))) {
    const int p = par();
    out += p == 2 ? " (OpenMP threads)" : p == 1 ? " (its own pthreads)" : " (single-threaded)";
  }
  dlclose(h);
  return out;
}

BlasInfo detect() {
  void* sgemm = dlsym(RTLD_DEFAULT, "sgemm_");
  Dl_info where{};
  if (sgemm == nullptr || dladdr(sgemm, &where) == 0 || where.dli_fname == nullptr)
    return {"", "built into LibTorch", false};
  std::error_code ec;
  const std::filesystem::path resolved = std::filesystem::canonical(where.dli_fname, ec);
  BlasInfo info = classify_blas_library(ec ? std::string(where.dli_fname) : resolved.string());
  if (contains(info.name, "OpenBLAS")) {
    const std::string cfg = openblas_config(where.dli_fname);
    if (!cfg.empty()) info.name = cfg;
  }
  return info;
}

}  // namespace

BlasInfo classify_blas_library(const std::string& resolved_path) {
  const std::filesystem::path p(resolved_path);
  const std::string file = p.filename().string();
  const std::string dir = p.parent_path().filename().string();
  BlasInfo info{resolved_path, "", false};
  if (contains(resolved_path, "openblas")) {
    info.name = "OpenBLAS";
  } else if (contains(resolved_path, "mkl")) {
    info.name = "MKL";
  } else if (contains(resolved_path, "blis")) {
    info.name = "BLIS";
  } else if (contains(resolved_path, "atlas")) {
    info.name = "ATLAS";
  } else if (contains(file, "libtorch")) {
    info.name = "built into LibTorch";
  } else if (dir == "blas" && file.rfind("libblas.so", 0) == 0) {
    info.name = "reference BLAS (netlib)";
    info.reference = true;
  } else {
    info.name = "unrecognised BLAS " + file;
  }
  return info;
}

const BlasInfo& blas_info() {
  static const BlasInfo info = detect();
  return info;
}

void warn_if_reference_blas() {
  static const bool warned = [] {
    const BlasInfo& b = blas_info();
    if (b.reference)
      spdlog::warn("CPU matrix products run on the reference BLAS ({}): a training step is about 1.4x slower than "
                   "with OpenBLAS; install libopenblas0-openmp (scripts/install_deps.sh; docs/performance.md, "
                   "\"CPU BLAS\")",
                   b.library);
    return b.reference;
  }();
  (void)warned;
}

}  // namespace sw
