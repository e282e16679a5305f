// `sparseworld eval-occ`: score saved occupancy predictions against an Occ3D-nuScenes GT tree (docs/data-eval.md §5.2;
// docs/evaluation.md): one folder of <token>.npz (member `semantics`), or the per-horizon layout of `eval
// --save-predictions` and `infer` (predictions/<k>/<token>.npz), every horizon in one table.
#include <algorithm>
#include <filesystem>
#include <iostream>

#include <spdlog/spdlog.h>

#include "cli/registry.h"
#include "config/config.h"
#include "core/error.h"
#include "data/table_version.h"
#include "eval/metric_tables.h"
#include "eval/occ_dir_eval.h"

namespace {

namespace fs = std::filesystem;

struct EvalOccArgs {
  std::string pred_dir, gt_root, json_out, csv_out, mask, split, checkpoint, dataroot, version;
  std::vector<std::string> horizons;
  sw::cli::ConfigOptions cfg;
};

bool has_npz(const std::string& dir) {
  if (!fs::is_directory(dir)) return false;
  for (const auto& e : fs::directory_iterator(dir))
    if (e.is_regular_file() && e.path().extension() == ".npz") return true;
  return false;
}

/// The offsets to score: --horizons (key-frame offsets, or "all"), else the config's eval.horizons present in the
/// folder.
std::vector<int64_t> pick_offsets(const EvalOccArgs& a, const sw::Config& cfg, const sw::OccHorizonFolders& layout) {
  const auto present = [&](int64_t k) {
    return std::find(layout.offsets.begin(), layout.offsets.end(), k) != layout.offsets.end();
  };
  std::vector<int64_t> out;
  if (a.horizons.size() == 1 && a.horizons[0] == "all") return layout.offsets;
  if (!a.horizons.empty()) {
    for (const auto& h : a.horizons) {
      int64_t k = -1;
      try {
        size_t used = 0;
        k = std::stoll(h, &used);
        if (used != h.size()) k = -1;
      } catch (const std::exception&) {
        k = -1;
      }
      if (k < 0 || k > 6) SW_THROW(sw::ConfigError, "--horizons: '", h, "' is not a key-frame offset 0..6 or 'all'");
      if (!present(k)) {
        std::string have;
        for (auto o : layout.offsets) have += (have.empty() ? "" : ", ") + std::to_string(o);
        SW_THROW(sw::ConfigError, "--horizons: '", layout.root, "' has no folder ", k, "/ (present: ", have, ")");
      }
      if (std::find(out.begin(), out.end(), k) == out.end()) out.push_back(k);
    }
    std::sort(out.begin(), out.end());
    return out;
  }
  for (auto k : cfg.eval.horizons)
    if (present(k)) out.push_back(k);
    else spdlog::warn("eval-occ: '{}' has no folder {}/ (horizon {} of eval.horizons): not scored", layout.root, k,
                      sw::horizon_label(k));
  SW_CHECK_DATA(!out.empty(), "'", layout.root, "' has none of the eval.horizons folders; pass --horizons all");
  return out;
}

/// k when pred_dir is the <k>/ folder (k = 1..6) of a per-horizon layout, else -1: its <token>.npz are forecasts
/// of key frame c+k, so scoring them against the GT of <token> itself would be wrong.
int64_t horizon_of_folder(const std::string& pred_dir) {
  fs::path p = fs::path(pred_dir).lexically_normal();
  if (p.filename().empty()) p = p.parent_path();  // a trailing '/'
  const std::string name = p.filename().string();
  if (name.size() != 1 || name[0] < '1' || name[0] > '6') return -1;
  const sw::OccHorizonFolders parent = sw::find_horizon_folders(p.parent_path().string());
  return fs::path(parent.root) == p.parent_path() ? name[0] - '0' : -1;
}

int score_horizons(const EvalOccArgs& a, const sw::Config& cfg, sw::VisibilityMask mask,
                   const sw::OccHorizonFolders& layout, const std::vector<int64_t>& only = {}) {
  const std::vector<int64_t> offsets = only.empty() ? pick_offsets(a, cfg, layout) : only;
  // the nuScenes + Occ3D layout keeps gts/ inside the dataroot
  const std::string dataroot = a.dataroot.empty() ? fs::path(a.gt_root).lexically_normal().parent_path().string()
                                                  : a.dataroot;
  std::string version;
  try {
    version = sw::resolve_table_version(dataroot, a.version);
  } catch (const sw::Error& e) {
    SW_THROW(sw::ConfigError, "eval-occ: scoring the horizons of '", layout.root,
             "' needs the nuScenes tables (the key frame c+k of each token): ", e.what(),
             a.dataroot.empty() ? " (--dataroot defaults to the folder above --gt-root)" : "");
  }
  sw::NuScenesLoadOptions lo;
  lo.annotations = false;
  const sw::NuScenesTables tables = sw::NuScenesTables::load(dataroot, version, lo);
  const sw::OccHorizonsResult r = sw::evaluate_occ_horizons(layout, offsets, a.gt_root, tables, mask);
  for (auto k : offsets)
    if (r.past_scene_end.at(k) > 0)
      spdlog::info("eval-occ: {} of {} predictions of {}/ are for a key frame past their scene's end: not scored",
                   r.past_scene_end.at(k), r.num_pred.at(k), k);
  std::vector<sw::OccBaseline> baselines;
  if (r.has_copy) baselines = sw::occ_standard_baselines(r.model, r.copy);
  else {
    spdlog::warn("eval-occ: no copy-current-frame baseline (it needs {}/0/<token>.npz for every scored token)",
                 layout.root);
    baselines = {sw::occ_most_frequent_baseline(r.model)};
  }
  const sw::ReportInfo info{sw::occ_protocol(mask), a.split, sw::config_hash(cfg), a.checkpoint};
  std::cout << sw::occ_table_markdown(r.model, info, baselines);
  if (!a.json_out.empty()) sw::cli::write_text_file(a.json_out, sw::occ_horizons_json(r));
  if (!a.csv_out.empty()) sw::cli::write_text_file(a.csv_out, sw::occ_table_csv(r.model, info, baselines));
  return 0;
}

sw::cli::Register register_eval_occ{
    {"eval-occ", "Score saved occupancy predictions against Occ3D-nuScenes ground truth (mIoU / IoU)",
     [](CLI::App& app) -> std::function<int()> {
       auto a = std::make_shared<EvalOccArgs>();
       app.add_option("--pred-dir", a->pred_dir,
                      "folder of <token>.npz predictions (member 'semantics', 200x200x16), or a folder with "
                      "predictions/<k>/ per key-frame offset k (as `eval --save-predictions` and `infer` write)")
           ->required();
       app.add_option("--gt-root", a->gt_root, "Occ3D gts/ folder: <scene>/<token>/labels.npz (or <token>/labels.npz)")
           ->required();
       app.add_option("--json", a->json_out, "write the metrics as JSON to this file");
       app.add_option("--csv", a->csv_out, "write the table as CSV to this file");
       app.add_option("--mask", a->mask, "visibility mask: none (paper), camera (standard Occ3D) or lidar; default: "
                                         "eval.mask of the config (none)")
           ->check(CLI::IsMember(sw::choice_names<sw::VisibilityMask>()));
       app.add_option("--horizons", a->horizons,
                      "per-horizon folders: the key-frame offsets to score (e.g. 0 2 4 6), or 'all'; default: "
                      "eval.horizons of the config (0 2 4 6 = 0/1/2/3 s)")
           ->delimiter(',');
       app.add_option("--dataroot", a->dataroot,
                      "per-horizon folders: nuScenes root whose tables give the key frame c+k of each token; "
                      "default: the folder above --gt-root");
       app.add_option("--version", a->version,
                      "per-horizon folders: table folder under --dataroot; default: its only v1.0-* folder");
       app.add_option("--split", a->split, "split name printed with the table (e.g. val)");
       app.add_option("--checkpoint", a->checkpoint, "checkpoint name printed with the table");
       a->cfg.add_to(app, /*required=*/false);
       return [a]() {
         const sw::Config cfg = sw::load_config(a->cfg.paths, a->cfg.overrides);
         const sw::VisibilityMask mask =
             a->mask.empty() ? cfg.eval.mask : sw::parse_choice<sw::VisibilityMask>(a->mask, "--mask");
         if (!has_npz(a->pred_dir)) {
           const sw::OccHorizonFolders layout = sw::find_horizon_folders(a->pred_dir);
           if (!layout.offsets.empty()) return score_horizons(*a, cfg, mask, layout);
         } else if (const int64_t k = horizon_of_folder(a->pred_dir); k > 0) {
           fs::path p = fs::path(a->pred_dir).lexically_normal();
           if (p.filename().empty()) p = p.parent_path();
           spdlog::info("eval-occ: '{}' is the +{} key-frame folder of a per-horizon layout: scored against the GT "
                        "of key frame c+{} ({})", a->pred_dir, k, k, sw::horizon_label(k));
           return score_horizons(*a, cfg, mask, sw::find_horizon_folders(p.parent_path().string()), {k});
         }
         const sw::OccDirEvalResult r = sw::evaluate_occ_dir(a->pred_dir, a->gt_root, mask);
         if (!r.gt_without_pred.empty())
           spdlog::warn("partial overlap: {} of {} GT frames under '{}' have no prediction (scored {} samples)",
                        r.gt_without_pred.size(), r.num_gt, a->gt_root, r.confusion.num_samples());
         sw::ForecastOccEvaluator ev({0});
         ev.at(0) = r.confusion;
         const sw::ReportInfo info{sw::occ_protocol(mask), a->split,
                                   sw::config_hash(cfg), a->checkpoint};
         std::cout << sw::occ_table_markdown(ev, info);
         if (!a->json_out.empty()) sw::cli::write_text_file(a->json_out, sw::occ_result_json(r));
         if (!a->csv_out.empty()) sw::cli::write_text_file(a->csv_out, sw::occ_table_csv(ev, info));
         return 0;
       };
     }}};

}  // namespace
