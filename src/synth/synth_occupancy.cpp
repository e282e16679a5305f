// Occ3D ground truth of the synthetic world (see synth_occupancy.h).
#include "synth/synth_occupancy.h"

#include <algorithm>
#include <cmath>

#include "core/error.h"

namespace sw::synth {

OccupancyGT voxelize(const SceneIndex& index, const World& world, const Pose& ego2world, std::vector<int32_t>* owner) {
  OccupancyGT gt;
  const size_t n = size_t(occ::kGridX) * occ::kGridY * occ::kGridZ;
  gt.semantics.assign(n, uint8_t(occ::kFree));
  if (owner) owner->assign(n, -1);
  gt.mask_lidar.assign(n, 0);
  gt.mask_camera.assign(n, 0);
  const auto& prims = index.prims();
  std::vector<uint32_t> cand;
  static const double kSub[2] = {-0.1, 0.1};
  for (int i = 0; i < occ::kGridX; ++i) {
    for (int j = 0; j < occ::kGridY; ++j) {
      Vec3 c = voxel_centre(i, j, 0);
      // candidates: primitives listed in the cells of the four sub-sample columns
      cand.clear();
      Vec3 sub_w[4];
      for (int s = 0; s < 4; ++s) {
        sub_w[s] = ego2world.apply({c.x + kSub[s & 1], c.y + kSub[s >> 1], 0});
        const uint32_t *b, *e;
        index.cell_items(sub_w[s].x, sub_w[s].y, &b, &e);
        cand.insert(cand.end(), b, e);
      }
      std::sort(cand.begin(), cand.end());
      cand.erase(std::unique(cand.begin(), cand.end()), cand.end());
      Vec3 cw = ego2world.apply({c.x, c.y, 0});
      for (int k = 0; k < occ::kGridZ; ++k) {
        double z = kOccZMin + kVoxel * (k + 0.5);
        int label = occ::kFree;
        for (uint32_t pi : cand) {
          const Primitive& p = prims[pi];
          if (z + 0.1 < p.zmin || z - 0.1 > p.zmax) continue;
          bool in = p.occupies({cw.x, cw.y, z});
          if (!in && p.thin) {
            for (int s = 0; s < 8 && !in; ++s) in = p.occupies({sub_w[s & 3].x, sub_w[s & 3].y, z + kSub[s >> 2]});
          }
          if (in) {
            label = p.cls;
            if (owner) (*owner)[occ_index(i, j, k)] = p.object;
            break;
          }
        }
        if (label == occ::kFree && k == 2) label = world.roads.ground_class(cw.x, cw.y, world.seed);
        gt.semantics[occ_index(i, j, k)] = uint8_t(label);
      }
    }
  }
  return gt;
}

namespace {

constexpr double kCell = 0.1;       // observation cell (m)
constexpr double kInside = 0.2;     // the second point of a hit, this far beyond the surface along the ray
constexpr double kCameraRange = 70.0;
constexpr int64_t kXYBias = int64_t(1) << 20, kZBias = int64_t(1) << 19;

void sort_unique(std::vector<uint64_t>* v) {
  std::sort(v->begin(), v->end());
  v->erase(std::unique(v->begin(), v->end()), v->end());
}

/// world -> the frame of an object at pose p (x forward, y left)
Vec3 to_object(const Pose2& p, const Vec3& w) {
  const double c = std::cos(p.yaw), s = std::sin(p.yaw), dx = w.x - p.x, dy = w.y - p.y;
  return {c * dx + s * dy, -s * dx + c * dy, w.z};
}

}  // namespace

uint64_t observation_cell(const Vec3& p) {
  const int64_t i = int64_t(std::floor(p.x / kCell)) + kXYBias, j = int64_t(std::floor(p.y / kCell)) + kXYBias,
                k = int64_t(std::floor(p.z / kCell)) + kZBias;
  return (uint64_t(i) << 42) | (uint64_t(j) << 20) | uint64_t(k);
}

Vec3 observation_cell_centre(uint64_t cell) {
  const int64_t i = int64_t(cell >> 42), j = int64_t((cell >> 20) & ((uint64_t(1) << 22) - 1)),
                k = int64_t(cell & ((uint64_t(1) << 20) - 1));
  return {(double(i - kXYBias) + 0.5) * kCell, (double(j - kXYBias) + 0.5) * kCell, (double(k - kZBias) + 0.5) * kCell};
}

void SceneObservations::merge(const SceneObservations& other) {
  world.insert(world.end(), other.world.begin(), other.world.end());
  sort_unique(&world);
  if (objects.size() < other.objects.size()) objects.resize(other.objects.size());
  for (size_t o = 0; o < other.objects.size(); ++o) {
    if (other.objects[o].empty()) continue;
    objects[o].insert(objects[o].end(), other.objects[o].begin(), other.objects[o].end());
    sort_unique(&objects[o]);
  }
}

SceneObservations observe(const World& world, double t, const Pose& ego2world, const std::vector<Camera>& cams,
                          const std::vector<CameraImage>& images, const std::vector<LidarPoint>& lidar) {
  SceneObservations obs;
  obs.objects.resize(world.objects.size());
  std::vector<Pose2> poses(world.objects.size());
  for (size_t o = 0; o < poses.size(); ++o) poses[o] = world.object_pose(int(o), t);
  auto add = [&](const Vec3& origin, const Vec3& hit, int object) {
    const Vec3 d = (hit - origin).normalized();
    for (const Vec3& p : {hit, hit + d * kInside}) {
      if (object >= 0) obs.objects[size_t(object)].push_back(observation_cell(to_object(poses[size_t(object)], p)));
      else obs.world.push_back(observation_cell(p));
    }
  };
  for (size_t c = 0; c < cams.size(); ++c) {
    const Camera& cam = cams[c];
    const CameraImage& img = images[c];
    const Mat3 R = ego2world.R * cam.sensor2ego.R;
    const Vec3 o = ego2world.apply(cam.sensor2ego.t);
    for (int v = 0; v < cam.height; ++v)
      for (int u = 0; u < cam.width; ++u) {
        const size_t pix = size_t(v) * cam.width + u;
        const double dist = img.dist[pix];
        if (!(dist <= kCameraRange)) continue;  // sky (+inf) or far
        const Vec3 d = (R * Vec3((u + 0.5 - cam.cx) / cam.fx, (v + 0.5 - cam.cy) / cam.fy, 1.0)).normalized();
        add(o, o + d * dist, img.object[pix]);
      }
  }
  const Vec3 lo = ego2world.apply(lidar_to_ego().t);
  for (const LidarPoint& lp : lidar) add(lo, ego2world.apply(lp.p_ego), lp.object);
  sort_unique(&obs.world);
  for (auto& v : obs.objects) sort_unique(&v);
  return obs;
}

void keep_observed(const World& world, double t, const Pose& ego2world, const SceneObservations& obs,
                      const std::vector<int32_t>& owner, OccupancyGT* gt) {
  const size_t n = gt->semantics.size();
  SW_CHECK(owner.size() == n, "keep_observed: ", owner.size(), " owners for ", n, " voxels");
  std::vector<uint8_t> seen(n, 0);
  const Pose world2ego = ego2world.inverse();
  const double reach = 60.0;  // > the grid's half diagonal (56.6 m)
  auto mark = [&](const Vec3& p_world, int32_t who) {
    const Vec3 q = world2ego.apply(p_world);
    const int i = int(std::floor((q.x - kOccXMin) / kVoxel)), j = int(std::floor((q.y - kOccYMin) / kVoxel)),
              k = int(std::floor((q.z - kOccZMin) / kVoxel));
    if (i < 0 || j < 0 || k < 0 || i >= occ::kGridX || j >= occ::kGridY || k >= occ::kGridZ) return;
    const size_t idx = occ_index(i, j, k);
    if (owner[idx] == who) seen[idx] = 1;
  };
  const Vec3& e = ego2world.t;
  for (uint64_t cell : obs.world) {
    const Vec3 p = observation_cell_centre(cell);
    if (std::abs(p.x - e.x) > reach || std::abs(p.y - e.y) > reach) continue;
    mark(p, -1);
  }
  for (size_t o = 0; o < obs.objects.size() && o < world.objects.size(); ++o) {
    if (obs.objects[o].empty()) continue;
    const Pose2 pose = world.object_pose(int(o), t);
    if (std::abs(pose.x - e.x) > reach + 20 || std::abs(pose.y - e.y) > reach + 20) continue;
    const double c = std::cos(pose.yaw), s = std::sin(pose.yaw);
    for (uint64_t cell : obs.objects[o]) {
      const Vec3 l = observation_cell_centre(cell);
      mark({pose.x + c * l.x - s * l.y, pose.y + s * l.x + c * l.y, l.z}, int32_t(o));
    }
  }
  for (size_t idx = 0; idx < n; ++idx)
    if (!seen[idx]) gt->semantics[idx] = uint8_t(occ::kFree);
}

void camera_visibility(const std::vector<Camera>& cams, const std::vector<CameraImage>& images, OccupancyGT* gt) {
  struct Proj {
    Mat3 Rt;
    Vec3 t;
    const Camera* cam;
    const CameraImage* img;
  };
  std::vector<Proj> P;
  for (size_t c = 0; c < cams.size(); ++c) P.push_back({cams[c].sensor2ego.R.transposed(), cams[c].sensor2ego.t, &cams[c], &images[c]});
  for (int i = 0; i < occ::kGridX; ++i)
    for (int j = 0; j < occ::kGridY; ++j)
      for (int k = 0; k < occ::kGridZ; ++k) {
        Vec3 p = voxel_centre(i, j, k);
        size_t idx = occ_index(i, j, k);
        bool occupied = gt->semantics[idx] != occ::kFree;
        for (const Proj& pr : P) {
          Vec3 q = pr.Rt * (p - pr.t);
          if (q.z <= 0.1) continue;
          double u = pr.cam->fx * q.x / q.z + pr.cam->cx, v = pr.cam->fy * q.y / q.z + pr.cam->cy;
          if (u < 0 || v < 0 || u >= pr.cam->width || v >= pr.cam->height) continue;
          double D = pr.img->dist[size_t(int(v)) * pr.cam->width + size_t(int(u))];
          double dv = q.norm();
          if (occupied ? dv < D + 0.4 : dv < D) {
            gt->mask_camera[idx] = 1;
            break;
          }
        }
      }
}

void lidar_visibility(const std::vector<LidarPoint>& points, OccupancyGT* gt) {
  const Vec3 o_ego = lidar_to_ego().t;
  const double g0[3] = {(o_ego.x - kOccXMin) / kVoxel, (o_ego.y - kOccYMin) / kVoxel, (o_ego.z - kOccZMin) / kVoxel};
  const int dims[3] = {occ::kGridX, occ::kGridY, occ::kGridZ};
  for (const LidarPoint& lp : points) {
    const double g1[3] = {(lp.p_ego.x - kOccXMin) / kVoxel, (lp.p_ego.y - kOccYMin) / kVoxel,
                          (lp.p_ego.z - kOccZMin) / kVoxel};
    double d[3] = {g1[0] - g0[0], g1[1] - g0[1], g1[2] - g0[2]};  // t in [0, 1] from origin to return
    int cell[3], step[3];
    double tmax[3], tdelta[3];
    bool inside = true;
    for (int a = 0; a < 3; ++a) {
      cell[a] = int(std::floor(g0[a]));
      if (cell[a] < 0 || cell[a] >= dims[a]) inside = false;
      step[a] = d[a] > 0 ? 1 : -1;
      if (std::abs(d[a]) < 1e-12) {
        tmax[a] = 1e30, tdelta[a] = 1e30;
      } else {
        double next = d[a] > 0 ? std::floor(g0[a]) + 1 : std::floor(g0[a]);
        tmax[a] = (next - g0[a]) / d[a];
        tdelta[a] = 1.0 / std::abs(d[a]);
      }
    }
    if (!inside) continue;
    for (;;) {
      gt->mask_lidar[occ_index(cell[0], cell[1], cell[2])] = 1;
      int a = tmax[0] < tmax[1] ? (tmax[0] < tmax[2] ? 0 : 2) : (tmax[1] < tmax[2] ? 1 : 2);
      if (tmax[a] > 1.0) break;  // the return's own voxel was the last one
      cell[a] += step[a];
      tmax[a] += tdelta[a];
      if (cell[a] < 0 || cell[a] >= dims[a]) break;
    }
  }
}

}  // namespace sw::synth
