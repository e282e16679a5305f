#include "bench/model_bench.h"

#include "bench/bench_common.h"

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
#include "io/json_writer.h"
#include "ops/op_backend.h"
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

namespace {

/// The inputs every variant shares: random images of the config's size, fixed stamps, the voxelisation options.
struct InferInputs {
  int64_t t = 0, v = 0, F = 0;
  torch::Tensor images, ego2img, ego_state, stamps, current_rows;
  StampRows stamp_rows;
  VoxelizeOptions vox;
};

/// One variant's model and its timed call: eager (full or streaming) or, with var.graph on CUDA, the backbone
/// eagerly and the head replayed as one CUDA graph.
class InferVariantRun {
 public:
  InferVariantRun(const Variant& var, const ModelConfig& mc, int64_t h, int64_t w, const InferInputs& in,
                  const ModelBenchOptions& o, const torch::Device& dev)
      : var_(var), in_(in), o_(o), dev_(dev), model_(nullptr), vox_(in.vox) {
    ModelConfig m = mc;
    m.backbone.channels_last = var.channels_last;
    model_ = SparseWorld(m, h, w);
    const ops::OpBackend backend = var.kernels ? ops::OpBackend::kAuto : ops::OpBackend::kReference;
    model_->set_op_backend(backend);
    vox_.backend = backend;
    model_->to(dev);
    model_->eval();
    if (var.channels_last) conv_weights_channels_last(*model_);
  }
  /// The call to time; `note` says why a graph variant runs eagerly (capture failed), else stays empty.
  std::function<void()> step(std::string& note);

