// Procedural world generation (see synth_world.h and docs/synth.md).
#include "synth/synth_world.h"

#include <algorithm>
#include <cmath>

#include "core/error.h"

namespace sw::synth {

namespace {

double wrap_angle(double a) {
  while (a > kPi) a -= 2 * kPi;
  while (a < -kPi) a += 2 * kPi;
  return a;
}

Vec3 jitter(const Vec3& a, Rng& rng, double amount) {
  return {std::min(1.0, a.x * rng.uniform(1 - amount, 1 + amount)), std::min(1.0, a.y * rng.uniform(1 - amount, 1 + amount)),
          std::min(1.0, a.z * rng.uniform(1 - amount, 1 + amount))};
}

Primitive make_box(int cls, double cx, double cy, double z0, double z1, double len, double wid, double yaw, Vec3 albedo,
                   Texture tex = Texture::kPlain, bool thin = false) {
  Primitive p;
  p.shape = Shape::kBox;
  p.cls = uint8_t(cls);
  p.tex = tex;
  p.thin = thin;
  p.c = {cx, cy, 0.5 * (z0 + z1)};
  p.hx = 0.5 * len;
  p.hy = 0.5 * wid;
  p.hz = 0.5 * (z1 - z0);
  p.cos_yaw = std::cos(yaw);
  p.sin_yaw = std::sin(yaw);
  p.albedo = albedo;
  p.finalize();
  return p;
}

Primitive make_cylinder(int cls, double cx, double cy, double z0, double z1, double r, Vec3 albedo, Texture tex,
                        bool thin) {
  Primitive p;
  p.shape = Shape::kCylinder;
  p.cls = uint8_t(cls);
  p.tex = tex;
  p.thin = thin;
  p.c = {cx, cy, 0.5 * (z0 + z1)};
  p.hx = r;
  p.hz = 0.5 * (z1 - z0);
  p.albedo = albedo;
  p.finalize();
  return p;
}

Primitive make_sphere(int cls, double cx, double cy, double cz, double r, Vec3 albedo, Texture tex) {
  Primitive p;
  p.shape = Shape::kSphere;
  p.cls = uint8_t(cls);
  p.tex = tex;
  p.c = {cx, cy, cz};
  p.hx = r;
  p.albedo = albedo;
  p.finalize();
  return p;
}

const char* category_of(int cls) {
  switch (cls) {
    case 1: return "movable_object.barrier";
    case 2: return "vehicle.bicycle";
    case 3: return "vehicle.bus.rigid";
    case 4: return "vehicle.car";
    case 5: return "vehicle.construction";
    case 6: return "vehicle.motorcycle";
    case 7: return "human.pedestrian.adult";
    case 8: return "movable_object.trafficcone";
    case 9: return "vehicle.trailer";
    case 10: return "vehicle.truck";
    default: SW_THROW(Error, "synth: no nuScenes category for class ", cls);
  }
}

/// Typical nuScenes box sizes [w, l, h] of a class, randomised.
void random_size(int cls, Rng& rng, double* w, double* l, double* h) {
  switch (cls) {
    case 1: *w = rng.uniform(0.4, 0.6), *l = rng.uniform(1.8, 2.6), *h = rng.uniform(0.9, 1.1); break;
    case 2: *w = rng.uniform(0.5, 0.7), *l = rng.uniform(1.6, 1.9), *h = rng.uniform(1.3, 1.7); break;
    case 3: *w = rng.uniform(2.8, 3.1), *l = rng.uniform(10.0, 12.5), *h = rng.uniform(3.2, 3.8); break;
    case 4: *w = rng.uniform(1.75, 2.05), *l = rng.uniform(4.1, 4.9), *h = rng.uniform(1.45, 1.85); break;
    case 5: *w = rng.uniform(2.5, 3.0), *l = rng.uniform(5.5, 7.0), *h = rng.uniform(2.8, 3.4); break;
    case 6: *w = rng.uniform(0.7, 0.9), *l = rng.uniform(1.9, 2.3), *h = rng.uniform(1.4, 1.7); break;
    case 7: *w = rng.uniform(0.55, 0.75), *l = rng.uniform(0.55, 0.8), *h = rng.uniform(1.55, 1.9); break;
    case 8: *w = rng.uniform(0.38, 0.45), *l = *w, *h = rng.uniform(0.7, 0.9); break;
    case 9: *w = rng.uniform(2.4, 2.7), *l = rng.uniform(7.0, 10.0), *h = rng.uniform(3.0, 3.6); break;
    case 10: *w = rng.uniform(2.3, 2.6), *l = rng.uniform(6.5, 9.0), *h = rng.uniform(2.8, 3.5); break;
    default: SW_THROW(Error, "synth: no size for class ", cls);
  }
}

struct Builder {
  World& w;
  Rng rng;

