#include "train/evaluator.h"

#include <spdlog/spdlog.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <numeric>
#include <optional>

#include "core/error.h"
#include "data/dataset.h"
#include "io/json_writer.h"
#include "io/npz.h"
#include "data/occ_gt.h"
#include "data/nuscenes_tables.h"
#include "eval/metric_tables.h"
#include "eval/occ_metrics.h"
#include "eval/plan_eval.h"
#include "eval/score_diagnostics.h"
#include "eval/voxelize.h"
#include "ops/nearest_neighbor.h"
#include "models/point_coder.h"
#include "train/progress.h"
#include "models/tass.h"

namespace sw {
namespace fs = std::filesystem;

namespace {

/// The sample's lidar2ego (LIDAR_TOP -> ego) from its float32 ego2lidar, inverted in double.
Eigen::Matrix4d lidar2ego_of(const torch::Tensor& ego2lidar) {
  const auto e = ego2lidar.to(torch::kCPU, torch::kFloat64).contiguous();
  const auto a = e.accessor<double, 2>();
  Eigen::Matrix4d m;
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 4; ++c) m(r, c) = a[r][c];
  return m.inverse();
}

/// The score diagnostics of every horizon in the log: where the points land and what the voxelisation keeps.
void log_score_diagnostics(const std::map<int64_t, ScoreDiagnostics>& diag) {
  for (const auto& [h, d] : diag) {
    const auto& o = d.occupied();
    const auto& f = d.free_space();
    const double n = static_cast<double>(std::max<int64_t>(o.points + f.points, 1));
    auto pc = [](int64_t a, int64_t b) { return b > 0 ? 100.0 * static_cast<double>(a) / static_cast<double>(b) : 0.0; };
    spdlog::info("eval: {} points: {:.1f} % land on GT-occupied voxels (kept {:.1f} %, max score p10/p50/p90 "
                 "{:.2f}/{:.2f}/{:.2f}), {:.1f} % on free space (kept {:.1f} %, p50 {:.2f})",
                 horizon_key(h), 100.0 * static_cast<double>(o.points) / n, pc(o.kept, o.points), o.quantile(0.1),
                 o.quantile(0.5), o.quantile(0.9), 100.0 * static_cast<double>(f.points) / n, pc(f.kept, f.points),
                 f.quantile(0.5));
  }
  const auto it = diag.find(0);
  if (it == diag.end()) return;
  std::string rows, reach;
  const auto& names = occ::kLabelNames;
  for (size_t k = 0; k < it->second.classes().size(); ++k) {
    const auto& r = it->second.classes()[k];
    if (r.gt_voxels > 0) {
      const double g = static_cast<double>(r.gt_voxels);
      reach += fmt::format("{}{} {:.1f}/{:.1f}", reach.empty() ? "" : ", ", names[k],
                           100.0 * static_cast<double>(r.gt_reached) / g,
                           100.0 * static_cast<double>(r.gt_right_kept) / g);
    }
    if (r.points == 0) continue;
    rows += fmt::format("{}{} {:.0f}/{:.2f}/{:.0f}/{:.0f}", rows.empty() ? "" : ", ", names[k],
                        100.0 * static_cast<double>(r.points) / static_cast<double>(std::max<int64_t>(it->second.occupied().points, 1)),
                        r.true_score_sum / static_cast<double>(r.points),
                        100.0 * static_cast<double>(r.argmax_right) / static_cast<double>(r.points),
                        100.0 * static_cast<double>(r.kept_right) / static_cast<double>(r.points));
  }
  spdlog::info("eval: 0s points on occupied voxels per GT class, share % / true-class score / right arg-max % / right "
               "and kept %: {}", rows);
  spdlog::info("eval: 0s GT voxels per class holding a point % / a kept point of the class %: {}", reach);
}

}  // namespace

