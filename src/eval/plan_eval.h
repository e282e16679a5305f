// Planning evaluation from the nuScenes tables (the `eval-plan` command, docs/data-eval.md §5.4): GT waypoints and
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
#include <Eigen/Dense>

#include <map>
#include <set>
#include <string>
#include <vector>

#include "data/nuscenes_tables.h"
#include "data/temporal.h"
#include "eval/plan_metrics.h"

namespace sw {

/// The frame of a trajectory file's waypoints: the current key frame's LIDAR_TOP frame (x right, y forward; what
/// the model regresses and the planning metric scores) or its ego frame (x forward, y left; what `eval
/// --save-predictions` and `infer` write for `visualize`).
enum class PlanFrame { kUnknown, kLidar, kEgo };
/// "lidar", "ego" or "unknown".
const char* plan_frame_name(PlanFrame f);
/// "lidar" -> kLidar, "ego" -> kEgo; ConfigError naming `what` otherwise.
PlanFrame parse_plan_frame(const std::string& name, const std::string& what);

/// A trajectory file (`trajectories.json`). Written form:
///   {"frame": "ego" | "lidar", "units": "m", "waypoints": "cumulative" | "per_step", "step_s": 0.5,
///    "trajectories": {"<token>": [[x1, y1], ..., [xS, yS]], ...}}
/// "cumulative": positions at +0.5 .. +S*0.5 s; "per_step": the displacements between consecutive steps (the
/// first from the origin). Files without the header, {"<token>": [[x, y] x S], ...} (older `eval` / `infer`
/// output, hand-made files), are read as cumulative metres in an unknown frame.
struct PlanFile {
  PlanFrame frame = PlanFrame::kUnknown;  ///< kUnknown: the file does not say
  bool per_step = false;                  ///< the file held per-step displacements (`waypoints` below are summed)
  std::map<std::string, torch::Tensor> waypoints;  ///< token -> (S >= 6, 2) float32 cumulative positions (m)
};

/// Read a trajectory file in either form. Throws DataError naming the file, the key or token (and the line) on
/// a malformed file, a unit other than "m", a step other than 0.5 s, or an unknown header key.
PlanFile read_plan_file(const std::string& path);
/// The waypoints of read_plan_file (cumulative, in the file's frame).
std::map<std::string, torch::Tensor> read_plan_predictions(const std::string& path);
/// Write `waypoints` (token -> (S, 2) cumulative positions, m) with the header above ("cumulative").
void write_plan_file(const std::string& path, const std::map<std::string, torch::Tensor>& waypoints, PlanFrame frame);

/// (S, 2) cumulative waypoints of the current LiDAR frame (on its z = 0 plane) -> the current ego frame (x, y),
/// with the key frame's LIDAR_TOP calibration lidar2ego (4 x 4, LiDAR -> ego).
torch::Tensor plan_lidar_to_ego(const torch::Tensor& wp_lidar, const Eigen::Matrix4d& lidar2ego);
/// The inverse of plan_lidar_to_ego: ego-frame (x, y) -> the point of the LiDAR z = 0 plane that maps there.
/// Throws DataError when the calibration makes that plane vertical in the ego frame.
torch::Tensor plan_ego_to_lidar(const torch::Tensor& wp_ego, const Eigen::Matrix4d& lidar2ego);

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

/// Score `preds` (cumulative positions in `frame`; ego-frame ones are mapped into each sample's LiDAR frame with
/// the tables' LIDAR_TOP calibration) on the intersection of their tokens with `filter` (all predicted tokens
/// when filter is empty). A token unknown to the tables, or without 6 real future frames, is a DataError;
/// frame kUnknown is an Error.
PlanEvalReport evaluate_planning(const NuScenesTables& t, const std::map<std::string, torch::Tensor>& preds,
                                 const std::vector<std::string>& filter, const PlanningOptions& opts,
                                 PlanFrame frame = PlanFrame::kLidar);

/// JSON of a report: per horizon l2/col under both protocols (m, percent), averages, counts.
std::string plan_result_json(const PlanEvalReport& r);

}  // namespace sw
