#include "train/trainer.h"

#include <spdlog/spdlog.h>
#include <torch/torch.h>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <numeric>
#include <optional>
#include <sstream>

#include "core/error.h"
#include "core/log.h"
#include "core/strings.h"
#include "core/torch_compat.h"
#include "data/dataset.h"
#include "data/image.h"
#include "data/loader.h"
#include "data/nuscenes_tables.h"
#include "eval/occ_metrics.h"
#include "losses/loss_options.h"
#include "models/sparse_world.h"
#include "io/atomic_file.h"
#include "train/checkpoint.h"
#include "train/distributed.h"
#include "train/evaluator.h"
#include "train/lr_schedule.h"
#include "train/multi_tensor_adamw.h"
#include "train/param_groups.h"
#include "train/pretrained_backbone.h"
#include "train/progress.h"
#include "train/sparse_world_loss.h"
#include "train/stop_signal.h"
#include "models/tass.h"
#include "train/tensorboard.h"

namespace sw {
namespace fs = std::filesystem;

bool config_change_allowed_on_resume(const std::string& key) {
  // bookkeeping that does not change what is computed
  static const char* kAllowed[] = {"work_dir", "data.num_workers", "data.prefetch", "train.log_interval",
                                   "train.eval_interval", "train.eval_max_samples", "train.best_metric",
                                   "train.checkpoint_interval", "train.keep_last",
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

class JsonlLog {
 public:
  explicit JsonlLog(const std::string& path) : out_(path, std::ios::app) {}
  /// `epoch` is 1-based, as the log's "epoch N/E" and the checkpoint names; `texts` are plain words (no escaping);
  /// `units` (value name -> unit word), when given, becomes the line's "units" object.
  void write(const std::string& kind, int64_t step, int64_t epoch, const std::map<std::string, double>& values,
             const std::map<std::string, std::string>& texts = {},
             const std::map<std::string, std::string>& units = {}) {
    out_ << "{\"kind\":\"" << kind << "\",\"step\":" << step << ",\"epoch\":" << epoch;
    for (const auto& [k, v] : texts) out_ << ",\"" << k << "\":\"" << v << "\"";
    if (!units.empty()) {
      out_ << ",\"units\":{";
      bool first = true;
      for (const auto& [k, u] : units) {
        out_ << (first ? "" : ",") << "\"" << k << "\":\"" << u << "\"";
        first = false;
      }
      out_ << "}";
    }
    for (const auto& [k, v] : values) out_ << ",\"" << k << "\":" << (std::isfinite(v) ? format_double(v) : "null");
    out_ << "}\n";
    out_.flush();
  }

 private:
  std::ofstream out_;
};

/// The run folder's log.txt as a sink of the program's logger while train() runs, removed when it returns, so
/// that a process training twice (a test) does not keep writing the first run's log.
class RunLogFile {
 public:
  RunLogFile() = default;
  RunLogFile(const RunLogFile&) = delete;
  RunLogFile& operator=(const RunLogFile&) = delete;
  void open(const std::string& path) {
    log::add_file(path);
    sink_ = spdlog::default_logger()->sinks().back();
  }
  ~RunLogFile() {
    if (!sink_) return;
    auto& sinks = spdlog::default_logger()->sinks();
    sinks.erase(std::remove(sinks.begin(), sinks.end(), sink_), sinks.end());
  }

 private:
  spdlog::sink_ptr sink_;
};

}  // namespace

bool best_metric_higher_is_better(const Config& cfg) {
  const std::string& m = cfg.train.best_metric;
  std::vector<std::string> valid;
  bool future = false;
  for (auto h : cfg.eval.horizons) {
    valid.push_back("miou/" + horizon_key(h));
    valid.push_back("iou/" + horizon_key(h));
    future = future || h > 0;
  }
  if (future) {  // the averages are over the forecast horizons
    valid.push_back("miou/avg");
    valid.push_back("iou/avg");
  }
  const size_t occupancy_scores = valid.size();
  for (const char* protocol : {"l2_stp3", "l2_uniad", "col_stp3", "col_uniad"})
    for (const char* t : {"1s", "2s", "3s"}) valid.push_back(std::string("plan/") + protocol + "/" + t);
  const auto it = std::find(valid.begin(), valid.end(), m);
  if (it == valid.end()) {
    const std::string hint = closest_match(m, valid);
    SW_THROW(ConfigError, "config key 'train.best_metric': '", m, "' is not a score the evaluation reports",
             hint.empty() ? std::string() : " (did you mean '" + hint + "'?)", "; one of: ", join(valid, ", "));
  }
  return static_cast<size_t>(it - valid.begin()) < occupancy_scores;
}

std::string describe_result(const TrainResult& r) {
  std::ostringstream os;
  const std::string last = r.last_checkpoint.empty() ? std::string("none") : r.last_checkpoint;
  if (r.already_complete) {
    os << "train: the run is complete (" << r.epochs_completed << "/" << r.epochs_total << " epochs, " << r.global_step
       << " steps); nothing to train. Last checkpoint: " << last
       << " (to train on, raise train.epochs and pass --allow-config-change)";
  } else if (r.epochs_completed < r.epochs_total) {
    os << "train: stopped in epoch " << r.epochs_completed + 1 << "/" << r.epochs_total << " after " << r.global_step
       << " steps (" << r.skipped_steps << " skipped); last checkpoint " << last << "; continue with --resume auto";
  } else {
    os << "train: done: " << r.epochs_done << " epoch(s) in this run, " << r.epochs_completed << "/" << r.epochs_total
       << " complete, " << r.global_step << " steps (" << r.skipped_steps << " skipped); last checkpoint " << last;
  }
  if (!r.best_checkpoint.empty()) os << "; best " << r.best_checkpoint;
  return os.str();
}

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
  CheckpointManager ckpts(ckpt_dir, cfg.train.keep_last);

  // ---- up-front checks: nothing in the work dir is created or changed before these have passed --------
  int64_t start_epoch = 0, start_iter = 0, global_step = 0;  // start_epoch: 0-based index of the next epoch
  const std::string resume_path = opts.resume == "auto" ? ckpts.latest() : opts.resume;
  std::optional<CheckpointReader> resume;
  if (!resume_path.empty()) {
    resume.emplace(resume_path);
    const std::string saved = resume->text("meta/config_yaml");
    auto diffs = config_differences(saved, to_yaml(cfg));
    if (!diffs.empty() && !opts.allow_config_change) {
      std::string list;
      for (const auto& d : diffs) list += "\n  " + d;
      SW_THROW(ConfigError, "resuming ", resume_path, " with a different config (pass --allow-config-change to accept):", list);
    }
    start_epoch = resume->integer("meta/epoch");
    start_iter = resume->integer("meta/iter_in_epoch");
    global_step = resume->integer("meta/global_step");
    if (start_epoch >= cfg.train.epochs && start_iter == 0) {  // the schedule is done: nothing to train or write
      TrainResult done;
      done.already_complete = true;
      done.epochs_completed = cfg.train.epochs;
      done.epochs_total = cfg.train.epochs;
      done.global_step = global_step;
      done.last_checkpoint = resume_path;
      if (fs::exists(ckpts.best_path())) done.best_checkpoint = ckpts.best_path();
      spdlog::info("{}", describe_result(done));  // before log.txt is opened: the folder stays as it was
      return done;
    }
  }
  // data.dataroot / data.version: DataError naming the folder when missing. The parsed index may be cached
  // next to the tables (data.cache_index), never in the work dir.
  auto tables = load_tables(cfg.data);
  TemporalOptions temporal;
  temporal.num_frames = static_cast<int>(cfg.model.num_frames);
  temporal.num_future = static_cast<int>(cfg.model.num_future_frames());
  auto dataset = std::make_shared<const OccDataset>(tables, cfg.data, temporal, cfg.data.train_split, /*train=*/true);
  SW_CHECK(dataset->size() > 0, "training split '", cfg.data.train_split, "' of ", cfg.data.dataroot, "/",
           cfg.data.version, " has no samples (scenes need at least 13 key frames)");
  if (!resume && !cfg.model.backbone.pretrained.empty())  // only a fresh run loads it
    SW_CHECK_DATA(fs::exists(cfg.model.backbone.pretrained), "model.backbone.pretrained: file '",
                  cfg.model.backbone.pretrained, "' does not exist");
  if (cfg.train.eval_interval > 0) check_model_eval_config(cfg);
  const bool track_best = cfg.train.eval_interval > 0 && !cfg.train.best_metric.empty();
  const bool best_higher = track_best ? best_metric_higher_is_better(cfg) : true;

  // ---- the run folder -------------------------------------------------------------------------------
  RunLogFile log_file;  // before the loader: its threads are joined before the sink goes
  if (main_rank) {
    fs::create_directories(work);
    log_file.open((work / "log.txt").string());
  }
  spdlog::info("train: work_dir {}, device {}, {} process(es) ({}), config {}", cfg.work_dir, device.str(),
               env.world_size, collective->backend(), config_hash(cfg));
  if (opts.resume == "auto" && resume_path.empty()) spdlog::info("train: --resume auto found no checkpoint; starting fresh");
  spdlog::info("train: {} samples in split '{}'", dataset->size(), cfg.data.train_split);
  if (main_rank) {
    const auto rc = check_resize_range(static_cast<int>(cfg.data.source_size[0]), static_cast<int>(cfg.data.source_size[1]),
                                       static_cast<int>(cfg.data.input_size[0]), static_cast<int>(cfg.data.input_size[1]),
                                       cfg.data.augment.resize_lim[0], cfg.data.augment.resize_lim[1]);
    if (!rc.warning.empty() && cfg.data.augment.resize_lim_mismatch_ok)
      spdlog::debug("train: {} (kept on purpose: data.augment.resize_lim_mismatch_ok)", rc.warning);
    else if (!rc.warning.empty())
      spdlog::warn("train: {} (if this is on purpose, set data.augment.resize_lim_mismatch_ok: true)", rc.warning);
  }
  // Epoch order: a permutation seeded by (seed, epoch); rank r takes elements r, r + W, ... (padded by
  // wrapping), in consecutive batches, so W ranks with batch b see at step s exactly the samples one process
  // with batch W * b sees at step s. Worker threads prefetch in order; the content is independent of timing.
  LoaderOptions lo;
  lo.batch_size = cfg.train.batch_size;
  lo.shuffle = true;
  lo.seed = static_cast<uint64_t>(cfg.seed);
  lo.rank = env.rank;
  lo.world_size = env.world_size;
  lo.num_workers = static_cast<int>(cfg.data.num_workers);
  lo.prefetch = static_cast<int>(cfg.data.prefetch);
  lo.drop_last = true;
  lo.skip_corrupt = cfg.data.on_corrupt_image == "skip";
  lo.build_gt_points = true;           // the losses' GT point sets off the training thread
  lo.pin_memory = device.is_cuda();    // asynchronous host-to-device copies
  lo.pin_device = device.is_cuda() && device.has_index() ? device.index() : 0;
  DataLoader loader(dataset, lo);

  // ---- model, optimiser, scheduler ----------------------------------------------------------------
  torch::manual_seed(static_cast<uint64_t>(cfg.seed));
  SparseWorld model(cfg.model, cfg.data.input_size[0], cfg.data.input_size[1]);
  model->to(device);
  std::vector<torch::Tensor> params;  // every trainable parameter, in module order (gradient clipping)
  for (auto& p : model->parameters())
    if (p.requires_grad()) params.push_back(p);
  const ParamGroups groups =
      make_param_groups(*model, parse_mult_rules(cfg.train.lr_mult, "train.lr_mult"),
                        parse_mult_rules(cfg.train.decay_mult, "train.decay_mult"), cfg.train.lr, cfg.train.weight_decay);
  if (groups.groups.size() > 1 && main_rank) spdlog::info("parameter groups: {}", groups.summary());
  const OptimizerImpl optim_impl = parse_optimizer_impl(cfg.train.optimizer_impl, "train.optimizer_impl");
  MultiTensorAdamW optimizer(groups.groups, torch::optim::AdamWOptions(cfg.train.lr).weight_decay(cfg.train.weight_decay),
                             optim_impl);
  if (main_rank)
    spdlog::info("optimizer: AdamW over {} trainable tensors ({:.2f} M values), {} step", groups.total_tensors(),
                 static_cast<double>(groups.total_elements()) / 1e6, optimizer.multi_tensor() ? "multi-tensor" : "per-tensor");
  const std::vector<int64_t> caps = cfg.model.stamp_capacities();
  TemporalScheduler::AllReduceFn reduce;
  if (env.enabled())
    reduce = [&collective, device](torch::Tensor& t) {
      // the group's tensors live on its device (NCCL: CUDA); copy there and back when t is elsewhere
      std::vector<torch::Tensor> v{t.device() == device ? t : t.to(device)};
      collective->allreduce_sum(v);
      if (!v[0].is_same(t)) t.copy_(v[0]);
    };
  TemporalScheduler sched(cfg.train.scheduling, caps, cfg.train.tass_distributed, reduce, torch::kCPU);
  GlobalNormalizer normalizer;  // loss averages over the global batch (docs/model.md §6.1 avg factors, all ranks)
  if (env.enabled()) {
    normalizer.world_size = env.world_size;
    normalizer.all_reduce = reduce;
  }
  // sum over ranks of CPU values (loss values for the log, the finite flag of a step)
  auto reduce_values = [&](std::vector<double>& v) {
    if (!env.enabled() || v.empty()) return;
    std::vector<torch::Tensor> t{torch::tensor(v, torch::kDouble).to(device)};
    collective->allreduce_sum(t);
    auto c = t[0].cpu().contiguous();
    std::copy(c.data_ptr<double>(), c.data_ptr<double>() + c.numel(), v.begin());
  };
  const PointSetLossOptions loss_opts = loss_options_from(cfg.train.loss);
  LrScheduleOptions lr_opts{cfg.train.lr, cfg.train.min_lr_ratio, cfg.train.epochs, cfg.train.warmup_iters,
                            cfg.train.warmup_ratio};

  // ---- resume ---------------------------------------------------------------------------------------
  std::vector<int64_t> resumed_stamps;  // the stamps in use when a mid-epoch checkpoint was written
  if (resume) {
    CheckpointReader& r = *resume;
    r.load_module("model/", *model);
    r.load_optimizer("optim", optimizer);
    // the checkpoint holds the global M (see save); with allreduce statistics rank 0 continues from it and
    // the other ranks from ones, so that the next all-reduce (sum of M - 1, plus 1) gives it back exactly
    if (env.enabled() && cfg.train.tass_distributed == "allreduce" && env.rank != 0) sched.reset();
    else sched.counts().copy_(r.tensor("meta/tass_counts"));
    compat::set_cpu_rng_state(r.tensor("meta/rng_cpu"));
    if (start_iter > 0) {
      auto st = r.tensor("meta/stamps").to(torch::kLong).contiguous();
      resumed_stamps.assign(st.data_ptr<int64_t>(), st.data_ptr<int64_t>() + st.numel());
    }
    spdlog::info("train: resumed {}: epoch {}/{} after {} iteration(s) of it, step {}", resume_path, start_epoch + 1,
                 cfg.train.epochs, start_iter, global_step);
    resume.reset();  // the archive's memory
  } else if (!cfg.model.backbone.pretrained.empty()) {  // a fresh run: the backbone starts from the given weights
    const auto rep = load_pretrained_backbone(*model->img_backbone, cfg.model.backbone.pretrained);
    if (main_rank)
      spdlog::info("train: image backbone from {} ({}): {} tensors, {} others in the file ignored",
                   cfg.model.backbone.pretrained, rep.format, rep.loaded, rep.ignored);
  } else if (main_rank && (cfg.model.backbone.norm_eval || cfg.model.backbone.frozen_stages >= 0)) {
    spdlog::warn("train: the image backbone starts from its random init with model.backbone.norm_eval={} and "
                 "frozen_stages={}: frozen BatchNorm statistics (mean 0, variance 1) leave it un-normalised and frozen "
                 "stages stay random; set model.backbone.pretrained, or train it from scratch with norm_eval=false "
                 "and frozen_stages=-1 (docs/training.md, \"The backbone from scratch\")",
                 cfg.model.backbone.norm_eval, cfg.model.backbone.frozen_stages);
  }
  broadcast_module(*collective, *model);
  spdlog::info("train: parameter hash {} (identical on every rank)", parameter_hash(*model));
  // the resolved config of the run, once the checkpoint and the backbone weights have loaded into the model
  if (main_rank) write_text_atomically(work / "config.yaml", to_yaml(cfg));

  TrainResult result;
  result.global_step = global_step;
  result.epochs_total = cfg.train.epochs;
  result.epochs_completed = start_epoch;
  std::unique_ptr<TensorBoardWriter> tb;
  std::unique_ptr<JsonlLog> jsonl;
  if (main_rank) {
    tb = std::make_unique<TensorBoardWriter>((work / "tb").string());
    jsonl = std::make_unique<JsonlLog>((work / "metrics.jsonl").string());
  }
  install_stop_handlers();

  std::vector<int64_t> stamps_vec;
  // Call on every rank. The M written (and used by evaluation) is the one the assignment uses: the sum over
  // ranks with allreduce statistics (a collective), this rank's own with per_rank.
  auto save = [&](int64_t epoch, int64_t iter_in_epoch, const std::string& path) {
    const torch::Tensor m = sched.assignment_counts();
    if (!main_rank) return;
    model->num_stamps_all.copy_(m.to(model->num_stamps_all.device()));
    CheckpointWriter w;
    w.put_module("model/", *model);
    w.put_optimizer("optim", optimizer);
    w.put("meta/config_yaml", to_yaml(cfg));
    w.put("meta/epoch", epoch);
    w.put("meta/iter_in_epoch", iter_in_epoch);
    w.put("meta/global_step", result.global_step);
    w.put("meta/tass_counts", m);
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
    // the phase of the steps after `step` (sparseworld plot marks where finetuning adds the forecast terms)
    if (main_rank)
      jsonl->write("epoch", global_step, epoch + 1,
                   {{"forecast_steps", static_cast<double>(phase.forecast_steps)},
                    {"traj_steps", static_cast<double>(phase.traj_steps)}},
                   {{"phase", phase.pretrain ? "pretrain" : "finetune"}});

    int64_t iters = static_cast<int64_t>(loader.num_batches()) / cfg.train.grad_accum;
    if (cfg.train.max_iters_per_epoch > 0) iters = std::min(iters, cfg.train.max_iters_per_epoch);
    SW_CHECK(iters > 0, "an epoch has no full step: ", loader.epoch_indices(epoch).size(), " samples per rank, batch ",
             bs, " x accumulation ", cfg.train.grad_accum);
    SW_CHECK(start_iter < iters, "the checkpoint resumes after iteration ", start_iter, " of epoch ", epoch + 1,
             ", which has only ", iters, " iterations");
    // micro-batches [start_iter * accum, iters * accum) of this epoch, prefetched in order by the loader
    loader.start_epoch(epoch, static_cast<size_t>(start_iter * cfg.train.grad_accum),
                       static_cast<size_t>(iters * cfg.train.grad_accum));

    model->train();
    Progress progress("epoch " + std::to_string(epoch + 1) + "/" + std::to_string(cfg.train.epochs), iters,
                      cfg.train.log_interval, opts.progress && main_rank);
    progress.set_start(start_iter);
    progress.set_after(iters * (cfg.train.epochs - epoch - 1));  // later epochs: the whole-run ETA
    std::map<std::string, double> window;
    int64_t window_n = 0;
    for (int64_t it = start_iter; it < iters; ++it) {
      const double lr = scheduled_lr(lr_opts, epoch, global_step);
      set_group_lrs(optimizer, groups, lr);
      if (phase.assign_every_iteration && it > start_iter) stamps_vec = sched.assign();
      const torch::Tensor stamps = stamps_tensor(stamps_vec, device);
      optimizer.zero_grads();
      std::map<std::string, double> step_terms;
      // the loss terms are read once, after the optimiser step has been queued: reading them right after
      // backward() would make the host wait for the device before it queues the clipping and the update
      std::vector<std::pair<std::string, torch::Tensor>> pending_terms;
      TassMatches tass;  // this step's matchings for the TASS statistics, applied after the update is queued
      bool finite = true;
      for (int64_t a = 0; a < cfg.train.grad_accum; ++a) {
        std::optional<SampleBatch> next = loader.next();
        SW_CHECK(next.has_value(), "the loader ended epoch ", epoch + 1, " early at iteration ", it + 1,
                 " (every sample of the remaining batches was skipped as corrupt?)");
        SampleBatch batch = std::move(*next);
        BatchGt gt = build_batch_gt(batch, device);
        SampleBatch dev = model_inputs_to(batch, device);
        const SparseWorldInputs in = train_step_inputs(dev, stamps, phase);
        LossTerms loss;
        {
          compat::CudaAutocast autocast(cfg.train.precision == "bf16", at::kBFloat16);
          SparseWorldOutput out = model->forward(in);
          loss = sparse_world_loss(out, batch, gt, stamps, phase, cfg.model, loss_opts, cfg.train.loss.traj_weight, &tass,
                                   &normalizer);
        }
        const double total = loss.total.item<double>();
        if (!std::isfinite(total)) finite = false;
        // keep going through the micro-batches on a bad loss: the loss normaliser is a collective, so every
        // rank makes the same calls; the step is skipped below on every rank
        if (!finite) continue;
        (loss.total / static_cast<double>(cfg.train.grad_accum)).backward();
        for (auto& [k, v] : loss.terms)
          if (v.defined()) pending_terms.emplace_back(k, v.detach());
        step_terms["total"] += total / cfg.train.grad_accum;
      }
      if (env.enabled()) {  // one rank's non-finite loss skips the step everywhere
        std::vector<double> bad{finite ? 0.0 : 1.0};
        reduce_values(bad);
        finite = bad[0] == 0.0;
      }
      if (!finite) {
        tass.apply(sched);  // the statistics count every forward pass, as before a skip
        ++result.skipped_steps;
        ++bad_in_row;
        spdlog::warn("train: non-finite loss in epoch {} iteration {}: step skipped ({} in a row)", epoch + 1, it + 1,
                     bad_in_row);
        SW_CHECK(bad_in_row < cfg.train.max_bad_steps, "stopping: ", bad_in_row,
                 " consecutive non-finite losses (train.max_bad_steps); last checkpoint: ", result.last_checkpoint);
        continue;
      }
      bad_in_row = 0;
      allreduce_gradients(*collective, *model);
      if (cfg.train.grad_clip > 0) clip_grad_norm(params, cfg.train.grad_clip, optim_impl);
      optimizer.step();
      tass.apply(sched);
      add_loss_terms(pending_terms, static_cast<double>(cfg.train.grad_accum), step_terms);
      ++global_step;
      ++steps_this_run;
      result.global_step = global_step;
      for (auto& [k, v] : step_terms) window[k] += v;
      ++window_n;
      progress.update(it + 1, {{"loss", step_terms["total"]}, {"lr", lr}});
      if (global_step % cfg.train.log_interval == 0 || it + 1 == iters) {
        // every rank takes part: the logged values are the mean over ranks of the rank values
        std::vector<double> vals;
        for (auto& [k, v] : window) vals.push_back(v / window_n);
        reduce_values(vals);
        std::map<std::string, double> avg;
        size_t vi = 0;
        for (auto& [k, v] : window) avg["train/loss/" + k] = vals[vi++] / env.world_size;
        avg["train/lr"] = lr;
        if (main_rank) {
          for (auto& [k, v] : avg) tb->add_scalar(k, v, global_step);
          tb->flush();
          jsonl->write("train", global_step, epoch + 1, avg);
        }
        window.clear();
        window_n = 0;
      }
      bool stop = stop_requested() || (opts.max_steps > 0 && steps_this_run >= opts.max_steps);
      if (env.enabled()) {  // a signal may reach one rank only: stop together
        std::vector<double> flag{stop ? 1.0 : 0.0};
        reduce_values(flag);
        stop = flag[0] > 0;
      }
      if (stop) {
        progress.finish();
        result.interrupted = stop_requested();
        // resume continues with the next iteration of this epoch; the file is named after the epoch it is in
        const bool epoch_finished = it + 1 == iters;
        save(epoch_finished ? epoch + 1 : epoch, epoch_finished ? 0 : it + 1, ckpts.epoch_path(epoch + 1));
        if (main_rank) ckpts.on_saved(epoch + 1);
        result.epochs_completed = epoch_finished ? epoch + 1 : epoch;
        result.epochs_done = result.epochs_completed - start_epoch;
        if (track_best && main_rank && fs::exists(ckpts.best_path())) result.best_checkpoint = ckpts.best_path();
        if (result.interrupted) spdlog::warn("train: stopped by signal {}", stop_signal());
        spdlog::info("{}", describe_result(result));
        return result;
      }
    }
    progress.finish();
    start_iter = 0;
    result.epochs_done = epoch + 1 - start_epoch;
    result.epochs_completed = epoch + 1;
    const bool eval_now =
        cfg.train.eval_interval > 0 && ((epoch + 1) % cfg.train.eval_interval == 0 || epoch + 1 == cfg.train.epochs);
    // an evaluated epoch keeps its checkpoint when best.pt may become it
    if ((epoch + 1) % cfg.train.checkpoint_interval == 0 || epoch + 1 == cfg.train.epochs || (eval_now && track_best)) {
      save(epoch + 1, 0, ckpts.epoch_path(epoch + 1));
      if (main_rank) ckpts.on_saved(epoch + 1);
    }
    if (eval_now) {
      const torch::Tensor m = sched.assignment_counts();  // collective with allreduce statistics
      if (main_rank) {  // held-out split with the test settings (evaluator.h); the others wait at the barrier
        model->num_stamps_all.copy_(m.to(model->num_stamps_all.device()));
        EvalRunOptions eo;
        eo.out_dir = (work / ("eval_epoch_" + std::to_string(epoch + 1))).string();
        eo.checkpoint_name = "epoch " + std::to_string(epoch + 1) + " of " + cfg.work_dir;
        eo.progress = opts.progress;
        eo.max_samples = cfg.train.eval_max_samples;
        EvalSummary es = evaluate_model(model, cfg, eo);
        // the units of metrics.json (scores and shares in percent, L2 in metres), named in the line's "units"
        std::map<std::string, double> vals;
        std::map<std::string, std::string> units;
        for (const auto& [k, v] : es.scalars) {
          if (!std::isfinite(v)) continue;
          vals["eval/" + k] = eval_metric_in_report_units(k, v);
          units["eval/" + k] = eval_metric_unit(k);
        }
        for (auto& [k, v] : vals) tb->add_scalar(k, v, global_step);
        tb->flush();
        jsonl->write("eval", global_step, epoch + 1, vals, {}, units);
        if (track_best) {
          const std::string& bm = cfg.train.best_metric;
          const auto it = es.scalars.find(bm);
          if (it == es.scalars.end() || !std::isfinite(it->second)) {
            spdlog::warn("train: the evaluation of epoch {} gave no finite {}; best.pt unchanged", epoch + 1, bm);
          } else {
            const double value = eval_metric_in_report_units(bm, it->second);  // best.json: metrics.json's unit
            if (ckpts.update_best(epoch + 1, bm, value, best_higher))
              spdlog::info("train: best {} so far: {:.4g} {} (epoch {}): {} is {}", bm, value,
                           eval_metric_unit(bm) == "percent" ? "%" : eval_metric_unit(bm), epoch + 1,
                           ckpts.best_path(), ckpts.epoch_path(epoch + 1));
          }
        }
        model->train();
      }
      collective->barrier();
    }
  }
  collective->barrier();
  if (track_best && main_rank && fs::exists(ckpts.best_path())) result.best_checkpoint = ckpts.best_path();
  spdlog::info("{}", describe_result(result));
  return result;
}

}  // namespace sw
