// eval.mask (docs/config.md) as an enum: which Occ3D visibility mask restricts the scored voxels
// (docs/data-eval.md §5).
#pragma once
#include "core/choice.h"

namespace sw {

/// none: every voxel (the paper's protocol); camera / lidar: only voxels with mask_camera / mask_lidar != 0
/// (the standard Occ3D protocol uses the camera mask).
enum class VisibilityMask { kNone, kCamera, kLidar };

template <>
struct ChoiceNames<VisibilityMask> {
  static constexpr Named<VisibilityMask> list[] = {
      {VisibilityMask::kNone, "none"}, {VisibilityMask::kCamera, "camera"}, {VisibilityMask::kLidar, "lidar"}};
};

}  // namespace sw