std::string eval_metric_unit(const std::string& key) {
  auto starts = [&](const char* p) { return key.rfind(p, 0) == 0; };
  auto ends = [&](const std::string& s) {
    return key.size() >= s.size() && key.compare(key.size() - s.size(), s.size(), s) == 0;
  };
  if (starts("plan/l2_")) return "m";
  if (starts("diagnostics/decoder/") && ends("/z_mean")) return "m";
  if (starts("occupied_voxels/")) return "voxels per sample";
  if (key == "diagnostics/point_class/classes_present") return "count";
  if (key == "diagnostics/blank_cameras/score_change") return "probability";
  if (const std::string u = score_diagnostics_unit(key); !u.empty()) return u;
  return "percent";  // mIoU, IoU, baselines, collision rates, the diagnostics' shares
}

double eval_metric_in_report_units(const std::string& key, double value) {
  return eval_metric_unit(key) == "percent" ? 100 * value : value;
}

void check_model_eval_config(const Config& cfg) {
  if (cfg.eval.mask != VisibilityMask::kNone)
    SW_THROW(ConfigError, "config key 'eval.mask': '", choice_name(cfg.eval.mask), "' is not applied by model evaluation, which "
             "scores without a visibility mask (the paper's protocol); for masked scores save the predictions "
             "(eval --save-predictions) and run eval-occ --mask ", choice_name(cfg.eval.mask));
}

namespace {

constexpr double kAboveGround = 0.2;  // m: above the layer z in [-0.2, 0.2] that holds a ground plane at z = 0

/// "/z07": the suffix of a height layer's occupied_voxels key
std::string layer_suffix(int64_t z) { return fmt::format("/z{:02d}", z); }
/// "diagnostics/decoder/init" for P_0 (stage 0), ".../layer<l>" for decoder layer l (stage l + 1)
std::string decoder_stage_key(size_t stage) {
  return "diagnostics/decoder/" + (stage == 0 ? std::string("init") : "layer" + std::to_string(stage - 1));
}

/// One evaluation of a model on a split: the set-up, the per-sample accumulation, the scores, the report files
/// and the log lines, as parts of evaluate_model().
class EvalRun {
 public:
  EvalRun(SparseWorld& model, const Config& cfg, const EvalRunOptions& opts);
  void add_sample(int64_t i);
  EvalSummary summary() const;
  void add_planning(EvalSummary& sum);
  void write_reports(EvalSummary& sum) const;
  void log_summary(const EvalSummary& sum) const;
  int64_t size() const { return n_; }
  void finish_predictions() const;

 private:
  void add_point_classes(const torch::Tensor& logits, const torch::Tensor& points, const torch::Tensor& occ0);
  void add_decoder_heights(const SparseWorldOutput& out);
  void blank_camera_check(const SparseWorldInputs& in, const torch::Tensor& cur_logits, const torch::Tensor& pred0);
  void save_grids(const std::map<int64_t, torch::Tensor>& pred, const std::string& token) const;
  void add_point_class_scalars(EvalSummary& sum) const;

