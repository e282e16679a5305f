// `sparseworld bench --mode train`: one optimiser step of the trainer, per variant and phase (model_bench.h).
#include <torch/torch.h>

#include <algorithm>
#include <numeric>
#include <random>

#include "core/cpu_allocator.h"
#include "core/error.h"
#include "core/log.h"
#include "core/strings.h"
#include "core/torch_compat.h"
#include "data/sample.h"
#include "models/sparse_world.h"
#include "ops/nearest_neighbor.h"
#include "ops/op_backend.h"
#include "bench/bench_common.h"
#include "bench/model_bench.h"
#include "train/multi_tensor_adamw.h"
#include "train/param_groups.h"
#include "train/sparse_world_loss.h"
#include "models/tass.h"

namespace sw {
using namespace bench;
namespace {

struct TrainVariant {
  std::string name;
  bool bf16 = false, kernels = false, channels_last = false, caching = true;
  /// CPU 1-NN matcher (nearest_neighbor_cpu: SIMD brute force, nearest_neighbor_grid); null = the trainer's choice
  NearestNeighbor (*cpu_nn)(const torch::Tensor&, const torch::Tensor&, int64_t) = nullptr;
  bool brute_nn = false;  ///< CUDA: the brute-force 1-NN kernel instead of the grid search (side-by-side row)
  OptimizerImpl optim = OptimizerImpl::kAuto;  ///< per_tensor: LibTorch's AdamW + clip_grad_norm_ loops (side by side)
};

std::vector<TrainVariant> train_variants(bool cuda) {
  if (cuda)
    return {{"plain/fp32", false, false, false},
            {"fast/fp32", false, true, true},
            {"fast/bf16", true, true, true},
            {"fast/bf16/brute-nn", true, true, true, true, nullptr, true},
            {"fast/bf16/per-tensor-adamw", true, true, true, true, nullptr, false, OptimizerImpl::kPerTensor}};
  return {{"c10-allocator/fp32", false, false, false, false, nearest_neighbor_cpu},
          {"caching-allocator/fp32", false, false, false, true, nearest_neighbor_cpu},
          {"caching-allocator/fp32/grid-nn", false, false, false, true, nearest_neighbor_grid}};
}

constexpr int64_t kGrid = 200, kHeight = 16;
constexpr int64_t kShiftPerStep = 4;  // voxels (1.6 m) the ego moves forward per 0.5 s future step

// One Occ3D-like world per sample: a ground layer (road |y| < 8 m, sidewalk to 11 m, terrain beyond), building
// blocks and vegetation along both sides, cars on the road; frame k is the window seen 1.6 k m further ahead.
torch::Tensor synthetic_occ(int64_t batch, int64_t frames, uint64_t seed) {
  const int64_t len = kGrid + kShiftPerStep * (frames - 1);
  torch::Tensor world = torch::full({batch, len, kGrid, kHeight}, 17, torch::kUInt8);
  auto w = world.accessor<uint8_t, 4>();
  std::mt19937_64 rng(seed);
  auto uni = [&](int64_t lo, int64_t hi) { return std::uniform_int_distribution<int64_t>(lo, hi)(rng); };
  for (int64_t b = 0; b < batch; ++b) {
    for (int64_t x = 0; x < len; ++x)
      for (int64_t y = 0; y < kGrid; ++y) {
        const double ym = std::abs((static_cast<double>(y) + 0.5) * 0.4 - 40.0);
        w[b][x][y][2] = ym < 8 ? 11 : (ym < 11 ? 13 : 14);
      }
    for (int side = 0; side < 2; ++side) {  // blocks 4-12 m long with gaps, alternately buildings and trees
      int64_t x = uni(0, 10);
      while (x < len) {
        const int64_t l = uni(10, 30), top = uni(6, 11);
        const uint8_t cls = uni(0, 2) == 0 ? 16 : 15;
        const int64_t y0 = side == 0 ? 137 : 55, y1 = side == 0 ? 145 : 63;  // |y| in [14.8, 18 m]
        for (int64_t xi = x; xi < std::min(len, x + l); ++xi)
          for (int64_t yi = y0; yi < y1; ++yi)
            for (int64_t z = 3; z <= top; ++z) w[b][xi][yi][z] = cls;
        x += l + uni(5, 20);
      }
    }
    for (int c = 0; c < 24; ++c) {  // cars 4.4 x 2 x 1.6 m on the road
      const int64_t x0 = uni(0, len - 11), y0 = uni(82, 113);
      for (int64_t xi = x0; xi < x0 + 11; ++xi)
        for (int64_t yi = y0; yi < y0 + 5; ++yi)
          for (int64_t z = 3; z < 7; ++z) w[b][xi][yi][z] = 4;
    }
  }
  std::vector<torch::Tensor> per_frame;
  for (int64_t k = 0; k < frames; ++k) per_frame.push_back(world.narrow(1, kShiftPerStep * k, kGrid));
  return torch::stack(per_frame, 1).contiguous();
}

SampleBatch synthetic_batch(const Config& cfg, int64_t batch) {
  const int64_t F = cfg.model.num_future_frames();
  const RandomInputs in = random_inputs(cfg, batch);
  SampleBatch s;
  s.images = in.images;
  s.ego2img = in.ego2img;
  s.ego_state = in.ego_state;
  s.ego2lidar = torch::eye(4).unsqueeze(0).expand({batch, 4, 4}).contiguous();
  s.traj = torch::zeros({batch, F, 2});
  s.traj.select(2, 1).fill_(0.4 * kShiftPerStep);  // LiDAR frame: y forward
  s.traj_mask = torch::ones({batch, F});
  s.fut2cur = torch::eye(4).repeat({batch, F, 1, 1});
  for (int64_t k = 1; k <= F; ++k) s.fut2cur.select(1, k - 1).select(1, 0).select(1, 3).fill_(0.4 * kShiftPerStep * k);
  s.occ = synthetic_occ(batch, F + 1, static_cast<uint64_t>(cfg.seed));
  for (int64_t b = 0; b < batch; ++b) {
    s.tokens.push_back("bench" + std::to_string(b));
    s.scenes.push_back("bench");
  }
  return s;
}

}  // namespace

std::vector<std::string> train_bench_variants(const std::string& device_type) {
  return variant_names(train_variants(device_type == "cuda"));
}

ModelBenchReport run_train_bench(const Config& cfg, const ModelBenchOptions& o) {
  const torch::Device dev = parse_device(o.device);
  check_variant_names(o.variants, train_bench_variants(dev.is_cuda() ? "cuda" : "cpu"), dev, "train");
  if (o.phase != "pretrain" && o.phase != "finetune" && o.phase != "both")
    SW_THROW(ConfigError, "bench: --phase must be pretrain, finetune or both, got '", o.phase, "'");
  std::vector<std::string> phases;
  if (o.phase != "finetune") phases.push_back("pretrain");
  if (o.phase != "pretrain") phases.push_back("finetune");

  ModelBenchReport rep = begin_report(cfg, o, dev, "train");
  const ModelConfig& mc = cfg.model;
  const int64_t F = mc.num_future_frames();

  torch::manual_seed(static_cast<uint64_t>(cfg.seed));
  // as the trainer: the loader's workers attach the GT point sets and page-lock the batch; the step copies them
  SampleBatch host = synthetic_batch(cfg, o.batch);
  {
    std::vector<double> gt_ms = time_calls([&] { attach_gt_points(host); }, 1, 3);
    rep.host_gt_ms = std::accumulate(gt_ms.begin(), gt_ms.end(), 0.0) / static_cast<double>(gt_ms.size());
  }
  if (dev.is_cuda()) host = pin_batch(std::move(host), dev.has_index() ? dev.index() : 0);
  const PointSetLossOptions default_loss_opts = loss_options_from(cfg.train.loss);
  const std::vector<int64_t> caps = mc.stamp_capacities();
  const int64_t epochs = std::max(cfg.train.epochs, cfg.train.finetune_epoch + F);

  for (const auto& var : train_variants(dev.is_cuda())) {
    if (!variant_selected(o.variants, var.name)) continue;
    for (const auto& phase_name : phases) {
      // the first pretraining epoch, or the first finetuning epoch of the full curriculum (K = F)
      const int64_t epoch = phase_name == "pretrain" ? 0 : cfg.train.finetune_epoch + F - 1;
      SW_CHECK(phase_name == "finetune" || cfg.train.finetune_epoch > 0,
               "bench: train.finetune_epoch=0 has no pretraining phase; use --phase finetune");
      const TrainPhase phase = train_phase(epoch, cfg.train.finetune_epoch, epochs, F, mc.extra_plan_step, mc.num_layers);
      const ops::OpBackend backend = var.kernels ? ops::OpBackend::kAuto : ops::OpBackend::kReference;
      PointSetLossOptions loss_opts = default_loss_opts;
      loss_opts.nn.backend(backend).grid(!var.brute_nn);
      if (!dev.is_cuda() && var.cpu_nn)
        loss_opts.matcher = [nn = var.cpu_nn, chunk = loss_opts.nn.chunk()](const torch::Tensor& q,
                                                                            const torch::Tensor& r) {
          return nn(q, r, chunk);
        };
      ModelConfig m = mc;
      m.backbone.channels_last = var.channels_last;
      set_cpu_caching_enabled(var.caching);
      reset_peak(dev);
      torch::manual_seed(static_cast<uint64_t>(cfg.seed));
      SparseWorld model(m, cfg.data.input_size[0], cfg.data.input_size[1]);
      model->to(dev);
      model->set_op_backend(backend);
      if (var.channels_last) conv_weights_channels_last(*model);
      model->train();
      std::vector<torch::Tensor> params;
      for (auto& p : model->parameters())
        if (p.requires_grad()) params.push_back(p);
      // the trainer's optimiser: its parameter groups (train.lr_mult / decay_mult) and AdamW implementation
      const ParamGroups groups =
          make_param_groups(*model, parse_mult_rules(cfg.train.lr_mult, "train.lr_mult"),
                            parse_mult_rules(cfg.train.decay_mult, "train.decay_mult"), cfg.train.lr, cfg.train.weight_decay);
      MultiTensorAdamW optimizer(groups.groups,
                                 torch::optim::AdamWOptions(cfg.train.lr).weight_decay(cfg.train.weight_decay), var.optim);
      TemporalScheduler sched(cfg.train.scheduling, caps, cfg.train.tass_distributed, {}, torch::kCPU);
      std::vector<int64_t> stamps_vec = sched.assign();
      double last_loss = 0;
      auto step = [&]() {
        if (phase.assign_every_iteration) stamps_vec = sched.assign();
        const torch::Tensor stamps = stamps_tensor(stamps_vec, dev);
        optimizer.zero_grads();
        BatchGt gt = build_batch_gt(host, dev);
        SampleBatch batch = model_inputs_to(host, dev);
        const SparseWorldInputs in = train_step_inputs(batch, stamps, phase);
        LossTerms loss;
        TassMatches tass;
        {
          compat::CudaAutocast ac(var.bf16 && dev.is_cuda(), at::kBFloat16);
          SparseWorldOutput out = model->forward(in);
          loss = sparse_world_loss(out, batch, gt, stamps, phase, m, loss_opts, cfg.train.loss.traj_weight, &tass);
        }
        // as the trainer: the total is read before backward (a non-finite loss skips the step), the terms
        // once after the update has been queued
        last_loss = loss.total.item<double>();
        loss.total.backward();
        std::vector<std::pair<std::string, torch::Tensor>> pending;
        for (auto& [k, v] : loss.terms)
          if (v.defined()) pending.emplace_back(k, v.detach());
        if (cfg.train.grad_clip > 0) clip_grad_norm(params, cfg.train.grad_clip, var.optim);
        optimizer.step();
        tass.apply(sched);
        std::map<std::string, double> terms;
        add_loss_terms(pending, 1.0, terms);
        sync(dev);
      };
      const std::vector<double> ms = time_calls(step, o.warmup, o.steps);
      SW_CHECK(std::isfinite(last_loss), "bench train ", var.name, " ", phase_name, ": non-finite loss ", last_loss);
      ModelBenchRow r;
      r.name = var.name + " " + phase_name;
      r.phase = phase_name;
      r.precision = var.bf16 && dev.is_cuda() ? "bf16" : "fp32";
      r.cuda_kernels = var.kernels && ops::use_cuda_kernel(ops::OpBackend::kAuto, dev);
      r.channels_last = var.channels_last;
      r.caching_cpu_allocator = var.caching;
      r.optimizer = optimizer.multi_tensor() ? "multi-tensor" : "per-tensor";
      rep.param_tensors = groups.total_tensors();
      rep.param_elements = groups.total_elements();
      set_timing(r, ms, o.batch, dev);
      spdlog::info("bench train {}: {:.1f} ms per step, {:.2f} samples/s, loss {:.3f}, peak {:.0f} MB", r.name,
                   r.mean_ms, r.fps, last_loss, r.peak_mem_mb);
      profile_variant(step, o, dev, r);
      rep.rows.push_back(r);
    }
  }
  set_cpu_caching_enabled(true);
  return rep;
}

}  // namespace sw
