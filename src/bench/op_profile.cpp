#include "bench/op_profile.h"

#include <algorithm>
#include <chrono>
#include <map>
#include <sstream>

#include "core/error.h"
#include "core/torch_compat.h"

#ifdef SW_HAVE_TORCH_PROFILER
#include <torch/csrc/autograd/profiler_kineto.h>
#endif

namespace sw {

std::string ProfileSummary::table(int top) const {
  std::ostringstream os;
  os.setf(std::ios::fixed);
  os.precision(3);
  os << iterations << " profiled calls: " << wall_ms_per_iter << " ms wall per call, " << device_busy_ms_per_iter
     << " ms device busy per call (" << device_events << " device events, " << cpu_events << " CPU events)\n\n";
  for (bool dev : {true, false}) {
    double group_us = 0;
    for (const auto& r : rows)
      if (r.device == dev) group_us += r.total_us;
    if (group_us == 0) continue;
    os << (dev ? "| device kernel / copy" : "| CPU operator (inclusive)")
       << " | calls per iter | ms per iter | share |\n|---|---|---|---|\n";
    int shown = 0;
    for (const auto& r : rows) {
      if (r.device != dev || shown++ >= top) continue;
      std::string name = r.name.size() > 110 ? r.name.substr(0, 107) + "..." : r.name;
      std::replace(name.begin(), name.end(), '|', '/');
      os << "| " << name << " | " << static_cast<double>(r.calls) / static_cast<double>(iterations) << " | "
         << r.total_us / 1000.0 / static_cast<double>(iterations) << " | ";
      if (dev) os << 100.0 * r.total_us / group_us << " %";
      else os << "-";  // inclusive times of nested operators do not add up to a whole
      os << " |\n";
    }
    os << "\n";
  }
  return os.str();
}

#ifdef SW_HAVE_TORCH_PROFILER
bool op_profiler_compiled() { return true; }

ProfileSummary profile_calls(const std::function<void()>& call, int64_t iterations, bool cuda,
                             const std::string& trace_path) {
  namespace prof = torch::autograd::profiler;
  SW_CHECK(iterations > 0, "profile_calls: iterations must be > 0, got ", iterations);
  std::set<prof::ActivityType> activities{prof::ActivityType::CPU};
  if (cuda) activities.insert(prof::ActivityType::CUDA);
  const prof::ProfilerConfig config(prof::ProfilerState::KINETO, /*report_input_shapes=*/false,
                                    /*profile_memory=*/false, /*with_stack=*/false, /*with_flops=*/false,
                                    /*with_modules=*/false);
  prof::prepareProfiler(config, activities);
  prof::enableProfiler(config, activities);
  const auto t0 = std::chrono::steady_clock::now();
  try {
    for (int64_t i = 0; i < iterations; ++i) call();
  } catch (...) {
    prof::disableProfiler();
    throw;
  }
  const double wall_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  std::unique_ptr<prof::ProfilerResult> result = prof::disableProfiler();
  SW_CHECK(result != nullptr, "profile_calls: the profiler returned no result");

  ProfileSummary s;
  s.iterations = iterations;
  s.wall_ms_per_iter = wall_ms / static_cast<double>(iterations);
  std::map<std::pair<bool, std::string>, ProfileRow> by_name;
  double device_us = 0;
  for (const auto& e : result->events()) {
    const bool dev = e.deviceType() != c10::DeviceType::CPU;
    const double us = compat::profiler_event_us(e);
    ProfileRow& r = by_name[{dev, e.name()}];
    r.name = e.name();
    r.device = dev;
    ++r.calls;
    r.total_us += us;
    if (dev) {
      device_us += us;
      ++s.device_events;
    } else {
      ++s.cpu_events;
    }
  }
  s.device_busy_ms_per_iter = device_us / 1000.0 / static_cast<double>(iterations);
  for (auto& [key, row] : by_name) s.rows.push_back(std::move(row));
  std::sort(s.rows.begin(), s.rows.end(), [](const ProfileRow& a, const ProfileRow& b) {
    return a.device != b.device ? a.device : a.total_us > b.total_us;
  });
  if (!trace_path.empty()) {
    try {
      result->save(trace_path);
    } catch (const std::exception& e) {  // e.g. Debian's 1.13: "Saving a trace requires ... Kineto support"
      s.trace_error = e.what();
      s.trace_error = s.trace_error.substr(0, s.trace_error.find('\n'));
    }
  }
  return s;
}
#else
bool op_profiler_compiled() { return false; }

ProfileSummary profile_calls(const std::function<void()>&, int64_t, bool, const std::string&) {
  SW_THROW(Error, "profile_calls: this build's LibTorch profiler API was not recognised at configure time "
                  "(CMake check SW_HAVE_TORCH_PROFILER); rebuild against LibTorch 1.13 or 2.x");
}
#endif

}  // namespace sw
