// LibTorch entry points of the CUDA kernels (ops/cuda_kernels.h). In builds without CUDA they exist but
// cuda_ops_available() is false and calling them throws; callers fall back to the ATen references.
#pragma once
#include <torch/torch.h>

#include <vector>

namespace sw::ops {

bool cuda_ops_available();

/// Same contract as msmv_sampling() (ops/msmv_sampling.h) for float32 CUDA tensors; differentiable with
/// respect to feats, the u/v location channels and the weights (custom backward kernel).
torch::Tensor msmv_sampling_cuda(const std::vector<torch::Tensor>& feats, const torch::Tensor& locations,
                                 const torch::Tensor& weights);

/// Exact 1-NN of every query row among ref rows (float32 CUDA (N, 3) / (M, 3)): {index int64 (N,), dist2 (N,)}.
std::pair<torch::Tensor, torch::Tensor> nearest_neighbor_cuda(const torch::Tensor& query, const torch::Tensor& ref);

}  // namespace sw::ops
