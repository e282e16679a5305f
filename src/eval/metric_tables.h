// Result tables (Markdown for humans, CSV for scripts) of the occupancy and planning metrics. Every table
// carries its protocol line, split, sample count, config hash and checkpoint, so a number is never separated from
// how it was measured. Values are printed x100 with 2 decimals (paper convention); NaN prints as "nan".
#pragma once
#include <string>
#include <vector>

#include "eval/eval_modes.h"
#include "eval/occ_metrics.h"

namespace sw {

struct PlanningResult;

/// What a table was computed on (all strings are printed verbatim; empty ones print as "-").
struct ReportInfo {
  std::string protocol;     ///< e.g. "Occ3D-nuScenes, no visibility mask, 17-class mIoU, dataset-level confusion"
  std::string split;        ///< e.g. "val"
  std::string config_hash;  ///< sw::config_hash of the resolved config
  std::string checkpoint;   ///< checkpoint path or name
};

/// Protocol line for the occupancy metrics under a visibility mask.
std::string occ_protocol(VisibilityMask mask);

/// A trivial baseline scored on the same samples and horizons as the model, shown next to its mIoU / IoU.
struct OccBaseline {
  std::string label;            ///< Markdown row suffix, e.g. "copy current frame"
  std::string key;              ///< CSV row prefix, as in metrics.json, e.g. "baseline_copy"
  std::string description;      ///< one line under the Markdown table
  ForecastOccEvaluator scores;  ///< the model's offsets
};

/// The two baselines of `sparseworld eval`: "copy current frame" (key baseline_copy: the 0 s prediction scored
/// against every horizon's GT; `copy` holds its confusions) and "most frequent class" (baseline_most_frequent:
/// every voxel the horizon's most frequent GT class, from the GT counts of `model`).
std::vector<OccBaseline> occ_standard_baselines(const ForecastOccEvaluator& model, const ForecastOccEvaluator& copy);
/// Only the most-frequent-class baseline (when there is no current-frame prediction to copy).
OccBaseline occ_most_frequent_baseline(const ForecastOccEvaluator& model);

/// Occupancy: rows mIoU, then "mIoU, <baseline>" per baseline, IoU and its baseline rows, and one row per class
/// 0..16 (model only); columns = horizons (+ "Avg." when there is a future horizon). Header lines state
/// protocol, split, samples (per horizon), config hash and checkpoint; one line per baseline follows the table.
std::string occ_table_markdown(const ForecastOccEvaluator& ev, const ReportInfo& info,
                               const std::vector<OccBaseline>& baselines = {});
/// CSV: leading "# key: value" lines, then `metric,<h0>,<h1>,...[,avg]` and the same rows as the Markdown
/// (baseline rows named `<key>/miou`, `<key>/iou`).
std::string occ_table_csv(const ForecastOccEvaluator& ev, const ReportInfo& info,
                          const std::vector<OccBaseline>& baselines = {});

/// Planning: rows L2 (m) and Col. (%) under the ST-P3 (average up to T) and UniAD (value at T) protocols, plus
/// the point-collision variant; columns 1 s / 2 s / 3 s / Avg.
std::string plan_table_markdown(const PlanningResult& r, const ReportInfo& info);
std::string plan_table_csv(const PlanningResult& r, const ReportInfo& info);

/// x100 with 2 decimals, "nan" for NaN.
std::string pct2(double fraction);
/// 2 decimals, "nan" for NaN (L2 in metres).
std::string fixed2(double value);

}  // namespace sw
