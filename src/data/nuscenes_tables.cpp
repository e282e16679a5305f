// nuScenes v1.0 JSON tables -> linked index (spec data-eval §1.3). See nuscenes_tables.h.
#include "data/nuscenes_tables.h"

#include <cmath>
#include <deque>
#include <filesystem>
#include <string_view>

#include <spdlog/spdlog.h>

#include "core/error.h"
#include "core/strings.h"
#include "io/json.h"

namespace sw {

namespace fs = std::filesystem;

Eigen::Matrix4d Pose::matrix() const {
  Eigen::Matrix4d m = Eigen::Matrix4d::Identity();
  m.topLeftCorner<3, 3>() = rotation.toRotationMatrix();
  m.topRightCorner<3, 1>() = translation;
  return m;
}

namespace {

/// Field access on one record with errors naming file, record index and token.
struct Rec {
  const std::string& file;
  size_t index;
  const json::Value& v;
  std::string_view token;  ///< view into the record (valid during the streaming callback)

  Rec(const std::string& f, size_t i, const json::Value& val) : file(f), index(i), v(val) {
    if (v.type != json::Type::Object)
      SW_THROW(DataError, file, ": record ", index, " is a JSON ", json::type_name(v.type), ", expected an object");
    const json::Value* t = v.find("token");
    if (!t || t->type != json::Type::String)
      SW_THROW(DataError, file, ": record ", index, " has no string field 'token'");
    token = t->str;
  }
  [[noreturn]] void fail(const std::string& what) const {
    SW_THROW(DataError, file, ": record ", index, " (token ", token, "): ", what);
  }
  const json::Value& field(const char* key, json::Type t) const {
    const json::Value* f = v.find(key);
    if (!f) fail(detail::cat("missing field '", key, "'"));
    if (f->type != t)
      fail(detail::cat("field '", key, "' is a ", json::type_name(f->type), ", expected a ", json::type_name(t)));
    return *f;
  }
  bool has(const char* key) const { return v.find(key) != nullptr; }
  std::string str(const char* key) const { return std::string(field(key, json::Type::String).str); }
  std::string str_or(const char* key, const std::string& dflt) const {
    const json::Value* f = v.find(key);
    return (f && f->type == json::Type::String) ? std::string(f->str) : dflt;
  }
  double num(const char* key) const { return field(key, json::Type::Number).number; }
  int64_t integer(const char* key) const {
    double d = num(key);
    if (!std::isfinite(d) || std::floor(d) != d) fail(detail::cat("field '", key, "' = ", d, " is not an integer"));
    return static_cast<int64_t>(d);
  }
  int64_t integer_or(const char* key, int64_t dflt) const { return has(key) ? integer(key) : dflt; }
  bool boolean(const char* key) const { return field(key, json::Type::Bool).boolean; }
  std::vector<double> numbers(const char* key, size_t n) const {
    const json::Value& a = field(key, json::Type::Array);
    if (a.items.size() != n) fail(detail::cat("field '", key, "' has ", a.items.size(), " values, expected ", n));
    std::vector<double> out(n);
    for (size_t i = 0; i < n; ++i) {
      if (a.items[i].type != json::Type::Number) fail(detail::cat("field '", key, "'[", i, "] is not a number"));
      out[i] = a.items[i].number;
    }
    return out;
  }
  Eigen::Vector3d vec3(const char* key) const {
    auto d = numbers(key, 3);
    Eigen::Vector3d out(d[0], d[1], d[2]);
    if (!out.allFinite()) fail(detail::cat("field '", key, "' is not finite: [", d[0], ", ", d[1], ", ", d[2], "]"));
    return out;
  }
  /// Quaternion stored as [w, x, y, z]; normalised (as pyquaternion does).
  Eigen::Quaterniond quat(const char* key) const {
    auto d = numbers(key, 4);
    Eigen::Quaterniond q(d[0], d[1], d[2], d[3]);
    double n = q.norm();
    if (!std::isfinite(n) || n < 1e-12)
      fail(detail::cat("field '", key, "' is not a valid quaternion: [", d[0], ", ", d[1], ", ", d[2], ", ", d[3], "]"));
    q.coeffs() /= n;
    return q;
  }
};

template <class T>
void add_token(std::unordered_map<std::string, int32_t>& idx, const Rec& r, int32_t i) {
  if (!idx.emplace(std::string(r.token), i).second) r.fail("duplicate token");
}

int32_t resolve(const std::unordered_map<std::string, int32_t>& idx, const Rec& r, const char* key,
                const char* table, bool allow_empty = false) {
  std::string tok = r.str(key);
  if (tok.empty() && allow_empty) return -1;
  auto it = idx.find(tok);
  if (it == idx.end()) r.fail(detail::cat("field '", key, "' = '", tok, "' is not a token of ", table, ".json"));
  return it->second;
}

std::string table_path(const std::string& dir, const char* name, bool required) {
  std::string p = (fs::path(dir) / (std::string(name) + ".json")).string();
  if (!fs::exists(p)) {
    if (required) SW_THROW(DataError, p, ": required nuScenes table is missing");
    return "";
  }
  return p;
}

}  // namespace

/// NuScenesTables::load() table by table, in dependency order; the indices of one table that later tables resolve
/// their tokens against live here until the load returns.
class NuScenesTablesReader {
 public:
  NuScenesTablesReader(NuScenesTables& t, std::string dir) : t(t), dir(std::move(dir)) {}
  void scenes();
  void samples();
  void link_scenes();
  void sensors();
  void sample_data();
  void ego_poses();
  void key_frames_by_channel();
  void annotations();
  void logs();

