// Small fixed-size geometry for the synthetic world (no torch, no Eigen: the renderer's inner loops use it).
// Frames follow docs/data-eval.md (conventions): ego x forward, y left, z up; camera x right, y down, z forward;
// quaternions are (w, x, y, z); matrices act on column vectors.
#pragma once
#include <array>
#include <cmath>
#include <cstdint>

namespace sw::synth {

constexpr double kPi = 3.14159265358979323846;

struct Vec3 {
  double x = 0, y = 0, z = 0;
  Vec3() = default;
  Vec3(double x_, double y_, double z_) : x(x_), y(y_), z(z_) {}
  Vec3 operator+(const Vec3& o) const { return {x + o.x, y + o.y, z + o.z}; }
  Vec3 operator-(const Vec3& o) const { return {x - o.x, y - o.y, z - o.z}; }
  Vec3 operator*(double s) const { return {x * s, y * s, z * s}; }
  Vec3 operator-() const { return {-x, -y, -z}; }
  double dot(const Vec3& o) const { return x * o.x + y * o.y + z * o.z; }
  Vec3 cross(const Vec3& o) const { return {y * o.z - z * o.y, z * o.x - x * o.z, x * o.y - y * o.x}; }
  double norm() const { return std::sqrt(dot(*this)); }
  Vec3 normalized() const {
    double n = norm();
    return n > 0 ? *this * (1.0 / n) : *this;
  }
};

/// Row-major 3x3 matrix.
struct Mat3 {
  std::array<double, 9> m{1, 0, 0, 0, 1, 0, 0, 0, 1};
  double operator()(int r, int c) const { return m[r * 3 + c]; }
  double& operator()(int r, int c) { return m[r * 3 + c]; }
  Vec3 operator*(const Vec3& v) const {
    return {m[0] * v.x + m[1] * v.y + m[2] * v.z, m[3] * v.x + m[4] * v.y + m[5] * v.z,
            m[6] * v.x + m[7] * v.y + m[8] * v.z};
  }
  Mat3 operator*(const Mat3& o) const {
    Mat3 r;
    for (int i = 0; i < 3; ++i)
      for (int j = 0; j < 3; ++j) r(i, j) = (*this)(i, 0) * o(0, j) + (*this)(i, 1) * o(1, j) + (*this)(i, 2) * o(2, j);
    return r;
  }
  Mat3 transposed() const {
    Mat3 r;
    for (int i = 0; i < 3; ++i)
      for (int j = 0; j < 3; ++j) r(i, j) = (*this)(j, i);
    return r;
  }
};

inline Mat3 rot_z(double yaw) {
  Mat3 r;
  double c = std::cos(yaw), s = std::sin(yaw);
  r.m = {c, -s, 0, s, c, 0, 0, 0, 1};
  return r;
}

/// Unit quaternion (w, x, y, z) of a rotation matrix (Shepperd's method; w >= 0).
inline std::array<double, 4> mat_to_quat(const Mat3& r) {
  double tr = r(0, 0) + r(1, 1) + r(2, 2);
  std::array<double, 4> q{};
  if (tr > 0) {
    double s = std::sqrt(tr + 1.0) * 2;
    q = {0.25 * s, (r(2, 1) - r(1, 2)) / s, (r(0, 2) - r(2, 0)) / s, (r(1, 0) - r(0, 1)) / s};
  } else if (r(0, 0) > r(1, 1) && r(0, 0) > r(2, 2)) {
    double s = std::sqrt(1.0 + r(0, 0) - r(1, 1) - r(2, 2)) * 2;
    q = {(r(2, 1) - r(1, 2)) / s, 0.25 * s, (r(0, 1) + r(1, 0)) / s, (r(0, 2) + r(2, 0)) / s};
  } else if (r(1, 1) > r(2, 2)) {
    double s = std::sqrt(1.0 + r(1, 1) - r(0, 0) - r(2, 2)) * 2;
    q = {(r(0, 2) - r(2, 0)) / s, (r(0, 1) + r(1, 0)) / s, 0.25 * s, (r(1, 2) + r(2, 1)) / s};
  } else {
    double s = std::sqrt(1.0 + r(2, 2) - r(0, 0) - r(1, 1)) * 2;
    q = {(r(1, 0) - r(0, 1)) / s, (r(0, 2) + r(2, 0)) / s, (r(1, 2) + r(2, 1)) / s, 0.25 * s};
  }
  if (q[0] < 0)
    for (auto& v : q) v = -v;
  double n = std::sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]);
  for (auto& v : q) v /= n;
  return q;
}

