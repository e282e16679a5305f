// Occ3D-nuScenes ground truth of the synthetic world (docs/data-eval.md §4): semantics by voxelising the primitives
// in the key frame's own ego frame, mask_camera by depth tests against the rendered camera depth, mask_lidar by
// traversing the voxels of every lidar return.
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
OccupancyGT voxelize(const SceneIndex& index, const World& world, const Pose& ego2world);

/// Sets mask_camera from the rendered depth (`images[c].dist`) of `cams[c]`: a free voxel is observed when its
/// centre is nearer than the surface seen at its pixel, an occupied one when within 0.4 m behind it.
void camera_visibility(const std::vector<Camera>& cams, const std::vector<CameraImage>& images, OccupancyGT* gt);

/// Sets mask_lidar: every voxel a ray from the lidar origin to a return passes through, and the return's voxel.
void lidar_visibility(const std::vector<LidarPoint>& points, OccupancyGT* gt);

}  // namespace sw::synth
