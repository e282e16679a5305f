// The whole SparseWorld network (docs/model.md §2-§5): ResNet + FPN, query initialisation with Adaptive
// Scaling, the Range-Adaptive Perception decoder, State-Conditioned Forecasting and planning.
// Inference voxelisation (docs/model.md §9) lives in src/eval; losses in src/losses; TASS scheduling in src/train.
//
// Submodule / buffer names follow the reference checkpoint (see models/reference_names.h for the table).
#pragma once
#include <torch/torch.h>

#include <vector>

#include "models/decoder_layer.h"
#include "models/ego_cross_attention.h"
#include "models/fpn.h"
#include "models/model_config.h"
#include "ops/op_backend.h"
#include "models/resnet.h"

namespace sw {

/// Query rows per stamp k = 0..F (ascending), on the CPU and on the model's device. Computing them needs the
/// stamps on the host; callers that run many fixed-stamp forwards (inference, CUDA graphs) make them once.
struct StampRows {
  std::vector<torch::Tensor> cpu;     ///< (M_k,) int64 on the CPU
  std::vector<torch::Tensor> device;  ///< the same on the model's device
  static StampRows make(const torch::Tensor& stamps, int64_t num_future, const torch::Device& device);
};

/// Inputs of one forward pass (B samples, T frames, V views, N = cfg.total_queries()).
struct SparseWorldInputs {
  torch::Tensor images;      ///< (B, T*V, 3, H, W) float32 normalised RGB, frame-major (index t*V + v, t = 0 current)
  torch::Tensor ego2img;     ///< (B, T*V, 4, 4) float32: current ego frame (m, homogeneous) -> pixels (u*d, v*d, d, 1)
  torch::Tensor ego_state;   ///< (B, ego_state_dim) float32 (docs/model.md §1.3)
  torch::Tensor stamps;      ///< (N,) int64 query timestamps 0..F from TASS (docs/model.md §7); stamp counts
                             ///< must match num_query / num_fu_query. Required when forecast_steps > 0 or the
                             ///< mask is on.
  bool temporal_mask = false;  ///< install the TS-MHSA temporal mask (finetuning/test); ANDed with cfg.temporal_mask
  int64_t forecast_steps = 0;  ///< K SCF steps (0..F); 6 at test, curriculum in training (docs/model.md §8.4)
  bool extra_plan_step = false;  ///< [QUIRK] one more planning step after the loop (docs/model.md §5.3); ANDed with
                                 ///< cfg.extra_plan_step and K < F
  const StampRows* stamp_rows = nullptr;  ///< optional, StampRows::make(stamps, ...): no host sync in forecasting
};

/// One SCF step k = 1..K (forecast of future frame k).
struct ForecastStep {
  torch::Tensor logits;       ///< (B, M_k, R, 17) class logits, R = num_refines.back()
  torch::Tensor points;       ///< (B, M_k, R, 3) normalised, ego frame of future frame k
  torch::Tensor query_index;  ///< (M_k,) int64 on the CPU: decoder query index of each row (stamp-0 queries first, then
                              ///< stamps 1..k, each in ascending index order)
  torch::Tensor traj;         ///< (B, 1, 2) planned displacement of step k (m)
};

/// Shape contract of the forward output (B samples, N queries, D = embed_dims, r_l = num_refines[l]).
struct SparseWorldOutput {
  torch::Tensor ego_feat;     ///< (B, 1, D)  MLP_plan(e)
  torch::Tensor gamma;        ///< (B, 1, 3)  Adaptive Scaling factors in (0.8, 1.5) (ones when disabled)
  torch::Tensor init_points;  ///< (B, N, 1, 3) normalised P_0 (carries gradient to P_init / MLP_scale / MLP_plan)
  std::vector<torch::Tensor> layer_logits;  ///< per layer l: (B, N, r_l, 17)  (nan_to_num applied)
  std::vector<torch::Tensor> layer_points;  ///< per layer l: (B, N, r_l, 3) normalised, current ego frame
  torch::Tensor query_feat;                 ///< (B, N, D) final decoder features
  std::vector<ForecastStep> forecasts;      ///< K steps
  torch::Tensor traj;                       ///< (B, K, 2) planned per-step displacements (empty (B, 0, 2) if K = 0)
  torch::Tensor traj_extra;                 ///< (B, 1, 2) extra planning step, or undefined
};

class SparseWorldImpl : public torch::nn::Module {
 public:
  /// image_h / image_w: network input size (config data.input_size) used to normalise pixel coordinates.
  SparseWorldImpl(const ModelConfig& cfg, int64_t image_h, int64_t image_w);

