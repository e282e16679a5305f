// One loaded training/evaluation sample and a batch of them: the contract between the data pipeline and the
// trainer/model (docs/data-eval.md §2-§4, docs/model.md §1).
//
// Shapes (T = num_frames, V = 6 cameras, F = future frames, (H, W) = data.input_size, B = batch):
//   images     (T*V, 3, H, W) float32  normalised RGB ((x - mean) / std), frame-major [c: 6 cams][c-1: 6 cams]...
//                                      camera order CAM_FRONT, FRONT_RIGHT, FRONT_LEFT, BACK, BACK_LEFT, BACK_RIGHT
//   ego2img    (T*V, 4, 4) float32     current ego frame -> homogeneous pixels (u d, v d, d, 1) of the augmented
//                                      image: IDA · K4 · inv(ego2global_C · sensor2ego_C) · ego2global_L(current)
//   ego2lidar  (4, 4) float32          current ego -> current LiDAR
//   ego_state  (21,) float32           [a(3), cmd(3), v(3), x1..x4(12)] (temporal.h) or the external table row
//   traj       (F, 2) float32          per-step [dx, dy] of the ego, current LiDAR frame (x right, y forward), m
//   traj_mask  (F,) float32            1 for real future steps (always 1 inside the index rule)
//   fut2cur    (F, 4, 4) float32       T_{k->0}: future ego frame k -> current ego frame, k = 1..F
//   occ        (F+1, 200, 200, 16) uint8  Occ3D semantics of frames c, c+1..c+F (each in its own ego frame),
//                                      17 = free; undefined (not defined()) when GT is not loaded
// A batch has the same fields with a leading B dimension (occ only when every sample has it).
#pragma once
#include <torch/torch.h>

#include <string>
#include <vector>

#include "data/image.h"
#include "data/occ_gt.h"

namespace sw {

struct LoadedSample {
  torch::Tensor images, ego2img, ego2lidar, ego_state, traj, traj_mask, fut2cur, occ;
  std::string token, scene;
  std::vector<std::string> image_paths;  ///< T*V absolute paths, same order as images (feature-cache keys)
  ImageAug aug;                          ///< the one augmentation draw applied to every image
};

struct SampleBatch {
  torch::Tensor images, ego2img, ego2lidar, ego_state, traj, traj_mask, fut2cur, occ;
  std::vector<std::string> tokens, scenes;
  std::vector<std::vector<std::string>> image_paths;
  /// The GT point sets of the losses, built on the host by the loader's workers (LoaderOptions::build_gt_points,
  /// attach_gt_points): per sample the filtered stacked GT and the F+1 single-frame sets. Empty when not built;
  /// the trainer then builds them itself (the same function, the same values).
  std::vector<OccPoints> gt_stacked;
  std::vector<std::vector<OccPoints>> gt_frames;
  int64_t size() const { return static_cast<int64_t>(tokens.size()); }
};

/// Stack samples along a new leading dimension. All samples must have the same shapes; `images` / `occ`
/// are stacked only when every sample defines them. Throws sw::Error on a shape mismatch.
SampleBatch collate(const std::vector<LoadedSample>& samples);

/// Fills b.gt_stacked / b.gt_frames from b.occ and b.fut2cur (stacked_gt with the temporal filter, occ_points per
/// frame: docs/model.md §6.2-§6.3). Needs b.occ; throws sw::Error naming what is missing otherwise. `reference`: with
/// the tensor implementation (occ_gt.h, sw::reference; same values, slower: benchmark baseline).
void attach_gt_points(SampleBatch& b, bool reference = false);

/// Whether pin_batch can page-lock memory here (a CUDA build with a visible device).
bool can_pin_memory();

/// Every tensor of the batch (model inputs, GT grids, GT point sets) in page-locked host memory, so that the
/// non-blocking copies to a CUDA device are asynchronous. The pinning runs with `cuda_device` as the current device
/// (the training process's own GPU: otherwise a loader thread would open a context on GPU 0 in every process).
/// Without can_pin_memory() the batch is returned as it is.
SampleBatch pin_batch(SampleBatch b, int cuda_device = 0);

/// The batch with the model's inputs (images, ego2img, ego_state) on `d` (non-blocking copies); the other fields
/// stay where they are (the losses move what they need).
SampleBatch model_inputs_to(SampleBatch b, const torch::Device& d);

}  // namespace sw
