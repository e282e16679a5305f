#include "models/sparse_world.h"

#include "core/error.h"
#include "models/point_coder.h"
#include "models/self_attention.h"
#include "models/sampling.h"
#include "ops/op_backend.h"

namespace sw {

namespace nn = torch::nn;

torch::Tensor block_stamps(const ModelConfig& cfg) {
  std::vector<torch::Tensor> parts{torch::zeros({cfg.num_query}, torch::kLong)};
  for (size_t k = 0; k < cfg.num_fu_query.size(); ++k)
    parts.push_back(torch::full({cfg.num_fu_query[k]}, static_cast<int64_t>(k + 1), torch::kLong));
  return torch::cat(parts);
}

namespace {
nn::Sequential mlp3(int64_t in, int64_t h1, int64_t h2, int64_t out) {  // Linear-ReLU-Linear-ReLU-Linear (.0 .2 .4)
  return nn::Sequential(nn::Linear(in, h1), nn::ReLU(), nn::Linear(h1, h2), nn::ReLU(), nn::Linear(h2, out));
}
}  // namespace

SparseWorldImpl::SparseWorldImpl(const ModelConfig& cfg, int64_t image_h, int64_t image_w)
    : cfg_(cfg), image_h_(image_h), image_w_(image_w) {
  cfg.validate("model");
  SW_CHECK(image_h > 0 && image_w > 0, "SparseWorld: bad input size ", image_h, "x", image_w);
  SW_CHECK(cfg.backbone.fpn_channels == cfg.embed_dims, "model.backbone.fpn_channels (", cfg.backbone.fpn_channels,
           ") must equal model.embed_dims (", cfg.embed_dims, ")");
  const int64_t d = cfg.embed_dims, n = cfg.total_queries(), r = cfg.num_refines.back();

  // registration order follows the reference state_dict where it is free to (names are what matter)
  decoder_layers = register_module("decoder_layers", nn::ModuleList());
  int64_t r_in = 1;
  for (int64_t l = 0; l < cfg.num_layers; ++l) {
    decoder_layers->push_back(DecoderLayer(cfg, r_in, cfg.num_refines[l], image_h, image_w));
    r_in = cfg.num_refines[l];
  }
  init_points = register_module("init_points", nn::Embedding(n, 3));
  {
    torch::NoGradGuard ng;  // docs/model.md §3.1: x ~ U(0, 1.1), y, z ~ U(0, 1)
    init_points->weight.uniform_(0.0, 1.0);
    init_points->weight.select(1, 0).mul_(1.1);
  }
  img_backbone = register_module("img_backbone", ResNet(ResNetOptions()
                                                            .depth(cfg.backbone.depth)
                                                            .frozen_stages(cfg.backbone.frozen_stages)
                                                            .norm_eval(cfg.backbone.norm_eval)
                                                            .with_cp(cfg.backbone.with_cp)));
  img_neck = register_module("img_neck", FPN(img_backbone->out_channels(), cfg.backbone.fpn_channels));

  plan_head = register_module("plan_head", mlp3(cfg.ego_state_dim, d, d, d));
  ego_cross_attn = register_module("ego_cross_attn", EgoCrossAttention(EgoCrossAttentionOptions()
                                                                           .embed_dims(d)
                                                                           .num_heads(cfg.num_heads)
                                                                           .dropout(cfg.dropout)
                                                                           .pc_range(cfg.pc_range)
                                                                           .spatial(cfg.spatial_cross_attn)
                                                                           .bias(cfg.ego_cross_bias)));
  position_encoder = register_module("position_encoder", make_position_encoder(4 * r, d));
  reg_branch = register_module("reg_branch", mlp3(d, d, d, 3 * r));
  vel_branch = register_module("vel_branch", mlp3(d, d, d, 2 * r));
  cls_branch = register_module("cls_branch", mlp3(d, d, d, occ::kNumClasses * r));
  points_scale_branch = register_module("points_scale_branch", mlp3(d, 64, 32, 3));
  traj_head = register_module("traj_head", nn::Sequential(nn::Linear(d, 2 * d), nn::Softplus(), nn::Linear(2 * d, 2)));
  {
    torch::NoGradGuard ng;
    nn::init::constant_(cls_branch[4]->as<nn::Linear>()->bias, kClsBiasInit);
  }

  num_stamps_all = register_buffer("num_stamps_all", torch::ones({n, cfg.num_future_frames() + 1}, torch::kLong));
  const auto& pc = cfg.pc_range;
  pc_range = register_buffer("pc_range", torch::tensor(std::vector<float>(pc.begin(), pc.end())));
  const std::vector<float> extent = {float(pc[3] - pc[0]), float(pc[4] - pc[1]), float(pc[5] - pc[2])};
  scene_size = register_buffer("scene_size", torch::tensor(extent));
  voxel_size = register_buffer("voxel_size", torch::full({3}, static_cast<float>(cfg.voxel_size)));
  std::vector<int64_t> vn;
  for (int i = 0; i < 3; ++i) vn.push_back(std::llround((pc[i + 3] - pc[i]) / cfg.voxel_size));
  voxel_num = register_buffer("voxel_num", torch::tensor(vn, torch::kLong));
}

std::vector<torch::Tensor> SparseWorldImpl::image_levels(const torch::Tensor& images) {
  SW_CHECK(images.dim() == 4 && images.size(1) == 3, "SparseWorld: images must be (N, 3, H, W), got ", images.sizes());
  auto x = cfg_.backbone.channels_last ? images.contiguous(torch::MemoryFormat::ChannelsLast) : images;
  auto levels = img_neck(img_backbone(x));
  SW_CHECK(static_cast<int64_t>(levels.size()) >= cfg_.num_levels, "SparseWorld: FPN gave ", levels.size(),
           " levels, model.num_levels is ", cfg_.num_levels);
  levels.resize(static_cast<size_t>(cfg_.num_levels));
  return levels;
}

std::vector<torch::Tensor> SparseWorldImpl::to_kernel_layout(const std::vector<torch::Tensor>& levels,
                                                             int64_t batch) const {
  const int64_t t = cfg_.num_frames, v = cfg_.num_views, g = cfg_.num_groups;
  std::vector<torch::Tensor> feats;
  for (const auto& f : levels) {  // (B*T*V, D, H_l, W_l)
    SW_CHECK(f.dim() == 4 && f.size(0) == batch * t * v && f.size(1) % g == 0, "SparseWorld: level of shape ",
             f.sizes(), " is not (B*T*V=", batch * t * v, ", D, H, W) with D divisible by ", g);
    const int64_t c = f.size(1) / g, h = f.size(2), w = f.size(3);
    const torch::Tensor src = f.reshape({batch, t, v, g, c, h, w}).permute({0, 1, 3, 2, 5, 6, 4});
    if (ops::use_cuda_kernel(backend_, f.device()) && f.scalar_type() != torch::kFloat) {
      // The CUDA sampling kernel reads float32: convert the (bf16 autocast) levels here, in the copy this layout
      // change makes anyway, instead of once per decoder layer and forecast step (each of which also kept its
      // float32 copy for backward). Same values: bf16 -> float32 is exact.
      torch::Tensor dst = torch::empty(src.sizes(), src.options().dtype(torch::kFloat));
      dst.copy_(src);
      feats.push_back(dst.view({batch * t * g, v, h, w, c}));
    } else {
      feats.push_back(src.reshape({batch * t * g, v, h, w, c}));
    }
  }
  return feats;
}

std::vector<torch::Tensor> SparseWorldImpl::extract_features(const torch::Tensor& images) {
  const int64_t t = cfg_.num_frames, v = cfg_.num_views;
  SW_CHECK(images.dim() == 5 && images.size(1) == t * v && images.size(2) == 3,
           "SparseWorld: images must be (B, T*V=", t * v, ", 3, H, W), got ", images.sizes());
  return to_kernel_layout(image_levels(images.flatten(0, 1)), images.size(0));
}

std::pair<torch::Tensor, torch::Tensor> SparseWorldImpl::initial_points(const torch::Tensor& ego_feat) {
  const int64_t b = ego_feat.size(0);
  const auto table = init_points->weight.view({1, -1, 1, 3});
  torch::Tensor gamma;
  if (cfg_.adaptive_scaling) {
    const auto raw = points_scale_branch->forward(ego_feat);          // (B, 1, 3)
    gamma = 0.8 + (torch::tanh(raw) + 1.0) / 2.0 * (1.5 - 0.8);      // docs/model.md §3.3, in (0.8, 1.5)
  } else {
    gamma = torch::ones({b, 1, 3}, ego_feat.options());
  }
  const auto gm = gamma.view({b, 1, 1, 3});
  torch::Tensor p0;
  if (cfg_.scaling_origin == ScalingOrigin::kRangeCorner)
    p0 = table * gm;  // [PAPER!=CODE] scales about (-40, -40, -1) m
  else
    p0 = normalise_points(denormalise_points(table, cfg_.pc_range) * gm, cfg_.pc_range);  // paper: about the ego
  return {p0, gamma};
}

void SparseWorldImpl::set_op_backend(ops::OpBackend backend) {
  backend_ = backend;
  for (const auto& m : modules(/*include_self=*/false))
    if (auto* s = m->as<SamplingImpl>()) s->set_backend(backend);
}

SparseWorldOutput SparseWorldImpl::forward(const SparseWorldInputs& in) {
  return forward_head(extract_features(in.images), in);
}

SparseWorldOutput SparseWorldImpl::forward_head(const std::vector<torch::Tensor>& feats, const SparseWorldInputs& in) {
  const int64_t n = cfg_.total_queries(), d = cfg_.embed_dims;
  SW_CHECK(in.ego_state.dim() == 2 && in.ego_state.size(1) == cfg_.ego_state_dim,
           "SparseWorld: ego_state must be (B, ", cfg_.ego_state_dim, "), got ", in.ego_state.sizes());
  const int64_t b = in.ego_state.size(0);
  SparseWorldOutput out;
  auto e = in.ego_state.view({b, 1, cfg_.ego_state_dim});
  if (cfg_.ego_state_input == EgoStateInput::kZeroed) e = torch::zeros_like(e);  // ablation: no ego-state information
  else if (cfg_.ego_state_scale != 1.0) e = e * cfg_.ego_state_scale;  // not in the reference (1.0)
  out.ego_feat = plan_head->forward(e);
  std::tie(out.init_points, out.gamma) = initial_points(out.ego_feat);

  torch::Tensor mask;
  if (in.temporal_mask && cfg_.temporal_mask) {
    SW_CHECK(in.stamps.defined() && in.stamps.dim() == 1 && in.stamps.size(0) == n,
             "SparseWorld: the temporal mask needs stamps of shape (", n, "), got ",
             in.stamps.defined() ? in.stamps.sizes() : torch::IntArrayRef{});
    mask = build_temporal_mask(in.stamps).to(out.ego_feat.device());
  }
  auto x = torch::zeros({b, n, d}, out.ego_feat.options());
  auto pts = out.init_points.expand({b, n, 1, 3});
  for (size_t l = 0; l < decoder_layers->size(); ++l) {
    auto o = decoder_layers[l]->as<DecoderLayerImpl>()->forward(pts.detach(), x, feats, in.ego2img, mask);
    x = o.x;
    pts = o.points;
    out.layer_logits.push_back(torch::nan_to_num(o.logits));
    out.layer_points.push_back(torch::nan_to_num(o.points));
  }
  out.query_feat = x;
  forecast(in, out);
  return out;
}

}  // namespace sw
