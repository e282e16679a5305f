// Bird's-eye view of an Occ3D grid and the metric <-> pixel mapping of a BEV panel.
//
// Grid: (200, 200, 16) labels, axes [x, y, z] of an ego frame (x forward, y left, z up), voxel (i, j, k) centred
// at (-40 + 0.4 (i + 0.5), -40 + 0.4 (j + 0.5), -1 + 0.4 (k + 0.5)) m, linear index (i * 200 + j) * 16 + k,
// 17 = free (docs/data-eval.md §4).
// Panel: x forward points UP, y left points LEFT (the driver's view from above): cell (i, j) is the
// scale x scale block at row (199 - i) * scale, column (199 - j) * scale.
#pragma once
#include <Eigen/Core>
#include <cstdint>
#include <vector>

#include "core/occ_labels.h"
#include "viz/canvas.h"

namespace sw::viz {

constexpr double kGridMin = -40.0;  ///< m, x and y
constexpr double kVoxel = 0.4;      ///< m

/// Top-down labels (200 * 200, index i * 200 + j): per column the label of the highest voxel whose label is not
/// free (17), else 17. `semantics` has 200 * 200 * 16 values (throws sw::Error otherwise).
std::vector<uint8_t> bev_labels(const std::vector<uint8_t>& semantics);

/// The BEV panel of top-down labels in the class colours (free = white), each cell scale x scale pixels.
Canvas render_bev(const std::vector<uint8_t>& bev, int scale);

/// Metric point of the panel's ego frame -> pixel position (sub-pixel, x = column, y = row) in a panel of
/// the given cell scale; the grid corner (40, 40) m is pixel (0, 0).
Eigen::Vector2d bev_pixel(double x_forward, double y_left, int scale);

/// Draw the ego footprint (planning footprint of eval/plan_metrics.h: 4.084 m x 1.85 m centred 0.5 m ahead of
/// the LiDAR origin `lidar_x` m ahead of the ego origin) at the origin of the panel's frame.
void draw_ego(Canvas& panel, int scale, double lidar_x = 0.985793);

/// A polyline of metric points (panel ego frame) with a dot at every point, 1 px white halo.
void draw_trajectory(Canvas& panel, const std::vector<Eigen::Vector2d>& pts, Rgb colour, int scale);

/// A scale bar of `metres` at the bottom-left of an area (x, y) .. (x + w, y + h) with its label.
void draw_scale_bar(Canvas& c, int x, int y, double metres, int scale, int text_scale = 1);

}  // namespace sw::viz
