#include <torch/torch.h>

#include <c10/core/CPUAllocator.h>

#include <sys/resource.h>

#include <cstdlib>
#include <cstring>
#include <string>
#include <thread>
#include <vector>

#include "core/cpu_allocator.h"
#include "test_util.h"

namespace sw {
namespace {

// Address, thread and memory sanitizers replace malloc (their mallopt does nothing)
#if defined(__SANITIZE_ADDRESS__) || defined(__SANITIZE_THREAD__)
#define SW_TEST_ASAN 1
#elif defined(__has_feature)
#if __has_feature(address_sanitizer) || __has_feature(thread_sanitizer) || __has_feature(memory_sanitizer)
#define SW_TEST_ASAN 1
#endif
#endif

/// Minor page faults of a free + malloc + touch of `bytes` after a first malloc + touch + free, on this thread.
long refault_pages(size_t bytes) {
  auto faults = [] {
    rusage u{};
    getrusage(RUSAGE_THREAD, &u);
    return u.ru_minflt;
  };
  auto touch = [](char* p, size_t n) {
    for (size_t i = 0; i < n; i += 4096) p[i] = static_cast<char>(i);
  };
  char* a = static_cast<char*>(std::malloc(bytes));
  touch(a, bytes);
  std::free(a);
  const long before = faults();
  char* b = static_cast<char*>(std::malloc(bytes));
  touch(b, bytes);
  const long after = faults();
  std::free(b);
  return after - before;
}

// With the tuning (test main installs it as the CLI does), a freed 8 MB block stays in the thread's arena: taking
// it again costs no page faults, on the main thread and on a fresh one (its own arena). With glibc's defaults the
// main thread's 8 MB is above the initial mmap threshold and faults all 2,048 pages again (a standalone check in a
// fresh process: 2,048 untuned, 0 tuned).
TEST(CpuAllocator, MallocTuningKeepsFreedMemoryForReuse) {
  const MallocTuning t = malloc_tuning();
#if defined(__GLIBC__) && !defined(SW_TEST_ASAN)
  for (const char* var : {"SW_MALLOC_TUNING", "SW_CPU_ALLOCATOR"}) {
    const char* v = std::getenv(var);
    if (v && std::string(v) == "default") GTEST_SKIP() << var << "=default: the tuning is switched off";
  }
  ASSERT_TRUE(t.active);
  EXPECT_EQ(t.mmap_threshold, size_t(32) << 20);
  EXPECT_EQ(t.trim_threshold, size_t(512) << 20);
  EXPECT_LT(refault_pages(size_t(8) << 20), 64);
  long worker = -1;
  std::thread([&] {
    refault_pages(size_t(8) << 20);  // the new arena's first heap grows once
    worker = refault_pages(size_t(8) << 20);
  }).join();
  EXPECT_LT(worker, 64);
#else
  GTEST_SKIP() << "not glibc malloc (a sanitizer's)";
#endif
}

TEST(CpuAllocator, ReusesLargeBlocksAndForwardsSmallOnes) {
  ASSERT_TRUE(install_cpu_caching_allocator());  // test main installed it already: idempotent
  set_cpu_caching_enabled(true);
  const CpuAllocatorStats s0 = cpu_allocator_stats();
  void* first = nullptr;
  {
    torch::Tensor a = torch::full({3 << 20}, 2.5f);  // 12 MB -> a fresh 12 MB block
    first = a.data_ptr();
    EXPECT_FLOAT_EQ(a[12345].item<float>(), 2.5f);
  }
  const CpuAllocatorStats s1 = cpu_allocator_stats();
  EXPECT_GE(s1.cached_bytes, size_t(12) << 20);
  torch::Tensor b = torch::arange(3 << 20, torch::kFloat32);  // same size class -> the same block again
  EXPECT_EQ(b.data_ptr(), first);
  EXPECT_FLOAT_EQ(b[3000000].item<float>(), 3000000.f);  // the reused block holds the new values
  const CpuAllocatorStats s2 = cpu_allocator_stats();
  EXPECT_EQ(s2.cached_allocs, s1.cached_allocs + 1);
  torch::Tensor small = torch::ones({1000});
  EXPECT_EQ(cpu_allocator_stats().small_allocs, s2.small_allocs + 1);
  EXPECT_GE(s2.fresh_allocs, s0.fresh_allocs + 1);
  b = torch::Tensor();  // the 12 MB block is free again
  // a block much larger than the request is not handed out (bounded waste)
  torch::Tensor c = torch::empty({1 << 20}, torch::kFloat32);  // 4 MB while only a 12 MB block might be free
  EXPECT_NE(c.data_ptr(), first);
}

TEST(CpuAllocator, ConcurrentUseKeepsValuesAndAccounting) {
  set_cpu_caching_enabled(true);
  std::vector<std::thread> threads;
  std::vector<double> sums(4, 0.0);
  for (int t = 0; t < 4; ++t) {
    threads.emplace_back([t, &sums] {
      for (int i = 0; i < 20; ++i) {
        torch::Tensor x = torch::full({(1 + (i % 3)) << 19}, float(t + 1));
        sums[t] += x.sum().item<double>() / x.numel();
      }
    });
  }
  for (auto& th : threads) th.join();
  for (int t = 0; t < 4; ++t) EXPECT_DOUBLE_EQ(sums[t], 20.0 * (t + 1));
  EXPECT_EQ(cpu_allocator_stats().in_use_bytes % (size_t(2) << 20), 0u);
}

TEST(CpuAllocator, RawInterfaceAndOneDnnConvolutionWork) {
  set_cpu_caching_enabled(true);
  c10::Allocator* a = c10::GetCPUAllocator();
  for (size_t n : {size_t(100), size_t(3) << 20}) {  // forwarded small block and cached large block
    void* p = a->raw_allocate(n);
    ASSERT_NE(p, nullptr);
    std::memset(p, 7, n);
    a->raw_deallocate(p);
  }
  // oneDNN (mkldnn_convolution) allocates its scratch through raw_allocate
  torch::Tensor x = torch::ones({1, 16, 64, 64});
  torch::Tensor w = torch::ones({32, 16, 3, 3});
  torch::Tensor y = torch::conv2d(x, w, {}, 1, 1);
  EXPECT_FLOAT_EQ(y[0][0][10][10].item<float>(), 16.f * 9.f);
  EXPECT_FLOAT_EQ(y[0][5][0][0].item<float>(), 16.f * 4.f);
}

TEST(CpuAllocator, DisablingForwardsEverythingAndEmptiesTheCache) {
  set_cpu_caching_enabled(true);
  { torch::Tensor a = torch::zeros({1 << 22}); }
  set_cpu_caching_enabled(false);
  EXPECT_EQ(cpu_allocator_stats().cached_bytes, 0u);
  const uint64_t fresh = cpu_allocator_stats().fresh_allocs;
  { torch::Tensor a = torch::zeros({1 << 22}); EXPECT_EQ(a.sum().item<float>(), 0.f); }
  EXPECT_EQ(cpu_allocator_stats().fresh_allocs, fresh);
  EXPECT_EQ(cpu_allocator_stats().cached_bytes, 0u);
  set_cpu_caching_enabled(true);
}

}  // namespace
}  // namespace sw
