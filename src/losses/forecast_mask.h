// Forecast validity mask m_i (docs/model.md §5.3 "Training-only extras", used by the losses of §6.5).
#pragma once
#include <torch/torch.h>

namespace sw {

/// Shift each forecast point by the GT ego step and keep it iff it stays in front of the range's back edge:
///   p' = lidar2ego(ego2lidar(p) + (-tau_x, -tau_y, 0)) = p - R_lidar->ego [tau_x, tau_y, 0]^T,
///   keep iff p'_x >= x_min (-40 m). Only the rotation matters (the translations cancel).
/// Unbatched: points (..., 3) m, lidar2ego (3, 3) or (4, 4) (top-left 3x3 used), step_xy (2,).
/// Batched:   points (B, ..., 3), lidar2ego (B, 3|4, 3|4), step_xy (B, 2).
/// step_xy = the GT displacement tau_{k+1} of this step (m, current LiDAR frame). Returns bool (...).
torch::Tensor forecast_validity_mask(const torch::Tensor& points, const torch::Tensor& lidar2ego,
                                     const torch::Tensor& step_xy, double x_min = -40.0);

}  // namespace sw
