#include "train/evaluator.h"

#include <spdlog/spdlog.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <numeric>
#include <sstream>

#include "core/error.h"
#include "data/dataset.h"
#include "data/npz.h"
#include "data/occ_gt.h"
#include "data/nuscenes_tables.h"
#include "eval/metric_tables.h"
#include "eval/occ_metrics.h"
#include "eval/plan_eval.h"
#include "eval/score_diagnostics.h"
#include "eval/voxelize.h"
#include "losses/nearest_neighbor.h"
#include "models/point_coder.h"
#include "train/progress.h"
#include "models/tass.h"

namespace sw {
namespace fs = std::filesystem;

namespace {

std::string json_number(double v) {
  if (!std::isfinite(v)) return "null";
  std::ostringstream os;
  os.precision(10);
  os << v;
  return os.str();
}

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
  std::string rows;
  const auto& names = occ::kLabelNames;
  for (size_t k = 0; k < it->second.classes().size(); ++k) {
    const auto& r = it->second.classes()[k];
    if (r.points == 0) continue;
    rows += fmt::format("{}{} {:.0f}/{:.2f}/{:.0f}/{:.0f}", rows.empty() ? "" : ", ", names[k],
                        100.0 * static_cast<double>(r.points) / static_cast<double>(std::max<int64_t>(it->second.occupied().points, 1)),
                        r.true_score_sum / static_cast<double>(r.points),
                        100.0 * static_cast<double>(r.argmax_right) / static_cast<double>(r.points),
                        100.0 * static_cast<double>(r.kept_right) / static_cast<double>(r.points));
  }
  spdlog::info("eval: 0s points on occupied voxels per GT class, share % / true-class score / right arg-max % / right "
               "and kept %: {}", rows);
}

}  // namespace

std::string eval_metric_unit(const std::string& key) {
  auto starts = [&](const char* p) { return key.rfind(p, 0) == 0; };
  if (starts("plan/l2_")) return "m";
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
  if (cfg.eval.mask != "none")
    SW_THROW(ConfigError, "config key 'eval.mask': '", cfg.eval.mask, "' is not applied by model evaluation, which "
             "scores without a visibility mask (the paper's protocol); for masked scores save the predictions "
             "(eval --save-predictions) and run eval-occ --mask ", cfg.eval.mask);
}

