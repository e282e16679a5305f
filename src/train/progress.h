// Progress display for training and evaluation loops: a live bar with it/s, ETA and the main losses on a
// terminal; plain periodic log lines when stderr is not a terminal (CI, files).
#pragma once
#include <chrono>
#include <cstdint>
#include <string>
#include <utility>
#include <vector>

namespace sw {

class Progress {
 public:
  /// total: iterations expected (0 = unknown); every: iterations between plain lines.
  Progress(std::string label, int64_t total, int64_t every, bool enabled = true);
  /// Report iteration `done` (1-based count) with named scalars.
  void update(int64_t done, const std::vector<std::pair<std::string, double>>& scalars);
  void finish();
  static bool stderr_is_terminal();
  /// "1h02m03s" style duration.
  static std::string format_duration(double seconds);

 private:
  std::string label_;
  int64_t total_, every_;
  bool enabled_, tty_;
  std::chrono::steady_clock::time_point start_;
  bool drawn_ = false;
};

}  // namespace sw
