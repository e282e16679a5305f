// The only place where LibTorch 1.13 (Debian, CPU) and 2.x (PyTorch wheel, CUDA) differ for this project.
// Everything else includes this header instead of testing TORCH_VERSION_* itself.
#pragma once
#include <torch/version.h>

#define SW_TORCH_VERSION_AT_LEAST(major, minor) \
  (TORCH_VERSION_MAJOR > (major) || (TORCH_VERSION_MAJOR == (major) && TORCH_VERSION_MINOR >= (minor)))

namespace sw::compat {

/// "1.13.0" or "2.11.0": the LibTorch this binary was compiled against.
inline const char* torch_version() { return TORCH_VERSION; }

}  // namespace sw::compat
