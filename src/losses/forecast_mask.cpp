// Forecast validity mask (docs/model.md §5.3).
#include "losses/forecast_mask.h"

#include "core/error.h"

namespace sw {

torch::Tensor forecast_validity_mask(const torch::Tensor& points, const torch::Tensor& lidar2ego,
                                     const torch::Tensor& step_xy, double x_min) {
  torch::NoGradGuard no_grad;
  SW_CHECK(points.dim() >= 1 && points.size(-1) == 3, "forecast_validity_mask: points must be (..., 3), got ",
           points.sizes());
  const bool batched = lidar2ego.dim() == 3;
  SW_CHECK((lidar2ego.dim() == 2 || batched) && lidar2ego.size(-1) == lidar2ego.size(-2) &&
               (lidar2ego.size(-1) == 3 || lidar2ego.size(-1) == 4),
           "forecast_validity_mask: lidar2ego must be (3|4, 3|4) or (B, 3|4, 3|4), got ", lidar2ego.sizes());
  if (batched) {
    SW_CHECK(points.dim() >= 2 && points.size(0) == lidar2ego.size(0), "forecast_validity_mask: batched points must be (",
             lidar2ego.size(0), ", ..., 3), got ", points.sizes());
    SW_CHECK(step_xy.dim() == 2 && step_xy.size(0) == lidar2ego.size(0) && step_xy.size(1) == 2,
             "forecast_validity_mask: step_xy must be (", lidar2ego.size(0), ", 2), got ", step_xy.sizes());
  } else {
    SW_CHECK(step_xy.numel() == 2, "forecast_validity_mask: step_xy must be (2,), got ", step_xy.sizes());
  }
  const auto dev = points.device();
  const torch::Tensor r = lidar2ego.to(dev, torch::kDouble);
  const torch::Tensor tau = step_xy.to(dev, torch::kDouble).reshape({-1, 2});         // (B|1, 2)
  const torch::Tensor row0 = r.reshape({-1, r.size(-2), r.size(-1)}).select(1, 0).slice(1, 0, 2);  // (B|1, 2): R[0, :2]
  torch::Tensor shift_x = (row0 * tau).sum(1);  // x component of R [tau_x, tau_y, 0]
  if (batched) {
    std::vector<int64_t> shape(points.dim() - 1, 1);  // (B, 1, ..., 1) against px (B, ...)
    shape[0] = shift_x.size(0);
    shift_x = shift_x.reshape(shape);
  } else {
    shift_x = shift_x.reshape({});
  }
  const torch::Tensor px = points.select(-1, 0).to(torch::kDouble);
  return (px - shift_x).ge(x_min);
}

}  // namespace sw
