// libFuzzer target: the JSON reader (src/io/json.cpp) and the nuScenes table loader
// (src/data/nuscenes_tables.cpp). Every input must load or throw sw::DataError; crashes, sanitizer reports and
// hangs are findings. Build: cmake -DSW_FUZZ=ON with clang (docs/development.md, "Fuzzing").
//
// Input: byte 0 picks one of the nine tables of a small valid version folder (one scene of 3 key frames,
// 6 cameras + LIDAR_TOP, one annotation); the rest replaces that table's file, then the folder is loaded.
// The same bytes also go through json::Document and the streaming reader directly.
#include <unistd.h>

#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <string>
#include <vector>

#include "core/error.h"
#include "io/json.h"
#include "data/nuscenes_tables.h"

namespace {

namespace fs = std::filesystem;

const char* kTables[] = {"scene", "sample", "sample_data", "ego_pose", "calibrated_sensor",
                         "sensor", "sample_annotation", "instance", "category"};
constexpr int kNumTables = 9;

std::string rec_list(const std::vector<std::string>& r) {
  std::string s = "[\n";
  for (size_t i = 0; i < r.size(); ++i) s += (i ? ",\n" : "") + r[i];
  return s + "\n]";
}

std::vector<std::string> valid_tables() {
  const std::vector<std::string> ch = {"CAM_FRONT", "CAM_FRONT_RIGHT", "CAM_FRONT_LEFT", "CAM_BACK",
                                       "CAM_BACK_LEFT", "CAM_BACK_RIGHT", "LIDAR_TOP"};
  std::vector<std::string> out(kNumTables);
  out[0] = rec_list({R"({"token": "sc0", "log_token": "l0", "nbr_samples": 3, "first_sample_token": "s0",)"
                     R"( "last_sample_token": "s2", "name": "scene-0001", "description": "fuzz"})"});
  std::vector<std::string> samples, sd, ep, cs, sensors;
  for (int f = 0; f < 3; ++f)
    samples.push_back("{\"token\": \"s" + std::to_string(f) + "\", \"timestamp\": " + std::to_string(1000000 + f * 500000) +
                      ", \"prev\": \"" + (f ? "s" + std::to_string(f - 1) : "") + "\", \"next\": \"" +
                      (f < 2 ? "s" + std::to_string(f + 1) : "") + "\", \"scene_token\": \"sc0\"}");
  for (size_t c = 0; c < ch.size(); ++c) {
    const std::string cn = std::to_string(c);
    sensors.push_back("{\"token\": \"se" + cn + "\", \"channel\": \"" + ch[c] + "\", \"modality\": \"camera\"}");
    cs.push_back("{\"token\": \"cs" + cn + "\", \"sensor_token\": \"se" + cn +
                 "\", \"translation\": [1.0, 0.0, 1.5], \"rotation\": [0.5, -0.5, 0.5, -0.5], \"camera_intrinsic\": " +
                 (c < 6 ? "[[1000.0, 0.0, 800.0], [0.0, 1000.0, 450.0], [0.0, 0.0, 1.0]]" : "[]") + "}");
    for (int f = 0; f < 3; ++f) {
      const std::string t = "sd" + cn + "_" + std::to_string(f);
      sd.push_back("{\"token\": \"" + t + "\", \"sample_token\": \"s" + std::to_string(f) + "\", \"ego_pose_token\": \"" +
                   t + "\", \"calibrated_sensor_token\": \"cs" + cn + "\", \"timestamp\": " +
                   std::to_string(1000000 + f * 500000) + ", \"fileformat\": \"jpg\", \"is_key_frame\": true, "
                   "\"height\": 900, \"width\": 1600, \"filename\": \"samples/x/" + t + ".jpg\", \"prev\": \"\", \"next\": \"\"}");
      ep.push_back("{\"token\": \"" + t + "\", \"timestamp\": " + std::to_string(1000000 + f * 500000) +
                   ", \"rotation\": [1.0, 0.0, 0.0, 0.0], \"translation\": [" + std::to_string(2 * f) + ".0, 0.0, 0.0]}");
    }
  }
  sd.push_back(R"({"token": "sweep", "sample_token": "s0", "ego_pose_token": "sweep", "calibrated_sensor_token": "cs0",)"
               R"( "timestamp": 1100000, "fileformat": "jpg", "is_key_frame": false, "height": 900, "width": 1600,)"
               R"( "filename": "sweeps/x.jpg", "prev": "", "next": ""})");
  ep.push_back(R"({"token": "sweep", "timestamp": 1100000, "rotation": [1, 0, 0, 0], "translation": [0.2, 0, 0]})");
  out[1] = rec_list(samples);
  out[2] = rec_list(sd);
  out[3] = rec_list(ep);
  out[4] = rec_list(cs);
  out[5] = rec_list(sensors);
  out[6] = rec_list({R"({"token": "a0", "sample_token": "s1", "instance_token": "i0", "visibility_token": "4",)"
                     R"( "attribute_tokens": [], "translation": [5.0, 1.0, 0.8], "size": [1.9, 4.5, 1.6],)"
                     R"( "rotation": [1.0, 0.0, 0.0, 0.0], "prev": "", "next": "", "num_lidar_pts": 10,)"
                     R"( "num_radar_pts": 0})"});
  out[7] = rec_list({R"({"token": "i0", "category_token": "c0", "nbr_annotations": 1,)"
                     R"( "first_annotation_token": "a0", "last_annotation_token": "a0"})"});
  out[8] = rec_list({R"({"token": "c0", "name": "vehicle.car", "description": "car", "index": 17})"});
  return out;
}

struct Folder {
  std::string root, dir;
  std::vector<std::string> tables = valid_tables();
  Folder() {
    const char* base = access("/dev/shm", W_OK) == 0 ? "/dev/shm" : "/tmp";
    root = std::string(base) + "/sw_fuzz_tables_" + std::to_string(getpid());
    dir = root + "/v1.0-fuzz";
    fs::create_directories(dir);
    for (int i = 0; i < kNumTables; ++i) write(i, tables[static_cast<size_t>(i)]);
    sw::NuScenesTables::load(root, "v1.0-fuzz");  // the base set must be valid
  }
  void write(int i, const std::string& text) const {
    FILE* f = std::fopen((dir + "/" + kTables[i] + ".json").c_str(), "wb");
    if (!f) return;
    std::fwrite(text.data(), 1, text.size(), f);
    std::fclose(f);
  }
};

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size == 0) return 0;
  static Folder folder;
  const int which = data[0] % kNumTables;
  const std::string text(reinterpret_cast<const char*>(data + 1), size - 1);
  try {
    sw::json::Document d = sw::json::Document::from_string(text, "fuzz.json");
    (void)d.root();
  } catch (const sw::DataError&) {
  }
  try {
    size_t n = 0;
    sw::json::for_each_element_view(text, "fuzz.json", [&](const sw::json::Value& v, size_t i) {
      if (i != n++) __builtin_trap();
      (void)v.find("token");
    });
  } catch (const sw::DataError&) {
  }
  folder.write(which, text);
  try {
    sw::NuScenesTables t = sw::NuScenesTables::load(folder.root, "v1.0-fuzz");
    // a loaded index must be internally consistent
    for (const auto& s : t.samples)
      if (s.scene < 0 || s.scene >= static_cast<int32_t>(t.scenes.size()) || s.frame_idx < 0) __builtin_trap();
    for (const auto& sd : t.sample_data)
      if (sd.ego_pose < 0 || sd.ego_pose >= static_cast<int32_t>(t.ego_poses.size())) __builtin_trap();
  } catch (const sw::DataError&) {
  }
  folder.write(which, folder.tables[static_cast<size_t>(which)]);
  return 0;
}
