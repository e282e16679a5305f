#include "eval/score_diagnostics.h"

#include <algorithm>
#include <cmath>

#include "core/error.h"
#include "eval/occ_metrics.h"

namespace sw {

ScoreDiagnostics::ScoreDiagnostics(VoxelizeOptions vox) : vox_(std::move(vox)) {
  vox_.validate();
  classes_.resize(static_cast<size_t>(vox_.num_classes()));
}

double ScoreDiagnostics::Group::quantile(double q) const {
  if (points == 0) return std::nan("");
  const double want = q * static_cast<double>(points);
  int64_t seen = 0;
  for (int b = 0; b < kBins; ++b) {
    seen += hist[static_cast<size_t>(b)];
    if (static_cast<double>(seen) >= want) return (b + 0.5) / kBins;
  }
  return (kBins - 0.5) / kBins;
}

void ScoreDiagnostics::add(const torch::Tensor& logits, const torch::Tensor& points_norm, const torch::Tensor& gt) {
  const int64_t c = vox_.num_classes();
  const auto dims = vox_.grid_dims();
  SW_CHECK(logits.dim() == 3 && logits.size(2) == c && points_norm.dim() == 3 &&
               points_norm.sizes().slice(0, 2) == logits.sizes().slice(0, 2) && points_norm.size(2) == 3,
           "score diagnostics: expected logits (Q, R, ", c, ") and points (Q, R, 3), got ", logits.sizes(), " and ",
           points_norm.sizes());
  SW_CHECK(gt.dim() == 3 && gt.size(0) == dims[0] && gt.size(1) == dims[1] && gt.size(2) == dims[2],
           "score diagnostics: GT grid ", gt.sizes(), ", expected (", dims[0], ", ", dims[1], ", ", dims[2], ")");
  torch::NoGradGuard ng;
  const torch::Tensor pts_n = points_norm.to(torch::kFloat32);
  // the scores and keep-mask exactly as the voxelisation computes them (eval/voxelize.h, steps 1-3)
  torch::Tensor scores = spread_suppress(torch::sigmoid(logits.to(torch::kFloat32)), pts_n, vox_.spread_thr);
  const torch::Tensor pts_m = decode_points(pts_n, vox_.pc_range);
  const torch::Tensor& thr = threshold_tensor(vox_, logits.device());  // the voxelisation's own (cached) thresholds
  const torch::Tensor keep = point_keep_mask(scores, pts_m, thr, vox_.ctr_dist_thr).reshape({-1});
  scores = scores.reshape({-1, c});
  auto [max_score, arg] = scores.max(-1);
  const torch::Tensor above = max_score > thr.index_select(0, arg);

  // the GT label of the voxel each point falls in (free outside the grid), with the voxelisation's index rule
  const int64_t nvox = dims[0] * dims[1] * dims[2];
  const torch::Tensor row = voxel_rows(pts_m.reshape({-1, 3}), vox_);
  const torch::Tensor inside = row.lt(nvox);
  const torch::Tensor flat = row.clamp_max(nvox - 1);
  const torch::Tensor gt_flat = gt.to(logits.device()).reshape({-1}).to(torch::kLong);
  const torch::Tensor label = torch::where(inside, gt_flat.index_select(0, flat), torch::full_like(flat, c));
  const torch::Tensor on_occ = label.lt(c);
  const torch::Tensor right_pt = arg.eq(label);  // never for free space or outside the grid (label c)
  const torch::Tensor right_kept_pt = right_pt.logical_and(keep);
  add_gt_reach(row, inside, right_kept_pt, gt_flat);

  const torch::Tensor bin = (max_score * kBins).floor().clamp(0, kBins - 1).to(torch::kLong);
  for (int which = 0; which < 2; ++which) {
    Group& g = which == 0 ? occupied_ : free_;
    const torch::Tensor sel = which == 0 ? on_occ : on_occ.logical_not();
    g.points += sel.sum().item<int64_t>();
    g.kept += sel.logical_and(keep).sum().item<int64_t>();
    g.above_thr += sel.logical_and(above).sum().item<int64_t>();
    g.max_score_sum += max_score.masked_select(sel).to(torch::kFloat64).sum().item<double>();
    const torch::Tensor h = torch::bincount(bin.masked_select(sel), {}, kBins).cpu();
    for (int b = 0; b < kBins; ++b) g.hist[static_cast<size_t>(b)] += h[b].item<int64_t>();
  }
  // per GT class of the occupied voxels: (points, true-class score, right arg-max, right and kept)
  const torch::Tensor lab = label.masked_select(on_occ);
  if (lab.numel() == 0) return;
  const torch::Tensor sc = scores.index_select(0, torch::nonzero(on_occ).reshape({-1}));
  const torch::Tensor true_score = sc.gather(1, lab.unsqueeze(1)).squeeze(1).to(torch::kFloat64);
  const torch::Tensor right = right_pt.masked_select(on_occ);
  const torch::Tensor right_kept = right_kept_pt.masked_select(on_occ);
  const auto n = torch::bincount(lab, {}, c).cpu();
  const auto ts = torch::bincount(lab, true_score, c).cpu();
  const auto ar = torch::bincount(lab.masked_select(right), {}, c).cpu();
  const auto rk = torch::bincount(lab.masked_select(right_kept), {}, c).cpu();
  for (int64_t k = 0; k < c; ++k) {
    ClassRow& r = classes_[static_cast<size_t>(k)];
    r.points += n[k].item<int64_t>();
    r.true_score_sum += ts[k].item<double>();
    r.argmax_right += ar[k].item<int64_t>();
    r.kept_right += rk[k].item<int64_t>();
  }
}

void ScoreDiagnostics::add_gt_reach(const torch::Tensor& row, const torch::Tensor& inside,
                                    const torch::Tensor& right_kept, const torch::Tensor& gt_flat) {
  const int64_t c = vox_.num_classes();
  const auto dims = vox_.grid_dims();
  const int64_t nvox = dims[0] * dims[1] * dims[2];
  auto voxels_of = [&](const torch::Tensor& sel) {  // bool (nvox,): the voxels the selected points fall in
    return torch::zeros({nvox}, gt_flat.options().dtype(torch::kBool)).index_fill_(0, row.masked_select(sel), true);
  };
  const torch::Tensor occ = gt_flat.lt(c);
  auto per_class = [&](const torch::Tensor& voxels) {  // GT voxels of each class among `voxels` (occupied ones)
    return torch::bincount(gt_flat.masked_select(voxels), {}, c);
  };
  // one host transfer: rows = all GT voxels, those holding a point, those holding a kept point of their class
  const torch::Tensor counts = torch::stack({per_class(occ), per_class(occ.logical_and(voxels_of(inside))),
                                             per_class(occ.logical_and(voxels_of(inside.logical_and(right_kept))))})
                                   .cpu();
  const auto a = counts.accessor<int64_t, 2>();
  for (int64_t k = 0; k < c; ++k) {
    ClassRow& r = classes_[static_cast<size_t>(k)];
    r.gt_voxels += a[0][k];
    r.gt_reached += a[1][k];
    r.gt_right_kept += a[2][k];
  }
}

std::map<std::string, double> ScoreDiagnostics::scalars(const std::string& prefix) const {
  std::map<std::string, double> out;
  const int64_t total = occupied_.points + free_.points;
  auto share = [](int64_t a, int64_t b) { return b > 0 ? static_cast<double>(a) / static_cast<double>(b) : std::nan(""); };
  for (int which = 0; which < 2; ++which) {
    const Group& g = which == 0 ? occupied_ : free_;
    const std::string p = prefix + (which == 0 ? "occupied/" : "free/");
    out[p + "share"] = share(g.points, total);
    out[p + "kept"] = share(g.kept, g.points);
    out[p + "above_thr"] = share(g.above_thr, g.points);
    out[p + "max_score_mean"] = g.points > 0 ? g.max_score_sum / static_cast<double>(g.points) : std::nan("");
    out[p + "max_score_p10"] = g.quantile(0.1);
    out[p + "max_score_p50"] = g.quantile(0.5);
    out[p + "max_score_p90"] = g.quantile(0.9);
  }
  const auto& names = occ::kLabelNames;
  for (size_t k = 0; k < classes_.size() && k < names.size(); ++k) {
    const ClassRow& r = classes_[k];
    const std::string p = prefix + "class/" + names[k] + "/";
    if (r.gt_voxels > 0) {
      out[p + "gt_voxels"] = static_cast<double>(r.gt_voxels);
      out[p + "gt_reached"] = share(r.gt_reached, r.gt_voxels);
      out[p + "gt_right_kept"] = share(r.gt_right_kept, r.gt_voxels);
    }
    if (r.points == 0) continue;
    out[p + "points"] = static_cast<double>(r.points);
    out[p + "true_score"] = r.true_score_sum / static_cast<double>(r.points);
    out[p + "argmax"] = share(r.argmax_right, r.points);
    out[p + "kept"] = share(r.kept_right, r.points);
  }
  return out;
}

std::string score_diagnostics_unit(const std::string& key) {
  if (key.rfind("diagnostics/scores/", 0) != 0) return "";
  auto ends = [&](const std::string& s) { return key.size() >= s.size() && key.compare(key.size() - s.size(), s.size(), s) == 0; };
  if (ends("/points") || ends("/gt_voxels")) return "count";
  if (ends("/true_score") || key.find("/max_score_") != std::string::npos) return "probability";
  return "percent";
}

}  // namespace sw
