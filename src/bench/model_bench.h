// `sparseworld bench --mode infer|train`: whole-model inference and training speed, every variant measured side by
// side in one run against the plain path (issue: GPU performance). Figures printed as one JSON object plus a table.
//
// Inference = normalised images (B, T*V, 3, H, W) + ego2img + ego state -> the 7 semantic grids (current frame and
// every forecast step, voxelised exactly as the evaluator does) and the planned trajectory, synchronised at the end.
// "full" runs the backbone on all T*V images; "streaming" runs it on the newest frame's V images and reuses the
// backbone features of the T-1 previous frames (the test-time cache of the reference, docs/data-eval.md §5.7).
// Weights are random (speed does not depend on them); the camera rig is a nuScenes-like ring of six cameras so
// that the sampling points project into the images as in real data.
//
// Training = one optimiser step exactly as the trainer makes it (TASS assignment, forward, every loss term of the
// phase incl. the 1-NN matchings, backward, global-norm clipping, AdamW), on a synthetic batch whose Occ3D grids
// have a realistic number of occupied voxels (a ground layer plus boxes, ~50 k per frame, the ego moving 1.6 m per
// future step). Rows are variant x phase: pretraining (one forecast step, weight 0, stacked GT) and finetuning at
// the full curriculum (K = F forecast steps, temporal mask, trajectory terms).
#pragma once
#include <string>
#include <vector>

#include "config/config.h"

namespace sw {

struct ModelBenchOptions {
  std::string device = "auto";  ///< cpu, cuda, auto
  int64_t steps = 20;           ///< timed iterations per variant
  int64_t warmup = 3;           ///< untimed iterations per variant first
  int64_t batch = 1;
  bool with_voxelize = true;    ///< include the 7 voxelisations (end to end); off = network only
  std::vector<std::string> variants;  ///< names to run (empty = all for the device)
  std::string phase = "both";   ///< train mode: pretrain, finetune or both
  /// When set: after timing, each variant runs profile_iters more iterations under LibTorch's profiler
  /// (bench/op_profile.h) and writes <dir>/<variant>.md (kernel and operator tables) and <dir>/<variant>.trace.json.
  std::string profile_dir;
  int64_t profile_iters = 3;
};

struct ModelBenchRow {
  std::string name;             ///< e.g. "plain/full", "fast/streaming"; train mode: "fast/bf16 finetune"
  std::string precision;        ///< fp32 | bf16
  std::string phase;            ///< train mode: pretrain | finetune (speed-ups compare rows of one phase)
  bool cuda_kernels = false, channels_last = false, streaming = false, caching_cpu_allocator = false;
  double mean_ms = 0, p50_ms = 0, p90_ms = 0, fps = 0;  ///< fps = batch / mean latency (train: samples/s)
  double peak_mem_mb = 0;       ///< CUDA: peak allocated by the caching allocator; CPU: process peak RSS so far
  bool graph = false;           ///< head replayed as a CUDA graph
  std::string optimizer;        ///< train mode: "multi-tensor" | "per-tensor" (AdamW step + gradient clipping)
  std::string note;             ///< e.g. why a graph capture fell back to eager
  /// With --profile: device busy time (sum of CUDA kernel / copy durations) and host wall time per iteration
  /// while profiled; 0 when not profiled or no device events were recorded.
  double profile_busy_ms = 0, profile_wall_ms = 0;
};

struct ModelBenchReport {
  std::string mode = "infer";   ///< infer | train
  std::string device_name, torch_version, cuda_version, config_hash;
  std::string blas;             ///< the CPU BLAS serving sgemm_ (core/blas.h)
  int64_t batch = 1, images_per_sample = 0, queries = 0;
  double card_bf16_tflops = 0;  ///< measured: 8192^3 bf16 matmul rate (CUDA only)
  double card_copy_gbps = 0;    ///< measured: device-to-device copy bandwidth, read + write bytes (CUDA only)
  /// train: milliseconds to build one batch's GT point sets on the host (attach_gt_points). The trainer's loader
  /// workers do this, off the training thread, so it is not part of the step time (it is part of the loader's rate).
  double host_gt_ms = 0;
  int64_t param_tensors = 0, param_elements = 0;  ///< train: trainable tensors / values the optimiser updates
  std::vector<ModelBenchRow> rows;
  std::string json() const;
  std::string table() const;  ///< markdown, with speed-ups against the first row
};

/// Runs the inference benchmark. Throws ConfigError for an unknown variant name or an unavailable device.
ModelBenchReport run_infer_bench(const Config& cfg, const ModelBenchOptions& opts);

/// Names of the inference variants for a device ("cpu" or "cuda").
std::vector<std::string> infer_bench_variants(const std::string& device_type);

/// Runs the training-step benchmark (see above). Throws ConfigError for an unknown variant or phase.
ModelBenchReport run_train_bench(const Config& cfg, const ModelBenchOptions& opts);

/// Names of the training variants for a device ("cpu" or "cuda").
std::vector<std::string> train_bench_variants(const std::string& device_type);

}  // namespace sw
