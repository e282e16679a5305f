// Planning metrics (docs/data-eval.md §5.4): L2 and collision rate at 1/2/3 s of the ego trajectory against
// ST-P3 BEV obstacle maps, as AD-MLP/deps/stp3 `PlanningMetric` (UniAD style) computes them, optionally with
// AD-MLP's `PlanningMetric_3` differences, and reported under two protocols:
//   * ST-P3 / AD-MLP / VAD ("stp3"): the value for T is the mean over the first n = 2T steps;
//   * UniAD ("uniad"): the value at step n = 2T only.
//
// Frames: trajectories are positions (m) in the CURRENT LiDAR frame, x right, y forward, at +0.5 s .. +3.0 s
// (cumulative sums of the per-step deltas). The BEV obstacle grid is ST-P3's: 200 x 200 cells of 0.5 m covering
// +-50 m, cell centre -49.75 + 0.5 * index, rows = forward, cols = left, in the yaw-only ego frame. The ~1 m
// LiDAR-to-ego offset is NOT corrected (inherited ST-P3/UniAD quirk, replicated on purpose).
#pragma once
#include <torch/torch.h>

#include <array>
#include <cstdint>
#include <string>
#include <vector>

namespace sw {

constexpr int64_t kBevCells = 200;
constexpr double kBevResolution = 0.5;  ///< m per cell
constexpr double kBevStart = -49.75;    ///< centre of cell 0 (m)
constexpr double kEgoLength = 4.084;    ///< m
constexpr double kEgoWidth = 1.85;      ///< m
constexpr double kEgoForwardShift = 0.5;  ///< footprint centred this far ahead of the LiDAR origin (m)

using Pixel = std::array<int64_t, 2>;  ///< (row, col)

/// Pixels (row, col) whose integer coordinates lie strictly inside the polygon given by vertex rows/cols, as
/// `skimage.draw.polygon(rows, cols)` does for the footprint (no clipping).
std::vector<Pixel> polygon_pixels(const std::vector<double>& rows, const std::vector<double>& cols);

/// The ego footprint at the origin: length x width rectangle centred `shift` m ahead, never rotated, as BEV
/// pixels. Default: rows 97..104 x cols 98..101 (32 pixels).
std::vector<Pixel> ego_footprint_pixels(double length = kEgoLength, double width = kEgoWidth,
                                        double shift = kEgoForwardShift);

/// A ground-truth box in the current yaw-only ego frame (x forward, y left, m); yaw = heading from +x towards +y.
struct BevBox {
  double x = 0, y = 0;
  double width = 0, length = 0;  ///< nuScenes size (w, l): width across, length along the heading
  double yaw = 0;
};

/// ST-P3 obstacle raster of one time step: each box is drawn as a filled polygon with vertices
/// round((p + 50) / 0.5) (half to even; row from x, col from y), clipped to the grid like cv2.fillPoly. The fill is
/// the closed polygon plus its 8-connected edges, which matches cv2.fillPoly for axis-aligned boxes (slanted edges
/// may differ from OpenCV by a pixel). Returns (200, 200) bool.
torch::Tensor rasterize_obstacles(const std::vector<BevBox>& boxes);

struct PlanningOptions {
  /// AD-MLP `PlanningMetric_3`: a prediction slice with max|p| < 0.1 m is set to 0, the lateral axis reaches
  /// the raster mirrored (col from +x instead of -x), and obj_col is always 0 [DEPARTS, docs/data-eval.md §8.5].
  bool admlp_variant = false;
  std::vector<int64_t> horizons_s = {1, 2, 3};  ///< T in seconds; n = 2T steps of 0.5 s
};

/// (forward, left) of a LiDAR-frame point (x right, y forward): (y, -x); mirrored variant: (y, x).
std::array<float, 2> lidar_to_bev(float x, float y, bool mirrored = false);

/// Whether the footprint translated to (forward, left) metres touches an obstacle of `occ` ((200, 200), CPU,
/// contiguous uint8/bool): row = int(forward / 0.5 + rr), col = int(left / 0.5 + cc), each clipped to [0, 199].
bool footprint_collides(float forward, float left, const std::vector<Pixel>& footprint, const torch::Tensor& occ);

/// Point variant (obj_col): row = int((forward + 49.75) / 0.5), col = int((left + 49.75) / 0.5), counted only
/// when both are in [0, 200) (no clipping). Returns false outside the grid.
bool point_collides(float forward, float left, const torch::Tensor& occ);

struct PlanningHorizon {
  int64_t seconds = 0;
  int64_t steps = 0;                    ///< n = 2T
  std::vector<double> l2_per_step;      ///< mean over samples of ||pred_t - gt_t|| (m), t < n
  std::vector<double> box_col_per_step;  ///< obj_box_col per step (fraction of samples)
  std::vector<double> obj_col_per_step;  ///< obj_col per step (fraction of samples)
  // the two protocols
  double l2_stp3 = 0, l2_uniad = 0;            ///< m
  double col_stp3 = 0, col_uniad = 0;          ///< obj_box_col, fraction
  double obj_col_stp3 = 0, obj_col_uniad = 0;  ///< point collision, fraction
};

struct PlanningResult {
  int64_t num_samples = 0;
  bool admlp_variant = false;
  std::vector<PlanningHorizon> horizons;
  /// "Avg." columns: mean over the horizons of the given protocol value
  double avg_l2_stp3() const;
  double avg_l2_uniad() const;
  double avg_col_stp3() const;
  double avg_col_uniad() const;
  double avg_obj_col_stp3() const;
  double avg_obj_col_uniad() const;
};

class PlanningEvaluator {
 public:
  explicit PlanningEvaluator(PlanningOptions opts = {});

  /// One sample. pred, gt: (S, 2) (or (S, >=2), only x, y are read) LiDAR-frame positions at +0.5 .. +S*0.5 s;
  /// gt is rows 1.. of ST-P3's gt_trajectory (row 0, the present pose, excluded). occupancy: (S', 200, 200),
  /// nonzero = obstacle, for the same future steps. S and S' must cover the longest horizon (2 * max T).
  /// Where the GT footprint collides at a step, that step adds 0 to the collision counts of this sample but the
  /// sample stays in the denominator. Throws DataError on bad shapes or non-finite values.
  void add(const torch::Tensor& pred, const torch::Tensor& gt, const torch::Tensor& occupancy,
           const std::string& what = "sample");

  int64_t num_samples() const { return total_; }
  PlanningResult result() const;

 private:
  struct Acc {
    std::vector<double> l2;
    std::vector<int64_t> box_col, obj_col;
  };
  PlanningOptions opts_;
  std::vector<Pixel> footprint_;
  std::vector<Acc> acc_;  ///< one per horizon (the AD-MLP zeroing depends on the evaluated slice)
  int64_t total_ = 0;
};

}  // namespace sw