EvalSummary evaluate_model(SparseWorld& model, const Config& cfg, const EvalRunOptions& opts) {
  check_model_eval_config(cfg);
  const std::string split = opts.split.empty() ? cfg.data.val_split : opts.split;
  const torch::Device device = model->parameters().front().device();
  auto tables = load_tables(cfg.data);  // parsed JSON index, cached next to the tables (data.cache_index)
  TemporalOptions temporal;
  temporal.num_frames = static_cast<int>(cfg.model.num_frames);
  temporal.num_future = static_cast<int>(cfg.model.num_future_frames());
  OccDataset dataset(tables, cfg.data, temporal, split, /*train=*/false);
  SW_CHECK(dataset.size() > 0, "evaluation split '", split, "' has no samples");
  const int64_t n = opts.max_samples > 0 ? std::min<int64_t>(opts.max_samples, dataset.size()) : dataset.size();
  const int64_t F = cfg.model.num_future_frames();
  for (auto h : cfg.eval.horizons)
    SW_CHECK(h <= F, "eval.horizons has offset ", h, " but the model forecasts only ", F, " frames");

  // stamps at test time: recomputed from the checkpoint's TASS matrix (docs/model.md §7.3)
  const std::vector<int64_t> caps = cfg.model.stamp_capacities();
  TemporalScheduler sched(cfg.train.scheduling, caps);
  sched.counts().copy_(model->num_stamps_all.to(torch::kCPU));
  const auto stamps_vec = sched.assign();
  const torch::Tensor stamps = stamps_tensor(stamps_vec, device);
  const torch::Tensor current_rows = torch::nonzero(stamps == 0).reshape({-1});
  const VoxelizeOptions vox = VoxelizeOptions::from_config(cfg.model, cfg.eval);

  ForecastOccEvaluator ev(cfg.eval.horizons), copy_baseline(cfg.eval.horizons);
  std::map<int64_t, ScoreDiagnostics> score_diag;  // per horizon (eval/score_diagnostics.h)
  for (auto h : cfg.eval.horizons) score_diag.emplace(h, ScoreDiagnostics(vox));
  std::map<int64_t, int64_t> pred_occupied;  // per horizon, summed over samples (a diagnostic: "predicts nothing")
  std::map<std::string, torch::Tensor> plan_preds;  // current LiDAR frame (planning metrics)
  std::map<std::string, torch::Tensor> plan_ego;    // current ego frame (trajectories.json, for visualize)
  double image_score_change = 0, image_voxel_change = 0;  // the blank-camera diagnostic of the first sample
  // Threshold-free semantics of the current frame: every predicted point's arg-max class against the label of its
  // nearest GT point (the loss's target), per target class, summed over samples.
  std::vector<int64_t> point_targets(occ::kNumLabels - 1, 0), point_hits(occ::kNumLabels - 1, 0);
  model->eval();
  torch::NoGradGuard ng;
  Progress progress("eval " + split, n, 10, opts.progress);
  for (int64_t i = 0; i < n; ++i) {
    const int64_t idx = n == static_cast<int64_t>(dataset.size()) ? i : i * static_cast<int64_t>(dataset.size()) / n;
    LoadedSample s = dataset.get(static_cast<size_t>(idx), 0);
    SW_CHECK(s.occ.defined(), "sample ", s.token, " has no Occ3D GT (data.occ_root)");
    SparseWorldInputs in;
    in.images = s.images.unsqueeze(0).to(device);
    in.ego2img = s.ego2img.unsqueeze(0).to(device);
    in.ego_state = s.ego_state.unsqueeze(0).to(device);
    in.stamps = stamps;
    in.temporal_mask = true;
    in.forecast_steps = F;
    auto out = model->forward(in);
    std::map<int64_t, torch::Tensor> pred;
    const auto cur_logits = out.layer_logits.back()[0].index_select(0, current_rows);
    const auto cur_points = out.layer_points.back()[0].index_select(0, current_rows);
    pred[0] = voxelize_occupancy(cur_logits, cur_points, vox).cpu();
    if (score_diag.count(0)) score_diag.at(0).add(cur_logits, cur_points, s.occ[0]);
    {
      const OccPoints gt0 = occ_points(s.occ[0]);
      if (gt0.points.size(0) > 0) {
        // on the model's device (the CUDA grid search there), two 17-bin histograms come back
        const auto pm = denormalise_points(cur_points.reshape({-1, 3}).to(torch::kFloat), cfg.model.pc_range);
        const auto nn = nearest_neighbor(pm.contiguous(), gt0.points.to(pm.device()).contiguous());
        const auto target = gt0.labels.to(pm.device()).index_select(0, nn.index);
        const auto hit = cur_logits.reshape({-1, cur_logits.size(-1)}).argmax(1).eq(target);
        const auto t = torch::bincount(target, {}, occ::kNumLabels - 1).cpu();
        const auto h = torch::bincount(target.masked_select(hit), {}, occ::kNumLabels - 1).cpu();
        for (int64_t c = 0; c < occ::kNumLabels - 1; ++c) {
          point_targets[c] += t[c].item<int64_t>();
          point_hits[c] += h[c].item<int64_t>();
        }
      }
    }
    if (i == 0) {
      // Does the model look at its cameras? The same sample with blank cameras (every normalised pixel 0, i.e. the
      // mean colour): how much the current frame's class scores move, and which share of the occupied voxels
      // changes label. Near 0 means the model predicts a prior that ignores the images.
      SparseWorldInputs blank = in;
      blank.images = torch::zeros_like(in.images);
      blank.forecast_steps = 0;
      auto ob = model->forward(blank);
      const auto blank_logits = ob.layer_logits.back()[0].index_select(0, current_rows);
      image_score_change = (blank_logits.sigmoid() - cur_logits.sigmoid()).abs().mean().item<double>();
      const auto vb = voxelize_occupancy(blank_logits, ob.layer_points.back()[0].index_select(0, current_rows), vox).cpu();
      const auto occupied = (pred[0] != occ::kNumLabels - 1) | (vb != occ::kNumLabels - 1);
      const int64_t n_occ = occupied.sum().item<int64_t>();
      image_voxel_change =
          n_occ > 0 ? static_cast<double>(((vb != pred[0]) & occupied).sum().item<int64_t>()) / static_cast<double>(n_occ) : 0.0;
    }
    for (int64_t k = 1; k <= F; ++k) {
      if (std::find(cfg.eval.horizons.begin(), cfg.eval.horizons.end(), k) == cfg.eval.horizons.end() && !opts.save_predictions)
        continue;
      const auto& f = out.forecasts[k - 1];
      pred[k] = voxelize_occupancy(f.logits[0], f.points[0], vox).cpu();
      if (score_diag.count(k)) score_diag.at(k).add(f.logits[0], f.points[0], s.occ[k]);
    }
    for (auto h : cfg.eval.horizons) {
      auto gt = s.occ[h];
      ev.add(h, gt, pred[h], {}, s.token);
      copy_baseline.add(h, gt, pred[0], {}, s.token);
      pred_occupied[h] += (pred[h] != occ::kNumLabels - 1).sum().item<int64_t>();
    }
    if (opts.save_predictions && !opts.out_dir.empty()) {
      for (auto& [k, grid] : pred) {
        const std::string dir = (fs::path(opts.out_dir) / "predictions" / std::to_string(k)).string();
        fs::create_directories(dir);
        auto g = grid.to(torch::kUInt8).contiguous();
        NpyArray a;
        a.descr = "|u1";
        a.shape = {g.size(0), g.size(1), g.size(2)};
        a.data.assign(g.data_ptr<uint8_t>(), g.data_ptr<uint8_t>() + g.numel());
        write_npz(dir + "/" + s.token + ".npz", {{"semantics", a}});
      }
    }
    plan_preds[s.token] = torch::cumsum(out.traj[0].cpu(), 0);
    if (opts.save_predictions) plan_ego[s.token] = plan_lidar_to_ego(plan_preds[s.token], lidar2ego_of(s.ego2lidar));
    progress.update(i + 1, {});
  }
  progress.finish();
  if (opts.save_predictions && !opts.out_dir.empty()) {
    fs::create_directories(opts.out_dir);
    write_plan_file((fs::path(opts.out_dir) / "trajectories.json").string(), plan_ego, PlanFrame::kEgo);
  }

  EvalSummary sum;
  sum.num_samples = n;
  for (auto h : cfg.eval.horizons) {
    const std::string key = horizon_key(h);
    sum.scalars["miou/" + key] = ev.at(h).miou();
    sum.scalars["iou/" + key] = ev.at(h).geometric_iou();
    sum.scalars["baseline_copy/miou/" + key] = copy_baseline.at(h).miou();
    sum.scalars["baseline_copy/iou/" + key] = copy_baseline.at(h).geometric_iou();
    const OccConfusion all_free = ev.at(h).constant_prediction(occ::kFree);
    const OccConfusion most_frequent = ev.at(h).constant_prediction(ev.at(h).most_frequent_gt_class());
    sum.scalars["baseline_all_free/miou/" + key] = all_free.miou();
    sum.scalars["baseline_all_free/iou/" + key] = all_free.geometric_iou();
    sum.scalars["baseline_most_frequent/miou/" + key] = most_frequent.miou();
    sum.scalars["baseline_most_frequent/iou/" + key] = most_frequent.geometric_iou();
    // mean occupied voxels per sample, predicted and GT
    sum.scalars["occupied_voxels/pred/" + key] = static_cast<double>(pred_occupied[h]) / static_cast<double>(n);
    const auto gt_counts = ev.at(h).gt_counts();
    sum.scalars["occupied_voxels/gt/" + key] =
        static_cast<double>(std::accumulate(gt_counts.begin(), gt_counts.end() - 1, int64_t(0))) / static_cast<double>(n);
  }
  {
    const int64_t total = std::accumulate(point_targets.begin(), point_targets.end(), int64_t(0));
    const int64_t hits = std::accumulate(point_hits.begin(), point_hits.end(), int64_t(0));
    double recall_sum = 0;
    int64_t present = 0;
    for (size_t c = 0; c < point_targets.size(); ++c)
      if (point_targets[c] > 0) {
        recall_sum += static_cast<double>(point_hits[c]) / static_cast<double>(point_targets[c]);
        ++present;
      }
    const double t = static_cast<double>(std::max<int64_t>(total, 1));
    sum.scalars["diagnostics/point_class/accuracy"] = static_cast<double>(hits) / t;
    sum.scalars["diagnostics/point_class/majority_share"] =
        static_cast<double>(*std::max_element(point_targets.begin(), point_targets.end())) / t;
    sum.scalars["diagnostics/point_class/balanced_accuracy"] = present > 0 ? recall_sum / static_cast<double>(present) : 0.0;
    sum.scalars["diagnostics/point_class/classes_present"] = static_cast<double>(present);
  }
  for (const auto& [h, d] : score_diag)
    for (const auto& [k, v] : d.scalars("diagnostics/scores/" + horizon_key(h) + "/")) sum.scalars[k] = v;
  sum.scalars["diagnostics/blank_cameras/score_change"] = image_score_change;
  sum.scalars["diagnostics/blank_cameras/voxel_change"] = image_voxel_change;
  sum.scalars["miou/avg"] = ev.average_miou();
  sum.scalars["iou/avg"] = ev.average_iou();

  PlanningOptions popt;
  std::vector<std::string> filter;
  if (!cfg.eval.plan_filter_tokens.empty()) filter = read_token_list(cfg.eval.plan_filter_tokens);
  PlanEvalReport plan = evaluate_planning(*tables, plan_preds, filter, popt);
  for (const auto& h : plan.result.horizons) {
    const std::string t = std::to_string(h.seconds) + "s";
    sum.scalars["plan/l2_stp3/" + t] = h.l2_stp3;
    sum.scalars["plan/l2_uniad/" + t] = h.l2_uniad;
    sum.scalars["plan/col_stp3/" + t] = h.col_stp3;
    sum.scalars["plan/col_uniad/" + t] = h.col_uniad;
  }

  if (!opts.out_dir.empty()) {
    fs::create_directories(opts.out_dir);
    ReportInfo info{occ_protocol("none"), split + " (" + std::to_string(n) + " samples)", config_hash(cfg),
                    opts.checkpoint_name};
    const auto baselines = occ_standard_baselines(ev, copy_baseline);
    std::ofstream(fs::path(opts.out_dir) / "forecast_table.md") << occ_table_markdown(ev, info, baselines);
    std::ofstream(fs::path(opts.out_dir) / "forecast_table.csv") << occ_table_csv(ev, info, baselines);
    ReportInfo pinfo = info;
    pinfo.protocol = "planning: ST-P3 (average up to T) and UniAD (value at T); obstacles from nuScenes boxes";
    std::ofstream(fs::path(opts.out_dir) / "planning_table.md") << plan_table_markdown(plan.result, pinfo);
    std::ofstream(fs::path(opts.out_dir) / "planning_table.csv") << plan_table_csv(plan.result, pinfo);
    sum.metrics_json_path = (fs::path(opts.out_dir) / "metrics.json").string();
    std::ofstream js(sum.metrics_json_path);
    js << "{\n  \"protocol\": \"" << info.protocol << "\",\n  \"split\": \"" << split << "\",\n  \"num_samples\": " << n
       << ",\n  \"config_hash\": \"" << info.config_hash << "\",\n  \"checkpoint\": \"" << opts.checkpoint_name
       << "\",\n  \"units\": {";
    // every value in the unit named for its key (scores and shares in percent, as the tables print them)
    bool first = true;
    for (const auto& [k, v] : sum.scalars) {
      js << (first ? "\n" : ",\n") << "    \"" << k << "\": \"" << eval_metric_unit(k) << "\"";
      first = false;
    }
    js << "\n  },\n  \"metrics\": {";
    first = true;
    for (const auto& [k, v] : sum.scalars) {
      js << (first ? "\n" : ",\n") << "    \"" << k << "\": " << json_number(eval_metric_in_report_units(k, v));
      first = false;
    }
    js << "\n  },\n  \"planning\": " << plan_result_json(plan) << "\n}\n";
  }
  spdlog::info("eval: {} samples of '{}': mIoU 0s {:.2f}, IoU 0s {:.2f}, mIoU avg {:.2f}", n, split,
               100 * sum.scalars["miou/0s"], 100 * sum.scalars["iou/0s"], 100 * sum.scalars["miou/avg"]);
  std::string occ_line;
  for (auto h : cfg.eval.horizons) {
    const std::string key = horizon_key(h);
    occ_line += fmt::format("{}{} {:.0f}/{:.0f}", occ_line.empty() ? "" : ", ", key,
                            sum.scalars["occupied_voxels/pred/" + key], sum.scalars["occupied_voxels/gt/" + key]);
  }
  spdlog::info("eval: occupied voxels per sample, predicted/GT: {}", occ_line);
  std::string vs_line;
  for (auto h : cfg.eval.horizons) {
    if (h == 0) continue;
    const std::string key = horizon_key(h);
    vs_line += fmt::format("{}{} {:.2f} / {:.2f} / {:.2f}", vs_line.empty() ? "" : ", ", key,
                           100 * sum.scalars["miou/" + key], 100 * sum.scalars["baseline_copy/miou/" + key],
                           100 * sum.scalars["baseline_most_frequent/miou/" + key]);
  }
  if (!vs_line.empty())
    spdlog::info("eval: forecast mIoU (%), model / copy current frame / most frequent class: {}", vs_line);
  const auto blank_msg = fmt::format(
      "eval: blank cameras (first sample) change the current-frame class scores by {:.2g} on average and the labels of "
      "{:.2f} % of its occupied voxels", image_score_change, 100 * image_voxel_change);
  if (image_voxel_change < 0.01)
    spdlog::warn("{}: the predictions barely depend on the images (a prior; docs/training.md, \"The backbone from scratch\")",
                 blank_msg);
  else
    spdlog::info("{}", blank_msg);
  spdlog::info("eval: current-frame points whose arg-max class is their nearest GT voxel's label: {:.1f} % (the majority "
               "label alone: {:.1f} %), mean recall over the {:.0f} target classes {:.1f} % (a constant classifier: {:.1f} %)",
               100 * sum.scalars["diagnostics/point_class/accuracy"], 100 * sum.scalars["diagnostics/point_class/majority_share"],
               sum.scalars["diagnostics/point_class/classes_present"],
               100 * sum.scalars["diagnostics/point_class/balanced_accuracy"],
               sum.scalars["diagnostics/point_class/classes_present"] > 0
                   ? 100.0 / sum.scalars["diagnostics/point_class/classes_present"] : 0.0);
  log_score_diagnostics(score_diag);
  return sum;
}

}  // namespace sw
