// Query points + class logits of one sample -> 200x200x16 semantic occupancy grid (docs/model.md §9,
// docs/data-eval.md §5.3, the reference's `OPUSHead.get_occ`). One function shared by evaluation, inference and
// export. voxelize_occupancy() runs on the device of its inputs: on CUDA with the kernels enabled it is the
// fused kernels of ops/voxelize_kernel.cu (ops::voxelize_cuda), else the ATen ops below (the reference, also
// what the traced export records); neither needs a host sync.
//
// Frames and units: points are NORMALISED w.r.t. pc_range (n = (p - p_min) / (p_max - p_min) per axis, not
// clamped), in the ego frame the grid belongs to (current frame, or future frame k for forecast step k).
// Grid axes [x, y, z], voxel (i, j, k) covers p_min + voxel_size * [i, i+1) etc.; label 17 (= num_classes) is free.
#pragma once
#include <torch/torch.h>

#include <array>
#include <vector>

#include "ops/op_backend.h"

namespace sw {

struct EvalConfig;

struct VoxelizeOptions {
  std::array<double, 6> pc_range = {-40, -40, -1, 40, 40, 5.4};  ///< [xmin, ymin, zmin, xmax, ymax, zmax] (m)
  double voxel_size = 0.4;                                       ///< m, cubic voxels
  /// Per-class score thresholds; their count is the number of classes C (17) and C is the free label.
  std::vector<double> score_thr = {0.35, 0.35, 0.35, 0.35, 0.35, 0.35, 0.35, 0.35, 0.35,
                                   0.35, 0.35, 0.35, 0.35, 0.35, 0.35, 0.25, 0.30};
  double ctr_dist_thr = 3.0;  ///< m: drop points at least this far from their query's centroid
  double spread_thr = 0.1;    ///< normalised units: spread suppression radius for manmade / vegetation
  bool padding = true;        ///< morphological closing with restore (step 5)
  /// kAuto: CUDA tensors through the fused kernels (ops::voxelize_cuda); kReference: the ATen ops below everywhere
  ops::OpBackend backend = ops::OpBackend::kAuto;

  /// The grid of the model config (`model.pc_range`, 6 values; `model.voxel_size`), the rest from the eval config.
  static VoxelizeOptions from_config(const std::vector<double>& pc_range, double voxel_size, const EvalConfig& eval);
  int64_t num_classes() const { return static_cast<int64_t>(score_thr.size()); }
  /// Grid size per axis, round((max - min) / voxel_size): (200, 200, 16) for the defaults.
  std::array<int64_t, 3> grid_dims() const;
  void validate() const;  ///< throws ConfigError on a malformed range / threshold list
};

/// The whole get_occ routine for one sample (fused CUDA kernels when the inputs are on CUDA and
/// ops::use_cuda_kernel(opts.backend, device), else voxelize_with_thresholds()).
///   logits:      (Q, R, C) class logits (any float dtype, converted to float32)
///   points_norm: (Q, R, 3) normalised point positions, same device
/// Returns (X, Y, Z) uint8 labels in 0..C (C = free) on the input device.
torch::Tensor voxelize_occupancy(const torch::Tensor& logits, const torch::Tensor& points_norm,
                                 const VoxelizeOptions& opts);

/// Steps 1-6 of voxelize_occupancy() with the (C,) float32 thresholds `thr` given (on the logits' device) instead of
/// made from opts.score_thr; no input checks of its own. The traced export path needs this form
/// (deploy/inference_path.h: voxelize_traceable).
torch::Tensor voxelize_with_thresholds(const torch::Tensor& logits, const torch::Tensor& points_norm,
                                       const VoxelizeOptions& opts, const torch::Tensor& thr);

// ---- the individual steps (public so that each one is tested on hand-built inputs) ------------------

/// Step 2: for points whose argmax is 15 (then, recomputed, 16) multiply all C scores by
/// min(1, spread_thr / rho), rho = distance of the point from its query's centroid in NORMALISED coordinates
/// [QUIRK: anisotropic in metres]. scores (Q, R, C) float32 probabilities, points_norm (Q, R, 3).
/// Classes >= C are skipped, so this is a no-op for C <= 15.
torch::Tensor spread_suppress(const torch::Tensor& scores, const torch::Tensor& points_norm, double spread_thr);

/// Normalised (..., 3) -> metres: p = n * (max - min) + min per axis.
torch::Tensor decode_points(const torch::Tensor& points_norm, const std::array<double, 6>& pc_range);

/// Step 3 keep-mask (Q, R) bool: distance to the query's centroid (metres, centroid over all R points) is
/// < ctr_dist_thr AND max score > score_thr[argmax] (both strict, as in the reference).
torch::Tensor point_keep_mask(const torch::Tensor& scores, const torch::Tensor& points_m, const torch::Tensor& thr,
                              double ctr_dist_thr);

/// Step 4's voxel of each point (P, 3) metres: (P,) int64 row-major index x * (Y * Z) + y * Z + z, per axis
/// floor((p - p_min) / voxel_size) in float32 (as `//`); X * Y * Z (one past the grid: the dump row) for a point
/// outside [0, dims) on any axis. The one index rule of the voxelisation and of eval's score diagnostics.
torch::Tensor voxel_rows(const torch::Tensor& points_m, const VoxelizeOptions& opts);

/// Step 4: scatter points (P, 3) metres with scores (P, C) into a dense (X, Y, Z, C) float32 volume, taking the
/// per-voxel per-class max; index = floor((p - p_min) / voxel_size) (float32 floor division, as `//`), points
/// outside [0, dims) on any axis dropped, empty voxels all 0. `keep` (P,) bool, optional: points with false are
/// ignored (the step-3 filter, applied without compacting the tensors).
torch::Tensor scatter_max_voxels(const torch::Tensor& points_m, const torch::Tensor& scores,
                                 const VoxelizeOptions& opts, const torch::Tensor& keep = {});

/// Step 5: per channel 3x3x3 closing (dilation = max-pool, erosion = -max-pool(-dil); stride 1, pad 1, the
/// implicit -inf padding makes out-of-grid neighbours ignored), then restore the original C scores at voxels
/// whose original max score > thr[original argmax]. occ (X, Y, Z, C) float32 -> same shape.
torch::Tensor close_and_restore(const torch::Tensor& occ, const torch::Tensor& thr);

/// Step 6: a voxel is occupied iff any class c has score > thr[c]; label = argmax (first on ties), else C.
/// occ (X, Y, Z, C) float32 -> (X, Y, Z) uint8.
torch::Tensor label_voxels(const torch::Tensor& occ, const torch::Tensor& thr);

/// thresholds as a float32 (C,) tensor on `device`
torch::Tensor threshold_tensor(const VoxelizeOptions& opts, const torch::Device& device);

}  // namespace sw
