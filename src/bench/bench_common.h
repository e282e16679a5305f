// Pieces shared by the model benchmarks (`bench --mode infer`, `bench --mode train`): the synthetic camera rig,
// device synchronisation, peak-memory accounting, the card's measured rates.
#pragma once
#include <torch/torch.h>

#include <functional>
#include <string>
#include <utility>
#include <vector>

#include "bench/model_bench.h"
#include "config/config.h"
#include "core/device.h"

namespace sw {
namespace bench {

/// (frames * views, 4, 4) ego -> homogeneous pixels of a nuScenes-like ring of six cameras (spec camera order)
/// 1.5 m above the ego origin, pinhole with a 70 degree horizontal field of view in network-input pixels.
torch::Tensor camera_rig(int64_t views, int64_t frames, int64_t h, int64_t w);

/// cudaDeviceSynchronize on a CUDA device, nothing on the CPU.
void sync(const torch::Device& d);

/// CUDA: peak bytes allocated by the caching allocator since reset_peak (MiB); CPU: process peak RSS so far.
double peak_mb(const torch::Device& d);
void reset_peak(const torch::Device& d);

/// "NVIDIA H100 80GB HBM3" or "CPU (N threads)".
std::string device_name(const torch::Device& d);

/// CUDA runtime version "13.0" of the build, "none" without CUDA.
std::string cuda_runtime_version();

/// Nearest-rank percentile, q in [0, 1].
double percentile(std::vector<double> v, double q);

/// The card's achievable rates measured on `d`: {bf16 8192^3 matmul TFLOP/s, device copy GB/s (read + write)};
/// {0, 0} on the CPU.
std::pair<double, double> measure_card(const torch::Device& d);


/// Throws ConfigError naming the first of `requested` that is not in `known` ("bench: unknown <what> variant").
void check_variant_names(const std::vector<std::string>& requested, const std::vector<std::string>& known,
                         const torch::Device& d, const std::string& what);

/// The names of a variant table (anything with a `name` member).
template <class V>
std::vector<std::string> variant_names(const std::vector<V>& variants) {
  std::vector<std::string> names;
  for (const auto& v : variants) names.push_back(v.name);
  return names;
}

/// Whether variant `name` runs: every one when nothing was requested, else the requested ones.
bool variant_selected(const std::vector<std::string>& requested, const std::string& name);

/// A report with the header filled: mode, device, versions, config hash, batch, images per sample, queries and
/// the card's measured rates (measure_card).
ModelBenchReport begin_report(const Config& cfg, const ModelBenchOptions& o, const torch::Device& d, const std::string& mode);

/// Random model inputs of `batch` samples on the CPU (drawn in this order from the global generator): images
/// (B, T*V, 3, H, W) ~ N(0, 1), ego2img (B, T*V, 4, 4) of camera_rig, ego_state (B, ego_state_dim) ~ N(0, 0.25).
struct RandomInputs {
  torch::Tensor images, ego2img, ego_state;
};
RandomInputs random_inputs(const Config& cfg, int64_t batch);

/// Conv weights in channels-last memory format, as Module.to(memory_format=channels_last) does.
void conv_weights_channels_last(torch::nn::Module& m);

/// `warmup` untimed calls, then `steps` timed ones (ms each).
std::vector<double> time_calls(const std::function<void()>& call, int64_t warmup, int64_t steps);

/// With o.profile_dir set: profiles o.profile_iters calls of `step` (bench/op_profile.h), writes
/// <dir>/<row name>.md and .trace.json (spaces and slashes in the name become '_') and fills
/// r.profile_busy_ms / profile_wall_ms. Does nothing when profile_dir is empty.
void profile_variant(const std::function<void()>& step, const ModelBenchOptions& o, const torch::Device& d,
                     ModelBenchRow& r);

/// mean / p50 / p90 of `ms`, fps = batch per mean latency, peak memory of `d`.
void set_timing(ModelBenchRow& r, const std::vector<double>& ms, int64_t batch, const torch::Device& d);

}  // namespace bench
}  // namespace sw
