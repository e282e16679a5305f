// Progress display for training and evaluation loops: a live bar with it/s, ETA (and, for a loop that is one
// epoch of a longer run, the ETA of the run) and the main losses on a terminal; plain periodic log lines when
// stderr is not a terminal (CI, files).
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
  /// The loop starts with `done` iterations already done (a resumed epoch): the rate counts only the ones run here.
  void set_start(int64_t done) { start_done_ = done; }
  /// Iterations of the run that follow this loop (later epochs): adds "run ETA", the time left for them and the
  /// rest of this loop at this loop's rate (what comes between loops, e.g. evaluations, is not counted).
  void set_after(int64_t iterations) { after_ = iterations; }
  /// The status text after `done` iterations in `elapsed_s` seconds: label, count, it/s, ETA, run ETA, scalars.
  std::string status(int64_t done, double elapsed_s, const std::vector<std::pair<std::string, double>>& scalars) const;
  static bool stderr_is_terminal();
  /// "1h02m03s" style duration.
  static std::string format_duration(double seconds);

 private:
  std::string label_;
  int64_t total_, every_;
  int64_t start_done_ = 0;
  int64_t after_ = -1;  ///< iterations after this loop; -1: not part of a longer run
  bool enabled_, tty_;
  std::chrono::steady_clock::time_point start_;
  bool drawn_ = false;
};

}  // namespace sw
