#include "models/fpn.h"

#include "core/error.h"

namespace sw {

namespace nn = torch::nn;
namespace F = torch::nn::functional;

ConvModuleImpl::ConvModuleImpl(int64_t in, int64_t out, int64_t kernel) {
  conv = register_module("conv", nn::Conv2d(nn::Conv2dOptions(in, out, kernel).padding(kernel / 2).bias(true)));
  nn::init::kaiming_normal_(conv->weight, 0.0, torch::kFanOut, torch::kReLU);
  nn::init::zeros_(conv->bias);
}

FPNImpl::FPNImpl(const std::vector<int64_t>& in_channels, int64_t out_channels) {
  lateral_convs = register_module("lateral_convs", nn::ModuleList());
  fpn_convs = register_module("fpn_convs", nn::ModuleList());
  for (auto c : in_channels) {
    lateral_convs->push_back(ConvModule(c, out_channels, 1));
    fpn_convs->push_back(ConvModule(out_channels, out_channels, 3));
  }
}

std::vector<torch::Tensor> FPNImpl::forward(const std::vector<torch::Tensor>& inputs) {
  SW_CHECK(inputs.size() == lateral_convs->size(), "FPN: expected ", lateral_convs->size(), " levels, got ",
           inputs.size());
  std::vector<torch::Tensor> lat;
  for (size_t i = 0; i < inputs.size(); ++i) lat.push_back(lateral_convs[i]->as<ConvModuleImpl>()->forward(inputs[i]));
  for (size_t i = lat.size() - 1; i > 0; --i) {
    const auto& fine = lat[i - 1];
    lat[i - 1] = fine + F::interpolate(lat[i], F::InterpolateFuncOptions()
                                                   .size(std::vector<int64_t>{fine.size(2), fine.size(3)})
                                                   .mode(torch::kNearest));
  }
  std::vector<torch::Tensor> outs;
  for (size_t i = 0; i < lat.size(); ++i) outs.push_back(fpn_convs[i]->as<ConvModuleImpl>()->forward(lat[i]));
  return outs;
}

}  // namespace sw
