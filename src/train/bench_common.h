// Pieces shared by the model benchmarks (`bench --mode infer`, `bench --mode train`): the synthetic camera rig,
// device synchronisation, peak-memory accounting, the card's measured rates.
#pragma once
#include <torch/torch.h>

#include <string>
#include <utility>
#include <vector>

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

/// Resolves "cpu" | "cuda" | "auto"; throws ConfigError for other names or cuda without a device.
torch::Device resolve_device(const std::string& name);

}  // namespace bench
}  // namespace sw
