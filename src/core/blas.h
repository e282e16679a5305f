// Which BLAS library does LibTorch's CPU matrix products (docs/performance.md, "CPU BLAS").
//
// Debian's LibTorch calls the system's libblas.so.3, which the alternatives system points at whichever
// implementation is installed. With none but Debian's reference implementation (netlib `libblas3`, what
// `--no-install-recommends` leaves), every matrix product runs unoptimised and a tiny-config training step is
// about 1.4x slower. scripts/install_deps.sh installs OpenBLAS (its OpenMP build, which shares LibTorch's OpenMP
// threads); the program says which library it got (`sparseworld --version`, bench's JSON) and warns once when a
// CPU run gets the reference one.
#pragma once
#include <string>

namespace sw {

struct BlasInfo {
  std::string library;     // the file (links resolved) that provides sgemm_; "" when LibTorch has its BLAS built in
  std::string name;        // "OpenBLAS 0.3.21 ... (OpenMP threads)", "reference BLAS (netlib)", "MKL", ...
  bool reference = false;  // the unoptimised reference implementation
};

/// Names the BLAS of a library file from its path, links resolved (the netlib reference implementation is
/// Debian's and Ubuntu's .../blas/libblas.so.3). For the library that the process loaded, blas_info().
BlasInfo classify_blas_library(const std::string& resolved_path);

/// The BLAS serving this process's sgemm_ (computed once).
const BlasInfo& blas_info();

/// Logs a warning, once per process, when blas_info() is the reference implementation.
void warn_if_reference_blas();

}  // namespace sw
