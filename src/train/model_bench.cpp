#include "train/model_bench.h"

#include "train/bench_common.h"

#include <torch/torch.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <deque>
#include <functional>
#include <iomanip>
#include <memory>
#include <sstream>

#include "core/cpu_allocator.h"
#include "core/error.h"
#include "core/log.h"
#include "core/strings.h"
#include "core/torch_compat.h"
#include "eval/voxelize.h"
#include "models/sparse_world.h"
#include "ops/cuda_ops.h"
#include "models/tass.h"

#ifdef SW_WITH_CUDA
#include <ATen/autocast_mode.h>
#include <ATen/cuda/CUDAGraph.h>
#include <c10/cuda/CUDAGuard.h>
#include <c10/cuda/CUDAStream.h>
#include <c10/cuda/CUDAFunctions.h>
#include <cuda_runtime_api.h>
#endif

namespace sw {
using namespace bench;
namespace {

struct Variant {
  std::string name;
  bool bf16 = false, kernels = false, channels_last = false, streaming = false, caching = false;
  bool graph = false;  ///< the decoder head + voxelisation replayed as one CUDA graph (backbone eager)
};

std::vector<Variant> all_variants(bool cuda) {
  if (cuda) {
    return {{"plain/full", false, false, false, false, true},
            {"plain/streaming", false, false, false, true, true},
            {"fast/full", true, true, true, false, true},
            {"fast/streaming", true, true, true, true, true},
            {"fast-fp32/streaming", false, true, true, true, true},
            {"fast/streaming+graph", true, true, true, true, true, true},
            {"fast-fp32/streaming+graph", false, true, true, true, true, true},
            {"fast/full+graph", true, true, true, false, true, true},
            {"fast-fp32/full+graph", false, true, true, false, true, true}};
  }
  return {{"c10-allocator/full", false, false, false, false, false},
          {"c10-allocator/streaming", false, false, false, true, false},
          {"caching-allocator/full", false, false, false, false, true},
          {"caching-allocator/streaming", false, false, false, true, true}};
}

}  // namespace

std::vector<std::string> infer_bench_variants(const std::string& device_type) {
  return variant_names(all_variants(device_type == "cuda"));
}

ModelBenchReport run_infer_bench(const Config& cfg_in, const ModelBenchOptions& o) {
  const torch::Device dev = resolve_device(o.device);
  const bool want_cuda = dev.is_cuda();
  check_variant_names(o.variants, infer_bench_variants(want_cuda ? "cuda" : "cpu"), dev, "infer");
  std::vector<Variant> variants;
  for (const auto& v : all_variants(want_cuda))
    if (variant_selected(o.variants, v.name)) variants.push_back(v);

  ModelBenchReport rep = begin_report(cfg_in, o, dev, "infer");
  const ModelConfig& mc = cfg_in.model;
  const int64_t t = mc.num_frames, v = mc.num_views, h = cfg_in.data.input_size[0], w = cfg_in.data.input_size[1];
  const int64_t F = mc.num_future_frames();

  torch::manual_seed(0);
  const RandomInputs host = random_inputs(cfg_in, o.batch);
  const torch::Tensor images = host.images.to(dev), ego2img = host.ego2img.to(dev), ego_state = host.ego_state.to(dev);
  const std::vector<int64_t> caps = mc.stamp_capacities();
  const torch::Tensor stamps = stamps_tensor(TemporalScheduler("manual", caps).assign(), dev);
  const torch::Tensor current_rows = torch::nonzero(stamps == 0).reshape({-1});
  const StampRows stamp_rows = StampRows::make(stamps, F, dev);
  const VoxelizeOptions vox = VoxelizeOptions::from_config(cfg_in.model, cfg_in.eval);

  for (const Variant& var : variants) {
    ModelConfig m = mc;
    m.backbone.channels_last = var.channels_last;
    set_cpu_caching_enabled(var.caching);
    ops::set_cuda_kernels_enabled(var.kernels);
    SparseWorld model(m, h, w);
    model->to(dev);
    model->eval();
    if (var.channels_last) conv_weights_channels_last(*model);
    torch::NoGradGuard ng;
    reset_peak(dev);
    // the frame cache: per level, (B*V, D, H_l, W_l) maps of the T-1 previous frames (newest first)
    std::deque<std::vector<torch::Tensor>> cache;
    // newest frame's V images through the backbone, the previous frames from the cache -> per level
    // (B*T*V, D, H_l, W_l), frame-major; then the cache moves on by one frame
    auto streamed_levels = [&]() {
      auto fresh = model->image_levels(images.narrow(1, 0, v).flatten(0, 1));
      while (static_cast<int64_t>(cache.size()) < t - 1) cache.push_back(fresh);  // first call fills it
      std::vector<torch::Tensor> levels;
      for (size_t l = 0; l < fresh.size(); ++l) {
        std::vector<torch::Tensor> frames{fresh[l].view({o.batch, v, fresh[l].size(1), fresh[l].size(2),
                                                         fresh[l].size(3)})};
        for (const auto& c : cache) frames.push_back(c[l].view_as(frames[0]));
        levels.push_back(torch::stack(frames, 1).flatten(0, 2));
      }
      cache.push_front(fresh);
      cache.pop_back();
      return levels;
    };
    auto inputs = [&]() {  // test-time inputs: fixed stamps, temporal mask on, all F forecast steps
      SparseWorldInputs in;
      in.images = images;
      in.ego2img = ego2img;
      in.ego_state = ego_state;
      in.stamps = stamps;
      in.temporal_mask = true;
      in.forecast_steps = F;
      in.stamp_rows = &stamp_rows;
      return in;
    };
    // the evaluator's outputs of one forward: per sample the current grid and F forecast grids, then the
    // cumulative trajectory
    auto outputs = [&](const SparseWorldOutput& out) {
      std::vector<torch::Tensor> res;
      for (int64_t b = 0; b < o.batch && o.with_voxelize; ++b) {
        res.push_back(voxelize_occupancy(out.layer_logits.back()[b].index_select(0, current_rows),
                                         out.layer_points.back()[b].index_select(0, current_rows), vox));
        for (int64_t k = 1; k <= F; ++k)
          res.push_back(voxelize_occupancy(out.forecasts[k - 1].logits[b], out.forecasts[k - 1].points[b], vox));
      }
      res.push_back(torch::cumsum(out.traj, 1));
      return res;
    };
    auto one = [&]() {
      compat::CudaAutocast ac(var.bf16 && dev.is_cuda(), at::kBFloat16);
      SparseWorldInputs in = inputs();
      outputs(var.streaming ? model->forward_head(model->to_kernel_layout(streamed_levels(), o.batch), in)
                            : model->forward(in));
      sync(dev);
    };
    std::function<void()> step = one;
    std::string note;
#ifdef SW_WITH_CUDA
    // CUDA graph of the fixed-shape head: backbone eagerly (streaming: on the 6 new images, the rest from the
    // frame cache; full: on all 30), then one graph replay for the decoder, forecasting, the 7 voxelisations and
    // the trajectory, reading static feature buffers.
    std::vector<torch::Tensor> static_levels;
    std::unique_ptr<at::cuda::CUDAGraph> graph;  // made only when captured: its constructor needs a CUDA device
    std::vector<torch::Tensor> graph_out;
    auto backbone = [&]() {
      compat::CudaAutocast ac(var.bf16, at::kBFloat16);
      auto levels = var.streaming ? streamed_levels() : model->image_levels(images.flatten(0, 1));
      for (size_t l = 0; l < levels.size(); ++l) {
        if (static_levels.size() <= l) static_levels.push_back(levels[l].clone());
        else static_levels[l].copy_(levels[l]);
      }
    };
    auto head = [&]() {
      compat::CudaAutocast ac(var.bf16, at::kBFloat16);
      SparseWorldInputs in = inputs();
      return outputs(model->forward_head(model->to_kernel_layout(static_levels, o.batch), in));
    };
    if (var.graph && dev.is_cuda()) {
      try {
        backbone();
        auto side = c10::cuda::getStreamFromPool();
        c10::cuda::CUDAStreamGuard sg(side);
        at::autocast::set_autocast_cache_enabled(false);
        head();
        head();
        sync(dev);
        graph = std::make_unique<at::cuda::CUDAGraph>();
        graph->capture_begin();
        try {
          graph_out = head();
        } catch (...) {
          try {  // end the (invalidated) capture, or every later allocation fails while the stream captures
            graph->capture_end();
          } catch (...) {
          }
          throw;
        }
        graph->capture_end();
        at::autocast::set_autocast_cache_enabled(true);
        step = [&]() {
          backbone();
          graph->replay();
          sync(dev);
        };
      } catch (const std::exception& e) {
        at::autocast::set_autocast_cache_enabled(true);
        note = std::string("graph capture failed, eager timing: ") + e.what();
        note = note.substr(0, note.find('\n'));
        for (char& ch : note)
          if (ch == '"' || ch == '\\') ch = '\'';
        spdlog::warn("bench infer {}: {}", var.name, note);
      }
    }
#endif
    const std::vector<double> ms = time_calls(step, o.warmup, o.steps);
    ModelBenchRow r;
    r.name = var.name;
    r.precision = var.bf16 && dev.is_cuda() ? "bf16" : "fp32";
    r.cuda_kernels = var.kernels && dev.is_cuda() && ops::cuda_ops_available();
    r.channels_last = var.channels_last;
    r.streaming = var.streaming;
    r.caching_cpu_allocator = var.caching;
    r.graph = var.graph && dev.is_cuda() && note.empty();
    r.note = note;
    set_timing(r, ms, o.batch, dev);
    spdlog::info("bench infer {}: {:.1f} ms mean, {:.2f} FPS", r.name, r.mean_ms, r.fps);
    profile_variant(step, o, dev, r);
    rep.rows.push_back(r);
  }
  ops::set_cuda_kernels_enabled(true);
  set_cpu_caching_enabled(true);
  return rep;
}

std::string ModelBenchReport::json() const {
  std::ostringstream os;
  os << std::setprecision(6);
  os << "{\"mode\": \"" << mode << "\", \"device\": \"" << device_name << "\", \"torch\": \"" << torch_version
     << "\", \"cuda\": \"" << cuda_version << "\", \"config_hash\": \"" << config_hash << "\", \"batch\": " << batch
     << ", \"images_per_sample\": " << images_per_sample << ", \"queries\": " << queries
     << ", \"card_bf16_tflops\": " << card_bf16_tflops << ", \"card_copy_gbps\": " << card_copy_gbps << ", \"host_gt_ms\": " << host_gt_ms << ", \"param_tensors\": " << param_tensors << ", \"param_elements\": " << param_elements << ", \"rows\": [";
  for (size_t i = 0; i < rows.size(); ++i) {
    const auto& r = rows[i];
    os << (i ? ", " : "") << "{\"name\": \"" << r.name << "\", \"phase\": \"" << r.phase
       << "\", \"precision\": \"" << r.precision
       << "\", \"cuda_kernels\": " << (r.cuda_kernels ? "true" : "false")
       << ", \"channels_last\": " << (r.channels_last ? "true" : "false")
       << ", \"streaming\": " << (r.streaming ? "true" : "false")
       << ", \"caching_cpu_allocator\": " << (r.caching_cpu_allocator ? "true" : "false") << ", \"mean_ms\": " << r.mean_ms
       << ", \"p50_ms\": " << r.p50_ms << ", \"p90_ms\": " << r.p90_ms << ", \"fps\": " << r.fps
       << ", \"cuda_graph\": " << (r.graph ? "true" : "false") << ", \"optimizer\": \"" << r.optimizer
       << "\", \"peak_mem_mb\": " << r.peak_mem_mb
       << ", \"profile_busy_ms\": " << r.profile_busy_ms << ", \"profile_wall_ms\": " << r.profile_wall_ms
       << ", \"note\": \"" << r.note << "\"}";
  }
  os << "]}";
  return os.str();
}

std::string ModelBenchReport::table() const {
  std::ostringstream os;
  os << "device " << device_name << ", LibTorch " << torch_version << ", CUDA " << cuda_version << ", config "
     << config_hash << ", batch " << batch << ", " << images_per_sample << " images/sample, " << queries
     << " queries";
  if (card_bf16_tflops > 0)
    os << "; card measured: bf16 matmul " << std::fixed << std::setprecision(0) << card_bf16_tflops
       << " TFLOP/s, copy " << card_copy_gbps << " GB/s";
  if (mode == "train")
    os << std::fixed << std::setprecision(1) << "; GT point sets built on the host by the loader's workers (not in the step): "
       << host_gt_ms << " ms per batch; AdamW over " << param_tensors << " trainable tensors ("
       << std::setprecision(2) << static_cast<double>(param_elements) / 1e6 << " M values)";
  os << "\n\n| variant | precision | kernels | channels-last | mean ms | p50 ms | p90 ms | "
     << (mode == "train" ? "samples/s" : "FPS") << " | speed-up | peak MB |\n"
     << "|---|---|---|---|---|---|---|---|---|---|\n";
  os << std::fixed;
  auto base_ms = [&](const ModelBenchRow& r) {  // the first row of the same phase is the baseline
    for (const auto& b : rows)
      if (b.phase == r.phase) return b.mean_ms;
    return r.mean_ms;
  };
  for (const auto& r : rows) {
    os << "| " << r.name << " | " << r.precision << " | " << (r.cuda_kernels ? "yes" : "no") << " | "
       << (r.channels_last ? "yes" : "no") << " | " << std::setprecision(1) << r.mean_ms << " | " << r.p50_ms << " | "
       << r.p90_ms << " | " << std::setprecision(2) << r.fps << " | " << std::setprecision(2)
       << base_ms(r) / r.mean_ms << "x | " << std::setprecision(0) << r.peak_mem_mb
       << " |\n";
  }
  for (const auto& r : rows)
    if (!r.note.empty()) os << "\n" << r.name << ": " << r.note << "\n";
  return os.str();
}

}  // namespace sw
