#include "models/resnet.h"

#include "core/error.h"
#include "core/torch_compat.h"

namespace sw {

namespace nn = torch::nn;

namespace {
nn::Conv2d conv(int64_t in, int64_t out, int64_t k, int64_t stride, int64_t pad) {
  return nn::Conv2d(nn::Conv2dOptions(in, out, k).stride(stride).padding(pad).bias(false));
}

// Activation checkpointing of one residual block (docs/model.md §2: `with_cp`, memory only): the forward runs
// without building a graph; the backward recomputes the block with grad enabled and differentiates it.
// The block is identified by a raw pointer (modules outlive their graphs). The block's parameters are
// explicit inputs so that blocks whose input needs no gradient (after the frozen stages) still train.
// Numerically identical to the plain path as long as the block is deterministic (BatchNorm in eval mode,
// which norm_eval guarantees; with norm_eval off the running statistics would be updated twice).
struct CheckpointedBlock : public torch::autograd::Function<CheckpointedBlock> {
  static torch::Tensor forward(torch::autograd::AutogradContext* ctx, int64_t block_ptr, const torch::Tensor& x,
                               torch::TensorList params) {
    ctx->saved_data["block"] = block_ptr;
    ctx->saved_data["n_params"] = static_cast<int64_t>(params.size());
    ctx->saved_data["autocast"] = compat::cuda_autocast_enabled();
    ctx->saved_data["autocast_dtype"] = static_cast<int64_t>(compat::cuda_autocast_dtype());
    ctx->save_for_backward({x});
    return reinterpret_cast<ResBlockImpl*>(block_ptr)->forward(x);
  }
  static torch::autograd::variable_list backward(torch::autograd::AutogradContext* ctx,
                                                 torch::autograd::variable_list grad_out) {
    auto* block = reinterpret_cast<ResBlockImpl*>(ctx->saved_data["block"].toInt());
    const auto n_params = ctx->saved_data["n_params"].toInt();
    // edge 0 is x (autograd edges count tensor inputs only)
    auto x = ctx->get_saved_variables()[0].detach().requires_grad_(ctx->needs_input_grad(0));
    torch::autograd::variable_list params = block->parameters();
    SW_CHECK(static_cast<int64_t>(params.size()) == n_params, "checkpointed block changed its parameters");
    torch::Tensor y;
    {
      torch::AutoGradMode enable(true);
      // the recompute sees the autocast state of the forward (autograd threads start with autocast off)
      compat::CudaAutocast autocast(ctx->saved_data["autocast"].toBool(),
                                    static_cast<at::ScalarType>(ctx->saved_data["autocast_dtype"].toInt()));
      y = block->forward(x);
    }
    torch::autograd::variable_list wrt;
    std::vector<int64_t> slot;  // index into the returned list
    if (x.requires_grad()) {
      wrt.push_back(x);
      slot.push_back(1);
    }
    for (int64_t i = 0; i < n_params; ++i)
      if (params[i].requires_grad()) {
        wrt.push_back(params[i]);
        slot.push_back(2 + i);
      }
    torch::autograd::variable_list result(2 + n_params);
    if (wrt.empty() || !y.requires_grad()) return result;
    auto grads = torch::autograd::grad({y}, wrt, {grad_out[0]}, /*retain_graph=*/false, /*create_graph=*/false,
                                       /*allow_unused=*/true);
    for (size_t k = 0; k < grads.size(); ++k) result[slot[k]] = grads[k];
    return result;
  }
};

}  // namespace

ResBlockImpl::ResBlockImpl(int64_t in_ch, int64_t planes, int64_t stride, bool bottleneck) : bottleneck_(bottleneck) {
  const int64_t out_ch = planes * expansion(bottleneck);
  if (bottleneck) {
    conv1 = register_module("conv1", conv(in_ch, planes, 1, 1, 0));
    bn1 = register_module("bn1", nn::BatchNorm2d(planes));
    conv2 = register_module("conv2", conv(planes, planes, 3, stride, 1));  // pytorch style: stride on the 3x3
    bn2 = register_module("bn2", nn::BatchNorm2d(planes));
    conv3 = register_module("conv3", conv(planes, out_ch, 1, 1, 0));
    bn3 = register_module("bn3", nn::BatchNorm2d(out_ch));
  } else {
    conv1 = register_module("conv1", conv(in_ch, planes, 3, stride, 1));
    bn1 = register_module("bn1", nn::BatchNorm2d(planes));
    conv2 = register_module("conv2", conv(planes, planes, 3, 1, 1));
    bn2 = register_module("bn2", nn::BatchNorm2d(planes));
  }
  if (stride != 1 || in_ch != out_ch) {
    downsample = register_module("downsample",
                                 nn::Sequential(conv(in_ch, out_ch, 1, stride, 0), nn::BatchNorm2d(out_ch)));
  }
}

torch::Tensor ResBlockImpl::forward(torch::Tensor x) {
  auto identity = downsample ? downsample->forward(x) : x;
  auto y = torch::relu(bn1(conv1(x)));
  if (bottleneck_) {
    y = torch::relu(bn2(conv2(y)));
    y = bn3(conv3(y));
  } else {
    y = bn2(conv2(y));
  }
  return torch::relu(y + identity);
}

ResNetImpl::ResNetImpl(const ResNetOptions& options) : options_(options) {
  std::vector<int64_t> blocks;
  switch (options.depth()) {
    case 18: blocks = {2, 2, 2, 2}; bottleneck_ = false; break;
    case 34: blocks = {3, 4, 6, 3}; bottleneck_ = false; break;
    case 50: blocks = {3, 4, 6, 3}; bottleneck_ = true; break;
    case 101: blocks = {3, 4, 23, 3}; bottleneck_ = true; break;
    default: SW_THROW(ConfigError, "ResNet depth ", options.depth(), " is not one of {18, 34, 50, 101}");
  }
  conv1 = register_module("conv1", conv(3, 64, 7, 2, 3));
  bn1 = register_module("bn1", nn::BatchNorm2d(64));
  int64_t in_ch = 64;
  for (int s = 0; s < 4; ++s) {
    const int64_t planes = 64 << s;
    nn::Sequential layer;
    for (int64_t b = 0; b < blocks[s]; ++b) {
      layer->push_back(ResBlock(in_ch, planes, (b == 0 && s > 0) ? 2 : 1, bottleneck_));
      in_ch = planes * ResBlockImpl::expansion(bottleneck_);
    }
    layers_.push_back(register_module("layer" + std::to_string(s + 1), layer));
  }
  // mmdet ResNet's own init (used when no pretrained weights are loaded): Kaiming-normal fan_out convs,
  // BN weight 1 / bias 0.
  for (auto& m : modules(/*include_self=*/false)) {
    if (auto* c = m->as<nn::Conv2d>()) {
      nn::init::kaiming_normal_(c->weight, 0.0, torch::kFanOut, torch::kReLU);
    } else if (auto* bn = m->as<nn::BatchNorm2d>()) {
      nn::init::ones_(bn->weight);
      nn::init::zeros_(bn->bias);
    }
  }
  freeze();
}

std::vector<int64_t> ResNetImpl::out_channels() const {
  const int64_t e = ResBlockImpl::expansion(bottleneck_);
  return {64 * e, 128 * e, 256 * e, 512 * e};
}

void ResNetImpl::freeze() {
  std::vector<std::shared_ptr<nn::Module>> frozen;
  if (options_.frozen_stages() >= 0) {
    frozen.push_back(conv1.ptr());
    frozen.push_back(bn1.ptr());
  }
  for (int64_t s = 1; s <= std::min<int64_t>(options_.frozen_stages(), 4); ++s) frozen.push_back(layers_[s - 1].ptr());
  for (auto& m : frozen) {
    m->eval();
    for (auto& p : m->parameters()) p.set_requires_grad(false);
  }
  if (options_.norm_eval()) {
    for (auto& m : modules(false))
      if (m->as<nn::BatchNorm2d>()) m->eval();
  }
}

void ResNetImpl::train(bool on) {
  nn::Module::train(on);
  if (on) freeze();
}

std::vector<torch::Tensor> ResNetImpl::forward(torch::Tensor images) {
  SW_CHECK(images.dim() == 4 && images.size(1) == 3, "ResNet: images must be (N, 3, H, W), got ", images.sizes());
  auto x = torch::relu(bn1(conv1(images)));
  x = torch::max_pool2d(x, 3, 2, 1);
  std::vector<torch::Tensor> outs;
  for (auto& layer : layers_) {
    for (auto& block : *layer) {
      auto* b = block.ptr()->as<ResBlockImpl>();
      if (options_.with_cp() && is_training() && torch::GradMode::is_enabled()) {
        const auto params = b->parameters();
        x = CheckpointedBlock::apply(reinterpret_cast<int64_t>(b), x, torch::TensorList(params));
      } else {
        x = b->forward(x);
      }
    }
    outs.push_back(x);
  }
  return outs;
}

}  // namespace sw
