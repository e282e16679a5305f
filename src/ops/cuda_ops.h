// LibTorch entry points of the CUDA kernels (ops/cuda_kernels.h). In builds without CUDA they exist but
// ops::cuda_kernels_compiled() is false and calling them throws. Callers go through each op's dispatch point
// (ops::msmv_sampling, nearest_neighbor, voxelize_occupancy), which picks the kernel or the reference.
#pragma once
#include <torch/torch.h>

#include <array>
#include <vector>

#include "ops/op_backend.h"

namespace sw::ops {

/// Same contract as msmv_sampling() (ops/msmv_sampling.h) for float32 CUDA tensors; differentiable with
/// respect to feats, the u/v location channels and the weights (custom backward kernel).
torch::Tensor msmv_sampling_cuda(const std::vector<torch::Tensor>& feats, const torch::Tensor& locations,
                                 const torch::Tensor& weights);

/// Exact 1-NN of every query row among ref rows (float32 CUDA (N, 3) / (M, 3)): {index int64 (N,), dist2 (N,)}.
std::pair<torch::Tensor, torch::Tensor> nearest_neighbor_cuda(const torch::Tensor& query, const torch::Tensor& ref);

/// The same results from the exact grid search (ops/nearest_neighbor_kernel.cu: the CPU nearest_neighbor_grid's
/// algorithm, built and queried on the device without a host sync); work per query follows the local density
/// instead of M. Requires M < 2^31.
std::pair<torch::Tensor, torch::Tensor> nearest_neighbor_grid_cuda(const torch::Tensor& query, const torch::Tensor& ref);

/// Constants of voxelize_cuda(), as eval/voxelize.h's VoxelizeOptions holds them (the ops library does not
/// depend on eval).
struct VoxelizeParams {
  std::array<double, 6> pc_range{};  ///< [xmin, ymin, zmin, xmax, ymax, zmax] (m)
  double voxel_size = 0.4;
  std::array<int64_t, 3> dims{};     ///< grid size per axis
  double spread_thr = 0.1;
  double ctr_dist_thr = 3.0;
  bool padding = true;
};

/// Most classes voxelize_cuda() handles (its per-point scores live in registers).
constexpr int64_t kVoxelizeCudaMaxClasses = 32;

/// The whole get_occ routine of eval/voxelize.h (voxelize_with_thresholds) as three fused kernels:
/// logits (Q, R, C) and normalised points (Q, R, 3) on one CUDA device (any float dtype, read as float32),
/// thr (C,) float32 on that device, C <= kVoxelizeCudaMaxClasses. Returns the (X, Y, Z) uint8 labels, C = free. No host sync and
/// no host-to-device copy, so it can be captured in a CUDA graph.
torch::Tensor voxelize_cuda(const torch::Tensor& logits, const torch::Tensor& points_norm, const torch::Tensor& thr,
                            const VoxelizeParams& params);

}  // namespace sw::ops
