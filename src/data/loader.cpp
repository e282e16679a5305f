// Multi-threaded batch loader (see loader.h).
#include "data/loader.h"

#include <ATen/Parallel.h>
#include <dlfcn.h>
#include <spdlog/spdlog.h>

#include "core/error.h"

namespace sw {

bool set_intra_op_threads_of_this_thread(int n) {
  // omp_set_num_threads changes only the calling thread's ICV; it is looked up at run time because the OpenMP
  // runtime is LibTorch's own (Debian's libgomp, or the copy bundled in the PyTorch wheel under another name)
  using SetThreads = void (*)(int);
  static const auto set_threads = reinterpret_cast<SetThreads>(dlsym(RTLD_DEFAULT, "omp_set_num_threads"));
  if (!set_threads) return false;
  // ATen initialises each thread's OpenMP thread count lazily, once, on the thread's first parallel call (to the
  // process-wide setting): trigger that first, or it would undo the setting below
  (void)at::get_num_threads();
  set_threads(n);
  return true;
}

namespace {

uint64_t splitmix64(uint64_t x) {
  x += 0x9E3779B97F4A7C15ull;
  x = (x ^ (x >> 30)) * 0xBF58476D1CE4E5B9ull;
  x = (x ^ (x >> 27)) * 0x94D049BB133111EBull;
  return x ^ (x >> 31);
}
}  // namespace

DataLoader::DataLoader(std::shared_ptr<const OccDataset> dataset, const LoaderOptions& opts)
    : ds_(std::move(dataset)), o_(opts) {
  SW_CHECK(o_.batch_size >= 1, "DataLoader: batch_size ", o_.batch_size);
  SW_CHECK(o_.world_size >= 1 && o_.rank >= 0 && o_.rank < o_.world_size, "DataLoader: rank ", o_.rank,
           " of world ", o_.world_size);
  SW_CHECK(o_.num_workers >= 0 && o_.prefetch >= 1, "DataLoader: num_workers ", o_.num_workers, " prefetch ",
           o_.prefetch);
}

DataLoader::~DataLoader() { stop(); }

std::vector<size_t> DataLoader::epoch_indices(int64_t epoch) const {
  const size_t n = ds_->size();
  std::vector<size_t> perm(n);
  for (size_t i = 0; i < n; ++i) perm[i] = i;
  if (o_.shuffle) {
    uint64_t state = splitmix64(o_.seed ^ splitmix64(static_cast<uint64_t>(epoch)));
    for (size_t i = n; i > 1; --i) {  // Fisher-Yates with a portable generator
      state = splitmix64(state);
      std::swap(perm[i - 1], perm[state % i]);
    }
  }
  if (n == 0) return {};
  const size_t ws = static_cast<size_t>(o_.world_size);
  const size_t per_rank = (n + ws - 1) / ws;
  std::vector<size_t> out;
  for (size_t k = 0; k < per_rank; ++k) out.push_back(perm[(static_cast<size_t>(o_.rank) + k * ws) % n]);
  return out;
}

size_t DataLoader::num_batches() const {
  size_t n = epoch_indices(0).size();
  size_t bs = static_cast<size_t>(o_.batch_size);
  return o_.drop_last ? n / bs : (n + bs - 1) / bs;
}

void DataLoader::stop() {
  {
    std::lock_guard<std::mutex> l(mu_);
    stopping_ = true;
  }
  cv_work_.notify_all();
  for (auto& t : workers_) t.join();
  workers_.clear();
  std::lock_guard<std::mutex> l(mu_);
  stopping_ = false;
  ready_.clear();
}

void DataLoader::start_epoch(int64_t epoch, size_t first_batch, size_t end_batch) {
  stop();
  order_ = epoch_indices(epoch);
  batches_.clear();
  const size_t bs = static_cast<size_t>(o_.batch_size);
  for (size_t i = 0; i < order_.size(); i += bs) {
    if (o_.drop_last && i + bs > order_.size()) break;
    batches_.emplace_back(order_.begin() + static_cast<std::ptrdiff_t>(i),
                          order_.begin() + static_cast<std::ptrdiff_t>(std::min(order_.size(), i + bs)));
  }
  if (end_batch < batches_.size()) batches_.resize(end_batch);
  SW_CHECK(first_batch <= batches_.size(), "DataLoader: cannot start epoch ", epoch, " at batch ", first_batch, " of ",
           batches_.size());
  epoch_seed_ = splitmix64(o_.seed * 0x100000001B3ull + static_cast<uint64_t>(epoch));
  next_to_hand_ = next_to_start_ = first_batch;
  for (int w = 0; w < o_.num_workers; ++w) workers_.emplace_back([this] { worker_loop(); });
}

std::optional<SampleBatch> DataLoader::load_batch(size_t b, std::exception_ptr& err) {
  std::vector<LoadedSample> samples;
  try {
    for (size_t i : batches_[b]) {
      try {
        samples.push_back(ds_->get(i, epoch_seed_));
      } catch (const DataError& e) {
        if (!o_.skip_corrupt) throw;
        spdlog::warn("skipping sample {} ({}): {}", i, ds_->token(i), e.what());
        std::lock_guard<std::mutex> l(mu_);
        ++skipped_;
      }
    }
    if (samples.empty()) return std::nullopt;
    SampleBatch batch = collate(samples);
    if (o_.build_gt_points && batch.occ.defined()) attach_gt_points(batch, o_.reference_gt_points);
    if (o_.pin_memory) batch = pin_batch(std::move(batch), o_.pin_device);
    return batch;
  } catch (...) {
    err = std::current_exception();
    return std::nullopt;
  }
}

void DataLoader::worker_loop() {
  if (o_.single_threaded_workers) set_intra_op_threads_of_this_thread(1);
  const size_t capacity = static_cast<size_t>(o_.num_workers) * static_cast<size_t>(o_.prefetch);
  while (true) {
    size_t b;
    {
      std::unique_lock<std::mutex> l(mu_);
      cv_work_.wait(l, [&] {
        return stopping_ || (next_to_start_ < batches_.size() && next_to_start_ < next_to_hand_ + capacity);
      });
      if (stopping_) return;
      b = next_to_start_++;
    }
    Result r;
    r.batch = load_batch(b, r.error);
    {
      std::lock_guard<std::mutex> l(mu_);
      ready_[b] = std::move(r);
    }
    cv_ready_.notify_all();
  }
}

std::optional<SampleBatch> DataLoader::next() {
  while (true) {
    if (next_to_hand_ >= batches_.size()) return std::nullopt;
    Result r;
    if (o_.num_workers == 0) {
      r.batch = load_batch(next_to_hand_, r.error);
      ++next_to_hand_;
    } else {
      std::unique_lock<std::mutex> l(mu_);
      cv_ready_.wait(l, [&] { return ready_.count(next_to_hand_) > 0; });
      r = std::move(ready_[next_to_hand_]);
      ready_.erase(next_to_hand_);
      ++next_to_hand_;
      l.unlock();
      cv_work_.notify_all();
    }
    if (r.error) std::rethrow_exception(r.error);
    if (r.batch) return r.batch;
    // every sample of the batch was skipped: go on with the next one
  }
}

int64_t DataLoader::skipped() const {
  std::lock_guard<std::mutex> l(mu_);
  return skipped_;
}

}  // namespace sw
