// Temporal sample construction (docs/data-eval.md §1.3, §2; docs/model.md §1.2-§1.5): which key frames become samples,
// the 5-frame x 6-camera image list with its projection matrices, future ego transforms, the ego future
// trajectory, the 21-D ego-state vector and the planning boxes. Pure geometry on the table index: no images
// or GT files are opened here. All matrices are computed in double (cast to float32 by the caller, last).
//
// Frames: "ego" = vehicle frame of the LIDAR_TOP key-frame sample_data (x forward, y left, z up);
// "LiDAR" = LIDAR_TOP sensor frame (x right, y forward, z up). 4x4 matrices act on column vectors, A2B maps
// A coordinates into B. Units: metres, seconds, radians, pixels.
#pragma once
#include <Eigen/Dense>
#include <array>
#include <string>
#include <unordered_map>
#include <vector>

#include "data/nuscenes_tables.h"

namespace sw {

/// Camera order of every frame (docs/data-eval.md §1.2; it matters numerically: the sampler keeps the first valid
/// camera).
inline const std::array<const char*, 6> kCameraOrder = {"CAM_FRONT",     "CAM_FRONT_RIGHT", "CAM_FRONT_LEFT",
                                                        "CAM_BACK",      "CAM_BACK_LEFT",   "CAM_BACK_RIGHT"};
constexpr int kNumCameras = 6;
constexpr int kEgoStateDim = 21;

struct TemporalOptions {
  int num_frames = 5;  ///< T: current + T-1 previous key frames (model.num_frames)
  int num_future = 6;  ///< F: future key frames (len(model.num_fu_query))
};

/// Current-frame sample indices of one scene under the reference rule (docs/data-eval.md §2): every frame f with
/// f + 12 < n gives c = f + 5, i.e. c in [5, n-8] (n - 12 samples). For T > 5 or F > 6 the window widens to
/// c in [max(5, T), n - 2 - max(6, F)] so that all history and future frames exist (frames 0 and n-1 unused).
std::vector<int32_t> scene_sample_indices(const NuScenesTables& t, int32_t scene, const TemporalOptions& o);
/// The same over several scenes (in the given scene order), or over all scenes when `scenes` is empty.
std::vector<int32_t> temporal_index(const NuScenesTables& t, const std::vector<int32_t>& scenes,
                                    const TemporalOptions& o);

/// One image of the T*6 list.
struct CameraFrame {
  std::string channel;       ///< CAM_FRONT, ...
  std::string sample_token;  ///< key frame the image belongs to
  std::string sample_data_token;
  std::string filename;      ///< relative to dataroot ("samples/CAM_FRONT/....jpg")
  int64_t timestamp = 0;     ///< µs
  int width = 0, height = 0;
  Eigen::Matrix3d intrinsic;   ///< K
  Eigen::Matrix4d sensor2ego;  ///< camera -> ego at the camera's capture time
  Eigen::Matrix4d ego2global;  ///< the camera sample_data's own ego pose
  /// Current ego frame -> homogeneous pixels (u*d, v*d, d, 1) of this image, before augmentation:
  /// K4 · inv(ego2global_C · sensor2ego_C) · ego2global_L(current) (docs/data-eval.md §1.3, "Projection matrices").
  Eigen::Matrix4d ego2img;
};

/// Planning GT box (vehicle.* and human.* categories), current ego frame.
struct PlanningBox {
  int frame = 0;                  ///< 1..F: future key frame
  std::string category;          ///< nuScenes category name
  std::string instance_token;
  Eigen::Vector3d center;         ///< metres, current ego frame
  Eigen::Vector3d size;           ///< (width, length, height) metres
  double yaw = 0;                 ///< heading about z in the current ego frame (rad)
};

struct TemporalSample {
  int32_t sample = -1;  ///< index into tables.samples
  std::string token, scene;
  int32_t frame_idx = 0, scene_len = 0;
  int64_t timestamp = 0;
  std::vector<std::string> history_tokens;  ///< T tokens: c, c-1, ..., c-T+1 (out of scene -> the current token)
  std::vector<std::string> future_tokens;   ///< F tokens: c+1 .. c+F (past the scene end -> the last frame)
  std::vector<int32_t> history_samples, future_samples;
  bool in_index = false;  ///< whether c satisfies the index rule (then no clipping happened)
  Eigen::Matrix4d lidar2ego, ego2global;   ///< current LIDAR_TOP key frame
  std::vector<CameraFrame> cameras;         ///< T*6, frame-major: [c: 6 cams][c-1: 6 cams]...
  std::vector<Eigen::Matrix4d> fut2cur;     ///< F: T_{k->0} = inv(ego2global(c)) · ego2global(c+k), k = 1..F
  std::vector<Eigen::Matrix4d> fut_ego2global;  ///< F: ego2global(c+k)
  std::vector<Eigen::Vector2d> traj;        ///< F per-step [dx, dy], current LiDAR frame (zero past the scene end)
  std::vector<Eigen::Vector2d> waypoints;   ///< F cumulative [x, y] = P_{c+k}, current LiDAR frame
  std::vector<float> traj_mask;             ///< F: 1 for real future steps, 0 for padded ones
  std::array<double, kEgoStateDim> ego_state{};  ///< see compute_ego_state()
  std::vector<std::vector<PlanningBox>> boxes;   ///< F lists (filled when the tables have annotations)
};

/// Build the temporal sample whose current frame is `sample` (any key frame; boundary clipping as above).
TemporalSample build_temporal_sample(const NuScenesTables& t, int32_t sample, const TemporalOptions& o);

/// The 21-D ego state of current frame c, computed from the LIDAR_TOP key-frame poses, in the AD-MLP key order
/// a, cmd, v, x (alphabetical, docs/data-eval.md §1.2):
///   [0:3]   a   = (v(c) - v(c-1)) / dt_c            acceleration, current LiDAR frame, m/s^2
///   [3:6]   cmd = one-hot [RIGHT, LEFT, STRAIGHT] from x of P_{c+6} (>= 2 m right, <= -2 m left; VAD rule)
///   [6:9]   v   = (P_c - P_{c-1}) / dt_c             velocity, current LiDAR frame, m/s
///   [9:21]  x_i = P_{c-i}, i = 1..4                  past LiDAR origins (x, y, z) in the current LiDAR frame, m
/// with P_k the LiDAR origin of frame k in the current LiDAR frame, v(c-1) = (P_{c-1} - P_{c-2}) / dt_{c-1}
/// and dt the key-frame timestamp difference in seconds. Frames outside the scene are clipped to the nearest
/// frame inside it (so v or a become 0 at the scene start). The command uses frame min(c+6, n-1).
std::array<double, kEgoStateDim> compute_ego_state(const NuScenesTables& t, int32_t sample);

/// Pose of the LIDAR_TOP sensor of key frame `sample` in global coordinates: ego2global_L · lidar2ego.
Eigen::Matrix4d lidar2global(const NuScenesTables& t, int32_t sample);
Eigen::Matrix4d ego2global_lidar(const NuScenesTables& t, int32_t sample);

/// External ego-state table (data.ego_state = table): one record per line,
/// "token,v1,...,v21" (commas and/or whitespace separate fields); blank lines and lines starting with '#'
/// are skipped; a first line whose second field is not a number is taken as a header.
class EgoStateTable {
 public:
  static EgoStateTable load(const std::string& path);
  bool contains(const std::string& token) const { return rows_.count(token) > 0; }
  /// DataError naming the file and token when absent.
  const std::array<float, kEgoStateDim>& at(const std::string& token) const;
  size_t size() const { return rows_.size(); }

 private:
  std::string path_;
  std::unordered_map<std::string, std::array<float, kEgoStateDim>> rows_;
};

}  // namespace sw
