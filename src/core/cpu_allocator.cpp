#include "core/cpu_allocator.h"

#include <c10/core/Allocator.h>
#include <c10/core/CPUAllocator.h>
#include <sys/mman.h>
#if defined(__GLIBC__)
#include <malloc.h>
#endif

#include <algorithm>
#include <array>
#include <atomic>
#include <cstdlib>
#include <cstring>
#include <map>
#include <mutex>
#include <new>
#include <string>
#include <unordered_map>
#include <vector>

#include "core/torch_compat.h"

namespace sw {
namespace {

constexpr size_t kGranule = size_t(2) << 20;  // 2 MB: huge-page size, and the size-class step

// LibTorch's raw interface (raw_allocate / raw_deallocate, through which oneDNN / ideep allocate their tensors and
// scratch buffers) works only if every DataPtr has data == context and carries the deleter raw_deleter() returns
// (c10/core/Allocator.h). So blocks are identified by their data pointer alone, and every DataPtr handed out, the
// forwarded small ones included, carries `release`, which tells the two kinds apart by looking the pointer up.
class CachingCpuAllocator final : public c10::Allocator {
 public:
  CachingCpuAllocator(c10::Allocator* fallback, size_t max_cached, size_t min_block)
      : fallback_(fallback),
        fallback_raw_deleter_(fallback->raw_deleter()),
        max_cached_(max_cached),
        min_block_(min_block) {}

  c10::DataPtr allocate(size_t n) SW_ALLOCATOR_ALLOCATE_CONST override {
    if (n < min_block_ || !enabled_.load(std::memory_order_relaxed)) {
      // no lock on this path: every small tensor of every loader worker passes here
      small_allocs_.fetch_add(1, std::memory_order_relaxed);
      c10::DataPtr d = fallback_->allocate(n);
      // a fallback without the raw interface keeps its own DataPtr (and raw_deleter() says null, as it would)
      if (!fallback_raw_deleter_ || d.get() != d.get_context()) return d;
      void* p = d.release_context();
      return c10::DataPtr(p, p, &CachingCpuAllocator::release, c10::Device(c10::DeviceType::CPU));
    }
    const size_t size = (n + kGranule - 1) / kGranule * kGranule;
    void* p = take(size);
    if (!p) {
      p = mmap(nullptr, size, PROT_READ | PROT_WRITE, MAP_PRIVATE | MAP_ANONYMOUS, -1, 0);
      if (p == MAP_FAILED) {
        // Give the cache back and retry once before reporting out-of-memory.
        cpu_release();
        p = mmap(nullptr, size, PROT_READ | PROT_WRITE, MAP_PRIVATE | MAP_ANONYMOUS, -1, 0);
        if (p == MAP_FAILED) throw std::bad_alloc();
      }
#ifdef MADV_HUGEPAGE
      madvise(p, size, MADV_HUGEPAGE);
#endif
      std::lock_guard<std::mutex> lock(mu_);
      ++stats_.fresh_allocs;
      mark_in_use(p, size);
      stats_.in_use_bytes += size;
      stats_.peak_bytes = std::max(stats_.peak_bytes, stats_.in_use_bytes + stats_.cached_bytes);
    }
    return c10::DataPtr(p, p, &CachingCpuAllocator::release, c10::Device(c10::DeviceType::CPU));
  }

  // The same function for every DataPtr of allocate(), as the raw interface requires.
  c10::DeleterFnPtr raw_deleter() const override {
    return fallback_raw_deleter_ ? &CachingCpuAllocator::release : nullptr;
  }

#if SW_ALLOCATOR_NEEDS_COPY_DATA
  void copy_data(void* dest, const void* src, std::size_t count) const override { std::memcpy(dest, src, count); }
#endif

  static void release(void* ptr) { instance_->give_back(ptr); }

  CpuAllocatorStats stats() const {
    std::lock_guard<std::mutex> lock(mu_);
    CpuAllocatorStats s = stats_;
    s.small_allocs = small_allocs_.load(std::memory_order_relaxed);
    return s;
  }

  void cpu_release() const {
    std::vector<std::pair<void*, size_t>> drop;
    {
      std::lock_guard<std::mutex> lock(mu_);
      for (auto& [size, ptrs] : free_) {
        for (void* p : ptrs) drop.emplace_back(p, size);
      }
      free_.clear();
      stats_.cached_bytes = 0;
    }
    for (auto& [p, size] : drop) munmap(p, size);
  }

  static CachingCpuAllocator* instance_;
  mutable std::atomic<bool> enabled_{true};

 private:
  // The smallest cached block of at least `size` bytes and at most 1.25 x `size` (bounded waste).
  void* take(size_t size) const {
    std::lock_guard<std::mutex> lock(mu_);
    auto it = free_.lower_bound(size);
    if (it == free_.end() || it->first > size + size / 4) return nullptr;
    const size_t got = it->first;
    void* p = it->second.back();
    it->second.pop_back();
    if (it->second.empty()) free_.erase(it);
    ++stats_.cached_allocs;
    stats_.cached_bytes -= got;
    stats_.in_use_bytes += got;
    mark_in_use(p, got);
    return p;
  }

