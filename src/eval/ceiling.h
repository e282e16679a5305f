// The ceiling of a point budget (`sparseworld ceiling`, docs/training.md "The ceiling of a config"): which
// IoU / mIoU a model with a given number of output points could reach if every point sat at the centre of a GT
// voxel with that voxel's class, scored through the evaluator's own voxelisation (thresholds, centroid filter,
// spread suppression, closing) against the same GT. A config whose ceiling is below a target cannot be trained
// to it, whatever the recipe.
#pragma once
#include <torch/torch.h>

#include <cstdint>
#include <string>
#include <vector>

#include "eval/voxelize.h"

namespace sw {

/// How the budget's points are chosen among the GT-occupied voxels of a frame.
enum class CeilingPlacement {
  kRandom,  ///< a uniformly random subset of the occupied voxels
  kCover,   ///< spread out first: voxels no two of the same class within Chebyshev distance 2, then distance 1,
            ///< then the rest (each in a random order), so that the closing fills the gaps between points
};

const char* ceiling_placement_name(CeilingPlacement p);
/// "random" or "cover"; ConfigError naming the value otherwise.
CeilingPlacement parse_ceiling_placement(const std::string& name);

/// The perfect output of `num_queries` x `points_per_query` points for one GT grid.
struct CeilingPoints {
  torch::Tensor logits;       ///< (Q, R, C) float32: +20 for the voxel's class, -20 elsewhere (padding: all -20)
  torch::Tensor points_norm;  ///< (Q, R, 3) float32 normalised w.r.t. pc_range (padding outside the range)
  int64_t placed = 0;         ///< points placed at distinct GT voxels (<= Q * R and <= occupied voxels)
  int64_t occupied = 0;       ///< GT-occupied voxels of the grid
};

/// Chooses min(Q * R, occupied) GT-occupied voxels of `gt` ((X, Y, Z) uint8, free = opts.num_classes()) by
/// `placement` (random order from `seed`), groups them into queries of R points by recursive bisection along the
/// longest axis (a balanced k-d tree), so that each query is spatially compact (the centroid filter keeps points
/// < ctr_dist_thr from their query's centroid), and fills a query's unused slots with copies of its first point. Queries with
/// no point get padding that the voxelisation drops.
CeilingPoints ceiling_points(const torch::Tensor& gt, int64_t num_queries, int64_t points_per_query,
                             const VoxelizeOptions& opts, CeilingPlacement placement, uint64_t seed);

}  // namespace sw
