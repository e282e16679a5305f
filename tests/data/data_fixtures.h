// Hand-made, self-consistent nuScenes tables for the data tests: one scene "scene-0001" of n key frames,
// 6 cameras + LIDAR_TOP, one sweep per frame, three annotated objects. Known geometry:
// * LiDAR-key-frame ego pose of frame f: position (2f, 0.1 f^2, 0), yaw 0.02 f (rad).
// * Camera C (index c) of frame f uses the ego pose at the fractional frame f + 0.02 (c + 1).
// * Cameras look along ego yaw {0, -55, 55, 180, 110, -110} deg (spec order), K = [[1000,0,800],[0,1000,450]].
// * LIDAR_TOP: translation (0.9, 0, 1.8), rotation yaw -90 deg (nuScenes-like: LiDAR x right, y forward).
#pragma once
#include <Eigen/Geometry>
#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

#include "core/error.h"
#include "data/nuscenes_tables.h"
#include "test_util.h"

namespace sw::test {

inline const std::vector<std::string>& fixture_channels() {
  static const std::vector<std::string> c = {"CAM_FRONT", "CAM_FRONT_RIGHT", "CAM_FRONT_LEFT", "CAM_BACK",
                                             "CAM_BACK_LEFT", "CAM_BACK_RIGHT", "LIDAR_TOP"};
  return c;
}
inline double fixture_cam_yaw_deg(int c) {
  static const double y[6] = {0, -55, 55, 180, 110, -110};
  return y[c];
}

/// Ego pose (ego -> global) at fractional frame f.
inline Eigen::Isometry3d fixture_ego_pose(double f) {
  Eigen::Isometry3d p = Eigen::Isometry3d::Identity();
  p.linear() = Eigen::AngleAxisd(0.02 * f, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  p.translation() = Eigen::Vector3d(2 * f, 0.1 * f * f, 0);
  return p;
}
/// sensor -> ego of channel c (0..5 cameras, 6 LiDAR).
inline Eigen::Isometry3d fixture_sensor2ego(int c) {
  Eigen::Isometry3d p = Eigen::Isometry3d::Identity();
  if (c == 6) {
    p.linear() = Eigen::AngleAxisd(-M_PI / 2, Eigen::Vector3d::UnitZ()).toRotationMatrix();
    p.translation() = Eigen::Vector3d(0.9, 0, 1.8);
    return p;
  }
  Eigen::Matrix3d r0;
  r0 << 0, 0, 1, -1, 0, 0, 0, -1, 0;  // camera (x right, y down, z forward) -> ego (x fwd, y left, z up)
  p.linear() = Eigen::AngleAxisd(fixture_cam_yaw_deg(c) * M_PI / 180, Eigen::Vector3d::UnitZ()).toRotationMatrix() * r0;
  p.translation() = Eigen::Vector3d(1.0 * std::cos(fixture_cam_yaw_deg(c) * M_PI / 180),
                                    1.0 * std::sin(fixture_cam_yaw_deg(c) * M_PI / 180), 1.5);
  return p;
}
inline Eigen::Matrix3d fixture_K() {
  Eigen::Matrix3d k;
  k << 1000, 0, 800, 0, 1000, 450, 0, 0, 1;
  return k;
}

inline std::string fmt_vec(const Eigen::Vector3d& v) {
  char b[200];
  std::snprintf(b, sizeof(b), "[%.17g, %.17g, %.17g]", v.x(), v.y(), v.z());
  return b;
}
inline std::string fmt_quat(const Eigen::Matrix3d& r, double scale = 1.0) {
  Eigen::Quaterniond q(r);
  char b[200];
  std::snprintf(b, sizeof(b), "[%.17g, %.17g, %.17g, %.17g]", scale * q.w(), scale * q.x(), scale * q.y(),
                scale * q.z());
  return b;
}

/// Write scene.json ... sample_annotation.json into `dir`. `defect` injects one error (see the tests).
inline void write_tiny_tables(const std::string& dir, int n, const std::string& defect = "") {
  const auto& ch = fixture_channels();
  std::string scene = "[{\"token\": \"scene0\", \"log_token\": \"log0\", \"nbr_samples\": " + std::to_string(n) +
                      ", \"first_sample_token\": \"s0\", \"last_sample_token\": \"s" + std::to_string(n - 1) +
                      "\", \"name\": \"scene-0001\", \"description\": \"fixture\"}]";
  std::string sample = "[";
  for (int f = 0; f < n; ++f) {
    std::string tok = "s" + std::to_string(f);
    if (defect == "duplicate_sample" && f == 2) tok = "s1";
    std::string scene_tok = (defect == "dangling_scene" && f == 1) ? "nope" : "scene0";
    sample += std::string(f ? ",\n" : "\n") + "{\"token\": \"" + tok + "\", \"timestamp\": " +
              std::to_string(1000000000000LL + 500000LL * f) + ", \"prev\": \"" +
              (f ? "s" + std::to_string(f - 1) : "") + "\", \"next\": \"" +
              (f + 1 < n ? "s" + std::to_string(f + 1) : "") + "\", \"scene_token\": \"" + scene_tok + "\"}";
  }
  sample += "\n]";
  std::string sensor = "[";
  std::string cs = "[";
  for (size_t c = 0; c < ch.size(); ++c) {
    bool cam = c < 6;
    sensor += std::string(c ? ",\n" : "\n") + "{\"token\": \"sensor_" + ch[c] + "\", \"channel\": \"" + ch[c] +
              "\", \"modality\": \"" + (cam ? "camera" : "lidar") + "\"}";
    Eigen::Isometry3d s2e = fixture_sensor2ego(static_cast<int>(c));
    std::string k = "[]";
    if (cam) k = "[[1000.0, 0.0, 800.0], [0.0, 1000.0, 450.0], [0.0, 0.0, 1.0]]";
    cs += std::string(c ? ",\n" : "\n") + "{\"token\": \"cs_" + ch[c] + "\", \"sensor_token\": \"sensor_" + ch[c] +
          "\", \"translation\": " + fmt_vec(s2e.translation()) + ", \"rotation\": " + fmt_quat(s2e.linear()) +
          ", \"camera_intrinsic\": " + k + "}";
  }
  sensor += "\n]";
  if (defect == "bad_json") sensor = sensor.substr(0, sensor.size() / 2);
  cs += "\n]";
  std::string sd = "[", ep = "[";
  bool first = true;
  for (int f = 0; f < n; ++f) {
    // LiDAR first so that record 0 of ego_pose.json is ep0_LIDAR_TOP
    for (int c : {6, 0, 1, 2, 3, 4, 5}) {
      double ff = c == 6 ? f : f + 0.02 * (c + 1);
      std::string tok = "sd" + std::to_string(f) + "_" + ch[c];
      std::string ept = "ep" + std::to_string(f) + "_" + ch[c];
      long long ts = 1000000000000LL + static_cast<long long>(std::llround(500000.0 * ff));
      std::string fname = (c == 6 ? "samples/LIDAR_TOP/" : "samples/" + ch[c] + "/") + tok +
                          (c == 6 ? ".pcd.bin" : ".jpg");
      std::string sep = first ? "\n" : ",\n";
      std::string ept_ref = (defect == "dangling_pose" && f == 0 && c == 6) ? "missing" : ept;
      sd += sep + "{\"token\": \"" + tok + "\", \"sample_token\": \"s" + std::to_string(f) +
            "\", \"ego_pose_token\": \"" + ept_ref + "\", \"calibrated_sensor_token\": \"cs_" + ch[c] +
            "\", \"timestamp\": " + std::to_string(ts) + ", \"fileformat\": \"" + (c == 6 ? "pcd" : "jpg") +
            "\", \"is_key_frame\": true, \"height\": " + (c == 6 ? "0" : "900") + ", \"width\": " +
            (c == 6 ? "0" : "1600") + ", \"filename\": \"" + fname + "\", \"prev\": \"\", \"next\": \"\"}";
      Eigen::Isometry3d p = fixture_ego_pose(ff);
      std::string tr = (defect == "nan_pose" && f == 0 && c == 6) ? "[NaN, 0.0, 0.0]" : fmt_vec(p.translation());
      ep += sep + "{\"token\": \"" + ept + "\", \"timestamp\": " + std::to_string(ts) + ", \"rotation\": " +
            fmt_quat(p.linear(), f == 0 && c == 6 ? 2.0 : 1.0) + ", \"translation\": " + tr + "}";
      first = false;
    }
    // a sweep (not a key frame), with its own pose
    std::string sw = "sweep" + std::to_string(f);
    sd += ",\n{\"token\": \"" + sw + "\", \"sample_token\": \"s" + std::to_string(f) + "\", \"ego_pose_token\": \"ep_" +
          sw + "\", \"calibrated_sensor_token\": \"cs_LIDAR_TOP\", \"timestamp\": 1, \"fileformat\": \"pcd\", " +
          "\"is_key_frame\": false, \"height\": 0, \"width\": 0, \"filename\": \"sweeps/x.bin\", \"prev\": \"\", " +
          "\"next\": \"\"}";
    ep += ",\n{\"token\": \"ep_" + sw + "\", \"timestamp\": 1, \"rotation\": [1, 0, 0, 0], \"translation\": [0, 0, 0]}";
  }
  sd += "\n]";
  ep += "\n]";
  std::string category =
      "[{\"token\": \"cat_car\", \"name\": \"vehicle.car\", \"description\": \"\"},"
      " {\"token\": \"cat_ped\", \"name\": \"human.pedestrian.adult\", \"description\": \"\"},"
      " {\"token\": \"cat_bar\", \"name\": \"movable_object.barrier\", \"description\": \"\"}]";
  std::string instance =
      "[{\"token\": \"inst_car\", \"category_token\": \"cat_car\"}, {\"token\": \"inst_ped\", \"category_token\": "
      "\"cat_ped\"}, {\"token\": \"inst_bar\", \"category_token\": \"cat_bar\"}]";
  std::string ann = "[";
  for (int f = 0; f < n; ++f) {
    // car 10 m ahead of the LiDAR-frame ego pose, pedestrian 5 m to the left, barrier behind
    Eigen::Isometry3d p = fixture_ego_pose(f);
    const char* inst[3] = {"inst_car", "inst_ped", "inst_bar"};
    Eigen::Vector3d local[3] = {{10, 0, 0.8}, {0, 5, 0.9}, {-8, 0, 0.5}};
    Eigen::Vector3d size[3] = {{1.9, 4.5, 1.6}, {0.6, 0.7, 1.8}, {0.5, 2.0, 1.0}};
    for (int o = 0; o < 3; ++o) {
      ann += std::string(f || o ? ",\n" : "\n") + "{\"token\": \"ann" + std::to_string(f) + "_" + std::to_string(o) +
             "\", \"sample_token\": \"s" + std::to_string(f) + "\", \"instance_token\": \"" + inst[o] +
             "\", \"visibility_token\": \"4\", \"attribute_tokens\": [], \"translation\": " + fmt_vec(p * local[o]) +
             ", \"size\": " + fmt_vec(size[o]) + ", \"rotation\": " + fmt_quat(p.linear()) +
             ", \"prev\": \"\", \"next\": \"\", \"num_lidar_pts\": 10, \"num_radar_pts\": 0}";
    }
  }
  ann += "\n]";
  write_file(dir + "/scene.json", scene);
  write_file(dir + "/sample.json", sample);
  write_file(dir + "/sensor.json", sensor);
  write_file(dir + "/calibrated_sensor.json", cs);
  write_file(dir + "/sample_data.json", sd);
  write_file(dir + "/ego_pose.json", ep);
  write_file(dir + "/category.json", category);
  write_file(dir + "/instance.json", instance);
  write_file(dir + "/sample_annotation.json", ann);
}

/// The DataError message of loading the tables at `root` (version v1.0-synth), "(no error)" when they load.
inline std::string tables_load_error(const std::string& root) {
  return error_of<DataError>([&] { NuScenesTables::load(root, "v1.0-synth"); }, "(no error)");
}

}  // namespace sw::test
