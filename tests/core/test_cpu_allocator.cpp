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

/// Whether the caching allocator is LibTorch's CPU allocator (test main installs it unless SW_CPU_ALLOCATOR=default).
bool caching_allocator_installed() {
  const char* v = std::getenv("SW_CPU_ALLOCATOR");
  return !(v && std::string(v) == "default") && install_cpu_caching_allocator();
}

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
  if (!caching_allocator_installed()) GTEST_SKIP() << "SW_CPU_ALLOCATOR=default";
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

// The raw interface (c10/core/Allocator.h) needs data == context and raw_deleter() on every DataPtr of
// allocate(): oneDNN frees what it got from raw_allocate through raw_deallocate. Forwarded small blocks, blocks made
// while caching is off and large cached blocks all qualify, and a block freed after caching was switched back on
// goes back to the allocator that made it.
TEST(CpuAllocator, EveryDataPtrSupportsTheRawInterface) {
  if (!caching_allocator_installed()) GTEST_SKIP() << "SW_CPU_ALLOCATOR=default";
  set_cpu_caching_enabled(true);
  c10::Allocator* a = c10::GetCPUAllocator();
  ASSERT_NE(a->raw_deleter(), nullptr);
  const size_t in_use = cpu_allocator_stats().in_use_bytes;
  for (bool caching : {true, false}) {
    set_cpu_caching_enabled(caching);
    for (size_t n : {size_t(0), size_t(100), size_t(3) << 20}) {
      c10::DataPtr d = a->allocate(n);
      EXPECT_EQ(d.get(), d.get_context()) << n << " bytes, caching " << caching;
      EXPECT_EQ(d.get_deleter(), a->raw_deleter()) << n << " bytes, caching " << caching;
    }
  }
  set_cpu_caching_enabled(false);
  void* made_off = a->raw_allocate(size_t(3) << 20);  // c10's block
  set_cpu_caching_enabled(true);
  std::memset(made_off, 1, size_t(3) << 20);
  a->raw_deallocate(made_off);
  for (size_t n : {size_t(100), size_t(3) << 20}) {  // forwarded small block and cached large block
    void* p = a->raw_allocate(n);
    ASSERT_NE(p, nullptr);
    std::memset(p, 7, n);
    a->raw_deallocate(p);
  }
  EXPECT_EQ(cpu_allocator_stats().in_use_bytes, in_use);
}

/// Runs `f` with oneDNN switched on or off for ATen's convolution dispatch, restoring the setting after.
template <class F>
torch::Tensor with_mkldnn(bool on, F f) {
  const bool before = at::globalContext().userEnabledMkldnn();
  at::globalContext().setUserEnabledMkldnn(on);
  torch::Tensor out;
  try {
    out = f();
  } catch (...) {
    at::globalContext().setUserEnabledMkldnn(before);
    throw;
  }
  at::globalContext().setUserEnabledMkldnn(before);
  return out;
}

// oneDNN allocates mkldnn tensors and its scratch through raw_allocate / raw_deallocate: with the caching allocator
// it used to abort in raw_deallocate. Each oneDNN route (a conv2d large enough for ATen to dispatch it to oneDNN,
// mkldnn_convolution itself, and a conv2d on a tensor converted with to_mkldnn(), of blocks above and below 1 MB)
// gives what c10's own allocator gives, and what the plain (non-oneDNN) convolution gives.
TEST(CpuAllocator, OneDnnConvolutionsMatchTheDefaultAllocator) {
  if (!caching_allocator_installed()) GTEST_SKIP() << "SW_CPU_ALLOCATOR=default";
  if (!at::hasMKLDNN()) GTEST_SKIP() << "LibTorch built without oneDNN";
  torch::manual_seed(3);
  const torch::Tensor x = torch::randn({2, 16, 64, 64});    // 512 KB
  const torch::Tensor big = torch::randn({1, 32, 128, 128});  // 2 MB: a cached block through the raw interface
  const torch::Tensor w = torch::randn({32, 16, 3, 3}), w2 = torch::randn({8, 32, 3, 3});
  const torch::Tensor b = torch::randn({32}), b2 = torch::randn({8});
  auto run_all = [&] {
    std::vector<torch::Tensor> r;
    for (int rep = 0; rep < 2; ++rep) {  // the second time from cached blocks
      r.clear();
      r.push_back(with_mkldnn(true, [&] { return torch::conv2d(x, w, b, 1, 1); }));
      r.push_back(torch::mkldnn_convolution(x, w, b, {1, 1}, {1, 1}, {1, 1}, 1));
      r.push_back(with_mkldnn(true, [&] { return torch::conv2d(x.to_mkldnn(), w, b, 1, 1).to_dense(); }));
      r.push_back(with_mkldnn(true, [&] { return torch::conv2d(big.to_mkldnn(), w2, b2, 1, 1).to_dense(); }));
    }
    return r;
  };
  set_cpu_caching_enabled(false);
  const std::vector<torch::Tensor> reference = run_all();
  const torch::Tensor plain = with_mkldnn(false, [&] { return torch::conv2d(x, w, b, 1, 1); });
  const torch::Tensor plain_big = with_mkldnn(false, [&] { return torch::conv2d(big, w2, b2, 1, 1); });
  set_cpu_caching_enabled(true);
  const CpuAllocatorStats s0 = cpu_allocator_stats();
  const std::vector<torch::Tensor> cached = run_all();
  const CpuAllocatorStats s1 = cpu_allocator_stats();
  EXPECT_GT(s1.cached_allocs + s1.fresh_allocs, s0.cached_allocs + s0.fresh_allocs);  // large blocks were ours
  ASSERT_EQ(cached.size(), reference.size());
  for (size_t i = 0; i < cached.size(); ++i) {
    EXPECT_TRUE(torch::allclose(cached[i], reference[i], 1e-5, 1e-5))
        << "route " << i << ": max diff " << (cached[i] - reference[i]).abs().max().item<float>();
    const torch::Tensor& p = i == 3 ? plain_big : plain;
    EXPECT_TRUE(torch::allclose(cached[i], p, 1e-4, 1e-3))
        << "route " << i << " vs plain: max diff " << (cached[i] - p).abs().max().item<float>();
  }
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
