#include "core/device.h"

#include <torch/cuda.h>

#include "core/blas.h"
#include "core/error.h"

namespace sw {

c10::Device parse_device(const std::string& name, int index) {
  if (name != "cpu" && name != "cuda" && name != "auto")
    SW_THROW(ConfigError, "--device must be cpu, cuda or auto, got '", name, "'");
  if (name == "cpu" || (name == "auto" && !torch::cuda::is_available())) {
    warn_if_reference_blas();  // the CPU step's matrix products (core/blas.h)
    return c10::Device(c10::kCPU);
  }
  if (!torch::cuda::is_available()) SW_THROW(ConfigError, "--device cuda: CUDA is not available in this build/machine");
  return c10::Device(c10::kCUDA, static_cast<c10::DeviceIndex>(index));
}

}  // namespace sw
