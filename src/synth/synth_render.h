// Ray casting of the synthetic world: a 2-D uniform grid over the primitives, per-pixel camera rays with
// class-dependent albedo, Lambert shading, procedural texture and haze, and a 32-beam lidar scan.
#pragma once
#include <cstdint>
#include <string>
#include <vector>

#include "synth/synth_world.h"

namespace sw::synth {

/// Pinhole camera rigidly mounted on the ego vehicle (nuScenes conventions, docs/data-eval.md §1.3):
/// `sensor2ego` maps camera coordinates (x right, y down, z forward) into the ego frame; `K` is the 3x3 intrinsic
/// matrix of an undistorted image of width x height pixels. A pixel (u, v) covers [u, u+1) x [v, v+1); its ray goes
/// through (u + 0.5, v + 0.5).
struct Camera {
  std::string channel;
  int width = 0, height = 0;
  double fx = 0, fy = 0, cx = 0, cy = 0;
  Pose sensor2ego;
  /// Projects an ego-frame point; false when behind the camera (z <= 0.1 m). `depth` = camera-frame z.
  bool project(const Vec3& p_ego, double* u, double* v, double* depth) const;
};

/// The 6 nuScenes cameras in converter order (docs/data-eval.md §1.2): CAM_FRONT, CAM_FRONT_RIGHT, CAM_FRONT_LEFT,
/// CAM_BACK, CAM_BACK_LEFT, CAM_BACK_RIGHT; FRONT/side 70 degrees and BACK 110 degrees horizontal field of view,
/// yaws 0, -55, +55, 180, +110, -110 degrees, mounted at ~1.5 m (positions from the real calibration).
std::vector<Camera> make_camera_rig(int width, int height);

/// LIDAR_TOP mounting (real nuScenes values rounded; x right, y forward, z up => lidar2ego yaw = -90 degrees).
Pose lidar_to_ego();

/// 2-D uniform grid over primitive bounds (xy), for ray traversal and voxelisation queries.
class SceneIndex {
 public:
  SceneIndex(std::vector<Primitive> prims, double cx, double cy, double half_extent, double cell);
  const std::vector<Primitive>& prims() const { return prims_; }
  /// Primitive indices whose xy bounds overlap the cell containing (x, y) (empty outside the grid).
  void cell_items(double x, double y, const uint32_t** begin, const uint32_t** end) const;

  struct Hit {
    double t = -1;     ///< distance along the unit ray; < 0: no hit
    int prim = -1;     ///< -1 with t >= 0: the ground plane
    Vec3 normal;
  };
  /// First hit of the unit-direction ray o + t d, t in (0, tmax]; includes the ground plane z = 0.
  /// `stamp` is per-thread scratch (resized as needed) for testing each primitive once per ray.
  Hit trace(const Vec3& o, const Vec3& d, double tmax, std::vector<uint32_t>* stamp, uint32_t* ray_id) const;

 private:
  std::vector<Primitive> prims_;
  double x0_, y0_, cell_;
  int n_;
  double zmax_ = 0;
  std::vector<uint32_t> start_, items_;
};

/// Everything rendered for one camera: 8-bit RGB (row-major, 3 bytes a pixel), the ray distance of the first hit
/// (metres; +inf for sky), its camera-frame depth z in decimetres (rounded, at most 65535; 0 for sky) and the class
/// of the first hit (17 = sky).
struct CameraImage {
  int width = 0, height = 0;
  std::vector<uint8_t> rgb;
  std::vector<float> dist;
  std::vector<uint16_t> depth_dm;
  std::vector<uint8_t> cls;
  std::vector<int32_t> object;  ///< annotated object index, or -1
};

/// Renders `cam` at ego pose `ego2world`. Deterministic (noise hashed from `noise_seed` and the pixel).
CameraImage render_camera(const SceneIndex& index, const World& world, const Camera& cam, const Pose& ego2world,
                          uint64_t noise_seed, std::vector<uint32_t>* stamp, uint32_t* ray_id);

/// One lidar return: ego-frame point, class and object of the surface hit (returns beyond 70 m are dropped).
struct LidarPoint {
  Vec3 p_ego;
  float intensity;
  int ring;
  int cls;
  int object;
};
/// HDL-32E-like scan: 32 beams from -30.67 to +10.67 degrees elevation, `azimuth_steps` columns.
std::vector<LidarPoint> lidar_scan(const SceneIndex& index, const World& world, const Pose& ego2world,
                                   int azimuth_steps, std::vector<uint32_t>* stamp, uint32_t* ray_id);

/// Shaded surface colour (linear, [0, 1]) at a hit, for the renderer and the docs picture.
Vec3 shade_surface(const World& world, int cls, const Primitive* prim, const Vec3& p, const Vec3& n, double dist);

}  // namespace sw::synth
