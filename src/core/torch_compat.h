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

#include <ATen/autocast_mode.h>
#include <ATen/core/Generator.h>
#include <ATen/CPUGeneratorImpl.h>

#include <type_traits>
#include <utility>

namespace sw::compat {

/// bf16/fp16 autocast for CUDA regions (RAII). 1.13 and 2.x spell the switches differently.
/// Whether CUDA autocast is on in this thread, and its dtype (the backward of a checkpointed block runs on an
/// autograd thread where it is off, so the recompute restores what the forward saw).
inline bool cuda_autocast_enabled() {
#if SW_TORCH_VERSION_AT_LEAST(2, 4)
  return at::autocast::is_autocast_enabled(at::kCUDA);
#else
  return at::autocast::is_enabled();
#endif
}
inline at::ScalarType cuda_autocast_dtype() {
#if SW_TORCH_VERSION_AT_LEAST(2, 4)
  return at::autocast::get_autocast_dtype(at::kCUDA);
#else
  return at::autocast::get_autocast_gpu_dtype();
#endif
}

class CudaAutocast {
 public:
  CudaAutocast(bool enabled, at::ScalarType dtype) : enabled_(enabled) {
    if (!enabled_) return;
#if SW_TORCH_VERSION_AT_LEAST(2, 4)
    prev_enabled_ = at::autocast::is_autocast_enabled(at::kCUDA);
    prev_dtype_ = at::autocast::get_autocast_dtype(at::kCUDA);
    at::autocast::set_autocast_enabled(at::kCUDA, true);
    at::autocast::set_autocast_dtype(at::kCUDA, dtype);
#else
    prev_enabled_ = at::autocast::is_enabled();
    prev_dtype_ = at::autocast::get_autocast_gpu_dtype();
    at::autocast::set_enabled(true);
    at::autocast::set_autocast_gpu_dtype(dtype);
#endif
  }
  ~CudaAutocast() {
    if (!enabled_) return;
#if SW_TORCH_VERSION_AT_LEAST(2, 4)
    at::autocast::set_autocast_enabled(at::kCUDA, prev_enabled_);
    at::autocast::set_autocast_dtype(at::kCUDA, prev_dtype_);
#else
    at::autocast::set_enabled(prev_enabled_);
    at::autocast::set_autocast_gpu_dtype(prev_dtype_);
#endif
    at::autocast::clear_cache();
  }
  CudaAutocast(const CudaAutocast&) = delete;
  CudaAutocast& operator=(const CudaAutocast&) = delete;

 private:
  bool enabled_;
  bool prev_enabled_ = false;
  at::ScalarType prev_dtype_ = at::kFloat;
};

/// State of the default CPU generator (dropout, random init) as a uint8 tensor, and its restore.
inline at::Tensor cpu_rng_state() {
  auto gen = at::detail::getDefaultCPUGenerator();
  std::lock_guard<std::mutex> lock(gen.mutex());
  return gen.get_state();
}
inline void set_cpu_rng_state(const at::Tensor& state) {
  auto gen = at::detail::getDefaultCPUGenerator();
  std::lock_guard<std::mutex> lock(gen.mutex());
  gen.set_state(state);
}

}  // namespace sw::compat

// c10::Allocator: 2.3 made allocate() non-const and added the pure virtual copy_data().
#if SW_TORCH_VERSION_AT_LEAST(2, 3)
#define SW_ALLOCATOR_ALLOCATE_CONST
#define SW_ALLOCATOR_NEEDS_COPY_DATA 1
#else
#define SW_ALLOCATOR_ALLOCATE_CONST const
#define SW_ALLOCATOR_NEEDS_COPY_DATA 0
#endif

namespace sw::compat {

namespace detail {
template <class E, class = void>
struct HasDurationNs : std::false_type {};
template <class E>
struct HasDurationNs<E, std::void_t<decltype(std::declval<const E&>().durationNs())>> : std::true_type {};
}  // namespace detail

/// Duration in microseconds of a LibTorch profiler event (torch::autograd::profiler::KinetoEvent; a template so
/// that this header does not pull in the profiler). 1.13 has durationUs() only; 2.x has durationNs() and dropped
/// durationUs(): detected from the type, not from a version number.
template <class KinetoEvent>
double profiler_event_us(const KinetoEvent& e) {
  if constexpr (detail::HasDurationNs<KinetoEvent>::value)
    return static_cast<double>(e.durationNs()) / 1e3;
  else
    return static_cast<double>(e.durationUs());
}

}  // namespace sw::compat

#include <ATen/core/Tensor.h>
#include <ATen/ops/_foreach_mul.h>

#include <sstream>
#include <string>
#include <type_traits>

namespace sw::compat {

/// The key under which torch::optim::Optimizer keeps a parameter's state: 1.13 uses the TensorImpl address
/// printed by c10::guts::to_string (an ostream of the pointer), 2.x the address itself (a void* key). Derived from
/// the map's key type, so a subclass's state is found by the library's own save/load.
template <class StateMap>
typename StateMap::key_type optimizer_state_key(const StateMap&, const at::Tensor& p) {
  using Key = typename StateMap::key_type;
  if constexpr (std::is_same_v<Key, std::string>) {
    std::ostringstream os;
    os << static_cast<const void*>(p.unsafeGetTensorImpl());
    return os.str();
  } else {
    return static_cast<Key>(p.unsafeGetTensorImpl());
  }
}

/// tensors[i] *= factor for a 0-dim tensor `factor` on their device: 2.1 added the list-times-tensor overload (one
/// fused launch per list, no host round trip); before it, one multiplication per tensor (the same values).
inline void foreach_mul_(at::TensorList tensors, const at::Tensor& factor) {
#if SW_TORCH_VERSION_AT_LEAST(2, 1)
  at::_foreach_mul_(tensors, factor);
#else
  for (const auto& t : tensors) t.mul_(factor);
#endif
}

}  // namespace sw::compat

#include <c10/util/Exception.h>

#include <cstdint>

namespace sw::compat {

/// Receives one LibTorch warning (TORCH_WARN): the source file and line inside LibTorch, and the message.
using TorchWarningSink = void (*)(const char* file, uint32_t line, const std::string& msg);

namespace detail {
/// 2.0 replaced the handler's (location, message, verbatim) arguments by one c10::Warning object and moved
/// set_warning_handler from namespace c10::Warning (now that class) to c10::WarningUtils.
class SinkWarningHandler : public c10::WarningHandler {
 public:
  TorchWarningSink sink = nullptr;
#if SW_TORCH_VERSION_AT_LEAST(2, 0)
  void process(const c10::Warning& w) override { sink(w.source_location().file, w.source_location().line, w.msg()); }
#else
  void process(const c10::SourceLocation& loc, const std::string& msg, const bool /*verbatim*/) override {
    sink(loc.file, loc.line, msg);
  }
#endif
};
}  // namespace detail

/// Sends the LibTorch warnings raised on the calling thread to `sink` instead of LibTorch's default handler (stderr;
/// through glog where LibTorch is built with it, whose first line is "Logging before InitGoogleLogging()"). c10 keeps
/// one handler per thread: threads started elsewhere keep the default.
inline void set_torch_warning_sink(TorchWarningSink sink) {
  static detail::SinkWarningHandler handler;
  handler.sink = sink;
#if SW_TORCH_VERSION_AT_LEAST(2, 0)
  c10::WarningUtils::set_warning_handler(&handler);
#else
  c10::Warning::set_warning_handler(&handler);
#endif
}

}  // namespace sw::compat