  SparseWorld& model_;
  const Config& cfg_;
  const EvalRunOptions& opts_;
  std::string split_;
  torch::Device device_;
  std::shared_ptr<const NuScenesTables> tables_;
  std::unique_ptr<OccDataset> dataset_;
  int64_t n_ = 0;
  int64_t F_ = 0;
  torch::Tensor stamps_, current_rows_;
  VoxelizeOptions vox_;
  ForecastOccEvaluator ev_, copy_baseline_;
  std::map<int64_t, ScoreDiagnostics> score_diag_;  // per horizon (eval/score_diagnostics.h)
  // per horizon, (Z,) occupied voxels per height layer summed over samples (their sum: a diagnostic, "predicts nothing")
  std::map<int64_t, torch::Tensor> pred_layers_, gt_layers_;
  struct StageHeights {
    double z_sum = 0;
    int64_t above = 0, points = 0;
  };
  std::vector<StageHeights> stage_heights_;  // the current queries' points: P_0, then every decoder layer
  std::map<std::string, torch::Tensor> plan_preds_;  // current LiDAR frame (planning metrics)
  std::map<std::string, torch::Tensor> plan_ego_;    // current ego frame (trajectories.json, for visualize)
  std::optional<PlanEvalReport> plan_;
  double image_score_change_ = 0, image_voxel_change_ = 0;  // the blank-camera diagnostic of the first sample
  // Threshold-free semantics of the current frame: every predicted point's arg-max class against the label of its
  // nearest GT point (the loss's target), per target class, summed over samples.
  std::vector<int64_t> point_targets_, point_hits_;
};

EvalRun::EvalRun(SparseWorld& model, const Config& cfg, const EvalRunOptions& opts)
    : model_(model),
      cfg_(cfg),
      opts_(opts),
      split_(opts.split.empty() ? cfg.data.val_split : opts.split),
      device_(model->parameters().front().device()),
      vox_(VoxelizeOptions::from_config(cfg.model.pc_range, cfg.model.voxel_size, cfg.eval)),
      ev_(cfg.eval.horizons),
      copy_baseline_(cfg.eval.horizons),
      point_targets_(occ::kNumLabels - 1, 0),
      point_hits_(occ::kNumLabels - 1, 0) {
  tables_ = load_tables(cfg.data);  // parsed JSON index, cached next to the tables (data.cache_index)
  TemporalOptions temporal;
  temporal.num_frames = static_cast<int>(cfg.model.num_frames);
  temporal.num_future = static_cast<int>(cfg.model.num_future_frames());
  dataset_ = std::make_unique<OccDataset>(tables_, cfg.data, temporal, split_, /*train=*/false);
  SW_CHECK(dataset_->size() > 0, "evaluation split '", split_, "' has no samples");
  n_ = opts.max_samples > 0 ? std::min<int64_t>(opts.max_samples, dataset_->size()) : dataset_->size();
  F_ = cfg.model.num_future_frames();
  for (auto h : cfg.eval.horizons)
    SW_CHECK(h <= F_, "eval.horizons has offset ", h, " but the model forecasts only ", F_, " frames");
  // stamps at test time: recomputed from the checkpoint's TASS matrix (docs/model.md §7.3)
  TemporalScheduler sched(cfg.train.scheduling, cfg.model.stamp_capacities());
  sched.counts().copy_(model->num_stamps_all.to(torch::kCPU));
  stamps_ = stamps_tensor(sched.assign(), device_);
  current_rows_ = torch::nonzero(stamps_ == 0).reshape({-1});
  for (auto h : cfg.eval.horizons) score_diag_.emplace(h, ScoreDiagnostics(vox_));
}

void EvalRun::add_sample(int64_t i) {
  const int64_t size = static_cast<int64_t>(dataset_->size());
  const int64_t idx = n_ == size ? i : i * size / n_;
  LoadedSample s = dataset_->get(static_cast<size_t>(idx), 0);
  SW_CHECK(s.occ.defined(), "sample ", s.token, " has no Occ3D GT (data.occ_root)");
  SparseWorldInputs in;
  in.images = s.images.unsqueeze(0).to(device_);
  in.ego2img = s.ego2img.unsqueeze(0).to(device_);
  in.ego_state = s.ego_state.unsqueeze(0).to(device_);
  in.stamps = stamps_;
  in.temporal_mask = true;
  in.forecast_steps = F_;
  auto out = model_->forward(in);
  std::map<int64_t, torch::Tensor> pred;
  const auto cur_logits = out.layer_logits.back()[0].index_select(0, current_rows_);
  const auto cur_points = out.layer_points.back()[0].index_select(0, current_rows_);
  pred[0] = voxelize_occupancy(cur_logits, cur_points, vox_).cpu();
  if (score_diag_.count(0)) score_diag_.at(0).add(cur_logits, cur_points, s.occ[0]);
  add_point_classes(cur_logits, cur_points, s.occ[0]);
  add_decoder_heights(out);
  if (i == 0) blank_camera_check(in, cur_logits, pred[0]);
  const auto& horizons = cfg_.eval.horizons;
  for (int64_t k = 1; k <= F_; ++k) {
    if (std::find(horizons.begin(), horizons.end(), k) == horizons.end() && !opts_.save_predictions) continue;
    const auto& f = out.forecasts[k - 1];
    pred[k] = voxelize_occupancy(f.logits[0], f.points[0], vox_).cpu();
    if (score_diag_.count(k)) score_diag_.at(k).add(f.logits[0], f.points[0], s.occ[k]);
  }
  for (auto h : horizons) {
    auto gt = s.occ[h];
    ev_.add(h, gt, pred[h], {}, s.token);
    copy_baseline_.add(h, gt, pred[0], {}, s.token);
    const auto p_layers = (pred[h] != occ::kNumLabels - 1).sum(std::vector<int64_t>{0, 1}).to(torch::kLong);
    const auto g_layers = (gt.cpu() != occ::kNumLabels - 1).sum(std::vector<int64_t>{0, 1}).to(torch::kLong);
    pred_layers_[h] = pred_layers_.count(h) ? pred_layers_[h] + p_layers : p_layers;
    gt_layers_[h] = gt_layers_.count(h) ? gt_layers_[h] + g_layers : g_layers;
  }
  if (opts_.save_predictions && !opts_.out_dir.empty()) save_grids(pred, s.token);
  plan_preds_[s.token] = torch::cumsum(out.traj[0].cpu(), 0);
  if (opts_.save_predictions) plan_ego_[s.token] = plan_lidar_to_ego(plan_preds_[s.token], lidar2ego_of(s.ego2lidar));
}

void EvalRun::add_point_classes(const torch::Tensor& logits, const torch::Tensor& points, const torch::Tensor& occ0) {
  const OccPoints gt0 = occ_points(occ0);
  if (gt0.points.size(0) == 0) return;
  // on the model's device (the CUDA grid search there), two 17-bin histograms come back
  const auto pm = denormalise_points(points.reshape({-1, 3}).to(torch::kFloat), cfg_.model.pc_range);
  const auto nn = nearest_neighbor(pm.contiguous(), gt0.points.to(pm.device()).contiguous());
  const auto target = gt0.labels.to(pm.device()).index_select(0, nn.index);
  const auto hit = logits.reshape({-1, logits.size(-1)}).argmax(1).eq(target);
  const auto t = torch::bincount(target, {}, occ::kNumLabels - 1).cpu();
  const auto h = torch::bincount(target.masked_select(hit), {}, occ::kNumLabels - 1).cpu();
  for (int64_t c = 0; c < occ::kNumLabels - 1; ++c) {
    point_targets_[c] += t[c].item<int64_t>();
    point_hits_[c] += h[c].item<int64_t>();
  }
}

void EvalRun::add_decoder_heights(const SparseWorldOutput& out) {
  // how high the current queries' points are at each stage of the decoder: where a model that fills only the
  // ground brings its points down (docs/evaluation.md, "Baselines and diagnostics")
  std::vector<torch::Tensor> stages = {out.init_points[0]};
  for (const auto& p : out.layer_points) stages.push_back(p[0]);
  if (stage_heights_.empty()) stage_heights_.resize(stages.size());
  for (size_t k = 0; k < stages.size(); ++k) {
    const auto pts = stages[k].index_select(0, current_rows_).reshape({-1, 3}).to(torch::kDouble);
    const auto z = denormalise_points(pts, cfg_.model.pc_range).select(1, 2);
    stage_heights_[k].z_sum += z.sum().item<double>();
    stage_heights_[k].above += (z > kAboveGround).sum().item<int64_t>();
    stage_heights_[k].points += z.numel();
  }
}

void EvalRun::blank_camera_check(const SparseWorldInputs& in, const torch::Tensor& cur_logits,
                                 const torch::Tensor& pred0) {
  // Does the model look at its cameras? The same sample with blank cameras (every normalised pixel 0, i.e. the
  // mean colour): how much the current frame's class scores move, and which share of the occupied voxels
  // changes label. Near 0 means the model predicts a prior that ignores the images.
  SparseWorldInputs blank = in;
  blank.images = torch::zeros_like(in.images);
  blank.forecast_steps = 0;
  auto ob = model_->forward(blank);
  const auto blank_logits = ob.layer_logits.back()[0].index_select(0, current_rows_);
  image_score_change_ = (blank_logits.sigmoid() - cur_logits.sigmoid()).abs().mean().item<double>();
  const auto vb = voxelize_occupancy(blank_logits, ob.layer_points.back()[0].index_select(0, current_rows_), vox_).cpu();
  const auto occupied = (pred0 != occ::kNumLabels - 1) | (vb != occ::kNumLabels - 1);
  const int64_t n_occ = occupied.sum().item<int64_t>();
  image_voxel_change_ =
      n_occ > 0 ? static_cast<double>(((vb != pred0) & occupied).sum().item<int64_t>()) / static_cast<double>(n_occ) : 0.0;
}

void EvalRun::save_grids(const std::map<int64_t, torch::Tensor>& pred, const std::string& token) const {
  for (auto& [k, grid] : pred) {
    const std::string dir = (fs::path(opts_.out_dir) / "predictions" / std::to_string(k)).string();
    fs::create_directories(dir);
    auto g = grid.to(torch::kUInt8).contiguous();
    NpyArray a;
    a.descr = "|u1";
    a.shape = {g.size(0), g.size(1), g.size(2)};
    a.data.assign(g.data_ptr<uint8_t>(), g.data_ptr<uint8_t>() + g.numel());
    write_npz(dir + "/" + token + ".npz", {{"semantics", a}});
  }
}

void EvalRun::finish_predictions() const {
  if (!opts_.save_predictions || opts_.out_dir.empty()) return;
  fs::create_directories(opts_.out_dir);
  write_plan_file((fs::path(opts_.out_dir) / "trajectories.json").string(), plan_ego_, PlanFrame::kEgo);
}

EvalSummary EvalRun::summary() const {
  EvalSummary sum;
  sum.num_samples = n_;
  const double n = static_cast<double>(n_);
  for (auto h : cfg_.eval.horizons) {
    const std::string key = horizon_key(h);
    sum.scalars["miou/" + key] = ev_.at(h).miou();
    sum.scalars["iou/" + key] = ev_.at(h).geometric_iou();
    sum.scalars["baseline_copy/miou/" + key] = copy_baseline_.at(h).miou();
    sum.scalars["baseline_copy/iou/" + key] = copy_baseline_.at(h).geometric_iou();
    const OccConfusion all_free = ev_.at(h).constant_prediction(occ::kFree);
    const OccConfusion most_frequent = ev_.at(h).constant_prediction(ev_.at(h).most_frequent_gt_class());
    sum.scalars["baseline_all_free/miou/" + key] = all_free.miou();
    sum.scalars["baseline_all_free/iou/" + key] = all_free.geometric_iou();
    sum.scalars["baseline_most_frequent/miou/" + key] = most_frequent.miou();
    sum.scalars["baseline_most_frequent/iou/" + key] = most_frequent.geometric_iou();
    // mean occupied voxels per sample, predicted and GT
    sum.scalars["occupied_voxels/pred/" + key] = static_cast<double>(pred_layers_.at(h).sum().item<int64_t>()) / n;
    const auto gt_counts = ev_.at(h).gt_counts();
    sum.scalars["occupied_voxels/gt/" + key] =
        static_cast<double>(std::accumulate(gt_counts.begin(), gt_counts.end() - 1, int64_t(0))) / n;
    // the same per height layer of the grid (z index, bottom first): where the occupancy is, not only how much
    for (int64_t z = 0; z < pred_layers_.at(h).size(0); ++z) {
      sum.scalars["occupied_voxels/pred/" + key + layer_suffix(z)] =
          static_cast<double>(pred_layers_.at(h)[z].item<int64_t>()) / n;
      sum.scalars["occupied_voxels/gt/" + key + layer_suffix(z)] =
          static_cast<double>(gt_layers_.at(h)[z].item<int64_t>()) / n;
    }
  }
  add_point_class_scalars(sum);
  for (size_t k = 0; k < stage_heights_.size(); ++k) {
    const StageHeights& st = stage_heights_[k];
    const std::string p = decoder_stage_key(k);
    const double n_pts = static_cast<double>(std::max<int64_t>(st.points, 1));
    sum.scalars[p + "/z_mean"] = st.z_sum / n_pts;
    sum.scalars[p + "/above_ground"] = static_cast<double>(st.above) / n_pts;
  }
  for (const auto& [h, d] : score_diag_)
    for (const auto& [k, v] : d.scalars("diagnostics/scores/" + horizon_key(h) + "/")) sum.scalars[k] = v;
  sum.scalars["diagnostics/blank_cameras/score_change"] = image_score_change_;
  sum.scalars["diagnostics/blank_cameras/voxel_change"] = image_voxel_change_;
  sum.scalars["miou/avg"] = ev_.average_miou();
  sum.scalars["iou/avg"] = ev_.average_iou();
  return sum;
}

void EvalRun::add_point_class_scalars(EvalSummary& sum) const {
  const int64_t total = std::accumulate(point_targets_.begin(), point_targets_.end(), int64_t(0));
  const int64_t hits = std::accumulate(point_hits_.begin(), point_hits_.end(), int64_t(0));
  double recall_sum = 0;
  int64_t present = 0;
  for (size_t c = 0; c < point_targets_.size(); ++c)
    if (point_targets_[c] > 0) {
      recall_sum += static_cast<double>(point_hits_[c]) / static_cast<double>(point_targets_[c]);
      ++present;
    }
  const double t = static_cast<double>(std::max<int64_t>(total, 1));
  sum.scalars["diagnostics/point_class/accuracy"] = static_cast<double>(hits) / t;
  sum.scalars["diagnostics/point_class/majority_share"] =
      static_cast<double>(*std::max_element(point_targets_.begin(), point_targets_.end())) / t;
  sum.scalars["diagnostics/point_class/balanced_accuracy"] = present > 0 ? recall_sum / static_cast<double>(present) : 0.0;
  sum.scalars["diagnostics/point_class/classes_present"] = static_cast<double>(present);
}

void EvalRun::add_planning(EvalSummary& sum) {
  PlanningOptions popt;
  std::vector<std::string> filter;
  if (!cfg_.eval.plan_filter_tokens.empty()) filter = read_token_list(cfg_.eval.plan_filter_tokens);
  plan_ = evaluate_planning(*tables_, plan_preds_, filter, popt);
  for (const auto& h : plan_->result.horizons) {
    const std::string t = std::to_string(h.seconds) + "s";
    sum.scalars["plan/l2_stp3/" + t] = h.l2_stp3;
    sum.scalars["plan/l2_uniad/" + t] = h.l2_uniad;
    sum.scalars["plan/col_stp3/" + t] = h.col_stp3;
    sum.scalars["plan/col_uniad/" + t] = h.col_uniad;
  }
}

void EvalRun::write_reports(EvalSummary& sum) const {
  if (opts_.out_dir.empty()) return;
  const fs::path out(opts_.out_dir);
  fs::create_directories(out);
  ReportInfo info{occ_protocol(VisibilityMask::kNone), split_ + " (" + std::to_string(n_) + " samples)", config_hash(cfg_),
                  opts_.checkpoint_name};
  const auto baselines = occ_standard_baselines(ev_, copy_baseline_);
  std::ofstream(out / "forecast_table.md") << occ_table_markdown(ev_, info, baselines);
  std::ofstream(out / "forecast_table.csv") << occ_table_csv(ev_, info, baselines);
  ReportInfo pinfo = info;
  pinfo.protocol = "planning: ST-P3 (average up to T) and UniAD (value at T); obstacles from nuScenes boxes";
  std::ofstream(out / "planning_table.md") << plan_table_markdown(plan_->result, pinfo);
  std::ofstream(out / "planning_table.csv") << plan_table_csv(plan_->result, pinfo);
  sum.metrics_json_path = (out / "metrics.json").string();
  json::Writer w;
  w.begin_object().member("protocol", info.protocol).member("split", split_).member("num_samples", n_);
  w.member("config_hash", info.config_hash).member("checkpoint", opts_.checkpoint_name);
  // every value in the unit named for its key (scores and shares in percent, as the tables print them)
  w.key("units").begin_object();
  for (const auto& [k, v] : sum.scalars) w.member(k, eval_metric_unit(k));
  w.end_object().key("metrics").begin_object();
  for (const auto& [k, v] : sum.scalars) w.key(k).number(eval_metric_in_report_units(k, v), 10);
  w.end_object().key("planning").raw(plan_result_json(*plan_)).end_object();
  std::ofstream(sum.metrics_json_path) << w.str();
}

void EvalRun::log_summary(const EvalSummary& summary) const {
  // a score the horizons do not have reads 0
  auto sc = [&](const std::string& k) {
    const auto it = summary.scalars.find(k);
    return it == summary.scalars.end() ? 0.0 : it->second;
  };
  spdlog::info("eval: {} samples of '{}': mIoU 0s {:.2f}, IoU 0s {:.2f}, mIoU avg {:.2f}", n_, split_, 100 * sc("miou/0s"),
               100 * sc("iou/0s"), 100 * sc("miou/avg"));
  std::string occ_line, vs_line;
  for (auto h : cfg_.eval.horizons) {
    const std::string key = horizon_key(h);
    occ_line += fmt::format("{}{} {:.0f}/{:.0f}", occ_line.empty() ? "" : ", ", key, sc("occupied_voxels/pred/" + key),
                            sc("occupied_voxels/gt/" + key));
    if (h == 0) continue;
    vs_line += fmt::format("{}{} {:.2f} / {:.2f} / {:.2f}", vs_line.empty() ? "" : ", ", key, 100 * sc("miou/" + key),
                           100 * sc("baseline_copy/miou/" + key), 100 * sc("baseline_most_frequent/miou/" + key));
  }
  spdlog::info("eval: occupied voxels per sample, predicted/GT: {}", occ_line);
  std::string layer_line;
  for (int64_t z = 0; summary.scalars.count("occupied_voxels/gt/0s" + layer_suffix(z)); ++z)
    layer_line += fmt::format("{}{:.0f}/{:.0f}", z ? ", " : "", sc("occupied_voxels/pred/0s" + layer_suffix(z)),
                              sc("occupied_voxels/gt/0s" + layer_suffix(z)));
  if (!layer_line.empty())
    spdlog::info("eval: occupied voxels per sample by height layer (bottom first), 0 s predicted/GT: {}", layer_line);
  std::string stage_line;
  for (size_t k = 0; k < stage_heights_.size(); ++k) {
    const std::string p = decoder_stage_key(k);
    stage_line += fmt::format("{}{} {:.2f} m / {:.0f} %", k ? ", " : "", p.substr(p.rfind('/') + 1), sc(p + "/z_mean"),
                              100 * sc(p + "/above_ground"));
  }
  if (!stage_line.empty())
    spdlog::info("eval: current-frame points by decoder stage, mean height / share above {} m: {}", kAboveGround,
                 stage_line);
  if (!vs_line.empty())
    spdlog::info("eval: forecast mIoU (%), model / copy current frame / most frequent class: {}", vs_line);
  const auto blank_msg = fmt::format(
      "eval: blank cameras (first sample) change the current-frame class scores by {:.2g} on average and the labels of "
      "{:.2f} % of its occupied voxels", image_score_change_, 100 * image_voxel_change_);
  if (image_voxel_change_ < 0.01)
    spdlog::warn("{}: the predictions barely depend on the images (a prior; docs/training.md, \"The backbone from scratch\")",
                 blank_msg);
  else
    spdlog::info("{}", blank_msg);
  const double present = sc("diagnostics/point_class/classes_present");
  spdlog::info("eval: current-frame points whose arg-max class is their nearest GT voxel's label: {:.1f} % (the majority "
               "label alone: {:.1f} %), mean recall over the {:.0f} target classes {:.1f} % (a constant classifier: {:.1f} %)",
               100 * sc("diagnostics/point_class/accuracy"), 100 * sc("diagnostics/point_class/majority_share"), present,
               100 * sc("diagnostics/point_class/balanced_accuracy"), present > 0 ? 100.0 / present : 0.0);
  log_score_diagnostics(score_diag_);
}

}  // namespace

EvalSummary evaluate_model(SparseWorld& model, const Config& cfg, const EvalRunOptions& opts) {
  check_model_eval_config(cfg);
  EvalRun run(model, cfg, opts);
  model->eval();
  torch::NoGradGuard ng;
  Progress progress("eval " + (opts.split.empty() ? cfg.data.val_split : opts.split), run.size(), 10, opts.progress);
  for (int64_t i = 0; i < run.size(); ++i) {
    run.add_sample(i);
    progress.update(i + 1, {});
  }
  progress.finish();
  run.finish_predictions();
  EvalSummary sum = run.summary();
  run.add_planning(sum);
  run.write_reports(sum);
  run.log_summary(sum);
  return sum;
}

}  // namespace sw
