// Exact 1-nearest-neighbour matching between point sets (docs/model.md §6.1), the matching behind the
// Chamfer/point loss, the focal-loss targets and the TASS statistics.
//
// Semantics (those of the reference's mmcv brute-force KNN kernel, k = 1):
//  * distance = squared Euclidean in metres, evaluated in float32 from direct coordinate differences as
//    (dx*dx + dy*dy) + dz*dz (no ||a||^2 - 2ab + ||b||^2 expansion, so there is no cancellation error and the
//    CPU and tensor paths below give bit-identical distances);
//  * the best candidate is replaced only on a strictly smaller distance, so on a tie the lowest reference
//    index wins;
//  * a NaN distance never replaces the best, so a query whose distances are all NaN gets index 0.
// Memory is O(N + M) on the CPU path and O(block * M) on the tensor path; no N x M matrix is formed.
// The CPU kernels are here (ops/nearest_neighbor.cpp), the CUDA ones beside them (ops/nearest_neighbor_kernel.cu,
// entry points in ops/cuda_ops.h); nearest_neighbor() is the one dispatch point.
#pragma once
#include <torch/torch.h>

#include <cstdint>
#include <functional>

#include "ops/op_backend.h"

namespace sw {

struct NearestNeighbor {
  torch::Tensor index;  ///< (N,) int64: for each query row, the index of its nearest reference row
  torch::Tensor dist2;  ///< (N,) float32: that squared distance (m^2)
};

struct NearestNeighborOptions {
  /// query rows per parallel task (CPU) or per block (tensor path; capped by a memory budget)
  TORCH_ARG(int64_t, chunk) = 4096;
  /// large sets (N x M >= 2^22) through the exact grid search; false: brute force on every device (the same
  /// results; the side-by-side row of `sparseworld bench --mode train`)
  TORCH_ARG(bool, grid) = true;
  /// kReference: CUDA tensors through nearest_neighbor_blocked's ATen ops instead of the kernels
  TORCH_ARG(ops::OpBackend, backend) = ops::OpBackend::kAuto;
};

/// Nearest reference point of every query point.
/// query: (N, 3), ref: (M, 3), any floating dtype (evaluated in float32), metres, same device; M >= 1 when
/// N >= 1. CPU tensors go through nearest_neighbor_grid when N x M >= 2^22 and nearest_neighbor_cpu below that;
/// CUDA tensors through the CUDA grid search (ops::nearest_neighbor_grid_cuda) when N x M >= 2^22 and the
/// brute-force CUDA kernel below that (ops::use_cuda_kernel); other devices through nearest_neighbor_blocked.
/// Not differentiable (results carry no gradient).
NearestNeighbor nearest_neighbor(const torch::Tensor& query, const torch::Tensor& ref,
                                 const NearestNeighborOptions& o = {});

/// CPU reference: SIMD over groups of query rows, all reference rows streamed in ascending order,
/// query chunks spread over the intra-op thread pool. Requires M < 2^31.
NearestNeighbor nearest_neighbor_cpu(const torch::Tensor& query, const torch::Tensor& ref, int64_t chunk = 4096);

/// CPU, exact, the same indices and bit-identical distances as nearest_neighbor_cpu (tested), with a uniform grid
/// over the reference points: each query scans shells of cells around its own until no unscanned cell can hold
/// a point as near, so the work per query follows the local density instead of M. Ties go to the lower
/// reference index. Falls back to nearest_neighbor_cpu when a coordinate is not finite. Requires M < 2^31.
NearestNeighbor nearest_neighbor_grid(const torch::Tensor& query, const torch::Tensor& ref, int64_t chunk = 4096);

/// Device-agnostic path from ATen ops on blocks of query rows (same float32 formula; argmin returns the
/// first minimum). Block rows = min(chunk, 2^25 / M) so each temporary stays around 128 MiB.
NearestNeighbor nearest_neighbor_blocked(const torch::Tensor& query, const torch::Tensor& ref, int64_t chunk = 4096);

/// A matcher that can replace nearest_neighbor (e.g. a CUDA kernel from src/ops); same contract.
using NearestNeighborFn = std::function<NearestNeighbor(const torch::Tensor& query, const torch::Tensor& ref)>;

}  // namespace sw