  int add_object(int cls, const Motion& m) {
    Object o;
    o.cls = cls;
    o.category = category_of(cls);
    random_size(cls, rng, &o.w, &o.l, &o.h);
    o.motion = m;
    o.albedo = jitter(class_albedo()[cls], rng, 0.1);
    o.seed = rng.next();
    w.objects.push_back(o);
    return int(w.objects.size()) - 1;
  }
  void tree(double x, double y) {
    double trunk_h = rng.uniform(1.8, 3.2), r = rng.uniform(1.4, 2.8);
    Vec3 bark = jitter({0.32, 0.42, 0.16}, rng, 0.08);
    w.scenery.push_back(make_cylinder(16, x, y, 0, trunk_h + 0.6, rng.uniform(0.18, 0.3), bark, Texture::kBark, true));
    w.scenery.push_back(make_sphere(16, x, y, trunk_h + r * 0.85, r, jitter(class_albedo()[16], rng, 0.12),
                                    Texture::kFoliage));
  }
  void pole(double x, double y) {
    w.scenery.push_back(make_cylinder(15, x, y, 0, rng.uniform(5.5, 8), 0.15, jitter(class_albedo()[15], rng, 0.05),
                                      Texture::kPlain, true));
  }
};

/// Position of a point beside a road: side 0 = road y=Y0 (block north of it), 1 = road y=Y1 (block south),
/// 2 = road x=X0 (block east), 3 = road x=X1 (block west); u along the road, d from the centre line towards the block.
void side_point(int side, double X0, double X1, double Y0, double Y1, double u, double d, double* x, double* y) {
  switch (side) {
    case 0: *x = u, *y = Y0 + d; break;
    case 1: *x = u, *y = Y1 - d; break;
    case 2: *x = X0 + d, *y = u; break;
    default: *x = X1 - d, *y = u; break;
  }
}

/// Heading of right-hand traffic on the half of the road next to this block side.
double side_traffic_yaw(int side) {
  switch (side) {
    case 0: return kPi;         // north half of a horizontal road drives -x
    case 1: return 0;           // south half drives +x
    case 2: return kPi / 2;     // east half of a vertical road drives +y
    default: return -kPi / 2;   // west half drives -y
  }
}

int block_type(int64_t bi, int64_t bj, uint64_t seed) {
  double r = lattice_hash(bi, bj, 7, seed);
  return r < 0.55 ? 0 : (r < 0.8 ? 1 : 2);  // 0 buildings, 1 park, 2 parking lot
}

}  // namespace

const std::array<Vec3, occ::kNumLabels>& class_albedo() {
  static const std::array<Vec3, occ::kNumLabels> a = {{
      {0.62, 0.32, 0.55},  // 0 others
      {0.92, 0.80, 0.22},  // 1 barrier
      {0.20, 0.80, 0.82},  // 2 bicycle
      {0.95, 0.55, 0.12},  // 3 bus
      {0.80, 0.14, 0.14},  // 4 car
      {0.78, 0.70, 0.05},  // 5 construction_vehicle
      {0.58, 0.22, 0.85},  // 6 motorcycle
      {0.98, 0.40, 0.68},  // 7 pedestrian
      {1.00, 0.42, 0.02},  // 8 traffic_cone
      {0.45, 0.62, 0.62},  // 9 trailer
      {0.18, 0.32, 0.85},  // 10 truck
      {0.36, 0.36, 0.38},  // 11 driveable_surface
      {0.58, 0.46, 0.34},  // 12 other_flat
      {0.80, 0.72, 0.56},  // 13 sidewalk
      {0.60, 0.62, 0.22},  // 14 terrain
      {0.50, 0.55, 0.82},  // 15 manmade
      {0.10, 0.50, 0.12},  // 16 vegetation
      {0.55, 0.70, 0.95},  // 17 (sky)
  }};
  return a;
}

int nearest_albedo_class(const Vec3& c) {
  int best = -1;
  double best_r = 1e9;
  for (int k = 0; k < occ::kNumLabels; ++k) {
    const Vec3& a = class_albedo()[size_t(k)];
    double s = std::clamp(c.dot(a) / a.dot(a), 0.15, 1.4);
    double r = (c - a * s).norm() / std::max(0.05, c.norm());
    if (r < best_r) best_r = r, best = k;
  }
  return best;
}

// ---- Primitive ----------------------------------------------------------------------------------------------

void Primitive::finalize() {
  if (shape == Shape::kBox) {
    double ex = std::abs(cos_yaw) * hx + std::abs(sin_yaw) * hy;
    double ey = std::abs(sin_yaw) * hx + std::abs(cos_yaw) * hy;
    xmin = c.x - ex, xmax = c.x + ex, ymin = c.y - ey, ymax = c.y + ey, zmin = c.z - hz, zmax = c.z + hz;
  } else if (shape == Shape::kCylinder) {
    xmin = c.x - hx, xmax = c.x + hx, ymin = c.y - hx, ymax = c.y + hx, zmin = c.z - hz, zmax = c.z + hz;
  } else {
    xmin = c.x - hx, xmax = c.x + hx, ymin = c.y - hx, ymax = c.y + hx, zmin = c.z - hx, zmax = c.z + hx;
  }
}

bool Primitive::contains(const Vec3& p) const {
  double dx = p.x - c.x, dy = p.y - c.y, dz = p.z - c.z;
  switch (shape) {
    case Shape::kBox: {
      double lx = cos_yaw * dx + sin_yaw * dy, ly = -sin_yaw * dx + cos_yaw * dy;
      return std::abs(lx) <= hx && std::abs(ly) <= hy && std::abs(dz) <= hz;
    }
    case Shape::kCylinder: return dx * dx + dy * dy <= hx * hx && std::abs(dz) <= hz;
    default: return dx * dx + dy * dy + dz * dz <= hx * hx;
  }
}

bool Primitive::occupies(const Vec3& p) const {
  if (!contains(p)) return false;
  if (shell <= 0 || shape != Shape::kBox) return true;
  double dx = p.x - c.x, dy = p.y - c.y;
  double lx = cos_yaw * dx + sin_yaw * dy, ly = -sin_yaw * dx + cos_yaw * dy;
  return std::abs(lx) > hx - shell || std::abs(ly) > hy - shell || p.z - c.z > hz - shell;
}

double Primitive::intersect(const Vec3& o, const Vec3& d, double tmin, double tmax, Vec3* normal) const {
  Vec3 q = o - c;
  switch (shape) {
    case Shape::kBox: {
      double ox = cos_yaw * q.x + sin_yaw * q.y, oy = -sin_yaw * q.x + cos_yaw * q.y, oz = q.z;
      double dx = cos_yaw * d.x + sin_yaw * d.y, dy = -sin_yaw * d.x + cos_yaw * d.y, dz = d.z;
      double t0 = tmin, t1 = tmax;
      int axis = -1;
      double sign = 0;
      const double oo[3] = {ox, oy, oz}, dd[3] = {dx, dy, dz}, hh[3] = {hx, hy, hz};
      for (int a = 0; a < 3; ++a) {
        if (std::abs(dd[a]) < 1e-12) {
          if (std::abs(oo[a]) > hh[a]) return -1;
          continue;
        }
        double inv = 1.0 / dd[a];
        double ta = (-hh[a] - oo[a]) * inv, tb = (hh[a] - oo[a]) * inv;
        double s = -1;
        if (ta > tb) std::swap(ta, tb), s = 1;
        if (ta > t0) t0 = ta, axis = a, sign = s;
        if (tb < t1) t1 = tb;
        if (t0 > t1) return -1;
      }
      if (axis < 0) return -1;  // origin inside (or entry before tmin)
      Vec3 nl(axis == 0 ? sign : 0, axis == 1 ? sign : 0, axis == 2 ? sign : 0);
      *normal = {cos_yaw * nl.x - sin_yaw * nl.y, sin_yaw * nl.x + cos_yaw * nl.y, nl.z};
      return t0;
    }
    case Shape::kCylinder: {
      double best = -1;
      double a = d.x * d.x + d.y * d.y;
      if (a > 1e-12) {
        double b = q.x * d.x + q.y * d.y, cc = q.x * q.x + q.y * q.y - hx * hx;
        double disc = b * b - a * cc;
        if (disc >= 0) {
          double t = (-b - std::sqrt(disc)) / a;
          double z = q.z + t * d.z;
          if (t > tmin && t < tmax && std::abs(z) <= hz) {
            best = t;
            *normal = Vec3((q.x + t * d.x) / hx, (q.y + t * d.y) / hx, 0);
          }
        }
      }
      if (std::abs(d.z) > 1e-12) {
        for (double cap : {hz, -hz}) {
          double t = (cap - q.z) / d.z;
          if (t <= tmin || t >= tmax || (best > 0 && t >= best)) continue;
          double px = q.x + t * d.x, py = q.y + t * d.y;
          if (px * px + py * py <= hx * hx && (cap > 0 ? d.z < 0 : d.z > 0)) {
            best = t;
            *normal = Vec3(0, 0, cap > 0 ? 1 : -1);
          }
        }
      }
      return best;
    }
    default: {
      double b = q.dot(d), cc = q.dot(q) - hx * hx;
      double disc = b * b - cc;  // d is unit length
      if (disc < 0) return -1;
      double t = -b - std::sqrt(disc);
      if (t <= tmin || t >= tmax) return -1;
      *normal = (q + d * t) * (1.0 / hx);
      return t;
    }
  }
}

// ---- road layout -------------------------------------------------------------------------------------------

int RoadLayout::ground_class(double x, double y, uint64_t seed) const {
  double rx = (x - x0) / bx, ry = (y - y0) / by;
  double dx = std::abs(x - (x0 + std::round(rx) * bx)), dy = std::abs(y - (y0 + std::round(ry) * by));
  double m = std::min(dx, dy), hw = half_road();
  if (m < hw) return 11;
  if (m < hw + walk_w) return 13;
  int type = block_type(int64_t(std::floor(rx)), int64_t(std::floor(ry)), seed);
  if (type == 2) return m < hw + walk_w + 1.5 ? 14 : 12;
  return 14;
}

// ---- ego route -----------------------------------------------------------------------------------------------

Pose2 EgoRoute::pose_at_s(double sq) const {
  SW_CHECK(s.size() >= 2, "synth: empty ego route");
  if (sq <= s.front()) return {x.front(), y.front(), yaw.front()};
  if (sq >= s.back()) {
    double e = sq - s.back();
    return {x.back() + e * std::cos(yaw.back()), y.back() + e * std::sin(yaw.back()), yaw.back()};
  }
  size_t i = size_t(std::upper_bound(s.begin(), s.end(), sq) - s.begin()) - 1;
  double f = (sq - s[i]) / std::max(1e-9, s[i + 1] - s[i]);
  return {x[i] + f * (x[i + 1] - x[i]), y[i] + f * (y[i + 1] - y[i]), wrap_angle(yaw[i] + f * wrap_angle(yaw[i + 1] - yaw[i]))};
}

double EgoRoute::distance_at(double t) const {
  double f = t / kDt;
  if (f <= 0) return dist_at.front();
  size_t i = size_t(f);
  if (i + 1 >= dist_at.size()) return dist_at.back();
  return dist_at[i] + (f - double(i)) * (dist_at[i + 1] - dist_at[i]);
}

namespace {

void append_line(EgoRoute& r, double ax, double ay, double bx, double by) {
  double len = std::hypot(bx - ax, by - ay);
  int n = std::max(1, int(std::ceil(len / 0.25)));
  for (int k = (r.x.empty() ? 0 : 1); k <= n; ++k) {
    double f = double(k) / n;
    r.x.push_back(ax + f * (bx - ax));
    r.y.push_back(ay + f * (by - ay));
  }
}

void append_bezier(EgoRoute& r, double ax, double ay, double cx, double cy, double bx, double by) {
  int n = 40;
  for (int k = 1; k <= n; ++k) {
    double f = double(k) / n, g = 1 - f;
    r.x.push_back(g * g * ax + 2 * g * f * cx + f * f * bx);
    r.y.push_back(g * g * ay + 2 * g * f * cy + f * f * by);
  }
}

void make_route(World& w, Rng& rng, double duration) {
  const RoadLayout& L = w.roads;
  static const int kDx[4] = {1, 0, -1, 0}, kDy[4] = {0, 1, 0, -1};
  int dir = rng.integer(0, 3);
  int64_t ni = 0, nj = 0;
  const double off = 0.5 * L.lane_w, hw = L.half_road();
  auto node = [&](int64_t i, int64_t j, double* x, double* y) { *x = L.x0 + double(i) * L.bx, *y = L.y0 + double(j) * L.by; };
  double need = 15.0 * (duration + 4.0) + 60.0;
  EgoRoute& r = w.ego;
  // start at the exit of the previous intersection
  double nx, ny;
  node(ni - kDx[dir], nj - kDy[dir], &nx, &ny);
  double hx = kDx[dir], hy = kDy[dir];
  double px = nx + hx * hw + hy * off, py = ny + hy * hw - hx * off;
  double length = 0;
  for (int guard = 0; guard < 1000 && length < need; ++guard) {
    node(ni, nj, &nx, &ny);
    hx = kDx[dir], hy = kDy[dir];
    double ex = nx - hx * hw + hy * off, ey = ny - hy * hw - hx * off;  // entry of this intersection
    append_line(r, px, py, ex, ey);
    double u = rng.uniform();
    int ndir = u < 0.55 ? dir : (u < 0.775 ? (dir + 1) % 4 : (dir + 3) % 4);  // straight, left, right
    double ox = kDx[ndir], oy = kDy[ndir];
    double xx = nx + ox * hw + oy * off, xy = ny + oy * hw - ox * off;  // exit
    if (ndir == dir) {
      append_line(r, ex, ey, xx, xy);
    } else {
      double cx = nx + (hy + oy) * off, cy = ny + (-hx - ox) * off;
      append_bezier(r, ex, ey, cx, cy, xx, xy);
    }
    px = xx, py = xy;
    dir = ndir;
    ni += kDx[dir], nj += kDy[dir];
    length = 0;
    for (size_t k = 1; k < r.x.size(); ++k) length += std::hypot(r.x[k] - r.x[k - 1], r.y[k] - r.y[k - 1]);
  }
  size_t n = r.x.size();
  r.s.assign(n, 0);
  r.yaw.assign(n, 0);
  for (size_t k = 1; k < n; ++k) r.s[k] = r.s[k - 1] + std::hypot(r.x[k] - r.x[k - 1], r.y[k] - r.y[k - 1]);
  for (size_t k = 0; k < n; ++k) {
    size_t a = k == 0 ? 0 : k - 1, b = k + 1 < n ? k + 1 : n - 1;
    r.yaw[k] = std::atan2(r.y[b] - r.y[a], r.x[b] - r.x[a]);
  }
  // curvature speed limit (lateral acceleration <= 2.5 m/s^2), then a backward pass for braking at 3 m/s^2
  std::vector<double> vlim(n, 15.0);
  for (size_t k = 0; k < n; ++k) {
    size_t a = k >= 8 ? k - 8 : 0, b = std::min(n - 1, k + 8);
    double ds = r.s[b] - r.s[a];
    double kappa = ds > 0 ? std::abs(wrap_angle(r.yaw[b] - r.yaw[a])) / ds : 0;
    if (kappa > 1e-4) vlim[k] = std::min(15.0, std::sqrt(2.5 / kappa));
  }
  for (size_t k = n - 1; k-- > 0;)
    vlim[k] = std::min(vlim[k], std::sqrt(vlim[k + 1] * vlim[k + 1] + 2 * 3.0 * (r.s[k + 1] - r.s[k])));
  auto limit_at = [&](double sq) {
    size_t i = size_t(std::upper_bound(r.s.begin(), r.s.end(), sq) - r.s.begin());
    return vlim[std::min(n - 1, i == 0 ? 0 : i - 1)];
  };
  // speed profile: phases of cruising at random targets, with full stops
  double t_end = duration + 4.0;
  int steps = int(std::ceil(t_end / EgoRoute::kDt)) + 1;
  double v = rng.uniform(0, 10), sdist = 0, phase_end = 0, target = 0;
  r.dist_at.clear();
  for (int i = 0; i < steps; ++i) {
    double t = i * EgoRoute::kDt;
    if (t >= phase_end) {
      bool stop = rng.chance(0.18);
      target = stop ? 0.0 : rng.uniform(4, 15);
      phase_end = t + (stop ? rng.uniform(2, 5) : rng.uniform(3, 8));
    }
    r.dist_at.push_back(sdist);
    double a = std::clamp((target - v) / EgoRoute::kDt, -3.0, 2.0);
    v = std::max(0.0, v + a * EgoRoute::kDt);
    v = std::min(v, limit_at(sdist));
    sdist += v * EgoRoute::kDt;
  }
}

}  // namespace

// ---- objects -------------------------------------------------------------------------------------------------

Pose2 World::object_pose(int i, double t) const {
  const Motion& m = objects[size_t(i)].motion;
  switch (m.kind) {
    case Motion::kStatic: return m.p0;
    case Motion::kEgoPath: return ego.pose_at_s(ego.distance_at(t + m.lead_time) + m.lead_gap);
    default: {
      double te = std::min(t, m.t_stop);
      // s(t) with constant acceleration and speed clamped to [0, vmax]
      double s = 0;
      if (std::abs(m.accel) < 1e-9) {
        s = m.speed * te;
      } else {
        double vend = m.accel > 0 ? m.vmax : 0.0;
        double tc = std::max(0.0, (vend - m.speed) / m.accel);
        double ta = std::min(te, tc);
        s = m.speed * ta + 0.5 * m.accel * ta * ta + (te > tc ? vend * (te - tc) : 0.0);
      }
      return {m.p0.x + s * std::cos(m.p0.yaw), m.p0.y + s * std::sin(m.p0.yaw), m.p0.yaw};
    }
  }
}

void World::object_primitives(int i, double t, std::vector<Primitive>* out) const {
  const Object& o = objects[size_t(i)];
  Pose2 p = object_pose(i, t);
  double c = std::cos(p.yaw), s = std::sin(p.yaw);
  auto at = [&](double fwd) { return std::pair<double, double>{p.x + c * fwd, p.y + s * fwd}; };
  size_t first = out->size();
  switch (o.cls) {
    case 4: {
      out->push_back(make_box(4, p.x, p.y, 0.15, 0.62 * o.h, o.l, o.w, p.yaw, o.albedo));
      auto q = at(-0.06 * o.l);
      out->push_back(make_box(4, q.first, q.second, 0.62 * o.h, o.h, 0.55 * o.l, 0.88 * o.w, p.yaw, o.albedo,
                              Texture::kGlass));
      break;
    }
    case 10:
    case 5: {
      auto cab = at(0.5 * o.l - 0.12 * o.l);
      out->push_back(make_box(o.cls, cab.first, cab.second, 0.3, 0.85 * o.h, 0.22 * o.l, o.w, p.yaw, o.albedo,
                              Texture::kGlass));
      auto cargo = at(-0.5 * o.l + 0.385 * o.l);
      out->push_back(make_box(o.cls, cargo.first, cargo.second, 0.3, o.h, 0.75 * o.l, o.w, p.yaw, o.albedo));
      break;
    }
    case 3: out->push_back(make_box(3, p.x, p.y, 0.3, o.h, o.l, o.w, p.yaw, o.albedo, Texture::kBusWindows)); break;
    case 9: out->push_back(make_box(9, p.x, p.y, 0.4, o.h, o.l, o.w, p.yaw, o.albedo)); break;
    case 2:
    case 6: {
      out->push_back(make_box(o.cls, p.x, p.y, 0.05, 0.55 * o.h, o.l, o.w, p.yaw, o.albedo, Texture::kPlain, true));
      auto q = at(-0.1 * o.l);
      out->push_back(make_box(o.cls, q.first, q.second, 0.55 * o.h, o.h, 0.5, 0.85 * o.w, p.yaw, o.albedo,
                              Texture::kPlain, true));
      break;
    }
    case 7: {
      double r = 0.5 * std::min(o.w, o.l);
      out->push_back(make_cylinder(7, p.x, p.y, 0.0, 0.86 * o.h, r, o.albedo, Texture::kPlain, true));
      Primitive head = make_sphere(7, p.x, p.y, o.h - 0.12, 0.12, o.albedo, Texture::kPlain);
      head.thin = true;
      out->push_back(head);
      break;
    }
    case 8: out->push_back(make_cylinder(8, p.x, p.y, 0.0, o.h, 0.5 * o.w, o.albedo, Texture::kPlain, true)); break;
    case 1: out->push_back(make_box(1, p.x, p.y, 0.0, o.h, o.l, o.w, p.yaw, o.albedo, Texture::kPlain, true)); break;
    default: SW_THROW(Error, "synth: no geometry for class ", o.cls);
  }
  for (size_t k = first; k < out->size(); ++k) (*out)[k].object = i;
}

std::vector<Primitive> World::primitives_at(double t) const {
  std::vector<Primitive> out;
  out.reserve(objects.size() * 2 + scenery.size());
  for (int i = 0; i < int(objects.size()); ++i) object_primitives(i, t, &out);
  out.insert(out.end(), scenery.begin(), scenery.end());
  return out;
}

// ---- generation ----------------------------------------------------------------------------------------------

namespace {

/// A block's rectangle [X0, X1] x [Y0, Y1] between road centre lines, and the inset of its inner area.
struct Block {
  double X0, X1, Y0, Y1;
  double e;                    ///< half road + sidewalk: the inner rectangle starts this far from each centre line
  double ix0, ix1, iy0, iy1;   ///< the inner rectangle
};

Block block_at(const RoadLayout& L, int64_t bi, int64_t bj) {
  Block k;
  k.X0 = L.x0 + double(bi) * L.bx, k.X1 = k.X0 + L.bx, k.Y0 = L.y0 + double(bj) * L.by, k.Y1 = k.Y0 + L.by;
  k.e = L.half_road() + L.walk_w;
  k.ix0 = k.X0 + k.e, k.ix1 = k.X1 - k.e, k.iy0 = k.Y0 + k.e, k.iy1 = k.Y1 - k.e;
  return k;
}

/// Type 0: rows of buildings along the four sides.
void add_buildings(Builder& B, const Block& k) {
  Rng& rng = B.rng;
  double depth_max = std::min(20.0, 0.5 * (std::min(k.ix1 - k.ix0, k.iy1 - k.iy0)) - 1);
  for (int side = 0; side < 4; ++side) {
    bool horiz = side < 2;
    double u0 = horiz ? k.ix0 + 0.5 : k.iy0 + depth_max + 1, u1 = horiz ? k.ix1 - 0.5 : k.iy1 - depth_max - 1;
    double u = u0;
    while (u < u1 - 6) {
      double width = std::min(rng.uniform(8, 25), u1 - u);
      double setback = rng.uniform(0.5, 5), depth = rng.uniform(8, depth_max), height = rng.uniform(5, 26);
      double cx, cy;
      side_point(side, k.X0, k.X1, k.Y0, k.Y1, u + 0.5 * width, k.e + setback + 0.5 * depth, &cx, &cy);
      double len = horiz ? width : depth, wid = horiz ? depth : width;
      B.w.scenery.push_back(make_box(15, cx, cy, -0.2, height, len, wid, 0, jitter(class_albedo()[15], rng, 0.1),
                                     Texture::kFacade));
      B.w.scenery.back().shell = 0.8;
      u += width + (rng.chance(0.35) ? rng.uniform(2, 8) : 0.3);
    }
  }
}

/// Type 1: a park of trees and bushes, sometimes a hedge.
void add_park(Builder& B, const Block& k) {
  Rng& rng = B.rng;
  auto& scenery = B.w.scenery;
  int n = int((k.ix1 - k.ix0) * (k.iy1 - k.iy0) / 110);
  for (int q = 0; q < n; ++q) B.tree(rng.uniform(k.ix0 + 2, k.ix1 - 2), rng.uniform(k.iy0 + 2, k.iy1 - 2));
  int nb = n / 2;
  for (int q = 0; q < nb; ++q) {
    double r = rng.uniform(0.6, 1.3);
    scenery.push_back(make_sphere(16, rng.uniform(k.ix0 + 1, k.ix1 - 1), rng.uniform(k.iy0 + 1, k.iy1 - 1), 0.3 * r, r,
                                  jitter(class_albedo()[16], rng, 0.12), Texture::kFoliage));
  }
  if (rng.chance(0.5)) {  // a hedge along the south edge with a gap
    double g = rng.uniform(k.ix0 + 5, k.ix1 - 10);
    scenery.push_back(make_box(16, 0.5 * (k.ix0 + g), k.iy0 + 0.6, 0, 1.1, g - k.ix0, 0.9, 0,
                               jitter(class_albedo()[16], rng, 0.1), Texture::kFoliage));
    scenery.push_back(make_box(16, 0.5 * (g + 4 + k.ix1), k.iy0 + 0.6, 0, 1.1, k.ix1 - g - 4, 0.9, 0,
                               jitter(class_albedo()[16], rng, 0.1), Texture::kFoliage));
  }
}

/// Type 2: a parking lot: rows of perpendicular parking, light poles, sometimes a construction vehicle or trailer.
void add_parking_lot(Builder& B, const Block& k) {
  Rng& rng = B.rng;
  for (double yr = k.iy0 + 5; yr < k.iy1 - 4; yr += 7.5) {
    for (double xr = k.ix0 + 3; xr < k.ix1 - 2; xr += 2.9) {
      double u = rng.uniform();
      if (u < 0.55) {
        Motion m;
        m.p0 = {xr, yr, (rng.chance(0.5) ? 0.5 : -0.5) * kPi + rng.uniform(-0.05, 0.05)};
        B.add_object(4, m);
      }
    }
    if (rng.chance(0.5)) B.pole(rng.uniform(k.ix0 + 2, k.ix1 - 2), yr + 3.6);
  }
  if (rng.chance(0.35)) {
    Motion m;
    m.p0 = {rng.uniform(k.ix0 + 6, k.ix1 - 6), k.iy1 - 3.0, rng.uniform(-0.2, 0.2)};
    B.add_object(rng.chance(0.5) ? 5 : 9, m);
  }
}

/// The parking strip of one side: parked vehicles, cone groups, barrier rows.
void add_parking_strip(Builder& B, const RoadLayout& L, const Block& k, int side, double ua, double ub) {
  Rng& rng = B.rng;
  const bool horiz = side < 2;
  const double hw = L.half_road();
  double dpark = L.lanes * L.lane_w + 0.5 * L.park_w;
  double yaw = side_traffic_yaw(side);
  double x, y;
  for (double u = ua; u < ub - 7;) {
    double r = rng.uniform();
    Motion m;
    if (r < 0.4) {
      side_point(side, k.X0, k.X1, k.Y0, k.Y1, u + 3.2, dpark, &x, &y);
      m.p0 = {x, y, yaw + rng.uniform(-0.04, 0.04)};
      B.add_object(rng.chance(0.1) ? 10 : 4, m);
      u += rng.chance(0.1) ? 10 : 6.5;
    } else if (r < 0.45) {
      for (int q = 0; q < 3; ++q) {
        side_point(side, k.X0, k.X1, k.Y0, k.Y1, u + 1 + 1.6 * q, dpark + rng.uniform(-0.6, 0.6), &x, &y);
        m.p0 = {x, y, rng.uniform(-kPi, kPi)};
        B.add_object(8, m);
      }
      u += 6;
    } else if (r < 0.49) {
      int nbar = rng.integer(3, 5);
      for (int q = 0; q < nbar; ++q) {
        side_point(side, k.X0, k.X1, k.Y0, k.Y1, u + 1.3 + 2.4 * q, hw - 0.45, &x, &y);
        m.p0 = {x, y, horiz ? 0.0 : kPi / 2};
        B.add_object(1, m);
      }
      u += 2.4 * nbar + 1;
    } else {
      u += 6;
    }
  }
}

/// Kerb-side furniture on the block's four sides: street trees, light poles, a bin or kiosk, the parking strip.
void add_kerb_side(Builder& B, const RoadLayout& L, const Block& k) {
  Rng& rng = B.rng;
  const double hw = L.half_road(), walk = L.walk_w;
  for (int side = 0; side < 4; ++side) {
    bool horiz = side < 2;
    double ua = (horiz ? k.X0 : k.Y0) + k.e + 2, ub = (horiz ? k.X1 : k.Y1) - k.e - 2;
    double x, y;
    if (rng.chance(0.65)) {
      double sp = rng.uniform(8, 14);
      for (double u = ua + rng.uniform(0, sp); u < ub; u += sp)
        if (rng.chance(0.85)) side_point(side, k.X0, k.X1, k.Y0, k.Y1, u, hw + 0.7, &x, &y), B.tree(x, y);
    }
    double psp = rng.uniform(20, 30);
    for (double u = ua + rng.uniform(0, psp); u < ub; u += psp)
      side_point(side, k.X0, k.X1, k.Y0, k.Y1, u, hw + 0.3, &x, &y), B.pole(x, y);
    if (rng.chance(0.3)) {  // a bin or a kiosk ("others")
      side_point(side, k.X0, k.X1, k.Y0, k.Y1, rng.uniform(ua, ub), hw + walk - 0.5, &x, &y);
      B.w.scenery.push_back(make_box(0, x, y, 0, rng.uniform(0.9, 2.2), rng.uniform(0.6, 1.6), 0.6, horiz ? 0 : kPi / 2,
                                     jitter(class_albedo()[0], rng, 0.1)));
    }
    add_parking_strip(B, L, k, side, ua, ub);
  }
}

/// Moving traffic on every lane of the road at index `idx` (horizontal: y = y0 + idx * by).
void add_lane_traffic(Builder& B, bool horizontal, int64_t idx) {
  World& w = B.w;
  Rng& rng = B.rng;
  const RoadLayout& L = w.roads;
  double c0 = horizontal ? L.y0 + double(idx) * L.by : L.x0 + double(idx) * L.bx;
  double a0 = horizontal ? w.region_xmin : w.region_ymin, a1 = horizontal ? w.region_xmax : w.region_ymax;
  for (int dirn = 0; dirn < 2; ++dirn) {
    double sign = dirn == 0 ? 1.0 : -1.0;
    double yaw = horizontal ? (sign > 0 ? 0 : kPi) : (sign > 0 ? kPi / 2 : -kPi / 2);
    for (int lane = 0; lane < L.lanes; ++lane) {
      int n = int((a1 - a0) / 70.0 * rng.uniform(0.6, 1.4));
      for (int k = 0; k < n; ++k) {
        double u = rng.uniform();
        int cls = u < 0.7 ? 4 : (u < 0.8 ? 10 : (u < 0.87 ? 3 : (u < 0.94 ? 6 : 2)));
        if (cls == 2 && lane != L.lanes - 1) cls = 4;
        double off = L.lane_w * (lane + 0.5) + (cls == 2 ? 1.0 : 0.0);  // right of the centre line
        double along = rng.uniform(a0, a1);
        Motion m;
        m.kind = Motion::kLine;
        // right of travel direction: horizontal +x -> -y, vertical +y -> +x
        if (horizontal) m.p0 = {along, c0 - sign * off, yaw};
        else m.p0 = {c0 + sign * off, along, yaw};
        double vmax = cls == 2 ? 6.0 : (cls == 3 || cls == 10 ? 10.0 : 14.0);
        m.speed = rng.chance(0.1) ? 0.0 : rng.uniform(cls == 2 ? 2.5 : 4.0, vmax);
        m.accel = m.speed > 0 ? rng.uniform(-0.6, 0.6) : 0.0;
        m.vmax = vmax;
        B.add_object(cls, m);
      }
    }
  }
}

/// Pedestrians of one block: along its sidewalks, and sometimes one crossing at its south-west node.
void add_pedestrians(Builder& B, const Block& k) {
  Rng& rng = B.rng;
  const RoadLayout& L = B.w.roads;
  const double hw = L.half_road(), walk = L.walk_w;
  for (int side = 0; side < 4; ++side) {
    bool horiz = side < 2;
    double ua = (horiz ? k.X0 : k.Y0) + 2, ub = (horiz ? k.X1 : k.Y1) - 2;
    int n = int((ub - ua) / 30.0 * rng.uniform(0.3, 1.5));
    for (int q = 0; q < n; ++q) {
      double x, y;
      side_point(side, k.X0, k.X1, k.Y0, k.Y1, rng.uniform(ua, ub), rng.uniform(hw + 1.5, hw + walk - 0.4), &x, &y);
      Motion m;
      m.kind = Motion::kLine;
      double along = horiz ? 0.0 : kPi / 2;
      m.p0 = {x, y, along + (rng.chance(0.5) ? 0 : kPi)};
      m.speed = rng.chance(0.25) ? 0.0 : rng.uniform(0.8, 1.6);
      m.vmax = 2.0;
      B.add_object(7, m);
    }
  }
  if (rng.chance(0.35)) {  // a pedestrian crossing the vertical road at x = X0 south of the node (X0, Y0)
    Motion m;
    m.kind = Motion::kLine;
    double dir = rng.chance(0.5) ? 1.0 : -1.0;
    m.p0 = {k.X0 - dir * (hw + 1.0), k.Y0 + hw + 1.5, dir > 0 ? 0.0 : kPi};
    m.speed = rng.uniform(1.0, 1.6);
    m.vmax = 2.0;
    m.t_stop = (2 * hw + 2.0) / m.speed;
    B.add_object(7, m);
  }
}

/// Drop the moving agents (from `first_moving`; pedestrians from `first_ped`) that would drive through the ego
/// vehicle, the lead car (object 0 when `has_lead`) or, on the same lane line, each other.
void drop_clashing_agents(World& w, double duration_s, size_t first_moving, size_t first_ped, bool has_lead) {
  std::vector<char> keep(w.objects.size(), 1);
  std::vector<double> times;
  for (double t = 0; t <= duration_s + 1e-9; t += 0.25) times.push_back(t);
  auto clash = [&](int a, int b, double min_d) {
    for (double t : times) {
      Pose2 pa = w.object_pose(a, t), pb = w.object_pose(b, t);
      if (std::hypot(pa.x - pb.x, pa.y - pb.y) < min_d) return true;
    }
    return false;
  };
  auto clash_ego = [&](int a, double min_d) {
    for (double t : times) {
      Pose2 pa = w.object_pose(a, t), pe = w.ego.pose_at(t);
      if (std::hypot(pa.x - pe.x, pa.y - pe.y) < min_d) return true;
    }
    return false;
  };
  auto reach = [&](int a) { return 0.5 * std::hypot(w.objects[size_t(a)].l, w.objects[size_t(a)].w); };
  for (size_t a = first_moving; a < w.objects.size(); ++a) {
    int ia = int(a);
    double ra = reach(ia);
    if (clash_ego(ia, ra + 3.0)) { keep[a] = 0; continue; }
    if (has_lead && clash(ia, 0, ra + 3.0)) { keep[a] = 0; continue; }
    if (a >= first_ped) continue;
    for (size_t b = first_moving; b < a && keep[a]; ++b) {
      if (!keep[b]) continue;
      const Motion &ma = w.objects[a].motion, &mb = w.objects[b].motion;
      // only agents on the same lane line can rear-end each other (crossing traffic is allowed to pass)
      bool same_line = std::abs(ma.p0.yaw - mb.p0.yaw) < 1e-6 &&
                       (std::abs(std::cos(ma.p0.yaw)) > 0.5 ? std::abs(ma.p0.y - mb.p0.y) < 1.2 : std::abs(ma.p0.x - mb.p0.x) < 1.2);
      if (same_line && clash(ia, int(b), ra + reach(int(b)) + 0.5)) keep[a] = 0;
    }
  }
  std::vector<Object> kept;
  for (size_t a = 0; a < w.objects.size(); ++a)
    if (keep[a]) kept.push_back(w.objects[a]);
  w.objects = std::move(kept);
}

}  // namespace

World make_world(const WorldOptions& opt) {
  World w;
  w.seed = hash_combine(opt.seed, uint64_t(opt.scene_index) + 1000);
  Builder B{w, Rng(w.seed)};
  Rng& rng = B.rng;
  RoadLayout& L = w.roads;
  L.bx = rng.uniform(60, 110);
  L.by = rng.uniform(60, 110);
  L.lanes = rng.chance(0.4) ? 2 : 1;
  L.walk_w = rng.uniform(2.5, 4.0);
  L.x0 = std::round(rng.uniform(300, 1500));
  L.y0 = std::round(rng.uniform(300, 1500));
  make_route(w, rng, opt.duration_s);

  double xmin = 1e18, xmax = -1e18, ymin = 1e18, ymax = -1e18;
  for (size_t k = 0; k < w.ego.x.size(); ++k) {
    xmin = std::min(xmin, w.ego.x[k]), xmax = std::max(xmax, w.ego.x[k]);
    ymin = std::min(ymin, w.ego.y[k]), ymax = std::max(ymax, w.ego.y[k]);
  }
  const double margin = 140;
  w.region_xmin = xmin - margin, w.region_xmax = xmax + margin;
  w.region_ymin = ymin - margin, w.region_ymax = ymax + margin;

  // the lead vehicle on the ego lane
  if (rng.chance(0.6)) {
    Motion m;
    m.kind = Motion::kEgoPath;
    m.lead_time = rng.uniform(1.0, 2.0);
    m.lead_gap = rng.uniform(8, 12);
    B.add_object(4, m);
  }
  const bool has_lead = !w.objects.empty();  // object 0

  // ---- blocks: buildings, parks, parking lots, and the kerb-side furniture of their four sides ----
  int64_t bi0 = int64_t(std::floor((w.region_xmin - L.x0) / L.bx)), bi1 = int64_t(std::floor((w.region_xmax - L.x0) / L.bx));
  int64_t bj0 = int64_t(std::floor((w.region_ymin - L.y0) / L.by)), bj1 = int64_t(std::floor((w.region_ymax - L.y0) / L.by));
  for (int64_t bi = bi0; bi <= bi1; ++bi) {
    for (int64_t bj = bj0; bj <= bj1; ++bj) {
      Rng br(hash_combine(hash_combine(w.seed, uint64_t(bi)), uint64_t(bj) + 77));
      std::swap(br, rng);  // builders draw from the block's own stream
      const Block k = block_at(L, bi, bj);
      const int type = block_type(bi, bj, w.seed);
      if (type == 0) add_buildings(B, k);
      else if (type == 1) add_park(B, k);
      else add_parking_lot(B, k);
      add_kerb_side(B, L, k);
      std::swap(br, rng);
    }
  }
  const size_t first_moving = w.objects.size();
  // ---- moving traffic on every lane of every road in the region ----
  for (int64_t j = bj0; j <= bj1 + 1; ++j) add_lane_traffic(B, true, j);
  for (int64_t i = bi0; i <= bi1 + 1; ++i) add_lane_traffic(B, false, i);
  const size_t first_ped = w.objects.size();
  // ---- pedestrians: along sidewalks, and crossing at intersections ----
  for (int64_t bi = bi0; bi <= bi1; ++bi)
    for (int64_t bj = bj0; bj <= bj1; ++bj) add_pedestrians(B, block_at(L, bi, bj));
  drop_clashing_agents(w, opt.duration_s, first_moving, first_ped, has_lead);
  return w;
}

}  // namespace sw::synth
