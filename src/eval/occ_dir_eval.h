// Scoring saved occupancy predictions against an Occ3D-nuScenes GT tree (the `eval-occ` command).
//
//   predictions: <pred_dir>/<token>.npz with member `semantics`, (200, 200, 16) integers (|u1, <i4 or <i8), 0..17
//   ground truth: <gt_root>/<scene>/<token>/labels.npz (Occ3D `gts/` layout) or <gt_root>/<token>/labels.npz
//
// A prediction whose token has no GT is an error (it names up to 5 such tokens); GT frames without a prediction
// are reported (partial overlap) but not an error. Every file problem is a DataError naming the file.
#pragma once
#include <map>
#include <string>
#include <vector>

#include "eval/occ_metrics.h"

namespace sw {

struct OccDirEvalResult {
  OccConfusion confusion;
  std::string mask = "none";
  int64_t num_pred = 0;              ///< prediction files found
  int64_t num_gt = 0;                ///< GT frames found
  std::vector<std::string> gt_without_pred;  ///< GT tokens with no prediction (sorted)
};

/// token -> labels.npz path for every `labels.npz` at depth 1 or 2 below gt_root (token = its folder name).
/// Throws DataError when gt_root does not exist, holds no labels.npz, or a token occurs twice.
std::map<std::string, std::string> index_occ3d_gt(const std::string& gt_root);

/// token -> path of every `<token>.npz` directly in pred_dir. Throws DataError when there is none.
std::map<std::string, std::string> index_predictions(const std::string& pred_dir);

/// Read one prediction file: (200, 200, 16) uint8 CPU tensor of labels checked to be in 0..17.
torch::Tensor read_prediction_npz(const std::string& path);

/// mask: "none", "camera" or "lidar" (only voxels with mask != 0 counted).
OccDirEvalResult evaluate_occ_dir(const std::string& pred_dir, const std::string& gt_root,
                                  const std::string& mask = "none");

/// The JSON document of a result: miou, iou (x100, null for NaN), per_class_iou {17 class names}, num_samples,
/// protocol, mask, num_pred, num_gt, num_gt_without_pred.
std::string occ_result_json(const OccDirEvalResult& r);

}  // namespace sw
