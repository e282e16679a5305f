// The `visualize` command: pictures of saved predictions next to the ground truth.
//
// Prediction folder (the contract shared with `eval --save-predictions` and the export/inference tools):
//   <pred>/predictions/<k>/<sample_token>.npz   Occ3D npz, member `semantics` uint8 (200, 200, 16), axes x-y-z of
//                                               the ego frame of key frame c+k; k = 0 current, 1..6 the forecast
//                                               horizons 0.5 s apart
//   <pred>/trajectories.json (optional)         the trajectory file of eval/plan_eval.h: cumulative planned
//                                               waypoints at +0.5 .. +3.0 s, m, with a header naming their frame
//                                               ("ego": current ego frame, x forward, y left, as `eval
//                                               --save-predictions` and `infer` write; "lidar": current LiDAR
//                                               frame, mapped into the ego frame with the sample's lidar2ego);
//                                               a file without the header is read as ego frame
// Ground truth: Occ3D labels.npz of the current and future key frames (tokens from the tables' next links, as
// data/temporal.h build_temporal_sample), GT trajectory = the LiDAR-origin waypoints of the same function.
//
// Written per sample (samples ordered by scene and time):
//   <out>/<scene>/<token>_bev.png       pred vs GT BEV, all horizons, trajectories, legend, scale bar
//   <out>/<scene>/<token>_cameras.png   the six current images with the predicted occupancy projected
// and per scene <out>/<scene>/drive.gif (one frame per sample: its BEV figure, 0.5 s a frame, looped).
#pragma once
#include <torch/torch.h>

#include <Eigen/Dense>
#include <cstdint>
#include <string>
#include <vector>

#include "eval/plan_eval.h"

namespace sw::viz {

struct VisualizeOptions {
  std::string pred_dir;  ///< holds predictions/<k>/ and trajectories.json
  std::string dataroot;  ///< nuScenes root: <version>/*.json and samples/
  std::string version;   ///< table folder; "" = the only v1.0-* folder under dataroot
  std::string gt_root;   ///< Occ3D gts/ root; "" = <dataroot>/gts
  std::string out_dir;
  int scale = 2;            ///< BEV pixels per voxel in the PNGs
  int gif_scale = 1;        ///< BEV pixels per voxel in the GIF frames
  int gif_delay_cs = 50;    ///< GIF frame time (1/100 s); 50 = real time at 2 Hz key frames
  int camera_width = 480;   ///< max width of each camera image in the camera picture (px; never enlarged)
  bool cameras = true;      ///< write <token>_cameras.png
  bool gif = true;          ///< write <scene>/drive.gif
  int64_t max_samples = 0;  ///< 0 = all samples with a current-frame prediction
};

struct VisualizeResult {
  std::vector<std::string> bev_pngs, camera_pngs, gifs;
  int64_t samples = 0;
  double seconds_per_sample = 0;  ///< wall time of the pictures (reading + drawing + encoding), per sample
  double seconds_total = 0;
};

/// The table folder of a dataroot: `version` when given, else the only `v1.0-*` folder (ConfigError otherwise).
std::string resolve_version(const std::string& dataroot, const std::string& version);

/// A prediction folder's trajectories.json (read_plan_file) for drawing: a file without the header is taken as
/// ego frame, what `eval --save-predictions` and `infer` wrote before the header (said in a debug log line).
/// The frame of the result is kEgo or kLidar.
PlanFile read_planned_trajectories(const std::string& path);

/// One sample's planned waypoints `wp` ((S, 2) cumulative positions in `frame`, m) in its current ego frame
/// (x forward, y left): LiDAR-frame ones mapped with the sample's LIDAR_TOP calibration `lidar2ego` (4 x 4,
/// LiDAR -> ego; plan_lidar_to_ego), ego-frame ones as they are. Throws sw::Error for kUnknown.
std::vector<Eigen::Vector2d> planned_waypoints_ego(const torch::Tensor& wp, PlanFrame frame,
                                                   const Eigen::Matrix4d& lidar2ego);

/// Throws DataError when the prediction folder does not follow the contract (naming the path) or a token is not
/// in the tables.
VisualizeResult visualize_predictions(const VisualizeOptions& opt);

}  // namespace sw::viz