 private:
  std::vector<torch::Tensor> streamed_levels();
  SparseWorldInputs inputs() const;
  std::vector<torch::Tensor> outputs(const SparseWorldOutput& out) const;
  void eager();
#ifdef SW_WITH_CUDA
  void graph_backbone();
  std::vector<torch::Tensor> graph_head();
  void capture();
  std::vector<torch::Tensor> static_levels_;
  std::unique_ptr<at::cuda::CUDAGraph> graph_;  // made only when captured: its constructor needs a CUDA device
  std::vector<torch::Tensor> graph_out_;
#endif
  const Variant& var_;
  const InferInputs& in_;
  const ModelBenchOptions& o_;
  const torch::Device dev_;
  SparseWorld model_;
  VoxelizeOptions vox_;  ///< in.vox with this variant's backend
  // the frame cache: per level, (B*V, D, H_l, W_l) maps of the T-1 previous frames (newest first)
  std::deque<std::vector<torch::Tensor>> cache_;
};

// newest frame's V images through the backbone, the previous frames from the cache -> per level
// (B*T*V, D, H_l, W_l), frame-major; then the cache moves on by one frame
std::vector<torch::Tensor> InferVariantRun::streamed_levels() {
  auto fresh = model_->image_levels(in_.images.narrow(1, 0, in_.v).flatten(0, 1));
  while (static_cast<int64_t>(cache_.size()) < in_.t - 1) cache_.push_back(fresh);  // first call fills it
  std::vector<torch::Tensor> levels;
  for (size_t l = 0; l < fresh.size(); ++l) {
    std::vector<torch::Tensor> frames{
        fresh[l].view({o_.batch, in_.v, fresh[l].size(1), fresh[l].size(2), fresh[l].size(3)})};
    for (const auto& c : cache_) frames.push_back(c[l].view_as(frames[0]));
    levels.push_back(torch::stack(frames, 1).flatten(0, 2));
  }
  cache_.push_front(fresh);
  cache_.pop_back();
  return levels;
}

SparseWorldInputs InferVariantRun::inputs() const {  // test-time inputs: fixed stamps, temporal mask on, all F steps
  SparseWorldInputs si;
  si.images = in_.images;
  si.ego2img = in_.ego2img;
  si.ego_state = in_.ego_state;
  si.stamps = in_.stamps;
  si.temporal_mask = true;
  si.forecast_steps = in_.F;
  si.stamp_rows = &in_.stamp_rows;
  return si;
}

// the evaluator's outputs of one forward: per sample the current grid and F forecast grids, then the cumulative
// trajectory
std::vector<torch::Tensor> InferVariantRun::outputs(const SparseWorldOutput& out) const {
  std::vector<torch::Tensor> res;
  for (int64_t b = 0; b < o_.batch && o_.with_voxelize; ++b) {
    res.push_back(voxelize_occupancy(out.layer_logits.back()[b].index_select(0, in_.current_rows),
                                     out.layer_points.back()[b].index_select(0, in_.current_rows), vox_));
    for (int64_t k = 1; k <= in_.F; ++k)
      res.push_back(voxelize_occupancy(out.forecasts[k - 1].logits[b], out.forecasts[k - 1].points[b], vox_));
  }
  res.push_back(torch::cumsum(out.traj, 1));
  return res;
}

void InferVariantRun::eager() {
  compat::CudaAutocast ac(var_.bf16 && dev_.is_cuda(), at::kBFloat16);
  SparseWorldInputs si = inputs();
  outputs(var_.streaming ? model_->forward_head(model_->to_kernel_layout(streamed_levels(), o_.batch), si)
                         : model_->forward(si));
  sync(dev_);
}

std::function<void()> InferVariantRun::step(std::string& note) {
  std::function<void()> eager_step = [this] { eager(); };
#ifdef SW_WITH_CUDA
  if (var_.graph && dev_.is_cuda()) {
    try {
      capture();
      return [this] {
        graph_backbone();
        graph_->replay();
        sync(dev_);
      };
    } catch (const std::exception& e) {
      at::autocast::set_autocast_cache_enabled(true);
      note = std::string("graph capture failed, eager timing: ") + e.what();
      note = note.substr(0, note.find('\n'));
      for (char& ch : note)
        if (ch == '"' || ch == '\\') ch = '\'';
      spdlog::warn("bench infer {}: {}", var_.name, note);
    }
  }
#else
  (void)note;
#endif
  return eager_step;
}

#ifdef SW_WITH_CUDA
// CUDA graph of the fixed-shape head: backbone eagerly (streaming: on the 6 new images, the rest from the frame
// cache; full: on all 30), then one graph replay for the decoder, forecasting, the 7 voxelisations and the
// trajectory, reading static feature buffers.
void InferVariantRun::graph_backbone() {
  compat::CudaAutocast ac(var_.bf16, at::kBFloat16);
  auto levels = var_.streaming ? streamed_levels() : model_->image_levels(in_.images.flatten(0, 1));
  for (size_t l = 0; l < levels.size(); ++l) {
    if (static_levels_.size() <= l) static_levels_.push_back(levels[l].clone());
    else static_levels_[l].copy_(levels[l]);
  }
}

std::vector<torch::Tensor> InferVariantRun::graph_head() {
  compat::CudaAutocast ac(var_.bf16, at::kBFloat16);
  SparseWorldInputs si = inputs();
  return outputs(model_->forward_head(model_->to_kernel_layout(static_levels_, o_.batch), si));
}

void InferVariantRun::capture() {
  graph_backbone();
  auto side = c10::cuda::getStreamFromPool();
  c10::cuda::CUDAStreamGuard sg(side);
  at::autocast::set_autocast_cache_enabled(false);
  graph_head();
  graph_head();
  sync(dev_);
  graph_ = std::make_unique<at::cuda::CUDAGraph>();
  graph_->capture_begin();
  try {
    graph_out_ = graph_head();
  } catch (...) {
    try {  // end the (invalidated) capture, or every later allocation fails while the stream captures
      graph_->capture_end();
    } catch (...) {
    }
    throw;
  }
  graph_->capture_end();
  at::autocast::set_autocast_cache_enabled(true);
}
#endif

InferInputs infer_inputs(const Config& cfg, const ModelBenchOptions& o, const torch::Device& dev) {
  const ModelConfig& mc = cfg.model;
  InferInputs in;
  in.t = mc.num_frames;
  in.v = mc.num_views;
  in.F = mc.num_future_frames();
  torch::manual_seed(0);
  const RandomInputs host = random_inputs(cfg, o.batch);
  in.images = host.images.to(dev);
  in.ego2img = host.ego2img.to(dev);
  in.ego_state = host.ego_state.to(dev);
  in.stamps = stamps_tensor(TemporalScheduler(SchedulingMode::kManual, mc.stamp_capacities()).assign(), dev);
  in.current_rows = torch::nonzero(in.stamps == 0).reshape({-1});
  in.stamp_rows = StampRows::make(in.stamps, in.F, dev);
  in.vox = VoxelizeOptions::from_config(mc.pc_range, mc.voxel_size, cfg.eval);
  return in;
}

}  // namespace

