#include "train/sparse_world_loss.h"

#include <cmath>

#include "core/error.h"
#include "losses/forecast_mask.h"
#include "losses/point_set_loss.h"
#include "losses/trajectory_loss.h"

namespace sw {

SparseWorldInputs train_step_inputs(const SampleBatch& batch, const torch::Tensor& stamps, const TrainPhase& phase) {
  SparseWorldInputs in;
  in.images = batch.images;
  in.ego2img = batch.ego2img;
  in.ego_state = batch.ego_state;
  in.stamps = stamps;
  in.temporal_mask = phase.install_temporal_mask;
  in.forecast_steps = phase.forecast_steps;
  in.extra_plan_step = !phase.pretrain;
  return in;
}

BatchGt build_batch_gt(const SampleBatch& batch, const torch::Device& device) {
  SW_CHECK(batch.occ.defined(), "training needs Occ3D GT: the batch has no occupancy grids (is data.occ_root right?)");
  BatchGt gt;
  const int64_t B = batch.occ.size(0), F1 = batch.occ.size(1);
  auto to = [&](OccPoints p) {  // non-blocking: asynchronous from the loader's page-locked buffers
    p.points = p.points.to(device, /*non_blocking=*/true);
    p.labels = p.labels.to(device, /*non_blocking=*/true);
    if (p.stamps.defined()) p.stamps = p.stamps.to(device, /*non_blocking=*/true);
    return p;
  };
  // the loader's workers normally built them (attach_gt_points); otherwise build them here, the same way
  SampleBatch local;
  const SampleBatch* src = &batch;
  if (static_cast<int64_t>(batch.gt_stacked.size()) != B || static_cast<int64_t>(batch.gt_frames.size()) != B) {
    local.occ = batch.occ;
    local.fut2cur = batch.fut2cur;
    attach_gt_points(local);
    src = &local;
  }
  for (int64_t b = 0; b < B; ++b) {
    SW_CHECK(static_cast<int64_t>(src->gt_frames[b].size()) == F1, "build_batch_gt: sample ", b, " has ",
             src->gt_frames[b].size(), " prebuilt GT frames, the batch's occ has ", F1);
    gt.stacked.push_back(to(src->gt_stacked[b]));
    std::vector<OccPoints> frames;
    for (const OccPoints& p : src->gt_frames[b]) frames.push_back(to(p));
    gt.frames.push_back(std::move(frames));
  }
  return gt;
}

torch::Tensor denormalize_points(const torch::Tensor& p, const std::vector<double>& r) {
  auto lo = torch::tensor({r[0], r[1], r[2]}, p.options());
  auto ext = torch::tensor({r[3] - r[0], r[4] - r[1], r[5] - r[2]}, p.options());
  return p * ext + lo;
}

namespace {

/// Per-sample point sets of a (B, Q, R, 3)/(B, Q, R, C) output against one GT set per sample.
std::vector<PointSetSample> make_sets(const torch::Tensor& points_m, const torch::Tensor& logits,
                                      const std::vector<const OccPoints*>& gts, const torch::Tensor& mask = {}) {
  std::vector<PointSetSample> sets;
  const int64_t B = points_m.size(0);
  for (int64_t b = 0; b < B; ++b) {
    PointSetSample s;
    s.pred_points = points_m[b].reshape({-1, 3});
    if (logits.defined()) s.pred_logits = logits[b].reshape({-1, logits.size(-1)});
    s.gt_points = gts[b]->points;
    s.gt_labels = gts[b]->labels;
    if (mask.defined()) s.pred_mask = mask[b].reshape({-1});
    sets.push_back(std::move(s));
  }
  return sets;
}

}  // namespace

void TassMatches::add(const PointSetLossResult& r, const BatchGt& gt) {
  for (size_t b = 0; b < r.pred_to_gt.size(); ++b) {
    const auto& g = gt.stacked[b];
    if (g.points.size(0) == 0) continue;
    items.push_back({r.pred_to_gt[b].detach(), g.labels, g.stamps});
  }
}

void TassMatches::apply(TemporalScheduler& scheduler) {
  // a sample's stacked GT (labels, stamps) appears once per matched layer: copy each tensor to the host once
  std::vector<std::pair<torch::Tensor, torch::Tensor>> host;  // (device tensor, its CPU copy)
  auto cpu = [&](const torch::Tensor& t) {
    for (const auto& h : host)
      if (h.first.is_same(t)) return h.second;
    host.emplace_back(t, t.cpu());
    return host.back().second;
  };
  for (const auto& m : items) scheduler.accumulate(m[0].cpu(), cpu(m[1]), cpu(m[2]));
  items.clear();
}

PointSetLossResult point_set_loss_global(const std::vector<PointSetSample>& sets, const PointSetLossOptions& opts,
                                         const GlobalNormalizer& norm) {
  if (!norm.enabled() || sets.empty()) return point_set_loss(sets, opts);
  int64_t n_gt = 0, n_pred = 0;
  for (const auto& s : sets) {
    n_gt += s.gt_points.size(0);
    n_pred += s.pred_points.size(0);
  }
  torch::Tensor counts = torch::tensor({static_cast<double>(n_gt), static_cast<double>(n_pred)}, torch::kDouble);
  norm.all_reduce(counts);
  const int64_t extra_gt = static_cast<int64_t>(std::llround(counts[0].item<double>())) - n_gt;
  const int64_t extra_pred = static_cast<int64_t>(std::llround(counts[1].item<double>())) - n_pred;
  SW_CHECK(extra_gt >= 0 && extra_pred >= 0, "global loss normaliser: the all-reduced point counts (", counts[0].item<double>(),
           ", ", counts[1].item<double>(), ") are smaller than this rank's (", n_gt, ", ", n_pred, ")");
  std::vector<PointSetSample> padded = sets;
  const PointSetSample& first = sets.front();
  const auto fopts = first.pred_points.options().requires_grad(false);
  auto count_only = [&](int64_t np, int64_t ng) {
    PointSetSample s;
    s.pred_points = torch::zeros({np, 3}, fopts);
    if (first.pred_logits.defined()) s.pred_logits = torch::zeros({np, first.pred_logits.size(1)}, fopts);
    s.gt_points = torch::zeros({ng, 3}, first.gt_points.options());
    s.gt_labels = torch::zeros({ng}, first.gt_labels.options());
    return s;
  };
  // one sample per side: a sample without predictions (or without GT) is counted but never matched
  if (extra_gt > 0) padded.push_back(count_only(0, extra_gt));
  if (extra_pred > 0) padded.push_back(count_only(extra_pred, 0));
  PointSetLossResult r = point_set_loss(padded, opts);
  r.pred_to_gt.resize(sets.size());
  r.gt_to_pred.resize(sets.size());
  const double w = static_cast<double>(norm.world_size);
  r.loss_pts = r.loss_pts * w;
  if (r.loss_cls.defined()) r.loss_cls = r.loss_cls * w;
  return r;
}

LossTerms sparse_world_loss(const SparseWorldOutput& out, const SampleBatch& batch, const BatchGt& gt,
                            const torch::Tensor& stamps, const TrainPhase& phase, const ModelConfig& model,
                            const PointSetLossOptions& loss_opts, double traj_weight, TassMatches* tass,
                            const GlobalNormalizer* norm) {
  LossTerms L;
  const GlobalNormalizer local;
  const GlobalNormalizer& gn = norm ? *norm : local;
  const auto& r = model.pc_range;
  const int64_t B = out.init_points.size(0);
  std::vector<const OccPoints*> stacked, current;
  for (int64_t b = 0; b < B; ++b) {
    stacked.push_back(&gt.stacked[b]);
    current.push_back(&gt.frames[b][0]);
  }

  // init points vs the filtered stacked GT (always, docs/model.md §6.2); they update M in both phases (§7.1)
  {
    auto res = point_set_loss_global(make_sets(denormalize_points(out.init_points, r), {}, stacked), loss_opts, gn);
    L.terms["init.loss_pts"] = res.loss_pts;
    if (tass) tass->add(res, gt);
  }

  const int64_t layers = static_cast<int64_t>(out.layer_points.size());
  torch::Tensor current_rows = torch::nonzero(stamps.to(torch::kCPU) == 0).reshape({-1}).to(out.init_points.device());
  for (int64_t l = 0; l < layers; ++l) {
    const auto pts = denormalize_points(out.layer_points[l], r);
    const auto& logits = out.layer_logits[l];
    if (phase.pretrain) {
      auto res = point_set_loss_global(make_sets(pts, logits, stacked), loss_opts, gn);
      L.terms["d" + std::to_string(l) + ".loss_cls"] = res.loss_cls;
      L.terms["d" + std::to_string(l) + ".loss_pts"] = res.loss_pts;
      if (tass && l < phase.stats_decoder_layers) tass->add(res, gt);
    } else {
      if (tass && l < phase.stats_decoder_layers) {
        // [QUIRK] the layer-0 stacked loss is computed for the statistics only (its value is overwritten)
        torch::NoGradGuard ng;
        tass->add(point_set_loss(make_sets(pts.detach(), logits.detach(), stacked), loss_opts), gt);
      }
      auto cur_pts = pts.index_select(1, current_rows);
      auto cur_logits = logits.index_select(1, current_rows);
      auto res = point_set_loss_global(make_sets(cur_pts, cur_logits, current), loss_opts, gn);
      L.terms["d" + std::to_string(l) + ".loss_cls"] = res.loss_cls;
      L.terms["d" + std::to_string(l) + ".loss_pts"] = res.loss_pts;
    }
  }

  // forecasts (docs/model.md §6.5): step k vs the Occ3D grid of frame k, masked by the validity mask
  const auto lidar2ego = torch::inverse(batch.ego2lidar.to(out.init_points.device()));
  const auto traj_gt = batch.traj.to(out.init_points.device());
  for (size_t k = 0; k < out.forecasts.size(); ++k) {
    const auto& f = out.forecasts[k];
    const int64_t step = static_cast<int64_t>(k) + 1;
    std::vector<const OccPoints*> frame;
    for (int64_t b = 0; b < B; ++b) frame.push_back(&gt.frames[b][step]);
    auto pts = denormalize_points(f.points, r);
    auto mask = forecast_validity_mask(pts.detach(), lidar2ego, traj_gt.select(1, step - 1));
    auto res = point_set_loss_global(make_sets(pts, f.logits, frame, mask), loss_opts, gn);
    L.terms["fu" + std::to_string(step) + ".loss_cls"] = res.loss_cls * phase.forecast_loss_weight;
    L.terms["fu" + std::to_string(step) + ".loss_pts"] = res.loss_pts * phase.forecast_loss_weight;
  }

  // planning (docs/model.md §6.6): steps 1..K' where the loop produced them, plus the extra curriculum step
  const int64_t K = out.traj.size(1);
  const int64_t kt = std::min<int64_t>(phase.traj_steps, K);
  if (kt > 0) {
    auto per_step = trajectory_losses(out.traj.narrow(1, 0, kt), traj_gt.narrow(1, 0, kt), traj_weight);
    for (int64_t k = 0; k < kt; ++k) L.terms["loss_traj_" + std::to_string(k + 1)] = per_step[k];
  }
  if (out.traj_extra.defined() && K < traj_gt.size(1))
    L.terms["loss_traj_extra"] = trajectory_loss(out.traj_extra, traj_gt.select(1, K), traj_weight);

  torch::Tensor total;
  for (auto& [name, t] : L.terms) {
    if (!t.defined()) continue;
    total = total.defined() ? total + t : t;
  }
  L.total = total;
  return L;
}

void add_loss_terms(const std::vector<std::pair<std::string, torch::Tensor>>& terms, double divisor,
                    std::map<std::string, double>& out) {
  if (terms.empty()) return;
  std::vector<torch::Tensor> values;
  for (const auto& kv : terms) values.push_back(kv.second.detach().reshape({}).to(torch::kDouble));
  const torch::Tensor host = torch::stack(values).to(torch::kCPU);
  const double* v = host.data_ptr<double>();
  for (size_t i = 0; i < terms.size(); ++i) out[terms[i].first] += v[i] / divisor;
}

}  // namespace sw
