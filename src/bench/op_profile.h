// Where the time of a repeated call goes, from LibTorch's own profiler (Kineto): per CUDA kernel (and memcpy /
// memset) and per CPU operator, summed over a few calls. Used by `sparseworld bench --profile DIR`. CUDA
// kernel events need a LibTorch built with Kineto + CUPTI (the PyTorch wheels are); Debian's 1.13 records the
// CPU operators only. The GPU image has no nsys, so this is the project's profiler.
#pragma once
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

namespace sw {

struct ProfileRow {
  std::string name;
  bool device = false;  ///< a CUDA kernel / memcpy / memset (else a CPU operator, time inclusive of its children)
  int64_t calls = 0;
  double total_us = 0;
};

struct ProfileSummary {
  int64_t iterations = 0;
  double wall_ms_per_iter = 0;     ///< host wall time per call while profiled (the profiler adds overhead)
  double device_busy_ms_per_iter = 0;  ///< sum of the device events' durations per call (one stream: GPU busy time)
  int64_t device_events = 0, cpu_events = 0;
  std::vector<ProfileRow> rows;    ///< device rows first, each group by total time, largest first
  /// Why the requested Chrome trace was not written (first line of LibTorch's error, e.g. no Kineto); empty when
  /// it was written or none was asked for.
  std::string trace_error;
  /// Markdown: busy vs wall time, then the `top` largest device rows and the `top` largest CPU operators.
  std::string table(int top = 25) const;
};

/// True when this build was compiled against a LibTorch whose profiler API this module knows (a CMake check).
bool op_profiler_compiled();

/// Calls `call` `iterations` times under the profiler (CPU operators, plus CUDA activity when `cuda`);
/// `call` must synchronise the device itself. When `trace_path` is not empty the Chrome trace is written there
/// too (chrome://tracing, Perfetto); a trace this LibTorch cannot save is reported in trace_error, the tables are
/// still returned. Throws Error when the profiler is not compiled in.
ProfileSummary profile_calls(const std::function<void()>& call, int64_t iterations, bool cuda,
                             const std::string& trace_path = "");

}  // namespace sw
