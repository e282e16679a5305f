// FPN neck (docs/model.md §2): mmdet `FPN`, lateral 1x1 conv (bias) per level, top-down nearest upsampling
// to the exact size of the finer map, 3x3 output conv (pad 1, bias); no extra levels, norm or activation.
// Names equal the reference's after the `img_neck.` prefix: lateral_convs.{i}.conv, fpn_convs.{i}.conv.
#pragma once
#include <torch/torch.h>

#include <vector>

namespace sw {

/// mmcv ConvModule without norm/activation: a single conv registered as "conv".
class ConvModuleImpl : public torch::nn::Module {
 public:
  ConvModuleImpl(int64_t in, int64_t out, int64_t kernel);
  torch::Tensor forward(const torch::Tensor& x) { return conv->forward(x); }
  torch::nn::Conv2d conv{nullptr};
};
TORCH_MODULE(ConvModule);

class FPNImpl : public torch::nn::Module {
 public:
  /// Kaiming-normal (fan_out, ReLU gain) weights, zero biases (ConvModule's constructor-time init).
  FPNImpl(const std::vector<int64_t>& in_channels, int64_t out_channels);

  /// {C2..C5} (N, in_channels[i], H_i, W_i) -> {P2..P5} (N, out_channels, H_i, W_i)
  std::vector<torch::Tensor> forward(const std::vector<torch::Tensor>& inputs);

 private:
  torch::nn::ModuleList lateral_convs, fpn_convs;
};
TORCH_MODULE(FPN);

}  // namespace sw
