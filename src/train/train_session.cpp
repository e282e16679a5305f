#include "train/train_session.h"

#include <spdlog/spdlog.h>

#include <algorithm>
#include <cmath>

#include "core/device.h"
#include "core/error.h"
#include "core/log.h"
#include "core/torch_compat.h"
#include "data/dataset.h"
#include "data/image.h"
#include "io/atomic_file.h"
#include "train/evaluator.h"
#include "train/pretrained_backbone.h"

namespace sw {
namespace fs = std::filesystem;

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

/// The training loader: an epoch is a permutation seeded by (seed, epoch); rank r takes elements r, r + W, ...
/// (padded by wrapping), in consecutive batches, so W ranks with batch b see at step s exactly the samples one
/// process with batch W * b sees at step s. Worker threads prefetch in order; the content is independent of timing.
LoaderOptions loader_options(const Config& cfg, const DistEnv& env, const torch::Device& device) {
  LoaderOptions lo;
  lo.batch_size = cfg.train.batch_size;
  lo.shuffle = true;
  lo.seed = static_cast<uint64_t>(cfg.seed);
  lo.rank = env.rank;
  lo.world_size = env.world_size;
  lo.num_workers = static_cast<int>(cfg.data.num_workers);
  lo.prefetch = static_cast<int>(cfg.data.prefetch);
  lo.drop_last = true;
  lo.skip_corrupt = cfg.data.on_corrupt_image == CorruptImagePolicy::kSkip;
  lo.build_gt_points = true;         // the losses' GT point sets off the training thread
  lo.pin_memory = device.is_cuda();  // asynchronous host-to-device copies
  lo.pin_device = device.is_cuda() && device.has_index() ? device.index() : 0;
  return lo;
}

void warn_about_resize_range(const DataConfig& d) {
  const auto rc = check_resize_range(static_cast<int>(d.source_size[0]), static_cast<int>(d.source_size[1]),
                                     static_cast<int>(d.input_size[0]), static_cast<int>(d.input_size[1]),
                                     d.augment.resize_lim[0], d.augment.resize_lim[1]);
  if (!rc.warning.empty() && d.augment.resize_lim_mismatch_ok)
    spdlog::debug("train: {} (kept on purpose: data.augment.resize_lim_mismatch_ok)", rc.warning);
  else if (!rc.warning.empty())
    spdlog::warn("train: {} (if this is on purpose, set data.augment.resize_lim_mismatch_ok: true)", rc.warning);
}

}  // namespace

ResumePlan plan_resume(const Config& cfg, const TrainOptions& opts, const CheckpointManager& ckpts) {
  ResumePlan plan;
  plan.path = opts.resume == "auto" ? ckpts.latest() : opts.resume;
  if (plan.path.empty()) return plan;
  plan.reader.emplace(plan.path);
  const std::string saved = plan.reader->text("meta/config_yaml");
  const auto diffs = config_differences(saved, to_yaml(cfg));
  if (!diffs.empty() && !opts.allow_config_change) {
    std::string list;
    for (const auto& d : diffs) list += "\n  " + d;
    SW_THROW(ConfigError, "resuming ", plan.path, " with a different config (pass --allow-config-change to accept):", list);
  }
  plan.start_epoch = plan.reader->integer("meta/epoch");
  plan.start_iter = plan.reader->integer("meta/iter_in_epoch");
  plan.global_step = plan.reader->integer("meta/global_step");
  plan.schedule_done = plan.start_epoch >= cfg.train.epochs && plan.start_iter == 0;
  return plan;
}

/// The run folder's log.txt as a sink of the program's logger while the session lives, removed with it, so
/// that a process training twice (a test) does not keep writing the first run's log.
class TrainSession::RunLogFile {
 public:
  explicit RunLogFile(const std::string& path) {
    log::add_file(path);
    sink_ = spdlog::default_logger()->sinks().back();
  }
  RunLogFile(const RunLogFile&) = delete;
  RunLogFile& operator=(const RunLogFile&) = delete;
  ~RunLogFile() {
    auto& sinks = spdlog::default_logger()->sinks();
    sinks.erase(std::remove(sinks.begin(), sinks.end(), sink_), sinks.end());
  }

