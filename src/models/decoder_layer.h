// One Range-Adaptive Perception decoder layer (docs/model.md §4): PE, 4-D sampling, adaptive mixing,
// TS-MHSA, FFN (post-norm) and the occupancy head. Submodule names equal the reference's
// `pts_bbox_head.transformer.decoder.decoder_layers.{l}.*`.
#pragma once
#include <torch/torch.h>

#include <vector>

#include "core/occ_labels.h"
#include "models/adaptive_mixing.h"
#include "models/model_config.h"
#include "models/sampling.h"
#include "models/self_attention.h"

namespace sw {

constexpr double kClsBiasInit = -4.59511985013459;  ///< -log((1 - 0.01) / 0.01), docs/model.md §4.6

/// A Sequential with a concrete forward, so it can be nested inside another Sequential.
class NestedSequentialImpl : public torch::nn::SequentialImpl {
 public:
  using SequentialImpl::SequentialImpl;
  torch::Tensor forward(torch::Tensor x) { return SequentialImpl::forward(x); }
};
TORCH_MODULE(NestedSequential);

/// mmcv FFN(num_fcs = 2) with its identity residual: x + Dropout(Linear(Dropout(ReLU(Linear(x))))).
/// Names: layers.0.0 (first Linear), layers.1 (second Linear).
class FFNImpl : public torch::nn::Module {
 public:
  FFNImpl(int64_t embed_dims, int64_t hidden, double dropout);
  torch::Tensor forward(const torch::Tensor& x) { return x + layers->forward(x); }
  torch::nn::Sequential layers{nullptr};
};
TORCH_MODULE(FFN);

struct DecoderLayerOutput {
  torch::Tensor x;       ///< (B, N, D) features after LayerNorm3
  torch::Tensor logits;  ///< (B, N, R_out, 17) class logits (point-major)
  torch::Tensor points;  ///< (B, N, R_out, 3) normalised: n(mean_r d(points_in) + reg_scale * REG(x))
};

class DecoderLayerImpl : public torch::nn::Module {
 public:
  /// r_in / r_out: points per query in and out (docs/model.md §4: R_in = r_{l-1}, r_{-1} = 1).
  DecoderLayerImpl(const ModelConfig& cfg, int64_t r_in, int64_t r_out, int64_t image_h, int64_t image_w);

  /// points (B, N, r_in, 3) normalised (the caller detaches them, docs/model.md §4.7); x (B, N, D);
  /// feats/ego2img as Sampling::forward; mask (N, N) temporal mask or undefined.
  DecoderLayerOutput forward(const torch::Tensor& points, torch::Tensor x, const std::vector<torch::Tensor>& feats,
                             const torch::Tensor& ego2img, const torch::Tensor& mask = {});

  torch::nn::Sequential position_encoder{nullptr}, cls_branch{nullptr}, reg_branch{nullptr};
  SelfAttention self_attn{nullptr};
  Sampling sampling{nullptr};
  AdaptiveMixing mixing{nullptr};
  FFN ffn{nullptr};
  torch::nn::LayerNorm norm1{nullptr}, norm2{nullptr}, norm3{nullptr};

 private:
  int64_t r_in_, r_out_;
  double reg_scale_;
  std::vector<double> pc_range_;
};
TORCH_MODULE(DecoderLayer);

/// Linear(in -> D) - LayerNorm - ReLU - Linear(D -> D) - LayerNorm - ReLU (names .0 .1 .3 .4;
/// docs/model.md §4.1, §5.1).
torch::nn::Sequential make_position_encoder(int64_t in, int64_t dims);

}  // namespace sw
