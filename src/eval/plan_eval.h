// Planning evaluation from the nuScenes tables (the `eval-plan` command, data-eval-spec 5.4): GT waypoints and
// ST-P3 obstacle maps regenerated natively, predictions read from a JSON file, scored with PlanningEvaluator.
//
// Obstacle maps, following ST-P3 `FuturePredictionDataset.get_birds_eye_view_label`:
//   * instances "seen" in the receptive field = frames c-2, c-1, c: vehicle.* / human.* annotations with
//     visibility != "1" (ST-P3 FILTER_INVISIBLE_VEHICLES);
//   * future frame c+k (k = 1..6) draws the vehicle.* / human.* boxes of seen instances only (any visibility).
// [DEPARTS] ST-P3 rasterises each future frame in its own yaw-only ego frame and warps the raster into the present
// frame (nearest neighbour, cumulative_warp_features_reverse); here each box is transformed into the present ego
// frame first and rasterised there, so box edges can differ from the reference by about one 0.5 m cell.
#pragma once
#include <map>
#include <set>
#include <string>
#include <vector>

#include "data/nuscenes_tables.h"
#include "data/temporal.h"
#include "eval/plan_metrics.h"

namespace sw {

/// token -> (6, 2) float32 positions in the current LiDAR frame (cumulative, x right, y forward, m).
/// JSON file: {"<token>": [[x1, y1], ..., [x6, y6]], ...}. Throws DataError naming the file and token.
std::map<std::string, torch::Tensor> read_plan_predictions(const std::string& path);

/// One token per line (blank lines and '#' comments skipped), e.g. ST-P3's filter_token.txt.
std::vector<std::string> read_token_list(const std::string& path);

/// Instances seen in frames c, c-1, ..., c-receptive_field+1 (clipped to the scene) with visibility != "1".
std::set<std::string> stp3_seen_instances(const NuScenesTables& t, const TemporalSample& s, int receptive_field = 3);

/// (F, 200, 200) bool obstacle maps of the future frames, present ego frame, from s.boxes filtered by `seen`.
torch::Tensor stp3_obstacle_maps(const TemporalSample& s, const std::set<std::string>& seen);

struct PlanEvalReport {
  PlanningResult result;
  int64_t num_pred = 0;              ///< tokens in the prediction file
  int64_t num_filter = 0;            ///< tokens in the filter list (0 = no filter)
  int64_t filter_without_pred = 0;   ///< filter tokens with no prediction (skipped)
  int64_t pred_outside_filter = 0;   ///< predictions not in the filter (ignored)
};

/// Score `preds` on the intersection of their tokens with `filter` (all predicted tokens when filter is empty).
/// A token unknown to the tables, or without 6 real future frames, is a DataError.
PlanEvalReport evaluate_planning(const NuScenesTables& t, const std::map<std::string, torch::Tensor>& preds,
                                 const std::vector<std::string>& filter, const PlanningOptions& opts);

/// JSON of a report: per horizon l2/col under both protocols (m, percent), averages, counts.
std::string plan_result_json(const PlanEvalReport& r);

}  // namespace sw