 private:
  spdlog::sink_ptr sink_;
};

TrainSession::TrainSession(const Config& c, const TrainOptions& o, const DistEnv& e)
    : cfg(c),
      opts(o),
      env(e),
      device(parse_device(o.device, e.local_rank)),
      main_rank(e.rank == 0),
      work(c.work_dir),
      ckpts((work / "checkpoints").string(), c.train.keep_last) {
  if (device.is_cuda()) torch::cuda::manual_seed_all(static_cast<uint64_t>(cfg.seed));
  collective = make_collective(env, device);
  SW_CHECK(cfg.train.precision == Precision::kFp32 || device.is_cuda(), "train.precision=", choice_name(cfg.train.precision),
           " needs a CUDA device (running on ", device.str(), ")");
}

TrainSession::~TrainSession() = default;

void TrainSession::start(ResumePlan& resume, LoopState& state) {
  // ---- checks: nothing in the work dir is created or changed before these have passed ----------------
  // data.dataroot / data.version: DataError naming the folder when missing. The parsed index may be cached
  // next to the tables (data.cache_index), never in the work dir.
  auto tables = load_tables(cfg.data);
  TemporalOptions temporal;
  temporal.num_frames = static_cast<int>(cfg.model.num_frames);
  temporal.num_future = static_cast<int>(cfg.model.num_future_frames());
  dataset = std::make_shared<const OccDataset>(tables, cfg.data, temporal, cfg.data.train_split, /*train=*/true);
  SW_CHECK(dataset->size() > 0, "training split '", cfg.data.train_split, "' of ", cfg.data.dataroot, "/",
           cfg.data.version, " has no samples (scenes need at least 13 key frames)");
  if (!resume.reader && !cfg.model.backbone.pretrained.empty())  // only a fresh run loads it
    SW_CHECK_DATA(fs::exists(cfg.model.backbone.pretrained), "model.backbone.pretrained: file '",
                  cfg.model.backbone.pretrained, "' does not exist");
  if (cfg.train.eval_interval > 0) check_model_eval_config(cfg);
  if (keeps_best_checkpoint(cfg)) best_metric_higher_is_better(cfg);

  // ---- the run folder and the data ----------------------------------------------------------------------
  if (main_rank) {  // before the loader: its threads are joined before the sink goes
    fs::create_directories(work);
    log_file_ = std::make_unique<RunLogFile>((work / "log.txt").string());
  }
  spdlog::info("train: work_dir {}, device {}, {} process(es) ({}), config {}", cfg.work_dir, device.str(),
               env.world_size, collective->backend(), config_hash(cfg));
  if (opts.resume == "auto" && resume.path.empty()) spdlog::info("train: --resume auto found no checkpoint; starting fresh");
  spdlog::info("train: {} samples in split '{}'", dataset->size(), cfg.data.train_split);
  if (main_rank) warn_about_resize_range(cfg.data);
  loader = std::make_unique<DataLoader>(dataset, loader_options(cfg, env, device));

  build_model_and_optimizer();
  if (resume.reader) restore(resume, state);
  else init_backbone();
  broadcast_module(*collective, *model);
  spdlog::info("train: parameter hash {} (identical on every rank)", parameter_hash(*model));
  // the resolved config of the run, once the checkpoint and the backbone weights have loaded into the model
  if (main_rank) write_text_atomically(work / "config.yaml", to_yaml(cfg));
}

