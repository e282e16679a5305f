// Plain CUDA kernels (no LibTorch headers) with host launchers; the ATen glue that checks tensors and picks
// streams lives in *_cuda_glue.cpp (CUDA builds only). Every kernel has an ATen/CPU reference it is tested
// against: msmv_sampling.h (sampling), ops/nearest_neighbor.h (matching).
#pragma once
#include <cstdint>

#include "ops/grid_search.h"

typedef struct CUstream_st* cudaStream_t;

namespace sw::ops::cuda {

constexpr int kMaxLevels = 4;

/// Feature pyramid in the kernel layout: level l is (Bk, Nv, H_l, W_l, C) contiguous float32.
struct LevelPtrs {
  const float* data[kMaxLevels];
  int h[kMaxLevels];
  int w[kMaxLevels];
  int levels;
};
struct LevelGradPtrs {
  float* data[kMaxLevels];
};

/// out (Bk, Q, C, P) = sum_l w * BIL_l (docs/model.md §12, 1-pixel border rule). out need not be zeroed.
void msmv_sampling_forward(const LevelPtrs& feats, const float* loc, const float* weights, float* out, int bk,
                           int nv, int q, int p, int c, cudaStream_t stream);

/// Accumulates (atomically) into grad_feats (zeroed by the caller), grad_loc (Bk, Q, P, 3; view channel left
/// 0) and grad_w (Bk, Q, P, L), both zeroed by the caller.
void msmv_sampling_backward(const LevelPtrs& feats, const float* loc, const float* weights, const float* grad_out,
                            const LevelGradPtrs& grad_feats, float* grad_loc, float* grad_w, int bk, int nv, int q,
                            int p, int c, cudaStream_t stream);

/// Exact 1-NN: for each of n query points (n, 3) the index of the nearest of m reference points (m, 3),
/// squared distance (dx*dx + dy*dy) + dz*dz in float32 without FMA contraction (bit-identical to the CPU
/// path); replaced only on a strictly smaller distance (ties -> lowest index; a row with no finite
/// distance -> index 0, distance +inf, as the CPU path). Reference points are tiled through shared memory; memory
/// is O(n + m).
void nearest_neighbor(const float* query, int64_t n, const float* ref, int64_t m, int64_t* index, float* dist2,
                      cudaStream_t stream);

/// The exact grid 1-NN (the CPU nearest_neighbor_grid's algorithm, same results as nearest_neighbor above):
/// device-resident grid parameters, so that building and querying the grid needs no host synchronisation.
struct NnGridParams {
  grid::GridShape shape;  ///< ops/grid_search.h, as the CPU search builds it
  int brute;              ///< non-finite reference coordinates: every query takes the brute-force rule
};
/// One thread: params from the reference set's per-axis min `lo` (3,) and max `hi` (3,) (device pointers).
void nn_grid_params(const float* lo, const float* hi, int64_t m, int64_t max_cells, NnGridParams* params,
                    cudaStream_t stream);
/// cell_id (m,) int64 of each reference point under `params` (clamped into the grid).
void nn_cell_ids(const float* ref, int64_t m, const NnGridParams* params, int64_t* cell_id, cudaStream_t stream);
/// The search: reference points sorted by cell (sorted_ref (m, 3), their original rows sorted_id (m,) int32),
/// cell_start (cells + 1,) = first sorted row of each cell (cumulative counts); ref (m, 3) in the original order
/// for the brute-force rule of non-finite coordinates.
void nn_grid_query(const float* query, int64_t n, const float* ref, int64_t m, const float* sorted_ref,
                   const int* sorted_id, const int64_t* cell_start, const NnGridParams* params, int64_t* index,
                   float* dist2, cudaStream_t stream);

/// Grid and rule constants of the fused voxelisation, as the float32 values the ATen path computes with:
/// decode p = n * range + pmin per axis; voxel index = floor((p - pmin) / voxel_size).
struct VoxelGridParams {
  float range[3];
  float pmin[3];
  float voxel_size;
  int dims[3];
  float spread_thr;
  float ctr_dist_thr;
  bool padding;
};
constexpr int kMaxVoxelClasses = 32;

/// Steps 1-4 of get_occ for q queries x r points with c <= kMaxVoxelClasses classes: logits (q, r, c) and
/// normalised points (q, r, 3) float32, thresholds thr (c,) on the device; the per-class max of the kept
/// points' scores is scattered into occ (dims[0] * dims[1] * dims[2], c) float32, which the caller zeroes.
void voxelize_points(const float* logits, const float* points_norm, int q, int r, int c, const float* thr,
                     const VoxelGridParams& g, float* occ, cudaStream_t stream);

/// Steps 5-6: closing with restore (when g.padding; `dilated` is scratch of occ's size, unused otherwise) and
/// the label arg-max into labels (dims[0] * dims[1] * dims[2],) uint8, c = free.
void voxelize_close_and_label(const float* occ, float* dilated, const float* thr, int c, const VoxelGridParams& g,
                              unsigned char* labels, cudaStream_t stream);

}  // namespace sw::ops::cuda
