// `sparseworld ceiling`: the IoU / mIoU that a config's point budget could reach with perfect points (every point at
// a GT voxel centre with its class), through the evaluator's voxelisation, per horizon (docs/training.md, "The
// ceiling of a config").
#include <spdlog/spdlog.h>

#include <cmath>
#include <iomanip>
#include <iostream>
#include <sstream>

#include "cli/registry.h"
#include "config/config.h"
#include "core/error.h"
#include "data/dataset.h"
#include "eval/ceiling.h"
#include "eval/occ_metrics.h"
#include "eval/voxelize.h"
#include "io/json_writer.h"

namespace {

struct CeilingArgs {
  sw::cli::ConfigOptions cfg;
  std::string split, json_out;
  int64_t max_samples = 8;
  uint64_t seed = 1;
};

std::string pct(double fraction) {
  if (!std::isfinite(fraction)) return "n/a";
  std::ostringstream os;
  os << std::fixed << std::setprecision(2) << 100.0 * fraction;
  return os.str();
}


int run_ceiling(const CeilingArgs& a) {
  const sw::Config cfg = sw::load_config(a.cfg.paths, a.cfg.overrides);
  const std::string split = a.split.empty() ? cfg.data.val_split : a.split;
  sw::TemporalOptions temporal;
  temporal.num_frames = static_cast<int>(cfg.model.num_frames);
  temporal.num_future = static_cast<int>(cfg.model.num_future_frames());
  sw::OccDataset dataset(sw::load_tables(cfg.data), cfg.data, temporal, split, /*train=*/false);
  dataset.options().load_images = false;
  SW_CHECK_DATA(dataset.size() > 0, "split '", split, "' has no samples");
  const int64_t n = a.max_samples > 0 ? std::min<int64_t>(a.max_samples, dataset.size()) : dataset.size();
  const sw::VoxelizeOptions vox = sw::VoxelizeOptions::from_config(cfg.model.pc_range, cfg.model.voxel_size, cfg.eval);
  const int64_t R = cfg.model.num_refines.back();
  const std::vector<sw::CeilingPlacement> placements{sw::CeilingPlacement::kCover, sw::CeilingPlacement::kRandom};
  // queries that output points at horizon h: the current ones plus those of every step up to h (docs/model.md §5.3)
  std::vector<int64_t> queries;
  for (auto h : cfg.eval.horizons) {
    int64_t q = cfg.model.num_query;
    for (int64_t j = 0; j < h; ++j) q += cfg.model.num_fu_query.at(static_cast<size_t>(j));
    queries.push_back(q);
  }
  std::vector<sw::ForecastOccEvaluator> ev(placements.size(), sw::ForecastOccEvaluator(cfg.eval.horizons));
  std::vector<double> occupied(cfg.eval.horizons.size(), 0), placed(cfg.eval.horizons.size(), 0);
  for (int64_t i = 0; i < n; ++i) {
    const int64_t idx = n == static_cast<int64_t>(dataset.size()) ? i : i * static_cast<int64_t>(dataset.size()) / n;
    const sw::LoadedSample s = dataset.get(static_cast<size_t>(idx), 0);
    SW_CHECK_DATA(s.occ.defined(), "sample ", s.token, " has no Occ3D GT (data.occ_root)");
    for (size_t h = 0; h < cfg.eval.horizons.size(); ++h) {
      const int64_t off = cfg.eval.horizons[h];
      const auto gt = s.occ[off];
      for (size_t p = 0; p < placements.size(); ++p) {
        const auto cp = sw::ceiling_points(gt, queries[h], R, vox, placements[p], a.seed + static_cast<uint64_t>(i));
        ev[p].add(off, gt, sw::voxelize_occupancy(cp.logits, cp.points_norm, vox), {}, s.token);
        if (p == 0) {
          occupied[h] += static_cast<double>(cp.occupied) / n;
          placed[h] += static_cast<double>(cp.placed) / n;
        }
      }
    }
    spdlog::info("ceiling: sample {}/{} ({})", i + 1, n, s.token);
  }

  std::ostringstream md;
  md << "Ceiling of " << R << " points per query with perfect points, split " << split << ", " << n
     << " samples (percent)\n\n";
  md << "| horizon | queries x points | GT occupied (mean) | placed (mean) | IoU cover | mIoU cover | IoU random | mIoU random |\n";
  md << "|---|---|---|---|---|---|---|---|\n";
  for (size_t h = 0; h < cfg.eval.horizons.size(); ++h) {
    const int64_t off = cfg.eval.horizons[h];
    md << "| " << sw::horizon_label(off) << " | " << queries[h] << " x " << R << " = " << queries[h] * R << " | "
       << std::llround(occupied[h]) << " | " << std::llround(placed[h]);
    for (auto& e : ev) md << " | " << pct(e.at(off).geometric_iou()) << " | " << pct(e.at(off).miou());
    md << " |\n";
  }
  const auto cls = ev[0].at(cfg.eval.horizons.front()).per_class_iou();
  md << "\nPer-class IoU, cover placement, " << sw::horizon_label(cfg.eval.horizons.front()) << ":";
  for (int64_t c = 0; c + 1 < sw::occ::kNumLabels; ++c)
    if (std::isfinite(cls[c])) md << " " << sw::occ::kLabelNames[c] << " " << pct(cls[c]);
  md << "\n";
  std::cout << md.str();

  if (!a.json_out.empty()) {
    sw::json::Writer w;
    auto pct_value = [&w](double fraction) -> sw::json::Writer& {
      return std::isfinite(fraction) ? w.raw(pct(fraction)) : w.null();
    };
    w.begin_object().member("units", "percent").member("split", split).member("num_samples", n);
    w.member("points_per_query", R).key("horizons").begin_array(sw::json::Writer::Layout::kBlock);
    for (size_t h = 0; h < cfg.eval.horizons.size(); ++h) {
      const int64_t off = cfg.eval.horizons[h];
      w.begin_object(sw::json::Writer::Layout::kInline).member("horizon", sw::horizon_key(off));
      w.member("queries", queries[h]).key("gt_occupied_mean").number(occupied[h], 6).key("placed_mean").number(placed[h], 6);
      for (size_t p = 0; p < placements.size(); ++p) {
        const auto& c = ev[p].at(off);
        w.key(sw::ceiling_placement_name(placements[p])).begin_object().key("iou");
        pct_value(c.geometric_iou()).key("miou");
        pct_value(c.miou()).key("per_class_iou").begin_array();
        const auto pc = c.per_class_iou();
        for (int64_t k = 0; k + 1 < sw::occ::kNumLabels; ++k) pct_value(pc[k]);
        w.end_array().end_object();
      }
      w.end_object();
    }
    w.end_array().end_object();
    sw::cli::write_text_file(a.json_out, w.str());
  }
  return 0;
}

sw::cli::Register register_ceiling{
    {"ceiling", "IoU / mIoU a config's point budget reaches with perfect points (every point at a GT voxel)",
     [](CLI::App& app) -> std::function<int()> {
       auto a = std::make_shared<CeilingArgs>();
       a->cfg.add_to(app);
       app.add_option("--split", a->split, "split to score (default: data.val_split)");
       app.add_option("--max-samples", a->max_samples, "samples spread evenly over the split (0 = all)")
           ->capture_default_str();
       app.add_option("--seed", a->seed, "seed of the placement's random order")->capture_default_str();
       app.add_option("--json", a->json_out, "write the table as JSON (percent) to this file");
       return [a]() { return run_ceiling(*a); };
     }}};

}  // namespace
