// Shared fixtures of the model tests: a tiny configuration and a ring of pinhole cameras.
#pragma once
#include <torch/torch.h>

#include <cmath>
#include <vector>

#include "models/model_config.h"
#include "models/sparse_world.h"

namespace sw::test {

constexpr int64_t kTinyH = 32, kTinyW = 88;

/// 2 layers, 16 + 4 + 4 queries, 2 frames x 2 views, ResNet-18, 32-d features.
inline ModelConfig tiny_config() {
  ModelConfig c;
  c.embed_dims = 32;
  c.num_query = 16;
  c.num_fu_query = {4, 4};
  c.num_frames = 2;
  c.num_views = 2;
  c.num_levels = 4;
  c.num_groups = 2;
  c.num_points = 2;
  c.num_layers = 2;
  c.num_refines = {1, 4};
  c.num_heads = 4;
  c.ffn_dims = 64;
  c.mixing_out_points = 4;
  c.backbone.depth = 18;
  c.backbone.fpn_channels = 32;
  c.backbone.with_cp = false;
  return c;
}

/// Pinhole camera looking along yaw `psi` (rad) from height 1.5 m, displaced by `dx` metres along the ego x
/// axis; 90 degree horizontal field of view on a W x H image. Ego (x fwd, y left, z up) -> pixels (u*d, v*d, d, 1).
inline torch::Tensor pinhole(double psi, double dx, int64_t h, int64_t w) {
  const double fx = w / 2.0, fy = w / 2.0, cx = w / 2.0, cy = h / 2.0;
  auto k = torch::tensor({fx, 0.0, cx, 0.0, 0.0, fy, cy, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0},
                         torch::kFloat64)
               .view({4, 4});
  const double s = std::sin(psi), c = std::cos(psi);
  // camera axes: x right = (s, -c, 0), y down = (0, 0, -1), z forward = (c, s, 0); origin at (dx, 0, 1.5)
  auto e = torch::tensor({s, -c, 0.0, -s * dx, 0.0, 0.0, -1.0, 1.5, c, s, 0.0, -c * dx, 0.0, 0.0, 0.0, 1.0},
                         torch::kFloat64)
               .view({4, 4});
  return torch::matmul(k, e).to(torch::kFloat32);
}

/// (B, T*V, 4, 4): V cameras spread evenly in yaw; frame t displaced by -2 t metres (ego moved forward).
inline torch::Tensor ring_cameras(int64_t b, int64_t t, int64_t v, int64_t h, int64_t w) {
  std::vector<torch::Tensor> mats;
  for (int64_t it = 0; it < t; ++it)
    for (int64_t iv = 0; iv < v; ++iv) mats.push_back(pinhole(2.0 * M_PI * iv / v, -2.0 * it, h, w));
  return torch::stack(mats).unsqueeze(0).expand({b, t * v, 4, 4}).contiguous();
}

/// FPN-like random features in kernel layout for an H x W input (strides 4..32, conv rounding).
inline std::vector<torch::Tensor> random_feats(const ModelConfig& c, int64_t b, int64_t h, int64_t w) {
  std::vector<torch::Tensor> f;
  int64_t hh = (h + 1) / 2, ww = (w + 1) / 2;  // stem conv
  hh = (hh + 1) / 2;                            // max-pool
  ww = (ww + 1) / 2;
  for (int64_t l = 0; l < c.num_levels; ++l) {
    f.push_back(torch::randn({b * c.num_frames * c.num_groups, c.num_views, hh, ww, c.embed_dims / c.num_groups}));
    hh = (hh + 1) / 2;
    ww = (ww + 1) / 2;
  }
  return f;
}

/// A tiny model built from `seed` in eval mode.
inline SparseWorld tiny_model(const ModelConfig& c, int64_t seed = 3) {
  torch::manual_seed(seed);
  SparseWorld m(c, kTinyH, kTinyW);
  m->eval();
  return m;
}

/// Standard inputs (no images: use forward_head with random_feats) for the tiny model.
inline SparseWorldInputs tiny_inputs(const ModelConfig& c, int64_t b, int64_t seed = 5) {
  torch::manual_seed(seed);
  SparseWorldInputs in;
  in.ego2img = ring_cameras(b, c.num_frames, c.num_views, kTinyH, kTinyW);
  in.ego_state = torch::randn({b, c.ego_state_dim});
  in.stamps = block_stamps(c);
  in.temporal_mask = true;
  in.forecast_steps = c.num_future_frames();
  return in;
}

}  // namespace sw::test