/// Rotation matrix of a quaternion (w, x, y, z), normalised first (as pyquaternion does).
inline Mat3 quat_to_mat(const std::array<double, 4>& q_in) {
  double n = std::sqrt(q_in[0] * q_in[0] + q_in[1] * q_in[1] + q_in[2] * q_in[2] + q_in[3] * q_in[3]);
  double w = q_in[0] / n, x = q_in[1] / n, y = q_in[2] / n, z = q_in[3] / n;
  Mat3 r;
  r.m = {1 - 2 * (y * y + z * z), 2 * (x * y - z * w),     2 * (x * z + y * w),
         2 * (x * y + z * w),     1 - 2 * (x * x + z * z), 2 * (y * z - x * w),
         2 * (x * z - y * w),     2 * (y * z + x * w),     1 - 2 * (x * x + y * y)};
  return r;
}

/// Rigid transform p' = R p + t.
struct Pose {
  Mat3 R;
  Vec3 t;
  Vec3 apply(const Vec3& p) const { return R * p + t; }
  Pose inverse() const {
    Mat3 rt = R.transposed();
    return {rt, -(rt * t)};
  }
  Pose operator*(const Pose& o) const { return {R * o.R, R * o.t + t}; }
};

// ---- deterministic hashing / random numbers (identical on every platform and thread count) ----

inline uint64_t splitmix64(uint64_t x) {
  x += 0x9e3779b97f4a7c15ULL;
  x = (x ^ (x >> 30)) * 0xbf58476d1ce4e5b9ULL;
  x = (x ^ (x >> 27)) * 0x94d049bb133111ebULL;
  return x ^ (x >> 31);
}

inline uint64_t hash_combine(uint64_t a, uint64_t b) { return splitmix64(a ^ (splitmix64(b) + 0x632be59bd9b4e019ULL)); }

/// xorshift-style generator seeded through splitmix64; uniform() in [0, 1).
class Rng {
 public:
  explicit Rng(uint64_t seed) : s_(splitmix64(seed) | 1) {}
  uint64_t next() {
    s_ = splitmix64(s_);
    return s_;
  }
  double uniform() { return double(next() >> 11) * (1.0 / 9007199254740992.0); }
  double uniform(double a, double b) { return a + (b - a) * uniform(); }
  int integer(int lo, int hi_inclusive) { return lo + int(next() % uint64_t(hi_inclusive - lo + 1)); }
  bool chance(double p) { return uniform() < p; }

 private:
  uint64_t s_;
};

/// Hash of a 2-D/3-D integer lattice point to [0, 1).
inline double lattice_hash(int64_t x, int64_t y, int64_t z, uint64_t seed) {
  uint64_t h = hash_combine(hash_combine(hash_combine(seed, uint64_t(x)), uint64_t(y)), uint64_t(z));
  return double(h >> 11) * (1.0 / 9007199254740992.0);
}

/// Smooth value noise in [0, 1) on a unit lattice (trilinear, smoothstep weights).
inline double value_noise(double x, double y, double z, uint64_t seed) {
  double fx = std::floor(x), fy = std::floor(y), fz = std::floor(z);
  int64_t ix = int64_t(fx), iy = int64_t(fy), iz = int64_t(fz);
  double u = x - fx, v = y - fy, w = z - fz;
  u = u * u * (3 - 2 * u);
  v = v * v * (3 - 2 * v);
  w = w * w * (3 - 2 * w);
  double acc = 0;
  for (int c = 0; c < 8; ++c) {
    int dx = c & 1, dy = (c >> 1) & 1, dz = (c >> 2) & 1;
    double wt = (dx ? u : 1 - u) * (dy ? v : 1 - v) * (dz ? w : 1 - w);
    acc += wt * lattice_hash(ix + dx, iy + dy, iz + dz, seed);
  }
  return acc;
}

}  // namespace sw::synth
