#include "train/progress.h"

#include <spdlog/spdlog.h>
#include <unistd.h>

#include <algorithm>
#include <cstdio>
#include <sstream>

namespace sw {

Progress::Progress(std::string label, int64_t total, int64_t every, bool enabled)
    : label_(std::move(label)), total_(total), every_(every > 0 ? every : 1), enabled_(enabled),
      tty_(stderr_is_terminal()), start_(std::chrono::steady_clock::now()) {}

bool Progress::stderr_is_terminal() { return ::isatty(STDERR_FILENO) == 1; }

std::string Progress::format_duration(double s) {
  if (s < 0 || s != s) return "?";
  int64_t t = static_cast<int64_t>(s + 0.5);
  char buf[32];
  if (t >= 3600) std::snprintf(buf, sizeof(buf), "%lldh%02lldm%02llds", (long long)(t / 3600), (long long)(t / 60 % 60), (long long)(t % 60));
  else if (t >= 60) std::snprintf(buf, sizeof(buf), "%lldm%02llds", (long long)(t / 60), (long long)(t % 60));
  else std::snprintf(buf, sizeof(buf), "%llds", (long long)t);
  return buf;
}

std::string Progress::status(int64_t done, double elapsed, const std::vector<std::pair<std::string, double>>& scalars) const {
  const double rate = elapsed > 0 ? static_cast<double>(done - start_done_) / elapsed : 0;
  std::ostringstream os;
  os << label_ << " " << done;
  if (total_ > 0) os << "/" << total_;
  char r[32];
  std::snprintf(r, sizeof(r), " %.2f it/s", rate);
  os << r;
  if (total_ > 0 && rate > 0) {
    const int64_t left = std::max<int64_t>(0, total_ - done);
    os << " ETA " << format_duration(static_cast<double>(left) / rate);
    if (after_ >= 0) os << ", run ETA " << format_duration(static_cast<double>(left + after_) / rate);
  }
  for (const auto& [k, v] : scalars) {
    char b[64];
    std::snprintf(b, sizeof(b), " %s=%.4g", k.c_str(), v);
    os << b;
  }
  return os.str();
}

void Progress::update(int64_t done, const std::vector<std::pair<std::string, double>>& scalars) {
  if (!enabled_) return;
  const double elapsed = std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
  const std::string text = status(done, elapsed, scalars);
  if (tty_) {
    const int width = 28;
    std::string bar;
    if (total_ > 0) {
      int filled = static_cast<int>(width * std::min<double>(1.0, static_cast<double>(done) / total_));
      bar = "[" + std::string(filled, '#') + std::string(width - filled, '.') + "] ";
    }
    std::fprintf(stderr, "\r\033[K%s%s", bar.c_str(), text.c_str());
    std::fflush(stderr);
    drawn_ = true;
  } else if (done % every_ == 0 || done == total_) {
    spdlog::info("{}", text);
  }
}

void Progress::finish() {
  if (drawn_) std::fprintf(stderr, "\n");
  drawn_ = false;
}

}  // namespace sw
