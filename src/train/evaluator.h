// Evaluation of a model on a split (the `eval` command and the trainer's evaluation hook): runs the model
// with the test settings (all F forecast steps, temporal mask, stamps from the checkpoint's TASS matrix),
// voxelises the current and forecast outputs (docs/model.md §9), scores them against each frame's own Occ3D grid
// (docs/data-eval.md §5.2) next to trivial baselines, and scores the planned trajectories (§5.4).
#pragma once
#include <map>
#include <string>

#include "config/config.h"
#include "models/sparse_world.h"

namespace sw {

struct EvalRunOptions {
  std::string split;                 ///< "" = data.val_split
  std::string out_dir;               ///< metrics.json, forecast_table.{md,csv}, planning_table.{md,csv}
  std::string checkpoint_name;       ///< printed on every table
  /// <out_dir>/predictions/<k>/<token>.npz (Occ3D format, k = 0..F) and <out_dir>/trajectories.json (the
  /// cumulative planned waypoints in the current ego frame (x forward, y left), m, with the header of
  /// eval/plan_eval.h that says so): the prediction-folder layout shared with `infer`, read by `visualize`,
  /// `eval-occ` and `eval-plan`
  bool save_predictions = false;
  /// 0 = all; else this many samples spread evenly over the split (sample i * size / N, in drive order), so that
  /// a quick evaluation sees every scene instead of the first one
  int64_t max_samples = 0;
  bool progress = true;
};

struct EvalSummary {
  int64_t num_samples = 0;
  /// e.g. "miou/0s", "iou/1s", "miou/avg", "baseline_copy/miou/1s", "plan/l2_stp3/1s", as computed: scores and
  /// shares as fractions in [0, 1]; metrics.json and the trainer's `eval/<key>` scalars hold them in the units of
  /// eval_metric_unit() (eval_metric_in_report_units)
  std::map<std::string, double> scalars;
  std::string metrics_json_path;
};

/// Unit of a scalar in metrics.json: "percent" (mIoU, IoU, baselines, collision rates, the diagnostics'
/// shares), "m" (plan/l2_*), "voxels per sample" (occupied_voxels/*), "count"
/// (diagnostics/point_class/classes_present) or "probability" (diagnostics/blank_cameras/score_change).
std::string eval_metric_unit(const std::string& key);
/// `value` of EvalSummary::scalars in the unit of eval_metric_unit(key) (x100 for "percent").
double eval_metric_in_report_units(const std::string& key, double value);

/// Throws ConfigError when `cfg` asks for what evaluate_model() does not do: a visibility mask (`eval.mask` other
/// than none). evaluate_model() scores unmasked, the paper's protocol; masked scores come from `eval-occ --mask` on
/// saved predictions (`eval --save-predictions`). The trainer calls it up front when it will evaluate.
void check_model_eval_config(const Config& cfg);

/// Evaluate `model` (already on its device, weights loaded) for `cfg`.
EvalSummary evaluate_model(SparseWorld& model, const Config& cfg, const EvalRunOptions& opts);

}  // namespace sw
