// ResNet image backbone (docs/model.md §2): mmdet `ResNet`, style 'pytorch' (stride on the 3x3 conv), plain
// 7x7 stem + max-pool, out_indices (0, 1, 2, 3) -> C2..C5. Submodule names equal the reference checkpoint's
// names after the `img_backbone.` prefix (conv1, bn1, layer1.0.conv1, layer1.0.downsample.0, ...).
#pragma once
#include <torch/torch.h>

#include <vector>

namespace sw {

struct ResNetOptions {
  TORCH_ARG(int64_t, depth) = 50;          ///< 18, 34 (BasicBlock) or 50, 101 (Bottleneck)
  TORCH_ARG(int64_t, frozen_stages) = 1;   ///< -1: none; 0: stem; k: stem + layer1..layerk (no grad, eval)
  TORCH_ARG(bool, norm_eval) = true;       ///< every BatchNorm stays in eval mode (frozen statistics)
  TORCH_ARG(bool, with_cp) = false;        ///< activation checkpointing per residual block (memory only)
};

/// One residual block (BasicBlock when `bottleneck` is false). Names: conv1 bn1 conv2 bn2 [conv3 bn3]
/// [downsample.0 (1x1 conv) downsample.1 (BN)].
class ResBlockImpl : public torch::nn::Module {
 public:
  ResBlockImpl(int64_t in_ch, int64_t planes, int64_t stride, bool bottleneck);
  /// x (N, in_ch, H, W) -> (N, planes * expansion, ceil(H / stride), ceil(W / stride))
  torch::Tensor forward(torch::Tensor x);
  static int64_t expansion(bool bottleneck) { return bottleneck ? 4 : 1; }

 private:
  bool bottleneck_;
  torch::nn::Conv2d conv1{nullptr}, conv2{nullptr}, conv3{nullptr};
  torch::nn::BatchNorm2d bn1{nullptr}, bn2{nullptr}, bn3{nullptr};
  torch::nn::Sequential downsample{nullptr};
};
TORCH_MODULE(ResBlock);

class ResNetImpl : public torch::nn::Module {
 public:
  explicit ResNetImpl(const ResNetOptions& options = {});

  /// images (N, 3, H, W) float32, normalised RGB -> {C2, C3, C4, C5}: (N, c_i, H/4, W/4) ... (N, c_i, H/32, W/32)
  /// (sizes rounded up as the convolutions do), c = out_channels().
  std::vector<torch::Tensor> forward(torch::Tensor images);

  /// Channels of C2..C5: 64/128/256/512 (18, 34) or 256/512/1024/2048 (50, 101).
  std::vector<int64_t> out_channels() const;

  /// Module::train, then re-applies frozen stages and norm_eval (BNs stay in eval mode).
  void train(bool on = true) override;

  const ResNetOptions& options() const { return options_; }

 private:
  void freeze();
  ResNetOptions options_;
  bool bottleneck_;
  torch::nn::Conv2d conv1{nullptr};
  torch::nn::BatchNorm2d bn1{nullptr};
  std::vector<torch::nn::Sequential> layers_;
};
TORCH_MODULE(ResNet);

}  // namespace sw