  // Large blocks in use, sharded by address so that freeing a small block (a lookup that finds nothing) rarely
  // waits for another thread. Lock order: mu_ before a shard's lock.
  struct Shard {
    std::mutex mu;
    std::unordered_map<void*, size_t> blocks;
  };
  static constexpr size_t kShards = 64;
  Shard& shard_of(void* p) const {
    const auto a = reinterpret_cast<uintptr_t>(p);
    return shards_[((a >> 12) ^ (a >> 21)) % kShards];  // large blocks are page aligned
  }
  void mark_in_use(void* p, size_t size) const {
    Shard& sh = shard_of(p);
    std::lock_guard<std::mutex> lock(sh.mu);
    sh.blocks[p] = size;
  }
  // The size of large block `p` (0: not one of ours), which is no longer marked in use.
  size_t unmark_in_use(void* p) const {
    Shard& sh = shard_of(p);
    std::lock_guard<std::mutex> lock(sh.mu);
    auto it = sh.blocks.find(p);
    if (it == sh.blocks.end()) return 0;
    const size_t size = it->second;
    sh.blocks.erase(it);
    return size;
  }

  void give_back(void* p) const {
    if (!p) return;
    const size_t size = unmark_in_use(p);
    if (size == 0) {
      // a block of the fallback allocator: a small one, one made while caching was off, or one from before install
      if (fallback_raw_deleter_) fallback_raw_deleter_(p);
      return;
    }
    {
      std::lock_guard<std::mutex> lock(mu_);
      stats_.in_use_bytes -= size;
      if (enabled_.load(std::memory_order_relaxed) && stats_.cached_bytes + size <= max_cached_) {
        stats_.cached_bytes += size;
        free_[size].push_back(p);
        return;
      }
    }
    munmap(p, size);
  }

  c10::Allocator* fallback_;
  c10::DeleterFnPtr fallback_raw_deleter_;  // null: the fallback has no raw interface, so neither has this one
  size_t max_cached_;
  size_t min_block_;
  mutable std::mutex mu_;
  mutable std::map<size_t, std::vector<void*>> free_;
  mutable std::array<Shard, kShards> shards_;
  mutable CpuAllocatorStats stats_;  // small_allocs lives in small_allocs_
  mutable std::atomic<uint64_t> small_allocs_{0};
};

CachingCpuAllocator* CachingCpuAllocator::instance_ = nullptr;
std::once_flag install_once;
MallocTuning tuning;

constexpr size_t kMmapThreshold = size_t(32) << 20;  // glibc's largest allowed value on 64-bit (HEAP_MAX_SIZE / 2)
constexpr size_t kTrimThreshold = size_t(512) << 20;

void apply_malloc_tuning() {
  const char* env = std::getenv("SW_MALLOC_TUNING");
  if (env && std::string(env) == "default") return;
#if defined(__GLIBC__)
  // mallopt returns 1 on success; fixing the mmap threshold also ends glibc's dynamic adjustment of both values.
  // Each setting is recorded on its own (a sanitizer's malloc ignores both); active = both took effect.
  if (mallopt(M_MMAP_THRESHOLD, static_cast<int>(kMmapThreshold)) == 1) tuning.mmap_threshold = kMmapThreshold;
  if (mallopt(M_TRIM_THRESHOLD, static_cast<int>(kTrimThreshold)) == 1) tuning.trim_threshold = kTrimThreshold;
  tuning.active = tuning.mmap_threshold != 0 && tuning.trim_threshold != 0;
#endif
}

}  // namespace

bool install_cpu_caching_allocator(size_t max_cached_bytes, size_t min_block_bytes) {
  const char* env = std::getenv("SW_CPU_ALLOCATOR");
  if (env && std::string(env) == "default") return CachingCpuAllocator::instance_ != nullptr;
  std::call_once(install_once, [&] {
    apply_malloc_tuning();
    // Leaked on purpose: tensors released during static destruction still return their blocks here.
    CachingCpuAllocator::instance_ =
        new CachingCpuAllocator(c10::GetDefaultCPUAllocator(), max_cached_bytes, min_block_bytes);
    c10::SetCPUAllocator(CachingCpuAllocator::instance_, /*priority=*/1);
  });
  return true;
}

MallocTuning malloc_tuning() { return tuning; }

CpuAllocatorStats cpu_allocator_stats() {
  return CachingCpuAllocator::instance_ ? CachingCpuAllocator::instance_->stats() : CpuAllocatorStats{};
}

void set_cpu_caching_enabled(bool enabled) {
  if (!CachingCpuAllocator::instance_) return;
  CachingCpuAllocator::instance_->enabled_ = enabled;
  if (!enabled) CachingCpuAllocator::instance_->cpu_release();
}

void cpu_allocator_release_cached() {
  if (CachingCpuAllocator::instance_) CachingCpuAllocator::instance_->cpu_release();
}

}  // namespace sw
