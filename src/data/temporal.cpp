// Temporal sample construction (see temporal.h; docs/data-eval.md §1.3 and §2).
#include "data/temporal.h"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <sstream>

#include "core/error.h"

namespace sw {

namespace {

Eigen::Matrix4d rigid_inverse(const Eigen::Matrix4d& m) {
  Eigen::Matrix4d r = Eigen::Matrix4d::Identity();
  Eigen::Matrix3d rt = m.topLeftCorner<3, 3>().transpose();
  r.topLeftCorner<3, 3>() = rt;
  r.topRightCorner<3, 1>() = -rt * m.topRightCorner<3, 1>();
  return r;
}

/// Sample index of frame f of the scene, clipped into [0, n-1].
int32_t frame_clipped(const NuScenesTables& t, const NuScene& sc, int64_t f) {
  f = std::clamp<int64_t>(f, 0, static_cast<int64_t>(sc.samples.size()) - 1);
  return sc.samples[static_cast<size_t>(f)];
}

}  // namespace

std::vector<int32_t> scene_sample_indices(const NuScenesTables& t, int32_t scene, const TemporalOptions& o) {
  const NuScene& sc = t.scenes.at(scene);
  const int64_t n = static_cast<int64_t>(sc.samples.size());
  const int64_t lo = std::max<int64_t>(5, o.num_frames);
  const int64_t hi = n - 2 - std::max<int64_t>(6, o.num_future);
  std::vector<int32_t> out;
  for (int64_t c = lo; c <= hi; ++c) out.push_back(sc.samples[static_cast<size_t>(c)]);
  return out;
}

std::vector<int32_t> temporal_index(const NuScenesTables& t, const std::vector<int32_t>& scenes,
                                    const TemporalOptions& o) {
  std::vector<int32_t> out;
  if (scenes.empty()) {
    for (size_t s = 0; s < t.scenes.size(); ++s) {
      auto v = scene_sample_indices(t, static_cast<int32_t>(s), o);
      out.insert(out.end(), v.begin(), v.end());
    }
  } else {
    for (int32_t s : scenes) {
      auto v = scene_sample_indices(t, s, o);
      out.insert(out.end(), v.begin(), v.end());
    }
  }
  return out;
}

Eigen::Matrix4d ego2global_lidar(const NuScenesTables& t, int32_t sample) {
  return t.pose_of(t.key_frame(sample, "LIDAR_TOP")).ego2global.matrix();
}

Eigen::Matrix4d lidar2global(const NuScenesTables& t, int32_t sample) {
  const NuSampleData& l = t.key_frame(sample, "LIDAR_TOP");
  return t.pose_of(l).ego2global.matrix() * t.calib_of(l).sensor2ego.matrix();
}

std::array<double, kEgoStateDim> compute_ego_state(const NuScenesTables& t, int32_t sample) {
  const NuSample& s = t.samples.at(sample);
  const NuScene& sc = t.scenes[s.scene];
  const int64_t c = s.frame_idx;
  const Eigen::Matrix4d inv_gc = rigid_inverse(lidar2global(t, sample));
  auto P = [&](int64_t f) -> Eigen::Vector3d {
    return (inv_gc * lidar2global(t, frame_clipped(t, sc, f))).topRightCorner<3, 1>();
  };
  auto ts = [&](int64_t f) -> double {
    return static_cast<double>(t.key_frame(frame_clipped(t, sc, f), "LIDAR_TOP").timestamp) * 1e-6;
  };
  auto vel = [&](int64_t f) -> Eigen::Vector3d {
    double dt = ts(f) - ts(f - 1);
    if (dt <= 0) return Eigen::Vector3d::Zero();
    return (P(f) - P(f - 1)) / dt;
  };
  std::array<double, kEgoStateDim> e{};
  Eigen::Vector3d v = vel(c), v1 = vel(c - 1);
  double dt = ts(c) - ts(c - 1);
  Eigen::Vector3d a = dt > 0 ? Eigen::Vector3d((v - v1) / dt) : Eigen::Vector3d::Zero();
  double x6 = P(c + 6).x();
  int cmd = x6 >= 2 ? 0 : (x6 <= -2 ? 1 : 2);
  for (int i = 0; i < 3; ++i) {
    e[i] = a[i];
    e[3 + i] = (cmd == i) ? 1.0 : 0.0;
    e[6 + i] = v[i];
  }
  for (int k = 1; k <= 4; ++k) {
    Eigen::Vector3d p = P(c - k);
    for (int i = 0; i < 3; ++i) e[9 + 3 * (k - 1) + i] = p[i];
  }
  return e;
}

TemporalSample build_temporal_sample(const NuScenesTables& t, int32_t sample, const TemporalOptions& o) {
  SW_CHECK(o.num_frames >= 1 && o.num_future >= 0, "build_temporal_sample: num_frames ", o.num_frames,
           " num_future ", o.num_future);
  const NuSample& s = t.samples.at(sample);
  const NuScene& sc = t.scenes[s.scene];
  const int64_t n = static_cast<int64_t>(sc.samples.size());
  const int64_t c = s.frame_idx;
  TemporalSample out;
  out.sample = sample;
  out.token = s.token;
  out.scene = sc.name;
  out.frame_idx = s.frame_idx;
  out.scene_len = static_cast<int32_t>(n);
  out.timestamp = s.timestamp;
  out.in_index = c >= std::max<int64_t>(5, o.num_frames) && c <= n - 2 - std::max<int64_t>(6, o.num_future);

  const NuSampleData& lidar = t.key_frame(sample, "LIDAR_TOP");
  out.lidar2ego = t.calib_of(lidar).sensor2ego.matrix();
  out.ego2global = t.pose_of(lidar).ego2global.matrix();

  // history: frame c-k, or the current frame when it would leave the scene (reference get_adj_info)
  for (int k = 0; k < o.num_frames; ++k) {
    int32_t h = (c - k >= 0) ? sc.samples[static_cast<size_t>(c - k)] : sample;
    out.history_samples.push_back(h);
    out.history_tokens.push_back(t.samples[h].token);
  }
  for (int k = 1; k <= o.num_future; ++k) {
    int32_t f = frame_clipped(t, sc, c + k);
    out.future_samples.push_back(f);
    out.future_tokens.push_back(t.samples[f].token);
  }

  // images: ego2img = K4 · inv(ego2global_C · sensor2ego_C) · ego2global_L(current)
  for (int32_t h : out.history_samples) {
    for (const char* ch : kCameraOrder) {
      const NuSampleData& sd = t.key_frame(h, ch);
      const NuCalibratedSensor& cs = t.calib_of(sd);
      if (!cs.has_intrinsic)
        SW_THROW(DataError, t.dataroot, "/", t.version, "/calibrated_sensor.json: ", cs.token, " (", ch,
                 ") has no camera_intrinsic");
      CameraFrame cf;
      cf.channel = ch;
      cf.sample_token = t.samples[h].token;
      cf.sample_data_token = sd.token;
      cf.filename = sd.filename;
      cf.timestamp = sd.timestamp;
      cf.width = sd.width;
      cf.height = sd.height;
      cf.intrinsic = cs.intrinsic;
      cf.sensor2ego = cs.sensor2ego.matrix();
      cf.ego2global = t.pose_of(sd).ego2global.matrix();
      Eigen::Matrix4d k4 = Eigen::Matrix4d::Identity();
      k4.topLeftCorner<3, 3>() = cs.intrinsic;
      cf.ego2img = k4 * rigid_inverse(cf.ego2global * cf.sensor2ego) * out.ego2global;
      out.cameras.push_back(std::move(cf));
    }
  }

  // future transforms and trajectory (LiDAR origins P_k in the current LiDAR frame)
  const Eigen::Matrix4d inv_e0 = rigid_inverse(out.ego2global);
  const Eigen::Matrix4d inv_g0 = rigid_inverse(out.ego2global * out.lidar2ego);
  Eigen::Vector3d prev = Eigen::Vector3d::Zero();
  Eigen::Vector2d cum = Eigen::Vector2d::Zero();
  for (int k = 1; k <= o.num_future; ++k) {
    int32_t f = out.future_samples[k - 1];
    Eigen::Matrix4d ek = ego2global_lidar(t, f);
    out.fut_ego2global.push_back(ek);
    out.fut2cur.push_back(inv_e0 * ek);
    Eigen::Vector3d p = (inv_g0 * lidar2global(t, f)).topRightCorner<3, 1>();
    Eigen::Vector2d d = (p - prev).head<2>();
    bool real = c + k <= n - 1;
    if (!real) d.setZero();
    out.traj.push_back(d);
    cum += d;
    out.waypoints.push_back(cum);
    out.traj_mask.push_back(real ? 1.f : 0.f);
    prev = p;
  }
  out.ego_state = compute_ego_state(t, sample);

  // planning boxes of the future frames, in the current ego frame
  out.boxes.resize(o.num_future);
  const Eigen::Matrix3d r0t = out.ego2global.topLeftCorner<3, 3>().transpose();
  for (int k = 1; k <= o.num_future; ++k) {
    if (c + k > n - 1) continue;
    const NuSample& fs = t.samples[out.future_samples[k - 1]];
    for (int32_t ai : fs.anns) {
      const NuAnnotation& a = t.annotations[ai];
      const std::string& cat = t.category_of(a);
      if (cat.rfind("vehicle.", 0) != 0 && cat.rfind("human.", 0) != 0) continue;
      PlanningBox b;
      b.frame = k;
      b.category = cat;
      b.instance_token = t.instances[a.instance].token;
      Eigen::Vector4d g(a.translation.x(), a.translation.y(), a.translation.z(), 1.0);
      b.center = (inv_e0 * g).head<3>();
      b.size = a.size;
      Eigen::Matrix3d r = r0t * a.rotation.toRotationMatrix();
      b.yaw = std::atan2(r(1, 0), r(0, 0));
      out.boxes[k - 1].push_back(std::move(b));
    }
  }
  return out;
}

EgoStateTable EgoStateTable::load(const std::string& path) {
  std::ifstream f(path);
  if (!f) SW_THROW(DataError, path, ": cannot open ego-state table (data.ego_state_table)");
  EgoStateTable t;
  t.path_ = path;
  std::string line;
  size_t lineno = 0;
  while (std::getline(f, line)) {
    ++lineno;
    for (char& ch : line)
      if (ch == ',' || ch == '\t' || ch == '\r' || ch == ';') ch = ' ';
    std::istringstream is(line);
    std::vector<std::string> fields;
    for (std::string w; is >> w;) fields.push_back(w);
    if (fields.empty() || fields[0][0] == '#') continue;
    auto is_number = [](const std::string& w) {
      char* end = nullptr;
      std::strtod(w.c_str(), &end);
      return end && *end == '\0' && !w.empty();
    };
    if (t.rows_.empty() && fields.size() > 1 && !is_number(fields[1])) continue;  // header line
    if (fields.size() != 1 + kEgoStateDim)
      SW_THROW(DataError, path, ": line ", lineno, ": ", fields.size() - 1, " values after the token, expected ",
               kEgoStateDim);
    std::array<float, kEgoStateDim> row{};
    for (int i = 0; i < kEgoStateDim; ++i) {
      const std::string& w = fields[1 + i];
      char* end = nullptr;
      double d = std::strtod(w.c_str(), &end);
      if (!end || *end != '\0' || !std::isfinite(d))
        SW_THROW(DataError, path, ": line ", lineno, ": value ", i + 1, " '", w, "' is not a finite number");
      row[i] = static_cast<float>(d);
    }
    if (!t.rows_.emplace(fields[0], row).second)
      SW_THROW(DataError, path, ": line ", lineno, ": duplicate token ", fields[0]);
  }
  return t;
}

const std::array<float, kEgoStateDim>& EgoStateTable::at(const std::string& token) const {
  auto it = rows_.find(token);
  if (it == rows_.end()) SW_THROW(DataError, path_, ": no ego-state row for sample token ", token);
  return it->second;
}

}  // namespace sw
