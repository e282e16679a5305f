// Binary cache of the nuScenes table index (see index_cache.h).
#include "data/index_cache.h"

#include <spdlog/spdlog.h>

#include <algorithm>
#include <cstring>
#include <filesystem>
#include <fstream>

#include "core/error.h"
#include "io/json.h"

namespace sw {

namespace fs = std::filesystem;

namespace {

constexpr char kMagic[8] = {'S', 'W', 'I', 'D', 'X', '0', '0', '1'};

struct Out {
  std::string b;
  template <class T>
  void pod(const T& v) {
    b.append(reinterpret_cast<const char*>(&v), sizeof(T));
  }
  void str(const std::string& s) {
    pod<uint64_t>(s.size());
    b += s;
  }
  void pose(const Pose& p) {
    for (int i = 0; i < 4; ++i) pod(p.rotation.coeffs()[i]);
    for (int i = 0; i < 3; ++i) pod(p.translation[i]);
  }
  void vec3(const Eigen::Vector3d& v) {
    for (int i = 0; i < 3; ++i) pod(v[i]);
  }
  void ints(const std::vector<int32_t>& v) {
    pod<uint64_t>(v.size());
    for (auto x : v) pod(x);
  }
};

struct In {
  std::string_view b;
  const std::string& path;
  size_t p = 0;
  template <class T>
  T pod() {
    if (p + sizeof(T) > b.size()) SW_THROW(DataError, path, ": truncated index cache");
    T v;
    std::memcpy(&v, b.data() + p, sizeof(T));
    p += sizeof(T);
    return v;
  }
  uint64_t count() {
    uint64_t n = pod<uint64_t>();
    if (n > b.size()) SW_THROW(DataError, path, ": corrupt index cache (count ", n, ")");
    return n;
  }
  std::string str() {
    uint64_t n = count();
    if (p + n > b.size()) SW_THROW(DataError, path, ": truncated index cache");
    std::string s(b.substr(p, n));
    p += n;
    return s;
  }
  Pose pose() {
    Pose r;
    for (int i = 0; i < 4; ++i) r.rotation.coeffs()[i] = pod<double>();
    for (int i = 0; i < 3; ++i) r.translation[i] = pod<double>();
    return r;
  }
  Eigen::Vector3d vec3() {
    Eigen::Vector3d v;
    for (int i = 0; i < 3; ++i) v[i] = pod<double>();
    return v;
  }
  std::vector<int32_t> ints() {
    std::vector<int32_t> v(count());
    for (auto& x : v) x = pod<int32_t>();
    return v;
  }
};

}  // namespace

std::string default_index_cache_path(const std::string& dataroot, const std::string& version) {
  return (fs::path(dataroot) / version / "sw_index.bin").string();
}

std::string tables_stamp(const std::string& dataroot, const std::string& version) {
  std::vector<std::string> parts;
  std::error_code ec;
  for (const auto& e : fs::directory_iterator(fs::path(dataroot) / version, ec)) {
    if (e.path().extension() != ".json") continue;
    auto mtime = fs::last_write_time(e.path(), ec).time_since_epoch().count();
    parts.push_back(e.path().filename().string() + ":" + std::to_string(fs::file_size(e.path(), ec)) + ":" +
                    std::to_string(mtime) + ";");
  }
  std::sort(parts.begin(), parts.end());
  std::string s;
  for (auto& p : parts) s += p;
  return s;
}

void write_index_cache(const NuScenesTables& t, const std::string& path, const std::string& stamp) {
  Out o;
  // one allocation for the whole image (no regrowth copies): an upper bound of the record sizes
  size_t est = 4096 + t.scenes.size() * 256 + t.samples.size() * 160 + t.sample_data.size() * 200 +
               t.ego_poses.size() * 120 + t.calibrated_sensors.size() * 200 + t.annotations.size() * 200;
  for (const auto& s : t.samples) est += s.anns.size() * 4;
  o.b.reserve(est);
  o.b.append(kMagic, 8);
  o.str(stamp);
  o.str(t.dataroot);
  o.str(t.version);
  o.pod<uint64_t>(t.sample_data_records_total);
  o.pod<uint64_t>(t.ego_pose_records_total);
  o.pod<uint64_t>(t.scenes.size());
  for (const auto& s : t.scenes) {
    o.str(s.token), o.str(s.name), o.str(s.log_token), o.str(s.description);
    o.pod(s.nbr_samples);
    o.ints(s.samples);
  }
  o.pod<uint64_t>(t.samples.size());
  for (const auto& s : t.samples) {
    o.str(s.token);
    o.pod(s.timestamp), o.pod(s.scene), o.pod(s.prev), o.pod(s.next), o.pod(s.frame_idx);
    o.pod<uint64_t>(s.data.size());
    for (const auto& d : s.data) o.pod(d.first), o.pod(d.second);
    o.ints(s.anns);
  }
  o.pod<uint64_t>(t.sample_data.size());
  for (const auto& d : t.sample_data) {
    o.str(d.token), o.str(d.filename);
    o.pod(d.sample), o.pod(d.ego_pose), o.pod(d.calibrated_sensor), o.pod(d.timestamp), o.pod(d.width),
        o.pod(d.height);
  }
  o.pod<uint64_t>(t.ego_poses.size());
  for (const auto& e : t.ego_poses) o.str(e.token), o.pod(e.timestamp), o.pose(e.ego2global);
  o.pod<uint64_t>(t.calibrated_sensors.size());
  for (const auto& c : t.calibrated_sensors) {
    o.str(c.token), o.pod(c.sensor), o.pose(c.sensor2ego), o.pod<uint8_t>(c.has_intrinsic);
    for (int i = 0; i < 9; ++i) o.pod(c.intrinsic.data()[i]);
  }
  o.pod<uint64_t>(t.sensors.size());
  for (const auto& s : t.sensors) o.str(s.token), o.str(s.channel), o.str(s.modality);
  o.pod<uint64_t>(t.categories.size());
  for (const auto& c : t.categories) o.str(c.token), o.str(c.name);
  o.pod<uint64_t>(t.instances.size());
  for (const auto& i : t.instances) o.str(i.token), o.pod(i.category);
  o.pod<uint64_t>(t.annotations.size());
  for (const auto& a : t.annotations) {
    o.str(a.token), o.pod(a.sample), o.pod(a.instance), o.vec3(a.translation), o.vec3(a.size);
    for (int i = 0; i < 4; ++i) o.pod(a.rotation.coeffs()[i]);
    o.pod(a.num_lidar_pts), o.pod(a.num_radar_pts), o.str(a.visibility_token);
  }
  o.pod<uint64_t>(t.logs.size());
  for (const auto& l : t.logs) o.str(l.token), o.str(l.location);
  o.b.append(kMagic, 8);
  std::string tmp = path + ".tmp";
  {
    std::ofstream f(tmp, std::ios::binary);
    if (!f) SW_THROW(DataError, tmp, ": cannot write index cache");
    f.write(o.b.data(), static_cast<std::streamsize>(o.b.size()));
    if (!f) SW_THROW(DataError, tmp, ": write failed");
  }
  fs::rename(tmp, path);
}

bool read_index_cache(const std::string& path, const std::string& stamp, NuScenesTables& t) {
  if (!fs::exists(path)) return false;
  json::MappedFile file(path);  // mapped, not copied: the trainval cache is ~300 MB
  const std::string_view b = file.view();
  if (b.size() < 16 || std::memcmp(b.data(), kMagic, 8) != 0 || std::memcmp(b.data() + b.size() - 8, kMagic, 8) != 0)
    SW_THROW(DataError, path, ": not an index cache of this format version (or truncated)");
  In in{b, path, 8};
  if (in.str() != stamp) return false;  // tables changed since the cache was written
  t = NuScenesTables();
  t.dataroot = in.str();
  t.version = in.str();
  t.sample_data_records_total = in.pod<uint64_t>();
  t.ego_pose_records_total = in.pod<uint64_t>();
  t.scenes.resize(in.count());
  for (auto& s : t.scenes) {
    s.token = in.str(), s.name = in.str(), s.log_token = in.str(), s.description = in.str();
    s.nbr_samples = in.pod<int64_t>();
    s.samples = in.ints();
  }
  t.samples.resize(in.count());
  for (auto& s : t.samples) {
    s.token = in.str();
    s.timestamp = in.pod<int64_t>(), s.scene = in.pod<int32_t>(), s.prev = in.pod<int32_t>(),
    s.next = in.pod<int32_t>(), s.frame_idx = in.pod<int32_t>();
    s.data.resize(in.count());
    for (auto& d : s.data) d.first = in.pod<int32_t>(), d.second = in.pod<int32_t>();
    s.anns = in.ints();
  }
  t.sample_data.resize(in.count());
  for (auto& d : t.sample_data) {
    d.token = in.str(), d.filename = in.str();
    d.sample = in.pod<int32_t>(), d.ego_pose = in.pod<int32_t>(), d.calibrated_sensor = in.pod<int32_t>();
    d.timestamp = in.pod<int64_t>(), d.width = in.pod<int32_t>(), d.height = in.pod<int32_t>();
  }
  t.ego_poses.resize(in.count());
  for (auto& e : t.ego_poses) e.token = in.str(), e.timestamp = in.pod<int64_t>(), e.ego2global = in.pose();
  t.calibrated_sensors.resize(in.count());
  for (auto& c : t.calibrated_sensors) {
    c.token = in.str(), c.sensor = in.pod<int32_t>(), c.sensor2ego = in.pose(), c.has_intrinsic = in.pod<uint8_t>();
    for (int i = 0; i < 9; ++i) c.intrinsic.data()[i] = in.pod<double>();
  }
  t.sensors.resize(in.count());
  for (auto& s : t.sensors) s.token = in.str(), s.channel = in.str(), s.modality = in.str();
  t.categories.resize(in.count());
  for (auto& c : t.categories) c.token = in.str(), c.name = in.str();
  t.instances.resize(in.count());
  for (auto& i : t.instances) i.token = in.str(), i.category = in.pod<int32_t>();
  t.annotations.resize(in.count());
  for (auto& a : t.annotations) {
    a.token = in.str(), a.sample = in.pod<int32_t>(), a.instance = in.pod<int32_t>();
    a.translation = in.vec3(), a.size = in.vec3();
    for (int i = 0; i < 4; ++i) a.rotation.coeffs()[i] = in.pod<double>();
    a.num_lidar_pts = in.pod<int64_t>(), a.num_radar_pts = in.pod<int64_t>(), a.visibility_token = in.str();
  }
  t.logs.resize(in.count());
  for (auto& l : t.logs) l.token = in.str(), l.location = in.str();
  if (in.p + 8 != b.size()) SW_THROW(DataError, path, ": corrupt index cache (", b.size() - in.p - 8, " stray bytes)");
  t.rebuild_lookups();
  return true;
}

NuScenesTables load_tables_cached(const std::string& dataroot, const std::string& version, bool use_cache,
                                  const std::string& cache_path, bool* from_cache) {
  if (from_cache) *from_cache = false;
  if (!use_cache) return NuScenesTables::load(dataroot, version);
  const std::string path = cache_path.empty() ? default_index_cache_path(dataroot, version) : cache_path;
  const std::string stamp = tables_stamp(dataroot, version);
  NuScenesTables t;
  try {
    if (read_index_cache(path, stamp, t)) {
      if (from_cache) *from_cache = true;
      t.dataroot = dataroot;  // the folder may have been moved since
      return t;
    }
  } catch (const DataError& e) {
    spdlog::warn("ignoring the index cache: {}", e.what());
  }
  t = NuScenesTables::load(dataroot, version);
  try {
    write_index_cache(t, path, stamp);
  } catch (const std::exception& e) {
    spdlog::warn("could not write the index cache {}: {}", path, e.what());
  }
  return t;
}

}  // namespace sw
