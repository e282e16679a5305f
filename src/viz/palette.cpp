#include "viz/palette.h"

#include "eval/occ_metrics.h"

namespace sw::viz {

const std::array<Rgb, occ::kNumLabels>& occ_palette() {
  static const std::array<Rgb, occ::kNumLabels> p = {{
      {0, 0, 0},        // 0 others
      {255, 120, 50},   // 1 barrier
      {255, 192, 203},  // 2 bicycle
      {255, 255, 0},    // 3 bus
      {0, 150, 245},    // 4 car
      {0, 255, 255},    // 5 construction_vehicle
      {200, 180, 0},    // 6 motorcycle
      {255, 0, 0},      // 7 pedestrian
      {255, 240, 150},  // 8 traffic_cone
      {135, 60, 0},     // 9 trailer
      {160, 32, 240},   // 10 truck
      {255, 0, 255},    // 11 driveable_surface
      {139, 137, 137},  // 12 other_flat
      {75, 0, 75},      // 13 sidewalk
      {150, 240, 80},   // 14 terrain
      {230, 230, 250},  // 15 manmade
      {0, 175, 0},      // 16 vegetation
      {255, 255, 255},  // 17 free
  }};
  return p;
}

Rgb occ_colour(int label) {
  if (label < 0 || label >= occ::kNumLabels) return {128, 128, 128};
  return occ_palette()[static_cast<size_t>(label)];
}

std::string occ_label_name(int label) {
  if (label < 0 || label >= occ::kNumLabels) return "invalid";
  return occ::kLabelNames[static_cast<size_t>(label)];
}

}  // namespace sw::viz
