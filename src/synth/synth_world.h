// Procedural synthetic driving world (issue 4, docs/synth.md): a Manhattan road grid with lanes, parking strips,
// sidewalks and blocks (buildings, parks, parking lots), static furniture (trees, poles, barriers, cones, parked
// vehicles), moving agents (cars, trucks, buses, motorcycles, bicycles, pedestrians) and an ego route with
// stops, accelerations and turns. Everything is a deterministic function of (seed, scene index).
//
// Frames: the world ("global") frame is flat, z up, ground at z = 0, metres. Class ids are the Occ3D ids of
// docs/data-eval.md §4 (0..16, 17 = free).
#pragma once
#include <cstdint>
#include <string>
#include <vector>

#include "core/occ_labels.h"
#include "synth/synth_math.h"

namespace sw::synth {

/// Display albedo (linear RGB in [0, 1]) of every Occ3D class; index 17 is the sky colour used in tests.
const std::array<Vec3, occ::kNumLabels>& class_albedo();
/// The class whose albedo best explains an RGB colour (0..1) up to a shading factor in [0.15, 1.4] (the renderer's
/// shading x texture range): how the tests read the class of a rendered pixel.
int nearest_albedo_class(const Vec3& rgb);

enum class Shape : uint8_t { kBox, kCylinder, kSphere };

/// Surface texture used by the renderer (multiplies the albedo; never changes the hue much).
enum class Texture : uint8_t { kPlain, kFacade, kGlass, kFoliage, kBusWindows, kBark };

/// One solid primitive in world coordinates.
/// Box: centre `c`, half extents (hx, hy, hz) along its local axes (x along `yaw`). Cylinder: vertical axis through
/// c.xy, radius hx, z in [c.z - hz, c.z + hz]. Sphere: centre c, radius hx.
struct Primitive {
  Shape shape = Shape::kBox;
  uint8_t cls = 0;
  Texture tex = Texture::kPlain;
  bool thin = false;  ///< voxelised with 8 sub-samples (small objects), else by the voxel centre
  Vec3 c;
  double hx = 0, hy = 0, hz = 0;
  double cos_yaw = 1, sin_yaw = 0;
  Vec3 albedo;
  int object = -1;  ///< index into World::objects, or -1 for scenery
  /// > 0: only the outer layer of this thickness (m) counts as occupied in the Occ3D GT (buildings: Occ3D, made
  /// from accumulated lidar, has no building interiors); the renderer always sees the full solid.
  double shell = 0;
  // axis-aligned bounds (filled by finalize())
  double xmin = 0, xmax = 0, ymin = 0, ymax = 0, zmin = 0, zmax = 0;
  void finalize();
  bool contains(const Vec3& p) const;
  /// contains(), restricted to the outer `shell` layer when shell > 0.
  bool occupies(const Vec3& p) const;
  /// Ray hit with t in (tmin, tmax): returns t (or a negative value) and the outward unit normal.
  double intersect(const Vec3& o, const Vec3& d, double tmin, double tmax, Vec3* normal) const;
};

/// Planar pose of an object or the ego vehicle at one time.
struct Pose2 {
  double x = 0, y = 0, yaw = 0;
};

/// How an annotated object moves.
struct Motion {
  enum Kind : uint8_t { kStatic, kLine, kEgoPath } kind = kStatic;
  Pose2 p0;              ///< kStatic: the pose; kLine: pose at t = 0
  double speed = 0;      ///< kLine: m/s at t = 0 along yaw
  double accel = 0;      ///< kLine: m/s^2 (speed is clamped to [0, vmax])
  double vmax = 0;       ///< kLine
  double t_stop = 1e9;   ///< kLine: stands still from this time on (pedestrians that reached the kerb)
  double lead_time = 0;  ///< kEgoPath: follows the ego route at s_ego(t + lead_time) + lead_gap
  double lead_gap = 0;
};

/// A nuScenes-annotated object (vehicle, pedestrian, barrier, cone).
struct Object {
  int cls = 4;
  std::string category;  ///< nuScenes category name (e.g. "vehicle.car")
  double w = 1, l = 1, h = 1;  ///< box size, nuScenes order [w, l, h]
  Motion motion;
  Vec3 albedo;
  uint64_t seed = 0;
};

/// The ego route: a dense polyline with arc length, and the speed profile sampled at 0.05 s.
struct EgoRoute {
  std::vector<double> s, x, y, yaw;  ///< polyline samples, spacing ~0.25 m
  std::vector<double> dist_at;       ///< travelled distance at t = i * kDt
  static constexpr double kDt = 0.05;
  Pose2 pose_at_s(double s) const;
  double distance_at(double t) const;
  Pose2 pose_at(double t) const { return pose_at_s(distance_at(t)); }
};

struct RoadLayout {
  double x0 = 0, y0 = 0;  ///< a road intersection
  double bx = 80, by = 80;  ///< block pitch along x and y
  int lanes = 1;            ///< lanes per direction
  double lane_w = 3.5, park_w = 2.5, walk_w = 3.0;
  double half_road() const { return lanes * lane_w + park_w; }
  /// Ground class (11 road, 12 other_flat, 13 sidewalk, 14 terrain) at a world position.
  int ground_class(double x, double y, uint64_t seed) const;
};

struct WorldOptions {
  uint64_t seed = 1;
  int scene_index = 0;
  double duration_s = 20;  ///< time span that must be covered by the route (key frames 0 .. duration)
};

struct World {
  uint64_t seed = 0;
  RoadLayout roads;
  std::vector<Primitive> scenery;  ///< static, non-annotated primitives (buildings, trees, poles)
  std::vector<Object> objects;     ///< annotated objects (static and moving)
  EgoRoute ego;
  double region_xmin = 0, region_xmax = 0, region_ymin = 0, region_ymax = 0;

  Pose2 object_pose(int i, double t) const;
  /// The primitives of object i posed at time t (appended to `out`).
  void object_primitives(int i, double t, std::vector<Primitive>* out) const;
  /// Every primitive at time t: moving/annotated objects first, then the scenery.
  std::vector<Primitive> primitives_at(double t) const;
};

World make_world(const WorldOptions& opt);

}  // namespace sw::synth
