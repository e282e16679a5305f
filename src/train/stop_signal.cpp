#include "train/stop_signal.h"

#include <atomic>
#include <csignal>

namespace sw {
namespace {
std::atomic<int> g_signal{0};
extern "C" void on_stop_signal(int sig) {
  if (g_signal.load() != 0) {
    std::signal(sig, SIG_DFL);
    std::raise(sig);
    return;
  }
  g_signal.store(sig);
}
}  // namespace

void install_stop_handlers() {
  std::signal(SIGINT, on_stop_signal);
  std::signal(SIGTERM, on_stop_signal);
}
bool stop_requested() { return g_signal.load() != 0; }
void reset_stop_request() { g_signal.store(0); }
int stop_signal() { return g_signal.load(); }

}  // namespace sw