ModelBenchReport run_infer_bench(const Config& cfg_in, const ModelBenchOptions& o) {
  const torch::Device dev = parse_device(o.device);
  const bool want_cuda = dev.is_cuda();
  check_variant_names(o.variants, infer_bench_variants(want_cuda ? "cuda" : "cpu"), dev, "infer");
  std::vector<Variant> variants;
  for (const auto& v : all_variants(want_cuda))
    if (variant_selected(o.variants, v.name)) variants.push_back(v);

  ModelBenchReport rep = begin_report(cfg_in, o, dev, "infer");
  const InferInputs in = infer_inputs(cfg_in, o, dev);
  for (const Variant& var : variants) {
    set_cpu_caching_enabled(var.caching);
    InferVariantRun run(var, cfg_in.model, cfg_in.data.input_size[0], cfg_in.data.input_size[1], in, o, dev);
    torch::NoGradGuard ng;
    reset_peak(dev);
    std::string note;
    const std::function<void()> step = run.step(note);
    const std::vector<double> ms = time_calls(step, o.warmup, o.steps);
    ModelBenchRow r;
    r.name = var.name;
    r.precision = var.bf16 && dev.is_cuda() ? "bf16" : "fp32";
    r.cuda_kernels = var.kernels && ops::use_cuda_kernel(ops::OpBackend::kAuto, dev);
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
  set_cpu_caching_enabled(true);
  return rep;
}

std::string ModelBenchReport::json() const {
  json::Writer w;
  auto n = [&w](const char* k, double v) { w.key(k).number(v, 6); };
  w.begin_object(json::Writer::Layout::kInline).member("mode", mode).member("device", device_name);
  w.member("torch", torch_version).member("cuda", cuda_version).member("blas", blas).member("config_hash", config_hash);
  w.member("batch", batch).member("images_per_sample", images_per_sample).member("queries", queries);
  n("card_bf16_tflops", card_bf16_tflops);
  n("card_copy_gbps", card_copy_gbps);
  n("host_gt_ms", host_gt_ms);
  w.member("param_tensors", param_tensors).member("param_elements", param_elements).key("rows").begin_array();
  for (const auto& r : rows) {
    w.begin_object().member("name", r.name).member("phase", r.phase).member("precision", r.precision);
    w.member("cuda_kernels", r.cuda_kernels).member("channels_last", r.channels_last).member("streaming", r.streaming);
    w.member("caching_cpu_allocator", r.caching_cpu_allocator);
    n("mean_ms", r.mean_ms);
    n("p50_ms", r.p50_ms);
    n("p90_ms", r.p90_ms);
    n("fps", r.fps);
    w.member("cuda_graph", r.graph).member("optimizer", r.optimizer);
    n("peak_mem_mb", r.peak_mem_mb);
    n("profile_busy_ms", r.profile_busy_ms);
    n("profile_wall_ms", r.profile_wall_ms);
    w.member("note", r.note).end_object();
  }
  return w.end_array().end_object().str();
}

std::string ModelBenchReport::table() const {
  std::ostringstream os;
  os << "device " << device_name << ", LibTorch " << torch_version << ", CUDA " << cuda_version << ", CPU BLAS " << blas
     << ", config " << config_hash << ", batch " << batch << ", " << images_per_sample << " images/sample, " << queries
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
