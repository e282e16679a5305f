// Which implementation of an op of src/ops runs (docs/architecture.md, "ops"). Each op has one entry point that
// looks at the tensors' device and this option; the option travels with the call (the op's options, a module's
// setting), never through a process-wide switch.
#pragma once
#include <c10/core/Device.h>

namespace sw::ops {

enum class OpBackend {
  kAuto,       ///< the CUDA kernel for CUDA tensors when this build has the kernels, else the reference
  kReference,  ///< the reference (ATen ops / the CPU code) on every device: the side-by-side baseline of `bench`
};

/// True in a build with the CUDA kernels (SW_WITH_CUDA); the entry points of ops/cuda_ops.h throw otherwise.
bool cuda_kernels_compiled();

/// Whether an op called with `backend` on tensors of `device` runs its CUDA kernel.
inline bool use_cuda_kernel(OpBackend backend, const c10::Device& device) {
  return backend == OpBackend::kAuto && device.is_cuda() && cuda_kernels_compiled();
}

}  // namespace sw::ops
