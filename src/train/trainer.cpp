#include "train/trainer.h"

#include <spdlog/spdlog.h>
#include <torch/torch.h>

#include <algorithm>
#include <deque>
#include <filesystem>
#include <fstream>
#include <future>
#include <numeric>
#include <random>

#include "core/error.h"
#include "core/log.h"
#include "core/torch_compat.h"
#include "data/dataset.h"
#include "data/nuscenes_tables.h"
#include "losses/loss_options.h"
#include "models/sparse_world.h"
#include "train/checkpoint.h"
#include "train/distributed.h"
#include "train/lr_schedule.h"
#include "train/progress.h"
#include "train/sparse_world_loss.h"
#include "train/stop_signal.h"
#include "train/tass.h"
#include "train/tensorboard.h"

namespace sw {
namespace fs = std::filesystem;

bool config_change_allowed_on_resume(const std::string& key) {
  // bookkeeping that does not change what is computed
  static const char* kAllowed[] = {"work_dir", "data.num_workers", "data.prefetch", "train.log_interval",
                                   "train.eval_interval", "train.checkpoint_interval", "train.keep_last",
                                   "data.dataroot", "data.occ_root", "data.cache_index"};
  for (const char* a : kAllowed)
    if (key == a) return true;
  return false;
}

namespace {

/// Flatten a YAML tree to dotted key -> scalar text (for config comparison on resume).
void flatten(const YAML::Node& n, const std::string& prefix, std::map<std::string, std::string>& out) {
  if (n.IsMap()) {
    for (auto it = n.begin(); it != n.end(); ++it)
      flatten(it->second, prefix.empty() ? it->first.Scalar() : prefix + "." + it->first.Scalar(), out);
  } else {
    YAML::Emitter e;
    e << YAML::Flow << n;
    out[prefix] = e.c_str();
  }
}

std::vector<std::string> config_differences(const std::string& a_yaml, const std::string& b_yaml) {
  std::map<std::string, std::string> a, b;
  flatten(YAML::Load(a_yaml), "", a);
  flatten(YAML::Load(b_yaml), "", b);
  std::vector<std::string> diffs;
  for (const auto& [k, v] : a) {
    auto it = b.find(k);
    const std::string other = it == b.end() ? "<absent>" : it->second;
    if (other != v && !config_change_allowed_on_resume(k)) diffs.push_back(k + ": " + v + " -> " + other);
  }
  for (const auto& [k, v] : b)
    if (!a.count(k) && !config_change_allowed_on_resume(k)) diffs.push_back(k + ": <absent> -> " + v);
  return diffs;
}

torch::Device pick_device(const std::string& name, const DistEnv& env) {
  if (name == "cpu") return torch::kCPU;
  if (name == "cuda" || (name == "auto" && torch::cuda::is_available())) {
    SW_CHECK(torch::cuda::is_available(), "--device cuda requested but CUDA is not available in this build/machine");
    return torch::Device(torch::kCUDA, static_cast<c10::DeviceIndex>(env.local_rank));
  }
  SW_CHECK(name == "auto", "--device must be cpu, cuda or auto, got '", name, "'");
  return torch::kCPU;
}

/// Epoch order: a permutation seeded by (seed, epoch), then this rank's strided shard; every rank gets the
/// same number of samples (the order wraps around).
std::vector<size_t> epoch_order(size_t n, uint64_t seed, int64_t epoch, int rank, int world) {
  std::vector<size_t> order(n);
  std::iota(order.begin(), order.end(), 0);
  std::mt19937_64 rng(seed * 1000003ULL + static_cast<uint64_t>(epoch));
  std::shuffle(order.begin(), order.end(), rng);
  const size_t per_rank = (n + world - 1) / world;
  std::vector<size_t> mine;
  for (size_t i = 0; i < per_rank; ++i) mine.push_back(order[(i * world + rank) % n]);
  return mine;
}

SampleBatch to_device(SampleBatch b, const torch::Device& d) {
  auto mv = [&](torch::Tensor& t) {
    if (t.defined()) t = t.to(d, /*non_blocking=*/true);
  };
  mv(b.images);
  mv(b.ego2img);
  mv(b.ego_state);
  return b;
}

class JsonlLog {
 public:
  explicit JsonlLog(const std::string& path) : out_(path, std::ios::app) {}
  void write(const std::string& kind, int64_t step, int64_t epoch, const std::map<std::string, double>& values) {
    out_ << "{\"kind\":\"" << kind << "\",\"step\":" << step << ",\"epoch\":" << epoch;
    for (const auto& [k, v] : values) out_ << ",\"" << k << "\":" << (std::isfinite(v) ? format_double(v) : "null");
    out_ << "}\n";
    out_.flush();
  }

