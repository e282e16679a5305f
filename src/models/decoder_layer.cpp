#include "models/decoder_layer.h"

#include "core/error.h"
#include "models/point_coder.h"

namespace sw {

namespace nn = torch::nn;

torch::nn::Sequential make_position_encoder(int64_t in, int64_t dims) {
  return nn::Sequential(nn::Linear(in, dims), nn::LayerNorm(nn::LayerNormOptions({dims})), nn::ReLU(),
                        nn::Linear(dims, dims), nn::LayerNorm(nn::LayerNormOptions({dims})), nn::ReLU());
}

FFNImpl::FFNImpl(int64_t embed_dims, int64_t hidden, double dropout) {
  layers = register_module(
      "layers", nn::Sequential(NestedSequential(nn::Linear(embed_dims, hidden), nn::ReLU(), nn::Dropout(dropout)),
                               nn::Linear(hidden, embed_dims), nn::Dropout(dropout)));
}

DecoderLayerImpl::DecoderLayerImpl(const ModelConfig& cfg, int64_t r_in, int64_t r_out, int64_t image_h,
                                   int64_t image_w)
    : r_in_(r_in), r_out_(r_out), reg_scale_(cfg.reg_scale), pc_range_(cfg.pc_range) {
  const int64_t d = cfg.embed_dims;
  position_encoder = register_module("position_encoder", make_position_encoder(3 * r_in, d));
  self_attn = register_module("self_attn", SelfAttention(d, cfg.num_heads, cfg.dropout, cfg.pc_range,
                                                         cfg.distance_bias, cfg.tau_constraint));
  sampling = register_module(
      "sampling", Sampling(SamplingOptions()
                               .embed_dims(d)
                               .num_frames(cfg.num_frames)
                               .num_views(cfg.num_views)
                               .num_groups(cfg.num_groups)
                               .num_points(cfg.num_points)
                               .num_levels(cfg.num_levels)
                               .image_h(image_h)
                               .image_w(image_w)
                               .pc_range(cfg.pc_range)
                               .level_weight_pairing(cfg.level_weight_pairing)));
  mixing = register_module("mixing", AdaptiveMixing(d, cfg.num_points * cfg.num_frames, cfg.num_groups,
                                                    cfg.mixing_out_points));
  ffn = register_module("ffn", FFN(d, cfg.ffn_dims, cfg.dropout));
  norm1 = register_module("norm1", nn::LayerNorm(nn::LayerNormOptions({d})));
  norm2 = register_module("norm2", nn::LayerNorm(nn::LayerNormOptions({d})));
  norm3 = register_module("norm3", nn::LayerNorm(nn::LayerNormOptions({d})));
  cls_branch = register_module(
      "cls_branch", nn::Sequential(nn::Linear(d, d), nn::LayerNorm(nn::LayerNormOptions({d})), nn::ReLU(),
                                   nn::Linear(d, d), nn::LayerNorm(nn::LayerNormOptions({d})), nn::ReLU(),
                                   nn::Linear(d, occ::kNumClasses * r_out)));
  reg_branch = register_module("reg_branch", nn::Sequential(nn::Linear(d, d), nn::ReLU(), nn::Linear(d, d),
                                                            nn::ReLU(), nn::Linear(d, 3 * r_out)));
  torch::NoGradGuard ng;
  nn::init::constant_(cls_branch[6]->as<nn::Linear>()->bias, kClsBiasInit);
}

DecoderLayerOutput DecoderLayerImpl::forward(const torch::Tensor& points, torch::Tensor x,
                                             const std::vector<torch::Tensor>& feats, const torch::Tensor& ego2img,
                                             const torch::Tensor& mask) {
  SW_CHECK(points.dim() == 4 && points.size(2) == r_in_ && points.size(3) == 3, "decoder layer: points must be (B, N, ",
           r_in_, ", 3), got ", points.sizes());
  const int64_t b = points.size(0), n = points.size(1);
  x = x + position_encoder->forward(points.flatten(2, 3));             // 4.1, point-major flattening
  x = norm1(mixing(sampling(points, x, feats, ego2img), x));           // 4.2-4.3
  x = norm2(self_attn(points, x, mask));                               // 4.4
  x = norm3(ffn(x));                                                   // 4.5
  DecoderLayerOutput out;
  out.x = x;
  out.logits = cls_branch->forward(x).view({b, n, r_out_, occ::kNumClasses});
  const auto delta = reg_scale_ * reg_branch->forward(x).view({b, n, r_out_, 3});  // metres
  out.points = normalise_points(denormalise_points(points, pc_range_).mean(2, true) + delta, pc_range_);
  return out;
}

}  // namespace sw
