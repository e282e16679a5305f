// The whole test-time inference path of SparseWorld as one function: backbone + decoder + all F SCF steps with
// the temporal mask and the checkpoint's TASS stamps (docs/model.md §5.3, §7.3), then get_occ voxelisation of the
// current frame and of every forecast step (§9) and the cumulative planned trajectory. It is what
// the evaluator computes (src/train/evaluator.cpp), packaged for `export` (traced into TorchScript) and
// `infer` (streaming with a frame cache). Torch ops only, no host sync on the data path, so it is traceable.
#pragma once
#include <torch/torch.h>

#include <string>
#include <vector>

#include "config/config.h"
#include "core/device.h"
#include "eval/voxelize.h"
#include "models/sparse_world.h"

namespace sw {

/// Fixed per checkpoint and config: what the evaluator uses at test time.
struct InferenceSettings {
  torch::Tensor stamps;        ///< (N,) int64 on the CPU: query stamps from the TASS matrix num_stamps_all
                               ///< (docs/model.md §7.3)
  int64_t forecast_steps = 0;  ///< F = model.num_future_frames() (all steps at test time)
  bool temporal_mask = true;   ///< TS-MHSA temporal mask on (ANDed with model.temporal_mask inside the model)
  VoxelizeOptions vox;         ///< model.pc_range / voxel_size + eval.score_thr / ctr_dist_thr / spread_thr / padding
  torch::Tensor thresholds;    ///< (C,) float32 CPU: vox.score_thr as a tensor, made outside any trace (see below)
};

/// A model for cfg.model with the weights of `checkpoint` (model/* keys, training or imported checkpoint), in
/// eval mode on `device`.
SparseWorld load_inference_model(const Config& cfg, const std::string& checkpoint, const torch::Device& device);


/// Settings of `model` (weights loaded: its num_stamps_all decides the stamps) under `cfg`
/// (train.scheduling for the assignment, eval.* for voxelisation), exactly as evaluate_model() computes them.
InferenceSettings inference_settings(SparseWorld& model, const Config& cfg);

struct InferenceResult {
  /// (B, F+1, X, Y, Z) uint8 labels 0..16, 17 = free. Index k = 0 is the current frame (last decoder layer,
  /// stamp-0 queries), k >= 1 is SCF step k in the ego frame of future key frame c+k. (X, Y, Z) = (200, 200, 16).
  torch::Tensor occupancy;
  /// (B, F, 2) float32: cumulative planned waypoints sum_{j<=k} traj_j, metres, in the current LiDAR frame
  /// (x right, y forward) like the planning GT (docs/data-eval.md §5.4).
  torch::Tensor trajectory;
};

/// Model output -> grids and waypoints (voxelisation per sample and horizon). `traceable` = false uses
/// eval's voxelize_occupancy() itself (the evaluator's code); true uses voxelize_traceable(), the same steps
/// with the thresholds passed in.
InferenceResult postprocess(const SparseWorldOutput& out, const InferenceSettings& s, bool traceable = false);

/// voxelize_occupancy() (eval/voxelize.h) with the (C,) thresholds given: eval's voxelize_with_thresholds().
/// Needed under the C++ tracer: voxelize_occupancy() builds its thresholds with torch::tensor(std::vector<float>),
/// which at::tensor fills by a raw memcpy after an (recorded) aten::empty, so the traced graph would read
/// uninitialised memory. Same ops otherwise, hence bit-identical results (tested).
torch::Tensor voxelize_traceable(const torch::Tensor& logits, const torch::Tensor& points_norm,
                                 const VoxelizeOptions& opts, const torch::Tensor& thresholds);

/// images (B, T*V, 3, H, W) float32 normalised, ego2img (B, T*V, 4, 4), ego_state (B, 21), same device as the model.
InferenceResult run_inference(SparseWorld& model, const torch::Tensor& images, const torch::Tensor& ego2img,
                              const torch::Tensor& ego_state, const InferenceSettings& s, bool traceable = false);

/// The same after the backbone: feats in kernel layout (SparseWorld::to_kernel_layout / extract_features).
InferenceResult run_inference_head(SparseWorld& model, const std::vector<torch::Tensor>& feats,
                                   const torch::Tensor& ego2img, const torch::Tensor& ego_state,
                                   const InferenceSettings& s, bool traceable = false);

}  // namespace sw
