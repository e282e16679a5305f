// Where the predicted points of one horizon land and how sure the classifier is there (docs/training.md, "Why the
// scenes are not fitted"): every point is looked up in the GT grid of its own frame (the voxel its position falls
// in) and sorted into "lands on an occupied voxel" or "lands on free space (or outside the grid)"; for both groups
// the distribution of the maximum class score, the share the voxelisation keeps (the keep-mask of
// eval/voxelize.h: score above the arg-max class's threshold and within ctr_dist_thr of the query's centroid), and
// for the occupied group, per GT class, the score of the true class and the shares with the right arg-max. From the
// GT side, per class: which share of its voxels holds a predicted point at all, and which a kept point of the right
// arg-max.
//
// It explains a low IoU / mIoU without guessing: points that land on occupied voxels but score below their
// threshold are a classifier that is unsure; points kept on free space are geometry that is wrong.
#pragma once
#include <torch/torch.h>

#include <array>
#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include "eval/voxelize.h"

namespace sw {

class ScoreDiagnostics {
 public:
  static constexpr int kBins = 20;  ///< maximum-score histogram bins of width 0.05

  explicit ScoreDiagnostics(VoxelizeOptions vox);

  /// One sample of one horizon. logits (Q, R, C) and points_norm (Q, R, 3) as voxelize_occupancy() takes them;
  /// gt (X, Y, Z) integer labels of the same frame, C = free. Any device; the counts come back to the host.
  void add(const torch::Tensor& logits, const torch::Tensor& points_norm, const torch::Tensor& gt);

  struct Group {
    int64_t points = 0;
    int64_t kept = 0;                      ///< passes the voxelisation's keep-mask
    int64_t above_thr = 0;                 ///< max score > threshold of the arg-max class (ignoring the centroid rule)
    double max_score_sum = 0;
    std::array<int64_t, kBins> hist{};     ///< of the maximum class score
    double quantile(double q) const;       ///< of the maximum score, from the histogram (bin centre)
  };
  struct ClassRow {
    int64_t points = 0;        ///< points landing on a GT voxel of this class
    double true_score_sum = 0; ///< sigmoid score of this class at those points
    int64_t argmax_right = 0;  ///< arg-max class is this class
    int64_t kept_right = 0;    ///< ... and the point is kept by the voxelisation
    int64_t gt_voxels = 0;     ///< GT voxels of this class
    int64_t gt_reached = 0;    ///< ... holding at least one predicted point (any score)
    int64_t gt_right_kept = 0; ///< ... holding a kept point whose arg-max is this class
  };

  const Group& occupied() const { return occupied_; }
  const Group& free_space() const { return free_; }
  const std::vector<ClassRow>& classes() const { return classes_; }

  /// Scalars under `prefix` (e.g. "diagnostics/scores/0s/"): occupied/share, occupied/kept, occupied/above_thr,
  /// occupied/max_score_{mean,p10,p50,p90}, the same for free/, class/<name>/{points,true_score,argmax,kept} for
  /// every class with points, and class/<name>/{gt_voxels,gt_reached,gt_right_kept} for every class with GT
  /// voxels. Shares are fractions in [0, 1]; scores are probabilities.
  std::map<std::string, double> scalars(const std::string& prefix) const;

 private:
  void add_gt_reach(const torch::Tensor& row, const torch::Tensor& inside, const torch::Tensor& right_kept,
                    const torch::Tensor& gt_flat);
  VoxelizeOptions vox_;
  Group occupied_, free_;
  std::vector<ClassRow> classes_;
};

/// Unit of a key written by ScoreDiagnostics::scalars(): "probability" (scores), "count" (class/<name>/points) or
/// "percent" (shares); "" when `key` is not one of them.
std::string score_diagnostics_unit(const std::string& key);

}  // namespace sw
