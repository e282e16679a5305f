// Multi-threaded batch loader over an OccDataset: epoch-seeded shuffle, rank sharding (DistributedSampler
// semantics), worker threads with a bounded prefetch, deterministic output order and content per (seed, epoch)
// whatever the thread timing, and the data.on_corrupt_image policy.
#pragma once
#include <condition_variable>
#include <cstddef>
#include <cstdint>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <thread>
#include <vector>

#include "data/dataset.h"

namespace sw {

struct LoaderOptions {
  int64_t batch_size = 1;
  bool shuffle = false;
  uint64_t seed = 0;
  int rank = 0, world_size = 1;
  int num_workers = 0;   ///< 0: load in the calling thread
  int prefetch = 2;      ///< batches prepared ahead per worker
  bool drop_last = false;
  bool skip_corrupt = true;  ///< data.on_corrupt_image == "skip": drop a sample whose load throws DataError
  bool build_gt_points = false;  ///< workers also build the losses' GT point sets (attach_gt_points) when occ is loaded
  bool reference_gt_points = false;  ///< ... with the tensor implementation (benchmark baseline; same values)
  bool pin_memory = false;       ///< workers page-lock every batch (pin_batch) for asynchronous copies to a CUDA device
  int pin_device = 0;            ///< the CUDA device the batches go to (its context does the pinning)
  bool single_threaded_workers = true;  ///< worker threads run LibTorch ops on one thread each (no OpenMP team per
                                        ///< worker: set_intra_op_threads_of_this_thread(1))
};

/// LibTorch's intra-op thread count for the calling thread only (ATen's OpenMP parallel_for opens a team of the
/// calling thread's OpenMP thread count, all cores by default, so N loader threads on N cores would each start an
/// N-thread team). Returns false where LibTorch has no OpenMP runtime (nothing changed then).
bool set_intra_op_threads_of_this_thread(int n);

class DataLoader {
 public:
  DataLoader(std::shared_ptr<const OccDataset> dataset, const LoaderOptions& opts);
  ~DataLoader();
  DataLoader(const DataLoader&) = delete;
  DataLoader& operator=(const DataLoader&) = delete;

  /// Dataset indices of this rank for `epoch`, in order (padded by wrapping so every rank gets the same count).
  std::vector<size_t> epoch_indices(int64_t epoch) const;
  /// Batches per epoch on this rank.
  size_t num_batches() const;

  /// Start an epoch (stops any running one). Sample i of epoch e gets the augmentation seed mix(seed, e).
  /// `first_batch` resumes mid-epoch: batches before it are not loaded and next() hands batch first_batch
  /// first, with exactly the content it has in an uninterrupted epoch. `end_batch` (if smaller than
  /// num_batches()) ends the epoch early, so no batch beyond a per-epoch iteration cap is loaded.
  void start_epoch(int64_t epoch, size_t first_batch = 0, size_t end_batch = SIZE_MAX);
  /// The next batch in order, or nullopt at the end of the epoch. Throws the load error when not skipping.
  std::optional<SampleBatch> next();
  /// Samples dropped because their load threw a DataError (skip policy), over the loader's life.
  int64_t skipped() const;

 private:
  void stop();
  void worker_loop();
  std::optional<SampleBatch> load_batch(size_t b, std::exception_ptr& err);

  std::shared_ptr<const OccDataset> ds_;
  LoaderOptions o_;
  std::vector<size_t> order_;
  std::vector<std::vector<size_t>> batches_;
  uint64_t epoch_seed_ = 0;
  size_t next_to_hand_ = 0, next_to_start_ = 0;
  struct Result {
    std::optional<SampleBatch> batch;
    std::exception_ptr error;
  };
  std::map<size_t, Result> ready_;
  std::vector<std::thread> workers_;
  mutable std::mutex mu_;
  std::condition_variable cv_work_, cv_ready_;
  bool stopping_ = false;
  int64_t skipped_ = 0;
};

}  // namespace sw
