// Colours of the pictures: the standard Occ3D-nuScenes 18-class occupancy colour map (the one of the
// SurroundOcc / OpenOccupancy / FlashOcc visualisation scripts: 0 others black ... 16 vegetation green,
// 17 free white) and the overlay colours (trajectories, ego, text).
#pragma once
#include <array>
#include <string>

#include "core/occ_labels.h"
#include "viz/canvas.h"

namespace sw::viz {


/// RGB of label 0..17, index = Occ3D label id.
const std::array<Rgb, occ::kNumLabels>& occ_palette();
/// Colour of a label; any other value gives grey (128, 128, 128).
Rgb occ_colour(int label);
/// Class names 0..17 ("others" ... "vegetation", "free"), as eval's occ::kLabelNames.
std::string occ_label_name(int label);

// overlay colours (not in the class palette)
inline constexpr Rgb kPredTrajColour{230, 20, 20};  ///< planned trajectory
inline constexpr Rgb kGtTrajColour{20, 20, 20};     ///< ground-truth trajectory
inline constexpr Rgb kEgoColour{255, 255, 255};     ///< ego box fill
inline constexpr Rgb kEgoOutline{0, 0, 0};
inline constexpr Rgb kHaloColour{255, 255, 255};  ///< 1 px halo around the trajectories
inline constexpr Rgb kTextColour{0, 0, 0};
inline constexpr Rgb kBackground{255, 255, 255};
inline constexpr Rgb kPanelBorder{96, 96, 96};
inline constexpr Rgb kMissingPanel{200, 200, 200};  ///< a panel with no grid (no prediction / GT frame)

}  // namespace sw::viz
