// The nuScenes v1.0 metadata tables, read natively from <dataroot>/<version>/*.json (docs/data-eval.md §1.3),
// resolved into integer-linked records.
//
// What is kept:
// * scene, sample (with frame_idx from the scene's prev/next linked list), sensor, calibrated_sensor,
//   category, instance, sample_annotation (with the sample.anns reverse index), log (optional file).
// * sample_data: only KEY FRAMES (is_key_frame == true) — the pipeline reads no sweeps (docs/data-eval.md §1.1) — with
//   the reverse index sample.data[channel] of the devkit.
// * ego_pose: only the poses referenced by the kept sample_data records.
// All quaternions are stored normalised, as (w, x, y, z). Poses are in metres (global map frame).
//
// Errors (sw::DataError, naming file and record token): a missing required table file, malformed JSON,
// a missing or mistyped field, duplicate tokens, dangling tokens (e.g. sample.scene_token that is not in
// scene.json), non-finite or zero-norm poses, broken scene linked lists.
#pragma once
#include <Eigen/Geometry>
#include <cstdint>
#include <string>
#include <unordered_map>
#include <vector>

namespace sw {

/// Rigid transform: rotation (unit quaternion w,x,y,z) + translation, metres.
struct Pose {
  Eigen::Quaterniond rotation = Eigen::Quaterniond::Identity();
  Eigen::Vector3d translation = Eigen::Vector3d::Zero();
  /// 4x4 homogeneous matrix [R | t] (column vectors, p' = M p).
  Eigen::Matrix4d matrix() const;
};

struct NuScene {
  std::string token, name, log_token, description;
  int64_t nbr_samples = 0;
  std::vector<int32_t> samples;  ///< sample indices in time order (the linked list from first_sample_token)
};

struct NuSensor {
  std::string token, channel, modality;
};

struct NuCalibratedSensor {
  std::string token;
  int32_t sensor = -1;
  Pose sensor2ego;
  bool has_intrinsic = false;
  Eigen::Matrix3d intrinsic = Eigen::Matrix3d::Identity();  ///< camera K (pixels); identity if absent
};

struct NuEgoPose {
  std::string token;
  int64_t timestamp = 0;  ///< µs
  Pose ego2global;
};

struct NuSampleData {
  std::string token, filename;
  int32_t sample = -1, ego_pose = -1, calibrated_sensor = -1;
  int64_t timestamp = 0;  ///< µs
  int32_t width = 0, height = 0;
};

struct NuSample {
  std::string token;
  int64_t timestamp = 0;  ///< µs
  int32_t scene = -1, prev = -1, next = -1;
  int32_t frame_idx = -1;  ///< 0-based position in the scene's linked list
  std::vector<std::pair<int32_t, int32_t>> data;  ///< (sensor index, key-frame sample_data index)
  std::vector<int32_t> anns;                      ///< sample_annotation indices, table order
};

struct NuCategory {
  std::string token, name;
};

struct NuInstance {
  std::string token;
  int32_t category = -1;
};

struct NuAnnotation {
  std::string token;
  int32_t sample = -1, instance = -1;
  Eigen::Vector3d translation = Eigen::Vector3d::Zero();  ///< box centre, global frame
  Eigen::Vector3d size = Eigen::Vector3d::Zero();         ///< (width, length, height) metres
  Eigen::Quaterniond rotation = Eigen::Quaterniond::Identity();
  int64_t num_lidar_pts = 0, num_radar_pts = 0;
  std::string visibility_token;
};

struct NuLog {
  std::string token, location;
};

struct NuScenesLoadOptions {
  bool annotations = true;  ///< read sample_annotation / instance / category (needed for planning GT)
};

/// All tables of one version folder.
class NuScenesTables {
 public:
  /// Read <dataroot>/<version>/*.json. Throws DataError (see file comment).
  static NuScenesTables load(const std::string& dataroot, const std::string& version,
                             const NuScenesLoadOptions& opts = {});

  std::string dataroot, version;
  std::vector<NuScene> scenes;
  std::vector<NuSample> samples;
  std::vector<NuSampleData> sample_data;  ///< key frames only
  std::vector<NuEgoPose> ego_poses;       ///< referenced by key frames only
  std::vector<NuCalibratedSensor> calibrated_sensors;
  std::vector<NuSensor> sensors;
  std::vector<NuCategory> categories;
  std::vector<NuInstance> instances;
  std::vector<NuAnnotation> annotations;
  std::vector<NuLog> logs;  ///< empty when log.json is absent
  /// Records of the full sample_data.json (key frames + sweeps), for reporting.
  size_t sample_data_records_total = 0;
  size_t ego_pose_records_total = 0;

  /// Index of the record with this token, or -1.
  int32_t find_scene(const std::string& token) const;
  int32_t find_scene_by_name(const std::string& name) const;
  int32_t find_sample(const std::string& token) const;
  /// Index of the sample, or DataError naming the token (with a "did you mean" hint).
  int32_t sample_index(const std::string& token) const;
  int32_t find_sensor_channel(const std::string& channel) const;
  /// The key-frame sample_data of `sample` for `channel` (e.g. "CAM_FRONT"); DataError when absent.
  const NuSampleData& key_frame(int32_t sample, const std::string& channel) const;
  /// Channel name of a sample_data record.
  const std::string& channel_of(const NuSampleData& sd) const;
  const NuCalibratedSensor& calib_of(const NuSampleData& sd) const { return calibrated_sensors[sd.calibrated_sensor]; }
  const NuEgoPose& pose_of(const NuSampleData& sd) const { return ego_poses[sd.ego_pose]; }
  /// Category name of an annotation ("vehicle.car", ...).
  const std::string& category_of(const NuAnnotation& a) const;

  /// Rebuild the token/name lookups from the record vectors (after deserialising a cached index).
  void rebuild_lookups();

 private:
  friend class NuScenesTablesReader;  // load()'s steps, table by table (nuscenes_tables.cpp)
  std::unordered_map<std::string, int32_t> scene_idx_, sample_idx_, scene_name_idx_;
};

}  // namespace sw