 private:
  NuScenesTables& t;
  const std::string dir;
  std::vector<std::string> scene_first;  // scene index -> first sample token (resolved by link_scenes)
  std::string scene_file, sample_file, sd_file;
  std::unordered_map<std::string, int32_t> sensor_idx, cs_idx;
  std::unordered_map<std::string, int32_t> pose_needed;  // ego_pose token -> slot
  std::vector<std::string> pose_first_user;              // slot -> a sample_data token using it
  // the same ego_pose tokens, looked up without building a std::string for each of the ~2.6 M ego_pose records
  std::deque<std::string> pose_keys;  // stable addresses for the views
  std::unordered_map<std::string_view, int32_t> pose_by_view;
};

void NuScenesTablesReader::scenes() {
  scene_file = table_path(dir, "scene", true);
  json::for_each_element(scene_file, [&](const json::Value& v, size_t i) {
    Rec r(scene_file, i, v);
    NuScene s;
    s.token = std::string(r.token);
    s.name = r.str("name");
    s.log_token = r.str_or("log_token", "");
    s.description = r.str_or("description", "");
    s.nbr_samples = r.integer("nbr_samples");
    scene_first.push_back(r.str("first_sample_token"));
    add_token<NuScene>(t.scene_idx_, r, static_cast<int32_t>(t.scenes.size()));
    if (!t.scene_name_idx_.emplace(s.name, static_cast<int32_t>(t.scenes.size())).second)
      r.fail(detail::cat("duplicate scene name '", s.name, "'"));
    t.scenes.push_back(std::move(s));
  });
}

void NuScenesTablesReader::samples() {
  sample_file = table_path(dir, "sample", true);
  std::vector<std::pair<std::string, std::string>> links;  // (prev, next) tokens
  json::for_each_element(sample_file, [&](const json::Value& v, size_t i) {
    Rec r(sample_file, i, v);
    NuSample s;
    s.token = std::string(r.token);
    s.timestamp = r.integer("timestamp");
    s.scene = resolve(t.scene_idx_, r, "scene_token", "scene");
    links.emplace_back(r.str("prev"), r.str("next"));
    add_token<NuSample>(t.sample_idx_, r, static_cast<int32_t>(t.samples.size()));
    t.samples.push_back(std::move(s));
  });
  for (size_t i = 0; i < t.samples.size(); ++i) {
    for (int k = 0; k < 2; ++k) {
      const std::string& tok = k == 0 ? links[i].first : links[i].second;
      if (tok.empty()) continue;
      auto it = t.sample_idx_.find(tok);
      if (it == t.sample_idx_.end())
        SW_THROW(DataError, sample_file, ": sample ", t.samples[i].token, ": field '", k == 0 ? "prev" : "next",
                 "' = '", tok, "' is not a token of sample.json");
      (k == 0 ? t.samples[i].prev : t.samples[i].next) = it->second;
    }
  }
}

void NuScenesTablesReader::link_scenes() {  // scene linked lists -> frame_idx
  for (size_t si = 0; si < t.scenes.size(); ++si) {
    NuScene& sc = t.scenes[si];
    auto it = t.sample_idx_.find(scene_first[si]);
    if (it == t.sample_idx_.end())
      SW_THROW(DataError, scene_file, ": scene ", sc.token, " (", sc.name, "): first_sample_token '", scene_first[si],
               "' is not a token of sample.json");
    int32_t cur = it->second, prev = -1;
    while (cur >= 0) {
      NuSample& s = t.samples[cur];
      if (s.scene != static_cast<int32_t>(si))
        SW_THROW(DataError, sample_file, ": sample ", s.token, " is linked from scene ", sc.name,
                 " but its scene_token is ", t.scenes[s.scene].token);
      if (s.frame_idx >= 0 || s.prev != prev)
        SW_THROW(DataError, sample_file, ": sample ", s.token, ": broken prev/next linked list in scene ", sc.name);
      s.frame_idx = static_cast<int32_t>(sc.samples.size());
      sc.samples.push_back(cur);
      prev = cur;
      cur = s.next;
    }
    if (static_cast<int64_t>(sc.samples.size()) != sc.nbr_samples)
      SW_THROW(DataError, scene_file, ": scene ", sc.token, " (", sc.name, "): nbr_samples = ", sc.nbr_samples,
               " but its linked list has ", sc.samples.size(), " samples");
  }
  for (const NuSample& s : t.samples)
    if (s.frame_idx < 0)
      SW_THROW(DataError, sample_file, ": sample ", s.token, " is not reachable from its scene's first_sample_token");
}

void NuScenesTablesReader::sensors() {
  const std::string sensor_file = table_path(dir, "sensor", true);
  json::for_each_element(sensor_file, [&](const json::Value& v, size_t i) {
    Rec r(sensor_file, i, v);
    add_token<NuSensor>(sensor_idx, r, static_cast<int32_t>(t.sensors.size()));
    t.sensors.push_back({std::string(r.token), r.str("channel"), r.str_or("modality", "")});
  });
  const std::string cs_file = table_path(dir, "calibrated_sensor", true);
  json::for_each_element(cs_file, [&](const json::Value& v, size_t i) {
    Rec r(cs_file, i, v);
    NuCalibratedSensor c;
    c.token = std::string(r.token);
    c.sensor = resolve(sensor_idx, r, "sensor_token", "sensor");
    c.sensor2ego.translation = r.vec3("translation");
    c.sensor2ego.rotation = r.quat("rotation");
    const json::Value* k = v.find("camera_intrinsic");
    if (k && k->type == json::Type::Array && !k->items.empty()) {
      if (k->items.size() != 3) r.fail("field 'camera_intrinsic' must be empty or 3x3");
      for (int a = 0; a < 3; ++a) {
        const json::Value& row = k->items[a];
        if (row.type != json::Type::Array || row.items.size() != 3) r.fail("field 'camera_intrinsic' must be 3x3");
        for (int b = 0; b < 3; ++b) {
          if (row.items[b].type != json::Type::Number || !std::isfinite(row.items[b].number))
            r.fail("field 'camera_intrinsic' has a non-finite or non-number entry");
          c.intrinsic(a, b) = row.items[b].number;
        }
      }
      c.has_intrinsic = true;
    }
    add_token<NuCalibratedSensor>(cs_idx, r, static_cast<int32_t>(t.calibrated_sensors.size()));
    t.calibrated_sensors.push_back(std::move(c));
  });
}

void NuScenesTablesReader::sample_data() {  // key frames only
  sd_file = table_path(dir, "sample_data", true);
  std::unordered_map<std::string, int32_t> sd_idx;
  t.sample_data_records_total = json::for_each_element(sd_file, [&](const json::Value& v, size_t i) {
    Rec r(sd_file, i, v);
    if (!r.boolean("is_key_frame")) return;
    NuSampleData d;
    d.token = std::string(r.token);
    d.filename = r.str("filename");
    d.timestamp = r.integer("timestamp");
    d.width = static_cast<int32_t>(r.integer_or("width", 0));
    d.height = static_cast<int32_t>(r.integer_or("height", 0));
    d.sample = resolve(t.sample_idx_, r, "sample_token", "sample");
    d.calibrated_sensor = resolve(cs_idx, r, "calibrated_sensor_token", "calibrated_sensor");
    std::string pt = r.str("ego_pose_token");
    auto ins = pose_needed.emplace(pt, static_cast<int32_t>(pose_needed.size()));
    if (ins.second) {
      pose_first_user.push_back(d.token);
      pose_keys.push_back(pt);
      pose_by_view.emplace(std::string_view(pose_keys.back()), ins.first->second);
    }
    d.ego_pose = ins.first->second;
    add_token<NuSampleData>(sd_idx, r, static_cast<int32_t>(t.sample_data.size()));
    t.sample_data.push_back(std::move(d));
  });
}

void NuScenesTablesReader::ego_poses() {  // only those referenced
  const std::string pose_file = table_path(dir, "ego_pose", true);
  t.ego_poses.resize(pose_needed.size());
  std::vector<char> found(pose_needed.size(), 0);
  t.ego_pose_records_total = json::for_each_element(pose_file, [&](const json::Value& v, size_t i) {
    const json::Value* tok = v.type == json::Type::Object ? v.find("token") : nullptr;
    if (tok && tok->type == json::Type::String) {
      auto it = pose_by_view.find(tok->str);
      if (it == pose_by_view.end()) return;  // a sweep's pose: not needed
      Rec r(pose_file, i, v);
      int32_t slot = it->second;
      if (found[slot]) r.fail("duplicate token");
      found[slot] = 1;
      NuEgoPose& p = t.ego_poses[slot];
      p.token = std::string(r.token);
      p.timestamp = r.integer("timestamp");
      p.ego2global.translation = r.vec3("translation");
      p.ego2global.rotation = r.quat("rotation");
    } else {
      Rec r(pose_file, i, v);  // throws the "no token" error
    }
  });
  for (const auto& kv : pose_needed)
    if (!found[kv.second])
      SW_THROW(DataError, sd_file, ": sample_data ", pose_first_user[kv.second], ": ego_pose_token '", kv.first,
               "' is not a token of ego_pose.json");
}

void NuScenesTablesReader::key_frames_by_channel() {  // reverse index sample.data[channel]
  for (size_t i = 0; i < t.sample_data.size(); ++i) {
    const NuSampleData& d = t.sample_data[i];
    int32_t sensor = t.calibrated_sensors[d.calibrated_sensor].sensor;
    NuSample& s = t.samples[d.sample];
    for (const auto& e : s.data)
      if (e.first == sensor)
        SW_THROW(DataError, sd_file, ": sample_data ", d.token, ": sample ", s.token, " already has a key frame for ",
                 t.sensors[sensor].channel, " (", t.sample_data[e.second].token, ")");
    s.data.emplace_back(sensor, static_cast<int32_t>(i));
  }
}

void NuScenesTablesReader::annotations() {  // optional tables
  std::string cat_file = table_path(dir, "category", false);
  std::string inst_file = table_path(dir, "instance", false);
  std::string ann_file = table_path(dir, "sample_annotation", false);
  if (ann_file.empty()) return;
  if (cat_file.empty()) SW_THROW(DataError, dir, "/category.json: missing (sample_annotation.json needs it)");
  if (inst_file.empty()) SW_THROW(DataError, dir, "/instance.json: missing (sample_annotation.json needs it)");
  std::unordered_map<std::string, int32_t> cat_idx, inst_idx, ann_idx;
  json::for_each_element(cat_file, [&](const json::Value& v, size_t i) {
    Rec r(cat_file, i, v);
    add_token<NuCategory>(cat_idx, r, static_cast<int32_t>(t.categories.size()));
    t.categories.push_back({std::string(r.token), r.str("name")});
  });
  json::for_each_element(inst_file, [&](const json::Value& v, size_t i) {
    Rec r(inst_file, i, v);
    add_token<NuInstance>(inst_idx, r, static_cast<int32_t>(t.instances.size()));
    t.instances.push_back({std::string(r.token), resolve(cat_idx, r, "category_token", "category")});
  });
  json::for_each_element(ann_file, [&](const json::Value& v, size_t i) {
    Rec r(ann_file, i, v);
    NuAnnotation a;
    a.token = std::string(r.token);
    a.sample = resolve(t.sample_idx_, r, "sample_token", "sample");
    a.instance = resolve(inst_idx, r, "instance_token", "instance");
    a.translation = r.vec3("translation");
    a.size = r.vec3("size");
    a.rotation = r.quat("rotation");
    a.num_lidar_pts = r.integer_or("num_lidar_pts", 0);
    a.num_radar_pts = r.integer_or("num_radar_pts", 0);
    a.visibility_token = r.str_or("visibility_token", "");
    add_token<NuAnnotation>(ann_idx, r, static_cast<int32_t>(t.annotations.size()));
    t.samples[a.sample].anns.push_back(static_cast<int32_t>(t.annotations.size()));
    t.annotations.push_back(std::move(a));
  });
}

void NuScenesTablesReader::logs() {
  std::string log_file = table_path(dir, "log", false);
  if (log_file.empty()) return;
  json::for_each_element(log_file, [&](const json::Value& v, size_t i) {
    Rec r(log_file, i, v);
    t.logs.push_back({std::string(r.token), r.str_or("location", "")});
  });
}

NuScenesTables NuScenesTables::load(const std::string& dataroot, const std::string& version,
                                    const NuScenesLoadOptions& opts) {
  NuScenesTables t;
  t.dataroot = dataroot;
  t.version = version;
  const std::string dir = (fs::path(dataroot) / version).string();
  if (!fs::is_directory(dir))
    SW_THROW(DataError, dir, ": nuScenes table folder not found (data.dataroot='", dataroot, "', data.version='",
             version, "')");
  NuScenesTablesReader reader(t, dir);
  reader.scenes();
  reader.samples();
  reader.link_scenes();
  reader.sensors();
  reader.sample_data();
  reader.ego_poses();
  reader.key_frames_by_channel();
  if (opts.annotations) reader.annotations();
  reader.logs();
  spdlog::debug("nuScenes {}: {} scenes, {} samples, {} key-frame sample_data of {}, {} annotations", dir,
                t.scenes.size(), t.samples.size(), t.sample_data.size(), t.sample_data_records_total,
                t.annotations.size());
  return t;
}

int32_t NuScenesTables::find_scene(const std::string& token) const {
  auto it = scene_idx_.find(token);
  return it == scene_idx_.end() ? -1 : it->second;
}

int32_t NuScenesTables::find_scene_by_name(const std::string& name) const {
  auto it = scene_name_idx_.find(name);
  return it == scene_name_idx_.end() ? -1 : it->second;
}

int32_t NuScenesTables::find_sample(const std::string& token) const {
  auto it = sample_idx_.find(token);
  return it == sample_idx_.end() ? -1 : it->second;
}

int32_t NuScenesTables::sample_index(const std::string& token) const {
  int32_t i = find_sample(token);
  if (i < 0) {
    std::string hint;
    if (samples.size() <= 100000) {
      std::vector<std::string> all;
      all.reserve(samples.size());
      for (const auto& s : samples) all.push_back(s.token);
      std::string m = closest_match(token, all);
      if (!m.empty()) hint = " (did you mean " + m + "?)";
    }
    SW_THROW(DataError, dataroot, "/", version, "/sample.json: no sample with token '", token, "'", hint);
  }
  return i;
}

int32_t NuScenesTables::find_sensor_channel(const std::string& channel) const {
  for (size_t i = 0; i < sensors.size(); ++i)
    if (sensors[i].channel == channel) return static_cast<int32_t>(i);
  return -1;
}

const NuSampleData& NuScenesTables::key_frame(int32_t sample, const std::string& channel) const {
  const NuSample& s = samples.at(sample);
  for (const auto& e : s.data)
    if (sensors[e.first].channel == channel) return sample_data[e.second];
  SW_THROW(DataError, dataroot, "/", version, "/sample_data.json: sample ", s.token, " has no key-frame ", channel,
           " sample_data");
}

const std::string& NuScenesTables::channel_of(const NuSampleData& sd) const {
  return sensors[calibrated_sensors[sd.calibrated_sensor].sensor].channel;
}

void NuScenesTables::rebuild_lookups() {
  scene_idx_.clear();
  sample_idx_.clear();
  scene_name_idx_.clear();
  for (size_t i = 0; i < scenes.size(); ++i) {
    scene_idx_.emplace(scenes[i].token, static_cast<int32_t>(i));
    scene_name_idx_.emplace(scenes[i].name, static_cast<int32_t>(i));
  }
  for (size_t i = 0; i < samples.size(); ++i) sample_idx_.emplace(samples[i].token, static_cast<int32_t>(i));
}

const std::string& NuScenesTables::category_of(const NuAnnotation& a) const {
  return categories[instances[a.instance].category].name;
}

}  // namespace sw
