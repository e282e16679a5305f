// Occ3D-nuScenes ground truth of the synthetic world (docs/data-eval.md §4, docs/synth.md "Occupancy GT"):
// semantics by voxelising the primitives in the key frame's own ego frame, with `--gt observed` then only the
// occupied voxels that a camera or the lidar saw at some key frame of the scene, as Occ3D keeps only what its
// accumulated lidar saw; mask_camera by depth tests against the rendered camera depth, mask_lidar by traversing the
// voxels of every lidar return.
#pragma once
#include <cstdint>
#include <vector>

#include "core/occ_labels.h"
#include "synth/synth_render.h"

namespace sw::synth {

/// Occ3D grid constants: 200 x 200 x 16 voxels of 0.4 m over x, y in [-40, 40], z in [-1, 5.4] (ego frame).
constexpr double kVoxel = 0.4, kOccXMin = -40.0, kOccYMin = -40.0, kOccZMin = -1.0;
inline size_t occ_index(int i, int j, int k) { return (size_t(i) * occ::kGridY + size_t(j)) * occ::kGridZ + size_t(k); }
inline Vec3 voxel_centre(int i, int j, int k) {
  return {kOccXMin + kVoxel * (i + 0.5), kOccYMin + kVoxel * (j + 0.5), kOccZMin + kVoxel * (k + 0.5)};
}

/// Three uint8 arrays of shape (200, 200, 16), C order, axes x, y, z (linear index (i*200 + j)*16 + k).
struct OccupancyGT {
  std::vector<uint8_t> semantics;    ///< class 0..16, 17 = free
  std::vector<uint8_t> mask_lidar;   ///< 1 = traversed or hit by a lidar ray
  std::vector<uint8_t> mask_camera;  ///< 1 = in front of, or at, the first surface seen by some camera pixel
};

/// Labels every voxel: a voxel takes the class of the first primitive (index order: annotated objects first)
/// occupying its centre (Primitive::occupies; thin primitives: any of 8 sub-samples at +-0.1 m); otherwise the layer k = 2, which
/// holds the ground plane z = 0, takes the ground class; everything else is free (17).
/// `owner`, when given, receives per voxel the annotated object (World::objects index) whose primitive labelled it,
/// -1 for scenery, the ground and free voxels.
OccupancyGT voxelize(const SceneIndex& index, const World& world, const Pose& ego2world,
                     std::vector<int32_t>* owner = nullptr);

/// The surfaces the sensors saw over a scene, in 0.1 m cells (packed by observation_cell()): each surface point a
/// camera pixel hit within 70 m or a lidar beam returned, and the same point 0.2 m further along its ray (just
/// inside the surface, so that the voxel behind a surface lying on a voxel face counts too). Scenery and ground in
/// world coordinates; each annotated object in its own frame (x forward, y left, origin at its pose), so that what
/// was seen of a moving object moves with it. Sorted and unique.
struct SceneObservations {
  std::vector<uint64_t> world;
  std::vector<std::vector<uint64_t>> objects;  ///< indexed like World::objects
  void merge(const SceneObservations& other);  ///< union
};
/// 0.1 m cell of a point (|x|, |y| < 100 km, |z| < 50 km), and its centre.
uint64_t observation_cell(const Vec3& p);
Vec3 observation_cell_centre(uint64_t cell);

/// What the cameras (`images`, rendered from `cams` at `ego2world`) and the lidar returns saw at time t.
SceneObservations observe(const World& world, double t, const Pose& ego2world, const std::vector<Camera>& cams,
                          const std::vector<CameraImage>& images, const std::vector<LidarPoint>& lidar);

/// Frees every occupied voxel of gt->semantics that no observation falls in: a voxel of object o (`owner`, from
/// voxelize()) counts o's observations posed at time t, any other voxel the world's.
void keep_observed(const World& world, double t, const Pose& ego2world, const SceneObservations& obs,
                      const std::vector<int32_t>& owner, OccupancyGT* gt);

/// Sets mask_camera from the rendered depth (`images[c].dist`) of `cams[c]`: a free voxel is observed when its
/// centre is nearer than the surface seen at its pixel, an occupied one when within 0.4 m behind it.
/// (Sets only; clear gt->mask_camera first to recompute it.)
void camera_visibility(const std::vector<Camera>& cams, const std::vector<CameraImage>& images, OccupancyGT* gt);

/// Sets mask_lidar: every voxel a ray from the lidar origin to a return passes through, and the return's voxel.
void lidar_visibility(const std::vector<LidarPoint>& points, OccupancyGT* gt);

}  // namespace sw::synth
