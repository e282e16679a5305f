// The Occ3D-nuScenes label set and grid (docs/data-eval.md §4): the one home of the class ids, their names, the
// free label and the 200 x 200 x 16 grid every area shares (data, models, eval, synth, viz).
#pragma once

#include <array>
#include <cstdint>

namespace sw::occ {

constexpr int64_t kNumClasses = 17;  ///< semantic classes 0..16: what the network scores
constexpr int kFree = 17;            ///< the label of a free voxel
constexpr int64_t kNumLabels = 18;   ///< labels of a grid: the 17 classes and free

/// Label ids (Occ3D-nuScenes order).
enum Label : int {
  kOthers = 0, kBarrier, kBicycle, kBus, kCar, kConstructionVehicle, kMotorcycle, kPedestrian, kTrafficCone,
  kTrailer, kTruck, kDriveableSurface, kOtherFlat, kSidewalk, kTerrain, kManmade, kVegetation
};
static_assert(kVegetation + 1 == kNumClasses && kFree == kNumClasses, "labels 0..16, then free");

/// Label names, index = label id ("others" ... "vegetation", then "free").
inline constexpr std::array<const char*, kNumLabels> kLabelNames = {
    "others",    "barrier",    "bicycle",           "bus",        "car",      "construction_vehicle",
    "motorcycle", "pedestrian", "traffic_cone",      "trailer",    "truck",    "driveable_surface",
    "other_flat", "sidewalk",   "terrain",           "manmade",    "vegetation", "free"};

/// The grid: 200 x 200 x 16 voxels of 0.4 m over [-40, 40] x [-40, 40] x [-1, 5.4] m, axes [x][y][z] in C order.
constexpr int kGridX = 200, kGridY = 200, kGridZ = 16;
constexpr int64_t kGridVoxels = int64_t(kGridX) * kGridY * kGridZ;

}  // namespace sw::occ
