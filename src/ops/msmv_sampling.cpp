#include "ops/msmv_sampling.h"

#include "core/error.h"
#include "ops/cuda_ops.h"

namespace sw::ops {

namespace {
using torch::indexing::Slice;
}

torch::Tensor msmv_bilinear_level(const torch::Tensor& feat, const torch::Tensor& locations) {
  SW_CHECK(feat.dim() == 5, "msmv_sampling: a feature level must be (Bk, N_v, H, W, C), got ", feat.sizes());
  SW_CHECK(locations.dim() == 4 && locations.size(3) == 3,
           "msmv_sampling: locations must be (Bk, Q, P, 3), got ", locations.sizes());
  SW_CHECK(feat.size(0) == locations.size(0), "msmv_sampling: batch of features (", feat.size(0),
           ") and locations (", locations.size(0), ") differ");
  const int64_t bk = feat.size(0), nv = feat.size(1), h = feat.size(2), w = feat.size(3), c = feat.size(4);
  const int64_t q = locations.size(1), p = locations.size(2);
  const auto loc = locations.to(feat.scalar_type());

  // Pixel coordinates (align_corners mapping) and the view index (no gradient: rounding).
  const auto x = loc.select(3, 0) * static_cast<double>(w - 1);  // (Bk, Q, P)
  const auto y = loc.select(3, 1) * static_cast<double>(h - 1);
  auto view = (loc.select(3, 2).detach() * static_cast<double>(nv - 1)).round().to(torch::kLong);
  view = view.clamp(0, nv - 1);
  // 1-pixel border rule of the kernel (docs/model.md §12); NaN coordinates fail every comparison.
  const auto inside = (y > -1.0) & (y < static_cast<double>(h)) & (x > -1.0) & (x < static_cast<double>(w));

  // Integer taps from clamped copies (huge or NaN coordinates must not overflow the cast); the bilinear
  // coefficients use the unclamped values so their gradient w.r.t. x and y is exact inside the map.
  const auto xs = torch::where(inside, x.detach(), torch::zeros_like(x)).floor();
  const auto ys = torch::where(inside, y.detach(), torch::zeros_like(y)).floor();
  const auto x0 = xs.to(torch::kLong), y0 = ys.to(torch::kLong);
  const auto fx = x - xs, fy = y - ys;  // in [0, 1) inside; differentiable in x, y
  const auto flat = feat.reshape({bk, nv * h * w, c});
  auto out = torch::zeros({bk, q, p, c}, feat.options());
  for (int dy = 0; dy <= 1; ++dy) {
    for (int dx = 0; dx <= 1; ++dx) {
      const auto xc = x0 + dx, yc = y0 + dy;
      const auto ok = inside & (xc >= 0) & (xc <= w - 1) & (yc >= 0) & (yc <= h - 1);
      const auto idx = torch::where(ok, (view * h + yc) * w + xc, torch::zeros_like(xc));  // (Bk, Q, P)
      const auto gathered = torch::gather(flat, 1, idx.reshape({bk, q * p, 1}).expand({bk, q * p, c}))
                                .reshape({bk, q, p, c});
      const auto wx = dx ? fx : 1.0 - fx;
      const auto wy = dy ? fy : 1.0 - fy;
      const auto coef = torch::where(ok, wx * wy, torch::zeros_like(wx));
      out = out + coef.unsqueeze(-1) * gathered;
    }
  }
  return out;
}

torch::Tensor msmv_sampling(const std::vector<torch::Tensor>& feats, const torch::Tensor& locations,
                            const torch::Tensor& weights, OpBackend backend) {
  if (use_cuda_kernel(backend, locations.device())) {
    std::vector<torch::Tensor> f32;
    for (const auto& f : feats) f32.push_back(f.scalar_type() == torch::kFloat ? f : f.to(torch::kFloat));
    return msmv_sampling_cuda(f32, locations.to(torch::kFloat), weights.to(torch::kFloat));
  }
  return msmv_sampling_reference(feats, locations, weights);
}

torch::Tensor msmv_sampling_reference(const std::vector<torch::Tensor>& feats, const torch::Tensor& locations,
                                      const torch::Tensor& weights) {
  SW_CHECK(!feats.empty(), "msmv_sampling: no feature levels");
  SW_CHECK(weights.dim() == 4 && weights.size(3) == static_cast<int64_t>(feats.size()),
           "msmv_sampling: weights must be (Bk, Q, P, L=", feats.size(), "), got ", weights.sizes());
  SW_CHECK(weights.size(0) == locations.size(0) && weights.size(1) == locations.size(1) &&
               weights.size(2) == locations.size(2),
           "msmv_sampling: weights ", weights.sizes(), " do not match locations ", locations.sizes());
  const int64_t c = feats[0].size(4);
  torch::Tensor out;
  for (size_t l = 0; l < feats.size(); ++l) {
    SW_CHECK(feats[l].size(4) == c && feats[l].size(1) == feats[0].size(1),
             "msmv_sampling: level ", l, " has shape ", feats[l].sizes(), ", level 0 has ", feats[0].sizes());
    const auto wl = weights.select(3, static_cast<int64_t>(l)).to(feats[l].scalar_type()).unsqueeze(-1);
    const auto term = wl * msmv_bilinear_level(feats[l], locations);
    out = out.defined() ? out + term : term;
  }
  return out.permute({0, 1, 3, 2}).contiguous();  // (Bk, Q, C, P)
}

}  // namespace sw::ops
