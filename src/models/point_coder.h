// Normalised <-> metric coordinates (docs/model.md §0): n(p) = (p - p_min) / (p_max - p_min) per axis, never
// clamped. `pc_range` = [xmin, ymin, zmin, xmax, ymax, zmax] in metres.
#pragma once
#include <torch/torch.h>

#include <vector>

namespace sw {

/// The (3,) constants p_min and p_max - p_min in the dtype/device of `o`, made once per (range, dtype, device):
/// building them from host values per call would be a host-to-device copy on every decoder layer and forecast
/// step (a stall on CUDA, and not allowed inside CUDA-graph capture). Values are those of a float64 tensor
/// converted to the dtype, as before.
const torch::Tensor& range_min(const std::vector<double>& pc, const torch::TensorOptions& o);
const torch::Tensor& range_size(const std::vector<double>& pc, const torch::TensorOptions& o);

/// (..., 3) normalised -> metres
inline torch::Tensor denormalise_points(const torch::Tensor& n, const std::vector<double>& pc) {
  return n * range_size(pc, n.options()) + range_min(pc, n.options());
}
/// (..., 3) metres -> normalised
inline torch::Tensor normalise_points(const torch::Tensor& p, const std::vector<double>& pc) {
  return (p - range_min(pc, p.options())) / range_size(pc, p.options());
}

}  // namespace sw