 private:
  std::ofstream out_;
};

}  // namespace

TrainResult train(const Config& cfg, const TrainOptions& opts) {
  const DistEnv env = DistEnv::from_env();
  const torch::Device device = pick_device(opts.device, env);
  if (device.is_cuda()) torch::cuda::manual_seed_all(static_cast<uint64_t>(cfg.seed));
  auto collective = make_collective(env, device);
  const bool main_rank = env.rank == 0;
  SW_CHECK(cfg.train.precision == "fp32" || device.is_cuda(), "train.precision=", cfg.train.precision,
           " needs a CUDA device (running on ", device.str(), ")");

  const fs::path work(cfg.work_dir);
  const std::string ckpt_dir = (work / "checkpoints").string();
  if (main_rank) {
    fs::create_directories(work);
    log::add_file((work / "log.txt").string());
    std::ofstream(work / "config.yaml") << to_yaml(cfg);
  }
  spdlog::info("train: work_dir {}, device {}, {} process(es) ({}), config {}", cfg.work_dir, device.str(),
               env.world_size, collective->backend(), config_hash(cfg));

  // ---- data ---------------------------------------------------------------------------------------
  auto tables = load_tables(cfg.data);  // parsed JSON index, cached next to the tables (data.cache_index)
  TemporalOptions temporal;
  temporal.num_frames = static_cast<int>(cfg.model.num_frames);
  temporal.num_future = static_cast<int>(cfg.model.num_future_frames());
  OccDataset dataset(tables, cfg.data, temporal, cfg.data.train_split, /*train=*/true);
  SW_CHECK(dataset.size() > 0, "training split '", cfg.data.train_split, "' of ", cfg.data.dataroot, "/",
           cfg.data.version, " has no samples (scenes need at least 13 key frames)");
  spdlog::info("train: {} samples in split '{}'", dataset.size(), cfg.data.train_split);

  // ---- model, optimiser, scheduler ----------------------------------------------------------------
  torch::manual_seed(static_cast<uint64_t>(cfg.seed));
  SparseWorld model(cfg.model, cfg.data.input_size[0], cfg.data.input_size[1]);
  model->to(device);
  std::vector<torch::Tensor> params;
  for (auto& p : model->parameters())
    if (p.requires_grad()) params.push_back(p);
  torch::optim::AdamW optimizer(params, torch::optim::AdamWOptions(cfg.train.lr).weight_decay(cfg.train.weight_decay));
  std::vector<int64_t> caps{cfg.model.num_query};
  for (auto k : cfg.model.num_fu_query) caps.push_back(k);
  TemporalScheduler::AllReduceFn reduce;
  if (env.enabled())
    reduce = [&collective](torch::Tensor& t) {
      std::vector<torch::Tensor> v{t};
      collective->allreduce_sum(v);
    };
  TemporalScheduler sched(cfg.train.scheduling, caps, cfg.train.tass_distributed, reduce, torch::kCPU);
  const PointSetLossOptions loss_opts = loss_options_from(cfg.train.loss);
  LrScheduleOptions lr_opts{cfg.train.lr, cfg.train.min_lr_ratio, cfg.train.epochs, cfg.train.warmup_iters,
                            cfg.train.warmup_ratio};

  // ---- resume ---------------------------------------------------------------------------------------
  CheckpointManager ckpts(ckpt_dir, cfg.train.keep_last);
  int64_t start_epoch = 0, start_iter = 0, global_step = 0;
  std::vector<int64_t> resumed_stamps;  // the stamps in use when a mid-epoch checkpoint was written
  std::string resume_path = opts.resume == "auto" ? ckpts.latest() : opts.resume;
  if (opts.resume == "auto" && resume_path.empty()) spdlog::info("train: --resume auto found no checkpoint; starting fresh");
  if (!resume_path.empty()) {
    CheckpointReader r(resume_path);
    const std::string saved = r.text("meta/config_yaml");
    auto diffs = config_differences(saved, to_yaml(cfg));
    if (!diffs.empty() && !opts.allow_config_change) {
      std::string list;
      for (const auto& d : diffs) list += "\n  " + d;
      SW_THROW(ConfigError, "resuming ", resume_path, " with a different config (pass --allow-config-change to accept):", list);
    }
    r.load_module("model/", *model);
    r.load_optimizer("optim", optimizer);
    sched.counts().copy_(r.tensor("meta/tass_counts"));
    start_epoch = r.integer("meta/epoch");
    start_iter = r.integer("meta/iter_in_epoch");
    global_step = r.integer("meta/global_step");
    compat::set_cpu_rng_state(r.tensor("meta/rng_cpu"));
    if (start_iter > 0) {
      auto st = r.tensor("meta/stamps").to(torch::kLong).contiguous();
      resumed_stamps.assign(st.data_ptr<int64_t>(), st.data_ptr<int64_t>() + st.numel());
    }
    spdlog::info("train: resumed {} at epoch {} iteration {} (step {})", resume_path, start_epoch, start_iter, global_step);
  }
  broadcast_module(*collective, *model);
  spdlog::info("train: parameter hash {} (identical on every rank)", parameter_hash(*model));

  TrainResult result;
  result.global_step = global_step;
  std::unique_ptr<TensorBoardWriter> tb;
  std::unique_ptr<JsonlLog> jsonl;
  if (main_rank) {
    tb = std::make_unique<TensorBoardWriter>((work / "tb").string());
    jsonl = std::make_unique<JsonlLog>((work / "metrics.jsonl").string());
  }
  install_stop_handlers();

  std::vector<int64_t> stamps_vec;
  auto save = [&](int64_t epoch, int64_t iter_in_epoch, const std::string& path) {
    if (!main_rank) return;
    model->num_stamps_all.copy_(sched.counts().to(model->num_stamps_all.device()));
    CheckpointWriter w;
    w.put_module("model/", *model);
    w.put_optimizer("optim", optimizer);
    w.put("meta/config_yaml", to_yaml(cfg));
    w.put("meta/epoch", epoch);
    w.put("meta/iter_in_epoch", iter_in_epoch);
    w.put("meta/global_step", result.global_step);
    w.put("meta/tass_counts", sched.counts());
    w.put("meta/rng_cpu", compat::cpu_rng_state());
    w.put("meta/stamps", stamps_tensor(stamps_vec, torch::kCPU));
    w.commit(path);
    result.last_checkpoint = path;
    spdlog::info("train: checkpoint {}", path);
  };

  const int64_t bs = cfg.train.batch_size;
  int64_t bad_in_row = 0;
  int64_t steps_this_run = 0;
  for (int64_t epoch = start_epoch; epoch < cfg.train.epochs; ++epoch) {
    const TrainPhase phase = train_phase(epoch, cfg.train.finetune_epoch, cfg.train.epochs,
                                         cfg.model.num_future_frames(), cfg.model.extra_plan_step, cfg.model.num_layers);
    if (phase.reset_stats && start_iter == 0) sched.reset();
    stamps_vec = resumed_stamps.empty() ? sched.assign() : resumed_stamps;
    resumed_stamps.clear();
    spdlog::info("train: epoch {}/{} ({}), forecast steps {}, lr {:.3g}", epoch + 1, cfg.train.epochs,
                 phase.pretrain ? "pretrain" : "finetune", phase.forecast_steps, scheduled_lr(lr_opts, epoch, global_step));

    auto order = epoch_order(dataset.size(), static_cast<uint64_t>(cfg.seed), epoch, env.rank, env.world_size);
    int64_t iters = static_cast<int64_t>(order.size()) / (bs * cfg.train.grad_accum);
    if (cfg.train.max_iters_per_epoch > 0) iters = std::min(iters, cfg.train.max_iters_per_epoch);
    SW_CHECK(iters > 0, "an epoch has no full step: ", order.size(), " samples per rank, batch ", bs, " x accumulation ",
             cfg.train.grad_accum);
    const uint64_t aug_seed = static_cast<uint64_t>(cfg.seed) * 7919ULL + static_cast<uint64_t>(epoch);
    // prefetch micro-batches in order on worker threads
    const int64_t micro_total = iters * cfg.train.grad_accum;
    auto load_micro = [&dataset, &order, bs, aug_seed](int64_t m) {
      std::vector<LoadedSample> s;
      for (int64_t j = 0; j < bs; ++j) {
        const size_t idx = order[static_cast<size_t>(m * bs + j)];
        s.push_back(dataset.get(idx, aug_seed));
      }
      return collate(s);
    };
    std::deque<std::future<SampleBatch>> queue;
    int64_t next_micro = start_iter * cfg.train.grad_accum;
    const int64_t depth = std::max<int64_t>(1, cfg.data.num_workers * cfg.data.prefetch);
    auto refill = [&] {
      while (static_cast<int64_t>(queue.size()) < depth && next_micro < micro_total) {
        queue.push_back(std::async(cfg.data.num_workers > 0 ? std::launch::async : std::launch::deferred, load_micro, next_micro));
        ++next_micro;
      }
    };
    refill();

    model->train();
    Progress progress("epoch " + std::to_string(epoch + 1), iters, cfg.train.log_interval, opts.progress && main_rank);
    std::map<std::string, double> window;
    int64_t window_n = 0;
    for (int64_t it = start_iter; it < iters; ++it) {
      const double lr = scheduled_lr(lr_opts, epoch, global_step);
      for (auto& g : optimizer.param_groups()) static_cast<torch::optim::AdamWOptions&>(g.options()).lr(lr);
      if (phase.assign_every_iteration && it > start_iter) stamps_vec = sched.assign();
      const torch::Tensor stamps = stamps_tensor(stamps_vec, device);
      optimizer.zero_grad();
      std::map<std::string, double> step_terms;
      bool finite = true;
      for (int64_t a = 0; a < cfg.train.grad_accum; ++a) {
        SampleBatch batch = queue.front().get();
        queue.pop_front();
        refill();
        BatchGt gt = build_batch_gt(batch, device);
        SampleBatch dev = to_device(batch, device);
        SparseWorldInputs in;
        in.images = dev.images;
        in.ego2img = dev.ego2img;
        in.ego_state = dev.ego_state;
        in.stamps = stamps;
        in.temporal_mask = phase.install_temporal_mask;
        in.forecast_steps = phase.forecast_steps;
        in.extra_plan_step = !phase.pretrain;
        LossTerms loss;
        {
          compat::CudaAutocast autocast(cfg.train.precision == "bf16", at::kBFloat16);
          SparseWorldOutput out = model->forward(in);
          loss = sparse_world_loss(out, batch, gt, stamps, phase, cfg.model, loss_opts, cfg.train.loss.traj_weight, &sched);
        }
        const double total = loss.total.item<double>();
        if (!std::isfinite(total)) {
          finite = false;
          break;
        }
        (loss.total / static_cast<double>(cfg.train.grad_accum)).backward();
        for (auto& [k, v] : loss.terms)
          if (v.defined()) step_terms[k] += v.item<double>() / cfg.train.grad_accum;
        step_terms["total"] += total / cfg.train.grad_accum;
      }
      if (!finite) {
        ++result.skipped_steps;
        ++bad_in_row;
        spdlog::warn("train: non-finite loss at epoch {} iteration {}: step skipped ({} in a row)", epoch, it, bad_in_row);
        SW_CHECK(bad_in_row < cfg.train.max_bad_steps, "stopping: ", bad_in_row,
                 " consecutive non-finite losses (train.max_bad_steps); last checkpoint: ", result.last_checkpoint);
        continue;
      }
      bad_in_row = 0;
      allreduce_gradients(*collective, *model);
      if (cfg.train.grad_clip > 0) torch::nn::utils::clip_grad_norm_(params, cfg.train.grad_clip);
      optimizer.step();
      ++global_step;
      ++steps_this_run;
      result.global_step = global_step;
      for (auto& [k, v] : step_terms) window[k] += v;
      ++window_n;
      progress.update(it + 1, {{"loss", step_terms["total"]}, {"lr", lr}});
      if (main_rank && (global_step % cfg.train.log_interval == 0 || it + 1 == iters)) {
        std::map<std::string, double> avg;
        for (auto& [k, v] : window) avg["train/loss/" + k] = v / window_n;
        avg["train/lr"] = lr;
        for (auto& [k, v] : avg) tb->add_scalar(k, v, global_step);
        tb->flush();
        jsonl->write("train", global_step, epoch, avg);
        window.clear();
        window_n = 0;
      }
      const bool stop = stop_requested() || (opts.max_steps > 0 && steps_this_run >= opts.max_steps);
      if (stop) {
        progress.finish();
        result.interrupted = stop_requested();
        // resume continues with the next iteration of this epoch
        save(it + 1 < iters ? epoch : epoch + 1, it + 1 < iters ? it + 1 : 0, ckpts.epoch_path(epoch));
        ckpts.on_saved(epoch);
        result.epochs_done = epoch - start_epoch;
        if (result.interrupted) spdlog::warn("train: stopped by signal {}; resume with --resume auto", stop_signal());
        return result;
      }
    }
    progress.finish();
    start_iter = 0;
    result.epochs_done = epoch + 1 - start_epoch;
    if ((epoch + 1) % cfg.train.checkpoint_interval == 0 || epoch + 1 == cfg.train.epochs) {
      save(epoch + 1, 0, ckpts.epoch_path(epoch));
      if (main_rank) ckpts.on_saved(epoch);
    }
  }
  collective->barrier();
  return result;
}

}  // namespace sw
