#include "bench/bench_common.h"

#include <sys/resource.h>

#include <algorithm>
#include <chrono>
#include <filesystem>
#include <fstream>
#include <cmath>
#include <sstream>

#include "core/blas.h"
#include "core/error.h"
#include "core/log.h"
#include "core/strings.h"
#include "core/torch_compat.h"
#include "bench/op_profile.h"

#ifdef SW_WITH_CUDA
#include <c10/cuda/CUDACachingAllocator.h>
#include <cuda_runtime_api.h>
#endif

namespace sw {
namespace bench {

torch::Tensor camera_rig(int64_t views, int64_t frames, int64_t h, int64_t w) {
  const double yaw_deg[6] = {0, -55, 55, 180, 110, -110};
  const double f = 0.5 * static_cast<double>(w) / std::tan(35.0 * M_PI / 180.0);
  torch::Tensor out = torch::zeros({frames * views, 4, 4}, torch::kFloat64);
  auto a = out.accessor<double, 3>();
  for (int64_t t = 0; t < frames; ++t) {
    for (int64_t v = 0; v < views; ++v) {
      const double psi = yaw_deg[v % 6] * M_PI / 180.0;
      const double fwd[3] = {std::cos(psi), std::sin(psi), 0}, right[3] = {std::sin(psi), -std::cos(psi), 0},
                   down[3] = {0, 0, -1};
      const double c[3] = {1.0 * std::cos(psi), 1.0 * std::sin(psi), 1.5};
      const double* rows[3] = {right, down, fwd};
      double rt[3][4];
      for (int r = 0; r < 3; ++r) {
        rt[r][3] = 0;
        for (int k = 0; k < 3; ++k) {
          rt[r][k] = rows[r][k];
          rt[r][3] -= rows[r][k] * c[k];
        }
      }
      const double kmat[3][3] = {{f, 0, 0.5 * w}, {0, f, 0.5 * h}, {0, 0, 1}};
      const int64_t i = t * views + v;
      for (int r = 0; r < 3; ++r)
        for (int col = 0; col < 4; ++col) {
          double s = 0;
          for (int k = 0; k < 3; ++k) s += kmat[r][k] * rt[k][col];
          a[i][r][col] = s;
        }
      a[i][3][3] = 1;
    }
  }
  return out.to(torch::kFloat32);
}

void sync(const torch::Device& d) {
#ifdef SW_WITH_CUDA
  if (d.is_cuda()) cudaDeviceSynchronize();
#endif
}

double peak_mb(const torch::Device& d) {
#ifdef SW_WITH_CUDA
  if (d.is_cuda()) {
    const auto stats = c10::cuda::CUDACachingAllocator::getDeviceStats(d.index() < 0 ? 0 : d.index());
    return static_cast<double>(stats.allocated_bytes[0].peak) / (1 << 20);
  }
#endif
  struct rusage ru {};
  getrusage(RUSAGE_SELF, &ru);
  return static_cast<double>(ru.ru_maxrss) / 1024.0;
}

void reset_peak(const torch::Device& d) {
#ifdef SW_WITH_CUDA
  if (d.is_cuda()) {
    c10::cuda::CUDACachingAllocator::emptyCache();
    c10::cuda::CUDACachingAllocator::resetPeakStats(d.index() < 0 ? 0 : d.index());
  }
#endif
}

std::string device_name(const torch::Device& d) {
#ifdef SW_WITH_CUDA
  if (d.is_cuda()) {
    cudaDeviceProp p{};
    cudaGetDeviceProperties(&p, d.index() < 0 ? 0 : d.index());
    return p.name;
  }
#endif
  std::ostringstream os;
  os << "CPU (" << torch::get_num_threads() << " threads)";
  return os.str();
}

double percentile(std::vector<double> v, double q) {
  std::sort(v.begin(), v.end());
  return v[static_cast<size_t>(std::min<double>(v.size() - 1, std::floor(q * (v.size() - 1) + 0.5)))];
}

// The card's achievable rates, measured here so the floor in docs/performance.md uses this card's numbers.
std::pair<double, double> measure_card(const torch::Device& d) {
  if (!d.is_cuda()) return {0, 0};
  torch::NoGradGuard ng;
  const int64_t n = 8192;
  auto a = torch::randn({n, n}, torch::TensorOptions().device(d).dtype(torch::kBFloat16));
  auto b = torch::randn({n, n}, a.options());
  for (int i = 0; i < 3; ++i) torch::mm(a, b);
  sync(d);
  auto t0 = std::chrono::steady_clock::now();
  const int reps = 20;
  for (int i = 0; i < reps; ++i) torch::mm(a, b);
  sync(d);
  const double s_mm = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  auto src = torch::empty({int64_t(1) << 28}, torch::TensorOptions().device(d).dtype(torch::kFloat32));  // 1 GiB
  auto dst = torch::empty_like(src);
  dst.copy_(src);
  sync(d);
  t0 = std::chrono::steady_clock::now();
  for (int i = 0; i < 10; ++i) dst.copy_(src);
  sync(d);
  const double s_cp = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return {2.0 * n * n * n * reps / s_mm / 1e12, 2.0 * 4.0 * (int64_t(1) << 28) * 10 / s_cp / 1e9};
}

std::string cuda_runtime_version() {
#ifdef SW_WITH_CUDA
  return std::to_string(CUDART_VERSION / 1000) + "." + std::to_string((CUDART_VERSION % 1000) / 10);
#else
  return "none";
#endif
}

void check_variant_names(const std::vector<std::string>& requested, const std::vector<std::string>& known,
                         const torch::Device& d, const std::string& what) {
  for (const auto& name : requested)
    if (std::find(known.begin(), known.end(), name) == known.end())
      SW_THROW(ConfigError, "bench: unknown ", what, " variant '", name, "' for ", d, " (known: ", join(known, ", "), ")");
}

bool variant_selected(const std::vector<std::string>& requested, const std::string& name) {
  return requested.empty() || std::find(requested.begin(), requested.end(), name) != requested.end();
}

ModelBenchReport begin_report(const Config& cfg, const ModelBenchOptions& o, const torch::Device& d,
                              const std::string& mode) {
  ModelBenchReport rep;
  rep.mode = mode;
  rep.device_name = device_name(d);
  rep.torch_version = compat::torch_version();
  rep.blas = blas_info().name;
  rep.cuda_version = cuda_runtime_version();
  rep.config_hash = config_hash(cfg);
  rep.batch = o.batch;
  rep.images_per_sample = cfg.model.num_frames * cfg.model.num_views;
  rep.queries = cfg.model.total_queries();
  std::tie(rep.card_bf16_tflops, rep.card_copy_gbps) = measure_card(d);
  return rep;
}

RandomInputs random_inputs(const Config& cfg, int64_t batch) {
  const ModelConfig& mc = cfg.model;
  const int64_t t = mc.num_frames, v = mc.num_views, h = cfg.data.input_size[0], w = cfg.data.input_size[1];
  RandomInputs in;
  in.images = torch::randn({batch, t * v, 3, h, w});
  in.ego2img = camera_rig(v, t, h, w).unsqueeze(0).expand({batch, t * v, 4, 4}).contiguous();
  in.ego_state = torch::randn({batch, mc.ego_state_dim}) * 0.5;
  return in;
}

void conv_weights_channels_last(torch::nn::Module& m) {
  for (auto& p : m.parameters())
    if (p.dim() == 4) p.set_data(p.contiguous(torch::MemoryFormat::ChannelsLast));
}

std::vector<double> time_calls(const std::function<void()>& call, int64_t warmup, int64_t steps) {
  for (int64_t i = 0; i < warmup; ++i) call();
  std::vector<double> ms;
  for (int64_t i = 0; i < steps; ++i) {
    const auto t0 = std::chrono::steady_clock::now();
    call();
    ms.push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
  }
  return ms;
}

void profile_variant(const std::function<void()>& step, const ModelBenchOptions& o, const torch::Device& d,
                     ModelBenchRow& r) {
  if (o.profile_dir.empty()) return;
  std::filesystem::create_directories(o.profile_dir);
  std::string stem = r.name;
  for (char& ch : stem)
    if (ch == ' ' || ch == '/' || ch == '+') ch = '_';
  const std::filesystem::path dir(o.profile_dir);
  const ProfileSummary s = profile_calls(step, o.profile_iters, d.is_cuda(), (dir / (stem + ".trace.json")).string());
  if (!s.trace_error.empty()) spdlog::warn("bench {}: no Chrome trace written ({})", r.name, s.trace_error);
  r.profile_busy_ms = s.device_busy_ms_per_iter;
  r.profile_wall_ms = s.wall_ms_per_iter;
  const std::filesystem::path md = dir / (stem + ".md");
  std::ofstream f(md);
  SW_CHECK(f.good(), "bench --profile: cannot write ", md.string());
  f << "# " << r.name << " (" << r.precision << ", batch " << o.batch << ", " << device_name(d) << ")\n\n"
    << "Timed: " << r.mean_ms << " ms mean per iteration.\n" << s.table(30);
  spdlog::info("bench {}: profiled {} calls: {:.2f} ms device busy of {:.2f} ms wall per call -> {}", r.name,
               s.iterations, s.device_busy_ms_per_iter, s.wall_ms_per_iter, md.string());
}

void set_timing(ModelBenchRow& r, const std::vector<double>& ms, int64_t batch, const torch::Device& d) {
  double sum = 0;
  for (double x : ms) sum += x;
  r.mean_ms = sum / static_cast<double>(ms.size());
  r.p50_ms = percentile(ms, 0.5);
  r.p90_ms = percentile(ms, 0.9);
  r.fps = 1000.0 * static_cast<double>(batch) / r.mean_ms;
  r.peak_mem_mb = peak_mb(d);
}

}  // namespace bench
}  // namespace sw
