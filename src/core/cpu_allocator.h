// A caching allocator for large CPU tensors.
//
// Why: every CPU tensor of more than a few hundred KB is a fresh mmap in glibc, so each allocation page-faults
// its whole size again. On virtual machines a 4 KB page fault costs ~20 us (measured on the 2-core Firecracker
// CI VM: a 44 MB tensor costs 0.22 s to allocate and touch, 0.004 s to reuse), which made one voxelisation
// (a few 200x200x16x17 volumes) take seconds. Blocks >= `min_block_bytes` are kept after release (size
// classes rounded to 2 MB, huge-page advised) and handed out again; smaller ones go to c10's default allocator.
// It supports LibTorch's raw interface (raw_allocate / raw_deallocate, used by oneDNN / ideep for mkldnn tensors
// and convolution scratch): every DataPtr it returns, forwarded ones included, has data == context and carries
// raw_deleter().
//
// Install once, before the first tensor (CLI main and test main do it). Set SW_CPU_ALLOCATOR=default in the
// environment to keep c10's allocator (e.g. to compare, or under a memory checker).
#pragma once
#include <cstddef>
#include <cstdint>

namespace sw {

struct CpuAllocatorStats {
  uint64_t cached_allocs = 0;   ///< large allocations served from the cache
  uint64_t fresh_allocs = 0;    ///< large allocations that mapped new memory
  uint64_t small_allocs = 0;    ///< forwarded to c10's default allocator
  size_t cached_bytes = 0;      ///< bytes held free in the cache now
  size_t in_use_bytes = 0;      ///< bytes of large blocks handed out now
  size_t peak_bytes = 0;        ///< max over time of in_use + cached
};

/// Installs the caching allocator as LibTorch's CPU allocator, unless SW_CPU_ALLOCATOR=default.
/// Idempotent. `max_cached_bytes`: free blocks beyond this are unmapped on release.
/// Returns true when the caching allocator is active.
bool install_cpu_caching_allocator(size_t max_cached_bytes = size_t(4) << 30, size_t min_block_bytes = size_t(1) << 20);

/// glibc malloc settings for a process whose many threads allocate and free the same sizes over and over (the
/// loader's workers: per-sample buffers below the caching allocator's 1 MB, the GT's 2.9 MB scratch grids, image
/// files). By default glibc returns freed memory at the top of each thread's arena to the OS (trim threshold twice
/// the dynamic mmap threshold, a few MB) and maps blocks above the mmap threshold afresh, so each sample faults its
/// pages in again; with 16 workers that was 3.4x the page faults of 2 workers on the same 96 samples (docs/data.md).
/// Tuned: mmap threshold 32 MB (glibc's maximum; larger tensors are the caching allocator's anyway) and trim
/// threshold 512 MB, i.e. freed memory stays in the arenas for reuse. Applied by install_cpu_caching_allocator
/// unless SW_MALLOC_TUNING=default (glibc's own behaviour) or SW_CPU_ALLOCATOR=default; no effect without glibc.
struct MallocTuning {
  bool active = false;
  size_t mmap_threshold = 0, trim_threshold = 0;  ///< bytes of each setting that took effect (0: glibc's own)
};
MallocTuning malloc_tuning();

/// Counters of the installed caching allocator (all zero when not installed).
CpuAllocatorStats cpu_allocator_stats();

/// Switches caching on/off at run time (off: every allocation goes to c10's default allocator and the cache is
/// emptied; blocks still in use return to the cache's accounting when released). For side-by-side benchmarks.
void set_cpu_caching_enabled(bool enabled);

/// Unmaps every cached free block (memory in use is untouched).
void cpu_allocator_release_cached();

}  // namespace sw
