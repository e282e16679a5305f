// Occ3D ground truth of the synthetic world (see synth_occupancy.h).
#include "synth/synth_occupancy.h"

#include <algorithm>
#include <cmath>

namespace sw::synth {

OccupancyGT voxelize(const SceneIndex& index, const World& world, const Pose& ego2world) {
  OccupancyGT gt;
  const size_t n = size_t(occ::kGridX) * occ::kGridY * occ::kGridZ;
  gt.semantics.assign(n, uint8_t(occ::kFree));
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
