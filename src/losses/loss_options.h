// Options of the occupancy point-set losses (docs/model.md §6.1), with the reference defaults.
// Kept free of the config headers (losses sit below train in the library graph); loss_options_from() fills
// them from `train.loss` (sw::LossConfig) by field name.
#pragma once
#include <cmath>
#include <cstdint>
#include <string>
#include <vector>

#include "core/choice.h"
#include "ops/nearest_neighbor.h"

namespace sw {

/// train.loss.chamfer [compat]: SmoothL1 of the matched distances (reference code) or squared L2 (paper),
/// docs/model.md §6.1.
enum class PointLoss { kSmoothL1, kSquaredL2 };

template <>
struct ChoiceNames<PointLoss> {
  static constexpr Named<PointLoss> list[] = {{PointLoss::kSmoothL1, "smooth_l1"}, {PointLoss::kSquaredL2, "squared_l2"}};
};

struct PointSetLossOptions {
  PointLoss chamfer = PointLoss::kSmoothL1;
  double pts_beta = 0.2;              ///< SmoothL1 beta (m)
  double pts_weight = 0.5;            ///< weight of each direction of the point loss
  double cls_weight = 2.0;            ///< focal-loss weight
  double focal_gamma = 2.0;
  double focal_alpha = 0.25;
  double empty_dist_thr = 0.2;        ///< GT point farther than this from its matched prediction ...
  double empty_weight = 3.0;          ///< ... gets this weight
  std::vector<int64_t> half_weight_labels = {11, 15, 16};  ///< GT labels whose point weight is halved
  double half_weight = 0.5;
  std::vector<double> cls_weights = {3, 2, 3, 2, 2, 3, 3, 2, 3, 2, 2, 1, 2, 1, 1, 1, 1};  ///< per logit column
  double dist_norm = std::sqrt(80.0 * 80.0 + 80.0 * 80.0);  ///< 113.137: range diagonal of the distance factor
  double prox_min = 0.4;              ///< clamp(1 / ||x - y||, prox_min, prox_max)
  double prox_max = 1.0;
  NearestNeighborOptions nn;          ///< how nearest_neighbor searches (chunk, grid, backend)
  NearestNeighborFn matcher;          ///< optional replacement for nearest_neighbor (e.g. a benchmark's)
};

/// Fill PointSetLossOptions from a struct with LossConfig's field names (train.loss).
template <class LossConfigT>
PointSetLossOptions loss_options_from(const LossConfigT& c) {
  PointSetLossOptions o;
  o.chamfer = c.chamfer;
  o.pts_beta = c.pts_beta;
  o.pts_weight = c.pts_weight;
  o.cls_weight = c.cls_weight;
  o.focal_gamma = c.focal_gamma;
  o.focal_alpha = c.focal_alpha;
  o.empty_dist_thr = c.empty_dist_thr;
  o.empty_weight = c.empty_weight;
  o.half_weight_labels = c.half_weight_labels;
  o.half_weight = c.half_weight;
  o.cls_weights = c.cls_weights;
  o.nn.chunk(c.nn_chunk);
  return o;
}

}  // namespace sw
