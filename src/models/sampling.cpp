#include "models/sampling.h"

#include "core/error.h"
#include "models/point_coder.h"
#include "ops/msmv_sampling.h"

namespace sw {

namespace nn = torch::nn;

SamplingImpl::SamplingImpl(const SamplingOptions& o) : o_(o) {
  const int64_t gp = o.num_groups() * o.num_points();
  sampling_offset = register_module("sampling_offset", nn::Linear(o.embed_dims(), gp * 3));
  scale_weights = register_module("scale_weights", nn::Linear(o.embed_dims(), gp * o.num_levels()));
  torch::NoGradGuard ng;
  nn::init::zeros_(sampling_offset->weight);
  nn::init::uniform_(sampling_offset->bias, -0.5, 0.5);
}

torch::Tensor SamplingImpl::forward(const torch::Tensor& points, const torch::Tensor& x,
                                    const std::vector<torch::Tensor>& feats, const torch::Tensor& ego2img,
                                    SamplingGeometry* geometry) {
  const int64_t b = points.size(0), n = points.size(1), r = points.size(2);
  const int64_t t = o_.num_frames(), nv = o_.num_views(), g = o_.num_groups(), p = o_.num_points(),
                l = o_.num_levels();
  SW_CHECK(ego2img.dim() == 4 && ego2img.size(0) == b && ego2img.size(1) == t * nv,
           "sampling: ego2img must be (B=", b, ", T*V=", t * nv, ", 4, 4), got ", ego2img.sizes());
  SW_CHECK(static_cast<int64_t>(feats.size()) == l, "sampling: expected ", l, " feature levels, got ", feats.size());

  // centre and unbiased spread of the query's points, metres (docs/model.md §4.2); zero spread for one point
  const auto pm = denormalise_points(points, o_.pc_range());
  const auto centre = pm.mean(2, true);                                       // (B, N, 1, 3)
  const auto spread = r > 1 ? pm.std(2, /*unbiased=*/true, true) : torch::zeros_like(centre);
  const auto offsets = sampling_offset(x).view({b, n, g * p, 3});
  const auto samples = centre + offsets * spread;                             // (B, N, G*P, 3) metres

  // level weights: softmax over L, same for all frames
  const auto omega = torch::softmax(scale_weights(x).view({b, n, g, p, l}), -1);

  // projection into all T*V images: h = A [S; 1]
  const auto hom = torch::cat({samples, torch::ones_like(samples.narrow(-1, 0, 1))}, -1).view({b, 1, n * g * p, 4});
  const auto h = torch::matmul(hom, ego2img.to(hom.scalar_type()).transpose(-1, -2));  // (B, TV, NGP, 4)
  const auto z = h.select(-1, 2);
  const auto zc = torch::clamp_min(z, 1e-5);
  const auto u = (h.select(-1, 0) / zc) / static_cast<double>(o_.image_w());
  const auto v = (h.select(-1, 1) / zc) / static_cast<double>(o_.image_h());
  const auto valid = ((z > 1e-5) & (u > 0) & (u < 1) & (v > 0) & (v < 1)).view({b, t, nv, n, g, p});

  // first valid view in camera order, view 0 when none is valid (docs/model.md §4.2 steps 3-4)
  auto order = torch::arange(nv, 0, -1, valid.options().dtype(torch::kLong)).view({1, 1, nv, 1, 1, 1});
  auto score = valid.to(torch::kLong) * order;
  auto chosen = std::get<1>(score.max(2, true));                         // (B, T, 1, N, G, P)
  const auto any_valid = valid.any(2, true);
  chosen = torch::where(any_valid, chosen, torch::zeros_like(chosen));
  const auto u_sel = torch::gather(u.view({b, t, nv, n, g, p}), 2, chosen).squeeze(2);  // (B, T, N, G, P)
  const auto v_sel = torch::gather(v.view({b, t, nv, n, g, p}), 2, chosen).squeeze(2);
  const auto view_coord = nv > 1 ? chosen.squeeze(2).to(u.scalar_type()) / static_cast<double>(nv - 1)
                                 : torch::zeros_like(u_sel);
  auto loc = torch::stack({u_sel, v_sel, view_coord}, -1)          // (B, T, N, G, P, 3)
                 .permute({0, 1, 3, 2, 4, 5})                     // (B, T, G, N, P, 3)
                 .reshape({b * t * g, n, p, 3});

  // level weights in kernel order (docs/model.md §4.2 step 6)
  torch::Tensor w;
  if (o_.level_weight_pairing() == LevelWeightPairing::kReference) {
    // flattened b*G*T + g*T + t and paired by flat index with the locations' b*T*G + t*G + g [QUIRK]
    w = omega.permute({0, 2, 1, 3, 4}).unsqueeze(2).expand({b, g, t, n, p, l}).reshape({b * g * t, n, p, l});
  } else {
    w = omega.permute({0, 2, 1, 3, 4}).unsqueeze(1).expand({b, t, g, n, p, l}).reshape({b * t * g, n, p, l});
  }
  if (geometry) {
    geometry->locations = loc;
    geometry->weights = w;
    geometry->valid = torch::gather(valid, 2, chosen).squeeze(2);
  }
  // fused CUDA kernel when built with CUDA and the tensors live there; else the ATen reference (same contract)
  // (under bf16 autocast the kernel still reads/accumulates in float32: SparseWorld::to_kernel_layout hands it
  // float32 levels, so ops::msmv_sampling's cast is a no-op there; locations and weights are cast, the output is
  // float32)
  const torch::Tensor out = ops::msmv_sampling(feats, loc, w, backend_);  // (B*T*G, N, C, P)
  const int64_t c = out.size(2);
  return out.view({b, t, g, n, c, p}).permute({0, 3, 2, 1, 5, 4}).reshape({b, n, g, t * p, c});
}

}  // namespace sw
