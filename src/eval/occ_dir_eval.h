// Scoring saved occupancy predictions against an Occ3D-nuScenes GT tree (the `eval-occ` command).
//
//   predictions, one folder: <pred_dir>/<token>.npz with member `semantics`, (200, 200, 16) integers
//     (|u1, <i4 or <i8), 0..17, scored against the GT of <token>;
//   predictions, one folder per horizon (what `eval --save-predictions` and `infer` write):
//     <pred_dir>/predictions/<k>/<token>.npz or <pred_dir>/<k>/<token>.npz, k = key-frame offset (0 = current
//     frame .. 6 = +3 s); <token> is the CURRENT key frame c and the grid the forecast of key frame c+k, scored
//     against the GT of c+k (found through the nuScenes tables);
//   ground truth: <gt_root>/<scene>/<token>/labels.npz (Occ3D `gts/` layout) or <gt_root>/<token>/labels.npz
//
// A prediction whose token has no GT is an error (it names up to 5 such tokens); GT frames without a prediction
// are reported (partial overlap) but not an error. Every file problem is a DataError naming the file.
#pragma once
#include <map>
#include <string>
#include <vector>

#include "data/nuscenes_tables.h"
#include "eval/eval_modes.h"
#include "eval/occ_metrics.h"

namespace sw {

struct OccDirEvalResult {
  OccConfusion confusion;
  VisibilityMask mask = VisibilityMask::kNone;
  int64_t num_pred = 0;              ///< prediction files found
  int64_t num_gt = 0;                ///< GT frames found
  std::vector<std::string> gt_without_pred;  ///< GT tokens with no prediction (sorted)
};

/// token -> labels.npz path for every `labels.npz` at depth 1 or 2 below gt_root (token = its folder name).
/// Throws DataError when gt_root does not exist, holds no labels.npz, or a token occurs twice.
std::map<std::string, std::string> index_occ3d_gt(const std::string& gt_root);

/// token -> path of every `<token>.npz` directly in pred_dir. Throws DataError when there is none (pointing at
/// the horizon sub-folders when pred_dir has them).
std::map<std::string, std::string> index_predictions(const std::string& pred_dir);

/// The horizon sub-folders of a prediction folder: <pred_dir>/predictions/<k>/ or <pred_dir>/<k>/ (k = 0..6).
struct OccHorizonFolders {
  std::string root;              ///< the folder that holds the <k>/ folders
  std::vector<int64_t> offsets;  ///< the k present, ascending; empty when pred_dir has no such folder
};
OccHorizonFolders find_horizon_folders(const std::string& pred_dir);

/// Read one prediction file: (200, 200, 16) uint8 CPU tensor of labels checked to be in 0..17.
torch::Tensor read_prediction_npz(const std::string& path);

/// mask: camera or lidar count only the voxels with that mask != 0.
OccDirEvalResult evaluate_occ_dir(const std::string& pred_dir, const std::string& gt_root,
                                  VisibilityMask mask = VisibilityMask::kNone);

/// The JSON document of a result: miou, iou (x100, null for NaN), per_class_iou {17 class names}, num_samples,
/// protocol, mask, num_pred, num_gt, num_gt_without_pred.
std::string occ_result_json(const OccDirEvalResult& r);

struct OccHorizonsResult {
  VisibilityMask mask = VisibilityMask::kNone;
  ForecastOccEvaluator model;  ///< one confusion per scored offset
  /// <root>/0/<token> scored against the GT of every scored horizon (the copy-current-frame baseline); only
  /// when <root>/0/ holds the current-frame prediction of every scored token
  bool has_copy = false;
  ForecastOccEvaluator copy;
  std::map<int64_t, int64_t> num_pred;        ///< prediction files per offset
  std::map<int64_t, int64_t> past_scene_end;  ///< of those, skipped because key frame c+k is past the scene end
  int64_t num_gt = 0;                         ///< GT frames under gt_root
};

/// Score `offsets` (each with a folder in `layout`) against the GT of key frame c+k, c+k from `tables` (the
/// scene's key frames in time order). Predictions whose c+k lies past the end of the scene are skipped and counted
/// (`infer` writes them for the last frames of a scene). A token unknown to the tables, or whose frame c+k has no
/// GT under gt_root, is a DataError naming up to 5 tokens.
OccHorizonsResult evaluate_occ_horizons(const OccHorizonFolders& layout, const std::vector<int64_t>& offsets,
                                        const std::string& gt_root, const NuScenesTables& tables,
                                        VisibilityMask mask = VisibilityMask::kNone);

/// JSON: protocol, mask, units, horizons {"<key>": {miou, iou, per_class_iou, num_samples, num_pred,
/// num_past_scene_end}}, miou_avg / iou_avg (mean over the offsets > 0), and with the copy baseline
/// baseline_copy {"<key>": {miou, iou}}; baseline_most_frequent likewise; percent, null for NaN.
std::string occ_horizons_json(const OccHorizonsResult& r);

}  // namespace sw
