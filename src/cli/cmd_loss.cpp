// `sparseworld loss --config C --checkpoint K --batch FILE [--epoch E] [--json OUT]`: every weighted loss term of one
// training forward on a given batch, under the reference's names (docs/training.md, "One batch, every loss term").
// The tool for "why is my loss not the reference's" and for checking a recipe change on one batch.
#include <spdlog/spdlog.h>

#include <cmath>
#include <iomanip>
#include <iostream>
#include <sstream>

#include "cli/registry.h"
#include "config/config.h"
#include "core/error.h"
#include "core/strings.h"
#include "data/sample.h"
#include "losses/loss_options.h"
#include "models/reference_names.h"
#include "models/sparse_world.h"
#include "io/checkpoint_file.h"
#include "io/json_writer.h"
#include "train/sparse_world_loss.h"
#include "models/tass.h"

namespace {

struct LossArgs {
  sw::cli::ConfigOptions cfg;
  std::string checkpoint, batch, json_out, device = "cpu";
  int64_t epoch = 1;  ///< 1-based, as the trainer counts epochs
};

/// The reference implementation's name of one of our loss terms (docs/model.md §6.7): init.loss_pts -> init_loss_pts,
/// loss_traj_<k> -> loss_traj_<k>s; the decoder (d<l>.*) and forecast (fu<k>.*) names are the same.
std::string reference_loss_name(const std::string& ours) {
  if (ours == "init.loss_pts") return "init_loss_pts";
  const std::string traj = "loss_traj_";
  if (ours.rfind(traj, 0) == 0 && ours != "loss_traj_extra") return ours + "s";
  return ours;
}

/// Checks `t` against an expected shape (-1 = any) and dtype; DataError naming the file and key otherwise.
torch::Tensor take(std::map<std::string, torch::Tensor>& m, const std::string& key, std::vector<int64_t> shape,
                   torch::ScalarType dtype, const std::string& path) {
  auto it = m.find(key);
  SW_CHECK_DATA(it != m.end(), "'", path, "' has no '", key, "' entry");
  const auto& t = it->second;
  bool ok = t.dim() == static_cast<int64_t>(shape.size());
  for (size_t i = 0; ok && i < shape.size(); ++i) ok = shape[i] < 0 || t.size(static_cast<int64_t>(i)) == shape[i];
  std::ostringstream want;
  want << "(";
  for (size_t i = 0; i < shape.size(); ++i) want << (i ? ", " : "") << (shape[i] < 0 ? std::string("*") : std::to_string(shape[i]));
  want << ")";
  SW_CHECK_DATA(ok, "'", path, "': '", key, "' has shape ", t.sizes(), ", expected ", want.str());
  SW_CHECK_DATA(t.scalar_type() == dtype, "'", path, "': '", key, "' is ", t.scalar_type(), ", expected ", dtype);
  return t.contiguous();
}

// the printed terms read as the JSON ones (json::Writer::number(v, 9))
std::string num9(double v) { return std::isfinite(v) ? sw::format_significant(v, 9) : "null"; }

int run_loss(const LossArgs& a) {
  sw::Config c = sw::load_config(a.cfg.paths, a.cfg.overrides);
  c.model.dropout = 0.0;  // a training forward without dropout: the same terms on every call
  if (a.epoch < 1 || a.epoch > c.train.epochs)
    SW_THROW(sw::ConfigError, "--epoch must be in [1, ", c.train.epochs, "] (train.epochs), got ", a.epoch);
  const int64_t F = c.model.num_future_frames(), N = c.model.total_queries();
  const int64_t T = c.model.num_frames, V = 6;
  auto m = sw::read_tensor_dict_file(a.batch, "batch file", "a torch.save'd dict of tensors");
  const auto images = take(m, "images", {-1, T * V, 3, -1, -1}, torch::kFloat, a.batch);
  const int64_t B = images.size(0), H = images.size(3), W = images.size(4);
  sw::SampleBatch b;
  b.images = images;
  b.ego2img = take(m, "ego2img", {B, T * V, 4, 4}, torch::kFloat, a.batch);
  b.ego_state = take(m, "ego_state", {B, 21}, torch::kFloat, a.batch);
  b.occ = take(m, "occ", {B, F + 1, 200, 200, 16}, torch::kUInt8, a.batch);
  b.fut2cur = take(m, "fut2cur", {B, F, 4, 4}, torch::kFloat, a.batch);
  b.traj = take(m, "traj", {B, F, 2}, torch::kFloat, a.batch);
  b.traj_mask = torch::ones({B, F});
  if (m.count("ego2lidar")) {
    b.ego2lidar = take(m, "ego2lidar", {B, 4, 4}, torch::kFloat, a.batch);
  } else {  // nuScenes LIDAR_TOP axes (x right, y forward): a 90 degree turn about z; only the rotation is used
    b.ego2lidar = torch::tensor({0.f, -1.f, 0.f, 0.f, 1.f, 0.f, 0.f, 0.f, 0.f, 0.f, 1.f, 0.f, 0.f, 0.f, 0.f, 1.f})
                      .view({1, 4, 4})
                      .repeat({B, 1, 1});
  }
  for (int64_t i = 0; i < B; ++i) {
    b.tokens.push_back("batch[" + std::to_string(i) + "]");
    b.scenes.push_back("");
  }

  const torch::Device device = a.device == "cuda" ? torch::Device(torch::kCUDA) : torch::Device(torch::kCPU);
  sw::SparseWorld model(c.model, H, W);
  sw::CheckpointReader(a.checkpoint).load_module("model/", *model);
  model->to(device);

  const std::vector<int64_t> caps = c.model.stamp_capacities();
  sw::TemporalScheduler sched(c.train.scheduling, caps);
  if (m.count("tass_counts")) {
    sched.counts().copy_(take(m, "tass_counts", {N, F + 1}, torch::kLong, a.batch));
  } else {
    sched.counts().copy_(model->num_stamps_all.to(torch::kCPU));
  }
  const sw::TrainPhase phase = sw::train_phase(a.epoch - 1, c.train.finetune_epoch, c.train.epochs, F,
                                               c.model.extra_plan_step, c.model.num_layers);
  const std::vector<int64_t> stamps_vec = sched.assign();
  const torch::Tensor stamps = sw::stamps_tensor(stamps_vec, device);
  const torch::Tensor before = sched.counts().clone();

  sw::BatchGt gt = sw::build_batch_gt(b, device);
  const sw::SampleBatch dev = sw::model_inputs_to(b, device);
  model->train();
  sw::TassMatches tass;
  const sw::SparseWorldOutput out = model->forward(sw::train_step_inputs(dev, stamps, phase));
  const sw::LossTerms loss = sw::sparse_world_loss(out, b, gt, stamps, phase, c.model, sw::loss_options_from(c.train.loss),
                                                   c.train.loss.traj_weight, &tass);
  tass.apply(sched);
  const torch::Tensor added = sched.counts() - before;

  std::map<std::string, double> terms;
  for (const auto& [k, v] : loss.terms)
    if (v.defined()) terms[reference_loss_name(k)] = v.item<double>();
  const double total = loss.total.item<double>();
  std::vector<int64_t> per_stamp(static_cast<size_t>(F + 1), 0);
  for (auto s : stamps_vec) ++per_stamp[static_cast<size_t>(s)];

  std::cout << "epoch " << a.epoch << " (" << (phase.pretrain ? "pretrain" : "finetune") << "), forecast steps "
            << phase.forecast_steps << ", batch " << B << "\n";
  for (const auto& [k, v] : terms) std::cout << std::left << std::setw(18) << k << " " << num9(v) << "\n";
  std::cout << std::left << std::setw(18) << "total" << " " << num9(total) << "\n";
  std::cout << "queries per stamp:";
  for (auto n : per_stamp) std::cout << " " << n;
  std::cout << "\nTASS statistics added by the step: " << added.sum().item<int64_t>() << " matches\n";

  if (!a.json_out.empty()) {
    sw::json::Writer w;
    w.begin_object().member("epoch", a.epoch).member("phase", phase.pretrain ? "pretrain" : "finetune");
    w.member("forecast_steps", phase.forecast_steps).member("batch_size", B).key("terms").begin_object();
    for (const auto& [k, v] : terms) w.key(k).number(v, 9);
    w.end_object().key("total").number(total, 9).key("stamps").begin_array();
    for (const int64_t st : stamps_vec) w.value(st);
    w.end_array().key("tass_counts_added").begin_array();
    const auto ad = added.to(torch::kLong).contiguous();
    for (int64_t q = 0; q < ad.size(0); ++q) {
      w.begin_array();
      for (int64_t k = 0; k < ad.size(1); ++k) w.value(ad[q][k].item<int64_t>());
      w.end_array();
    }
    w.end_array().end_object();
    sw::cli::write_text_file(a.json_out, w.str());
  }
  return 0;
}

sw::cli::Register register_loss{
    {"loss", "Every weighted loss term of one training forward on a saved batch (reference names)",
     [](CLI::App& app) -> std::function<int()> {
       auto a = std::make_shared<LossArgs>();
       a->cfg.add_to(app);
       app.add_option("--checkpoint", a->checkpoint, "checkpoint with the model's weights (train or import)")
           ->required();
       app.add_option("--batch", a->batch,
                      "torch.save'd dict: images (B,T*6,3,H,W) float32, ego2img (B,T*6,4,4), ego_state (B,21), occ "
                      "(B,F+1,200,200,16) uint8, fut2cur (B,F,4,4), traj (B,F,2); optional tass_counts (N,F+1) int64, "
                      "ego2lidar (B,4,4)")
           ->required();
       app.add_option("--epoch", a->epoch, "epoch whose phase the step runs, counted from 1 as the trainer's log "
                                           "does (epochs up to train.finetune_epoch pretrain)")
           ->capture_default_str();
       app.add_option("--device", a->device, "cpu or cuda")->capture_default_str()->check(CLI::IsMember({"cpu", "cuda"}));
       app.add_option("--json", a->json_out, "write the terms, total, stamps and TASS statistics as JSON");
       return [a]() { return run_loss(*a); };
     }}};

}  // namespace
