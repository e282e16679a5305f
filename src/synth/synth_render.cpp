// Ray casting renderer and lidar scanner for the synthetic world (see synth_render.h).
#include "synth/synth_render.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "core/error.h"

namespace sw::synth {

namespace {
constexpr double kInf = std::numeric_limits<double>::infinity();
double deg(double d) { return d * kPi / 180.0; }
double fmod_pos(double a, double m) {
  double r = std::fmod(a, m);
  return r < 0 ? r + m : r;
}
}  // namespace

// ---- cameras ---------------------------------------------------------------------------------------------------

bool Camera::project(const Vec3& p_ego, double* u, double* v, double* depth) const {
  Vec3 q = sensor2ego.inverse().apply(p_ego);
  if (q.z <= 0.1) return false;
  *u = fx * q.x / q.z + cx;
  *v = fy * q.y / q.z + cy;
  *depth = q.z;
  return true;
}

std::vector<Camera> make_camera_rig(int width, int height) {
  SW_CHECK(width >= 8 && height >= 8, "synth: image size too small: ", width, "x", height);
  struct Spec {
    const char* name;
    double yaw_deg, hfov_deg, x, y, z;
  };
  const Spec specs[6] = {{"CAM_FRONT", 0, 70, 1.70, 0.00, 1.51},       {"CAM_FRONT_RIGHT", -55, 70, 1.55, -0.49, 1.52},
                         {"CAM_FRONT_LEFT", 55, 70, 1.55, 0.49, 1.51},  {"CAM_BACK", 180, 110, 0.03, 0.00, 1.57},
                         {"CAM_BACK_LEFT", 110, 70, 1.05, 0.48, 1.56},  {"CAM_BACK_RIGHT", -110, 70, 1.05, -0.48, 1.56}};
  Mat3 base;  // camera (x right, y down, z forward) -> ego (x forward, y left, z up) for a forward camera
  base.m = {0, 0, 1, -1, 0, 0, 0, -1, 0};
  std::vector<Camera> cams;
  for (const Spec& s : specs) {
    Camera c;
    c.channel = s.name;
    c.width = width;
    c.height = height;
    c.fx = 0.5 * width / std::tan(0.5 * deg(s.hfov_deg));
    c.fy = c.fx;
    c.cx = 0.5 * width;
    c.cy = 0.5 * height;
    c.sensor2ego.R = rot_z(deg(s.yaw_deg)) * base;
    c.sensor2ego.t = {s.x, s.y, s.z};
    cams.push_back(c);
  }
  return cams;
}

Pose lidar_to_ego() {
  Pose p;
  p.R = rot_z(-kPi / 2);
  p.t = {0.985793, 0.0, 1.84019};
  return p;
}

// ---- spatial index -------------------------------------------------------------------------------------------

SceneIndex::SceneIndex(std::vector<Primitive> prims, double cx, double cy, double half_extent, double cell)
    : prims_(std::move(prims)), x0_(cx - half_extent), y0_(cy - half_extent), cell_(cell) {
  n_ = std::max(1, int(std::ceil(2 * half_extent / cell)));
  std::vector<uint32_t> count(size_t(n_) * n_ + 1, 0);
  auto range = [&](const Primitive& p, int* i0, int* i1, int* j0, int* j1) {
    *i0 = std::max(0, int(std::floor((p.xmin - x0_) / cell_)));
    *i1 = std::min(n_ - 1, int(std::floor((p.xmax - x0_) / cell_)));
    *j0 = std::max(0, int(std::floor((p.ymin - y0_) / cell_)));
    *j1 = std::min(n_ - 1, int(std::floor((p.ymax - y0_) / cell_)));
  };
  for (const Primitive& p : prims_) {
    zmax_ = std::max(zmax_, p.zmax);
    int i0, i1, j0, j1;
    range(p, &i0, &i1, &j0, &j1);
    for (int i = i0; i <= i1; ++i)
      for (int j = j0; j <= j1; ++j) ++count[size_t(i) * n_ + j + 1];
  }
  start_.assign(count.size(), 0);
  for (size_t k = 1; k < count.size(); ++k) start_[k] = start_[k - 1] + count[k];
  items_.assign(start_.back(), 0);
  std::vector<uint32_t> fill(start_.begin(), start_.end() - 1);
  for (uint32_t k = 0; k < prims_.size(); ++k) {
    int i0, i1, j0, j1;
    range(prims_[k], &i0, &i1, &j0, &j1);
    for (int i = i0; i <= i1; ++i)
      for (int j = j0; j <= j1; ++j) items_[fill[size_t(i) * n_ + j]++] = k;
  }
}

void SceneIndex::cell_items(double x, double y, const uint32_t** begin, const uint32_t** end) const {
  int i = int(std::floor((x - x0_) / cell_)), j = int(std::floor((y - y0_) / cell_));
  if (i < 0 || j < 0 || i >= n_ || j >= n_) {
    *begin = *end = items_.data();
    return;
  }
  size_t c = size_t(i) * n_ + j;
  *begin = items_.data() + start_[c];
  *end = items_.data() + start_[c + 1];
}

SceneIndex::Hit SceneIndex::trace(const Vec3& o, const Vec3& d, double tmax, std::vector<uint32_t>* stamp,
                                  uint32_t* ray_id) const {
  if (stamp->size() != prims_.size()) stamp->assign(prims_.size(), 0), *ray_id = 0;
  if (++*ray_id == 0) std::fill(stamp->begin(), stamp->end(), 0), *ray_id = 1;
  const uint32_t id = *ray_id;
  Hit hit;
  double best = tmax;
  if (d.z < -1e-12) {
    double tg = -o.z / d.z;
    if (tg > 0 && tg < best) best = tg, hit.t = tg, hit.prim = -1, hit.normal = {0, 0, 1};
  }
  double tlim = best;
  if (d.z > 1e-12) tlim = std::min(tlim, (zmax_ - o.z) / d.z);
  // clip to the grid rectangle
  double t_in = 0, t_out = tlim;
  const double lo[2] = {x0_, y0_}, oo[2] = {o.x, o.y}, dd[2] = {d.x, d.y};
  const double hi_off = n_ * cell_;
  for (int a = 0; a < 2; ++a) {
    if (std::abs(dd[a]) < 1e-12) {
      if (oo[a] < lo[a] || oo[a] > lo[a] + hi_off) return hit;
      continue;
    }
    double ta = (lo[a] - oo[a]) / dd[a], tb = (lo[a] + hi_off - oo[a]) / dd[a];
    if (ta > tb) std::swap(ta, tb);
    t_in = std::max(t_in, ta);
    t_out = std::min(t_out, tb);
  }
  if (t_in > t_out) return hit;
  double px = o.x + d.x * t_in, py = o.y + d.y * t_in;
  int ix = std::clamp(int(std::floor((px - x0_) / cell_)), 0, n_ - 1);
  int iy = std::clamp(int(std::floor((py - y0_) / cell_)), 0, n_ - 1);
  int sx = d.x > 0 ? 1 : -1, sy = d.y > 0 ? 1 : -1;
  double tmx = std::abs(d.x) > 1e-12 ? (x0_ + (ix + (d.x > 0)) * cell_ - o.x) / d.x : kInf;
  double tmy = std::abs(d.y) > 1e-12 ? (y0_ + (iy + (d.y > 0)) * cell_ - o.y) / d.y : kInf;
  double tdx = std::abs(d.x) > 1e-12 ? cell_ / std::abs(d.x) : kInf;
  double tdy = std::abs(d.y) > 1e-12 ? cell_ / std::abs(d.y) : kInf;
  for (;;) {
    size_t c = size_t(ix) * n_ + iy;
    for (uint32_t k = start_[c]; k < start_[c + 1]; ++k) {
      uint32_t pi = items_[k];
      if ((*stamp)[pi] == id) continue;
      (*stamp)[pi] = id;
      Vec3 nrm;
      double t = prims_[pi].intersect(o, d, 1e-6, best, &nrm);
      if (t > 0 && t < best) best = t, hit.t = t, hit.prim = int(pi), hit.normal = nrm;
    }
    double t_exit = std::min(tmx, tmy);
    if (best <= t_exit || t_exit >= t_out) break;
    if (tmx < tmy) {
      ix += sx, tmx += tdx;
      if (ix < 0 || ix >= n_) break;
    } else {
      iy += sy, tmy += tdy;
      if (iy < 0 || iy >= n_) break;
    }
  }
  return hit;
}

// ---- shading ---------------------------------------------------------------------------------------------------

Vec3 shade_surface(const World& world, int cls, const Primitive* prim, const Vec3& p, const Vec3& n, double dist) {
  const uint64_t s = world.seed;
  Vec3 albedo = prim ? prim->albedo : class_albedo()[size_t(cls)];
  double tex = 1.0;
  const Texture kind = prim ? prim->tex : Texture::kPlain;
  // finer texture close by, none past the point where it would alias
  double fine = dist < 60 ? 0.5 * value_noise(p.x * 4.1, p.y * 4.1, p.z * 4.1, s + 11) : 0.25;
  double coarse = value_noise(p.x * 0.6, p.y * 0.6, p.z * 0.6, s + 12);
  if (!prim) {
    const RoadLayout& L = world.roads;
    if (cls == 11) {
      tex = 0.86 + 0.12 * coarse + 0.1 * fine;
      // dashed lane lines along roads (not inside intersections)
      double rx = (p.x - L.x0) / L.bx, ry = (p.y - L.y0) / L.by;
      double dx = p.x - (L.x0 + std::round(rx) * L.bx), dy = p.y - (L.y0 + std::round(ry) * L.by);
      double hw = L.half_road();
      double lat = -1, along = 0;
      if (std::abs(dy) < hw && std::abs(dx) > hw) lat = std::abs(dy), along = p.x;
      else if (std::abs(dx) < hw && std::abs(dy) > hw) lat = std::abs(dx), along = p.y;
      if (lat >= 0) {
        for (int k = 0; k <= L.lanes; ++k) {
          double c = k * L.lane_w;
          bool solid = k == L.lanes;
          if (std::abs(lat - c) < 0.08 && (solid || fmod_pos(along, 6.0) < 3.0)) tex = 2.2;
        }
      }
    } else if (cls == 13) {
      bool joint = fmod_pos(p.x, 1.5) < 0.05 || fmod_pos(p.y, 1.5) < 0.05;
      tex = (joint ? 0.78 : 1.0) * (0.9 + 0.1 * coarse + 0.08 * fine);
    } else if (cls == 14) {
      tex = 0.72 + 0.35 * coarse + 0.25 * fine;
    } else {
      tex = 0.85 + 0.2 * coarse + 0.1 * fine;
    }
  } else {
    switch (kind) {
      case Texture::kFacade: {
        if (n.z > 0.5) {
          tex = 0.85;
        } else {
          double h = p.x * (-n.y) + p.y * n.x;
          bool window = p.z > 1.0 && fmod_pos(h, 3.0) > 0.8 && fmod_pos(h, 3.0) < 2.2 && fmod_pos(p.z, 3.2) > 1.0 &&
                        fmod_pos(p.z, 3.2) < 2.4;
          tex = window ? 0.6 : 0.95 + 0.1 * fine;
        }
        break;
      }
      case Texture::kGlass: tex = n.z > 0.5 ? 1.0 : 0.7; break;
      case Texture::kFoliage: tex = 0.75 + 0.35 * value_noise(p.x * 2.7, p.y * 2.7, p.z * 2.7, s + 13) + 0.1 * fine; break;
      case Texture::kBark: tex = 0.9 + 0.1 * fine; break;
      case Texture::kBusWindows: tex = (p.z > 1.4 && p.z < 2.6 && n.z < 0.5) ? 0.55 : 1.0; break;
      default: tex = 0.9 + 0.1 * coarse + 0.1 * fine; break;
    }
  }
  static const Vec3 sun = Vec3(0.45, 0.25, 0.86).normalized();
  double shade = 0.55 + 0.5 * std::max(0.0, n.dot(sun));
  Vec3 c = albedo * (tex * shade);
  double f = 1.0 - std::exp(-dist / 600.0);
  const Vec3 haze(0.78, 0.82, 0.88);
  return c * (1 - f) + haze * f;
}

namespace {
Vec3 sky_colour(const Vec3& d) {
  double a = std::clamp(d.z * 3.0, 0.0, 1.0);
  const Vec3 horizon(0.80, 0.85, 0.92), zenith = class_albedo()[17];
  return horizon * (1 - a) + zenith * a;
}
}  // namespace

CameraImage render_camera(const SceneIndex& index, const World& world, const Camera& cam, const Pose& ego2world,
                          uint64_t noise_seed, std::vector<uint32_t>* stamp, uint32_t* ray_id) {
  CameraImage img;
  img.width = cam.width;
  img.height = cam.height;
  size_t npix = size_t(cam.width) * cam.height;
  img.rgb.assign(npix * 3, 0);
  img.dist.assign(npix, std::numeric_limits<float>::infinity());
  img.depth_dm.assign(npix, 0);
  img.cls.assign(npix, uint8_t(occ::kFree));
  img.object.assign(npix, -1);
  const Mat3 R = ego2world.R * cam.sensor2ego.R;
  const Vec3 o = ego2world.apply(cam.sensor2ego.t);
  for (int v = 0; v < cam.height; ++v) {
    for (int u = 0; u < cam.width; ++u) {
      Vec3 dc((u + 0.5 - cam.cx) / cam.fx, (v + 0.5 - cam.cy) / cam.fy, 1.0);
      Vec3 d = (R * dc).normalized();
      SceneIndex::Hit h = index.trace(o, d, 600.0, stamp, ray_id);
      size_t pix = size_t(v) * cam.width + u;
      Vec3 col;
      if (h.t < 0) {
        col = sky_colour(d);
      } else {
        Vec3 p = o + d * h.t;
        const Primitive* prim = h.prim >= 0 ? &index.prims()[size_t(h.prim)] : nullptr;
        int cls = prim ? prim->cls : world.roads.ground_class(p.x, p.y, world.seed);
        col = shade_surface(world, cls, prim, p, h.normal, h.t);
        img.dist[pix] = float(h.t);
        // camera z of the hit: the ray's length over |dc| (dc has unit z)
        const double z_dm = 10.0 * h.t / dc.norm();
        img.depth_dm[pix] = uint16_t(std::lround(std::min(z_dm, 65535.0)));
        img.cls[pix] = uint8_t(cls);
        img.object[pix] = prim ? prim->object : -1;
      }
      double noise = (lattice_hash(u, v, 0, noise_seed) - 0.5) * (3.0 / 255.0);
      for (int ch = 0; ch < 3; ++ch) {
        double c = (ch == 0 ? col.x : (ch == 1 ? col.y : col.z)) + noise;
        img.rgb[pix * 3 + ch] = uint8_t(std::lround(std::clamp(c, 0.0, 1.0) * 255.0));
      }
    }
  }
  return img;
}

std::vector<LidarPoint> lidar_scan(const SceneIndex& index, const World& world, const Pose& ego2world,
                                   int azimuth_steps, std::vector<uint32_t>* stamp, uint32_t* ray_id) {
  std::vector<LidarPoint> pts;
  Pose l2e = lidar_to_ego();
  Pose world2ego = ego2world.inverse();
  const Vec3 o_ego = l2e.t;
  const Vec3 o = ego2world.apply(o_ego);
  for (int ring = 0; ring < 32; ++ring) {
    double el = deg(-30.67 + ring * (41.34 / 31.0));
    for (int a = 0; a < azimuth_steps; ++a) {
      double az = 2 * kPi * a / azimuth_steps;
      Vec3 d_ego(std::cos(el) * std::cos(az), std::cos(el) * std::sin(az), std::sin(el));
      Vec3 d = ego2world.R * d_ego;
      SceneIndex::Hit h = index.trace(o, d, 70.0, stamp, ray_id);
      if (h.t < 0) continue;
      Vec3 pw = o + d * h.t;
      const Primitive* prim = h.prim >= 0 ? &index.prims()[size_t(h.prim)] : nullptr;
      LidarPoint lp;
      lp.p_ego = world2ego.apply(pw);
      lp.cls = prim ? prim->cls : world.roads.ground_class(pw.x, pw.y, world.seed);
      lp.object = prim ? prim->object : -1;
      lp.ring = ring;
      lp.intensity = float(std::clamp(255.0 * std::abs(h.normal.dot(d)) * (prim ? 0.6 : 0.3), 0.0, 255.0));
      pts.push_back(lp);
    }
  }
  return pts;
}

}  // namespace sw::synth
