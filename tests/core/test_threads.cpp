// LibTorch's intra-op threads (core/threads.h): the physical cores counted from the CPU topology, and the test
// binary (like the program) running with at least that many threads unless OMP_NUM_THREADS says otherwise.
#include <ATen/Parallel.h>
#include <gtest/gtest.h>
#include <sched.h>

#include <cstdlib>
#include <thread>

#include "core/threads.h"

namespace sw {
namespace {

TEST(Threads, PhysicalCoresAndTheThreadCountInEffect) {
  const int cores = physical_cores_available();
  cpu_set_t set;
  CPU_ZERO(&set);
  ASSERT_EQ(sched_getaffinity(0, sizeof(set), &set), 0);
  const int allowed = CPU_COUNT(&set);
  if (cores == 0) GTEST_SKIP() << "no CPU topology under /sys on this machine";
  EXPECT_GE(cores, 1);
  EXPECT_LE(cores, allowed);  // hyperthreads share a core: never more cores than CPUs
  const char* env = std::getenv("OMP_NUM_THREADS");
  if (env == nullptr || *env == '\0') {
    EXPECT_GE(at::get_num_threads(), cores) << "test_main configures the threads as the program does";
    EXPECT_EQ(configure_intra_op_threads(), at::get_num_threads());  // idempotent
  }
}

}  // namespace
}  // namespace sw
