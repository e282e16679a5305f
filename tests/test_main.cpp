#include <execinfo.h>
#include <gtest/gtest.h>
#include <unistd.h>

#include <csignal>
#include <cstring>

#include "core/cpu_allocator.h"
#include "core/log.h"
#include "core/threads.h"

namespace {

// On a crash, print the test that was running and a raw backtrace (symbol names need -rdynamic, which the test
// binaries are linked with), then re-raise so the exit status stays a signal. Only async-signal-safe calls.
void crash_handler(int sig) {
  const char* name = "?";
  if (const auto* info = ::testing::UnitTest::GetInstance()->current_test_info()) name = info->name();
  const char* head = "\n*** fatal signal in test ";
  (void)!write(2, head, std::strlen(head));
  (void)!write(2, name, std::strlen(name));
  (void)!write(2, "\n", 1);
  void* frames[64];
  const int n = backtrace(frames, 64);
  backtrace_symbols_fd(frames, n, 2);
  std::signal(sig, SIG_DFL);
  std::raise(sig);
}

}  // namespace

int main(int argc, char** argv) {
  ::testing::InitGoogleTest(&argc, argv);
  for (int sig : {SIGSEGV, SIGBUS, SIGILL, SIGFPE, SIGABRT}) std::signal(sig, crash_handler);
  sw::install_cpu_caching_allocator();
  sw::configure_intra_op_threads();  // as the program does (core/threads.h)
  sw::log::init("warn");
  return RUN_ALL_TESTS();
}
