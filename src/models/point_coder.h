// Normalised <-> metric coordinates (model-spec 0): n(p) = (p - p_min) / (p_max - p_min) per axis, never
// clamped. `pc_range` = [xmin, ymin, zmin, xmax, ymax, zmax] in metres.
#pragma once
#include <torch/torch.h>

#include <vector>

namespace sw {

inline torch::Tensor range_min(const std::vector<double>& pc, const torch::TensorOptions& o) {
  return torch::tensor({pc[0], pc[1], pc[2]}, torch::TensorOptions().dtype(torch::kFloat64)).to(o);
}
inline torch::Tensor range_size(const std::vector<double>& pc, const torch::TensorOptions& o) {
  return torch::tensor({pc[3] - pc[0], pc[4] - pc[1], pc[5] - pc[2]}, torch::TensorOptions().dtype(torch::kFloat64))
      .to(o);
}
/// (..., 3) normalised -> metres
inline torch::Tensor denormalise_points(const torch::Tensor& n, const std::vector<double>& pc) {
  return n * range_size(pc, n.options()) + range_min(pc, n.options());
}
/// (..., 3) metres -> normalised
inline torch::Tensor normalise_points(const torch::Tensor& p, const std::vector<double>& pc) {
  return (p - range_min(pc, p.options())) / range_size(pc, p.options());
}

}  // namespace sw
