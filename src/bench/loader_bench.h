// Throughput of the input pipeline (`sparseworld bench --mode loader`): samples per second through the real
// DataLoader (worker threads, JPEG decode, Pillow-exact resize/crop/flip, photometric jitter when enabled,
// normalisation, matrices, Occ3D GT), and the rate per CPU core, from which a many-core host is extrapolated.
//
// The per-core rate is samples / CPU-seconds of this process over the timed epoch (getrusage), so it is
// meaningful on a shared machine where wall time also measures the other jobs; samples_per_second is wall time.
#pragma once
#include <cstdint>
#include <string>

#include "data/data_config.h"
#include "data/temporal.h"

namespace sw {

struct LoaderBenchOptions {
  std::string split = "all";  ///< as data.train_split
  bool train = true;          ///< training augmentation (random scale/crop/flip, photometric) or the test transform
  int workers = 0;            ///< loader threads; 0 = one per hardware thread
  int samples = 24;           ///< samples timed (after the warm-up)
  int warmup = 2;             ///< samples loaded first and not timed
  int batch_size = 1;
  std::string gt = "auto";    ///< "on", "off" or "auto" (on when the first sample's labels.npz exists)
  uint64_t seed = 17;
  int extrapolate_cores = 16;
  bool single_threaded_workers = true;  ///< LoaderOptions::single_threaded_workers (false: each worker may open OpenMP teams)
  bool scalar_resize = false;  ///< run the whole loader on the scalar resize passes (ImageAug::vector_passes off)
  bool reference_gt = false;   ///< the workers build the GT point sets with the tensor implementation (sw::reference)
};

struct MachineInfo {
  int hardware_threads = 0;
  std::string cpu_model;
  double load_average_1m = -1;  ///< /proc/loadavg, -1 if unknown
};
MachineInfo machine_info();

struct LoaderBenchResult {
  MachineInfo machine;
  int workers = 0;
  int64_t dataset_samples = 0;  ///< temporal samples of the split with all their image files present
  int64_t skipped_missing_images = 0;
  int64_t samples = 0;          ///< timed samples
  int64_t images_per_sample = 0;
  int src_w = 0, src_h = 0;     ///< size of the first decoded image
  bool gt = false, train = false, photometric = false;
  bool gt_points = false;  ///< the workers also build the losses' GT point sets (training transform with GT, as the trainer)
  bool pinned = false;     ///< the workers page-lock each batch (training transform on a machine with CUDA, as the trainer)
  bool single_threaded_workers = true;
  double seconds = 0, cpu_seconds = 0;
  double samples_per_second = 0;
  double samples_per_cpu_second = 0;  ///< the per-core rate
  double extrapolated_samples_per_second = 0;  ///< per-core rate x extrapolate_cores (ideal scaling)
  int extrapolate_cores = 0;
  /// with photometric jitter: ms per network-size image of the jitter + normalisation step alone, the scalar
  /// transcription of the spec vs the loader's vectorised fused pass (same run, same draws)
  double photometric_ms_reference = 0, photometric_ms = 0;
  /// the fused decode + resize + crop + flip of the first sample's images with its augmentation draw, ms per image:
  /// scalar passes vs the vector passes (same run, same bytes; equal when this CPU has no AVX2)
  double resize_ms_scalar = 0, resize_ms_vector = 0;
  bool vector_resize = false;  ///< the timed epochs ran the vector passes
  /// with GT: ms to build the first sample's GT point sets (attach_gt_points: F+1 single-frame sets + the filtered
  /// stacked GT), the tensor implementation vs the loader's (same run, same grids), and ms to read its F+1 labels.npz
  double gt_points_ms_reference = 0, gt_points_ms = 0, occ_read_ms = 0;
  bool reference_gt = false;  ///< the timed epochs built the GT point sets with the tensor implementation
  double peak_rss_mb = 0;     ///< the process's peak resident memory (getrusage ru_maxrss) at the end of the run
};

/// Run the benchmark on the dataset of `cfg` (data.dataroot / data.version, through the index cache).
/// Throws DataError when the split has no sample whose images all exist.
LoaderBenchResult run_loader_bench(const DataConfig& cfg, const TemporalOptions& temporal,
                                   const LoaderBenchOptions& o);

/// One JSON object (keys in a fixed order); `config_hash` is printed with it.
std::string loader_bench_json(const LoaderBenchResult& r, const std::string& config_hash);

}  // namespace sw