void TrainSession::build_model_and_optimizer() {
  torch::manual_seed(static_cast<uint64_t>(cfg.seed));
  model = SparseWorld(cfg.model, cfg.data.input_size[0], cfg.data.input_size[1]);
  model->to(device);
  for (auto& p : model->parameters())
    if (p.requires_grad()) params.push_back(p);
  groups = make_param_groups(*model, parse_mult_rules(cfg.train.lr_mult, "train.lr_mult"),
                             parse_mult_rules(cfg.train.decay_mult, "train.decay_mult"), cfg.train.lr,
                             cfg.train.weight_decay);
  if (groups.groups.size() > 1 && main_rank) spdlog::info("parameter groups: {}", groups.summary());
  optim_impl = cfg.train.optimizer_impl;
  optimizer = std::make_unique<MultiTensorAdamW>(
      groups.groups, torch::optim::AdamWOptions(cfg.train.lr).weight_decay(cfg.train.weight_decay), optim_impl);
  if (main_rank)
    spdlog::info("optimizer: AdamW over {} trainable tensors ({:.2f} M values), {} step", groups.total_tensors(),
                 static_cast<double>(groups.total_elements()) / 1e6, optimizer->multi_tensor() ? "multi-tensor" : "per-tensor");
  TemporalScheduler::AllReduceFn reduce;
  if (env.enabled())
    reduce = [this](torch::Tensor& t) {
      // the group's tensors live on its device (NCCL: CUDA); copy there and back when t is elsewhere
      std::vector<torch::Tensor> v{t.device() == device ? t : t.to(device)};
      collective->allreduce_sum(v);
      if (!v[0].is_same(t)) t.copy_(v[0]);
    };
  sched = std::make_unique<TemporalScheduler>(cfg.train.scheduling, cfg.model.stamp_capacities(),
                                              cfg.train.tass_distributed, reduce, torch::kCPU);
  if (env.enabled()) {
    normalizer.world_size = env.world_size;
    normalizer.all_reduce = reduce;
  }
  loss_opts = loss_options_from(cfg.train.loss);
  lr_opts = LrScheduleOptions{cfg.train.lr, cfg.train.min_lr_ratio, cfg.train.epochs, cfg.train.warmup_iters,
                              cfg.train.warmup_ratio};
}

void TrainSession::restore(ResumePlan& resume, LoopState& state) {
  CheckpointReader& r = *resume.reader;
  r.load_module("model/", *model);
  r.load_optimizer("optim", *optimizer);
  // the checkpoint holds the global M (see save); with allreduce statistics rank 0 continues from it and
  // the other ranks from ones, so that the next all-reduce (sum of M - 1, plus 1) gives it back exactly
  if (env.enabled() && cfg.train.tass_distributed == TassReduce::kAllreduce && env.rank != 0) sched->reset();
  else sched->counts().copy_(r.tensor("meta/tass_counts"));
  compat::set_cpu_rng_state(r.tensor("meta/rng_cpu"));
  if (resume.start_iter > 0) {
    auto st = r.tensor("meta/stamps").to(torch::kLong).contiguous();
    state.resumed_stamps.assign(st.data_ptr<int64_t>(), st.data_ptr<int64_t>() + st.numel());
  }
  spdlog::info("train: resumed {}: epoch {}/{} after {} iteration(s) of it, step {}", resume.path,
               resume.start_epoch + 1, cfg.train.epochs, resume.start_iter, resume.global_step);
  resume.reader.reset();  // the archive's memory
}