  SparseWorldOutput forward(const SparseWorldInputs& in);

  /// images (B, T*V, 3, H, W) -> L tensors in kernel layout (B*T*G, V, H_l, W_l, D/G), flat b*T*G + t*G + g.
  std::vector<torch::Tensor> extract_features(const torch::Tensor& images);

  /// ResNet + FPN on a flat image batch: images (N, 3, H, W) -> num_levels maps (N, D, H_l, W_l). For a
  /// per-frame feature cache (docs/model.md §2, test time): run it on the newest frame's V images and assemble with
  /// to_kernel_layout.
  std::vector<torch::Tensor> image_levels(const torch::Tensor& images);

  /// Per-level maps of B*T*V images in frame-major order, (B*T*V, D, H_l, W_l) -> kernel layout
  /// (B*T*G, V, H_l, W_l, D/G).
  std::vector<torch::Tensor> to_kernel_layout(const std::vector<torch::Tensor>& levels, int64_t batch) const;

  /// Everything after the image backbone (features from extract_features, e.g. from a frame cache).
  SparseWorldOutput forward_head(const std::vector<torch::Tensor>& feats, const SparseWorldInputs& in);

  /// P_0 and gamma from the ego feature (docs/model.md §3.1-§3.3): returns {P_0 (B, N, 1, 3), gamma (B, 1, 3)}.
  std::pair<torch::Tensor, torch::Tensor> initial_points(const torch::Tensor& ego_feat);

  const ModelConfig& config() const { return cfg_; }

  /// Which implementation the ops of the forward pass run (ops/op_backend.h): kAuto (default) the CUDA kernels
  /// for CUDA tensors, kReference the ATen references everywhere (`sparseworld bench`'s baseline rows).
  void set_op_backend(ops::OpBackend backend);
  ops::OpBackend op_backend() const { return backend_; }

  // ---- modules, named as in the reference checkpoint ----
  ResNet img_backbone{nullptr};
  FPN img_neck{nullptr};
  torch::nn::ModuleList decoder_layers{nullptr};
  torch::nn::Embedding init_points{nullptr};
  torch::nn::Sequential plan_head{nullptr}, points_scale_branch{nullptr};
  EgoCrossAttention ego_cross_attn{nullptr};
  torch::nn::Sequential position_encoder{nullptr}, reg_branch{nullptr}, vel_branch{nullptr}, cls_branch{nullptr};
  torch::nn::Sequential traj_head{nullptr};
  /// TASS statistics M (N, F+1) int64, initialised to ones (docs/model.md §7.1); updated by src/train.
  torch::Tensor num_stamps_all;
  torch::Tensor pc_range, scene_size, voxel_size, voxel_num;  ///< constant buffers (reference checkpoint)

 private:
  /// SCF loop (docs/model.md §5.3), in sparse_world_forecast.cpp.
  void forecast(const SparseWorldInputs& in, SparseWorldOutput& out);

  ModelConfig cfg_;
  ops::OpBackend backend_ = ops::OpBackend::kAuto;
  int64_t image_h_, image_w_;
};
TORCH_MODULE(SparseWorld);

}  // namespace sw

namespace sw {

/// Index-ordered stamps: the first num_query queries get stamp 0, the next num_fu_query[0] stamp 1, ...
/// (N,) int64. A valid schedule (right count per stamp) for tests and before TASS has statistics.
torch::Tensor block_stamps(const ModelConfig& cfg);

}  // namespace sw