void TrainSession::init_backbone() {
  if (!cfg.model.backbone.pretrained.empty()) {  // a fresh run: the backbone starts from the given weights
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
}

int64_t TrainSession::iterations(int64_t epoch) const {
  int64_t iters = static_cast<int64_t>(loader->num_batches()) / cfg.train.grad_accum;
  if (cfg.train.max_iters_per_epoch > 0) iters = std::min(iters, cfg.train.max_iters_per_epoch);
  SW_CHECK(iters > 0, "an epoch has no full step: ", loader->epoch_indices(epoch).size(), " samples per rank, batch ",
           cfg.train.batch_size, " x accumulation ", cfg.train.grad_accum);
  return iters;
}

void TrainSession::reduce_values(std::vector<double>& v) {
  if (!env.enabled() || v.empty()) return;
  std::vector<torch::Tensor> t{torch::tensor(v, torch::kDouble).to(device)};
  collective->allreduce_sum(t);
  auto c = t[0].cpu().contiguous();
  std::copy(c.data_ptr<double>(), c.data_ptr<double>() + c.numel(), v.begin());
}

bool TrainSession::step(const LoopState& state, std::map<std::string, double>& terms) {
  const int64_t accum = cfg.train.grad_accum;
  const torch::Tensor stamps = stamps_tensor(state.stamps, device);
  optimizer->zero_grads();
  // the loss terms are read once, after the optimiser step has been queued: reading them right after
  // backward() would make the host wait for the device before it queues the clipping and the update
  std::vector<std::pair<std::string, torch::Tensor>> pending_terms;
  TassMatches tass;  // this step's matchings for the TASS statistics, applied after the update is queued
  bool finite = true;
  for (int64_t a = 0; a < accum; ++a) {
    std::optional<SampleBatch> next = loader->next();
    SW_CHECK(next.has_value(), "the loader ended epoch ", state.epoch + 1, " early at iteration ", state.iter + 1,
             " (every sample of the remaining batches was skipped as corrupt?)");
    SampleBatch batch = std::move(*next);
    BatchGt gt = build_batch_gt(batch, device);
    SampleBatch dev = model_inputs_to(batch, device);
    const SparseWorldInputs in = train_step_inputs(dev, stamps, state.phase);
    LossTerms loss;
    {
      compat::CudaAutocast autocast(cfg.train.precision == Precision::kBf16, at::kBFloat16);
      SparseWorldOutput out = model->forward(in);
      loss = sparse_world_loss(out, batch, gt, stamps, state.phase, cfg.model, loss_opts, cfg.train.loss.traj_weight,
                               &tass, &normalizer);
    }
    const double total = loss.total.item<double>();
    if (!std::isfinite(total)) finite = false;
    // keep going through the micro-batches on a bad loss: the loss normaliser is a collective, so every
    // rank makes the same calls; the step is skipped below on every rank
    if (!finite) continue;
    (loss.total / static_cast<double>(accum)).backward();
    for (auto& [k, v] : loss.terms)
      if (v.defined()) pending_terms.emplace_back(k, v.detach());
    terms["total"] += total / accum;
  }
  if (env.enabled()) {  // one rank's non-finite loss skips the step everywhere
    std::vector<double> bad{finite ? 0.0 : 1.0};
    reduce_values(bad);
    finite = bad[0] == 0.0;
  }
  if (!finite) {
    tass.apply(*sched);  // the statistics count every forward pass, as before a skip
    return false;
  }
  allreduce_gradients(*collective, *model);
  torch::Tensor grad_norm;
  if (cfg.train.grad_clip > 0) grad_norm = clip_grad_norm(params, cfg.train.grad_clip, optim_impl);
  optimizer->step();
  tass.apply(*sched);
  // read back with the loss terms (one transfer; the per-tensor clipping path returns a host scalar);
  // add_loss_terms divides every value by `accum`
  if (grad_norm.defined())
    pending_terms.emplace_back(kGradNormTerm, grad_norm.to(device) * static_cast<double>(accum));
  add_loss_terms(pending_terms, static_cast<double>(accum), terms);
  return true;
}

void TrainSession::save(LoopState& state, int64_t epoch, int64_t iter_in_epoch, const std::string& path) {
  // the M written (and used by evaluation) is the one the assignment uses: the sum over ranks with allreduce
  // statistics (a collective), this rank's own with per_rank
  const torch::Tensor m = sched->assignment_counts();
  if (!main_rank) return;
  model->num_stamps_all.copy_(m.to(model->num_stamps_all.device()));
  CheckpointWriter w;
  w.put_module("model/", *model);
  w.put_optimizer("optim", *optimizer);
  w.put("meta/config_yaml", to_yaml(cfg));
  w.put("meta/epoch", epoch);
  w.put("meta/iter_in_epoch", iter_in_epoch);
  w.put("meta/global_step", state.result.global_step);
  w.put("meta/tass_counts", m);
  w.put("meta/rng_cpu", compat::cpu_rng_state());
  w.put("meta/stamps", stamps_tensor(state.stamps, torch::kCPU));
  w.commit(path);
  state.result.last_checkpoint = path;
  spdlog::info("train: checkpoint {}", path);
}

}  // namespace sw
