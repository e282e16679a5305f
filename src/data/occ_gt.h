// Occupancy GT as point sets (docs/data-eval.md §2, §4; docs/model.md §6.3), on CPU tensors.
#pragma once
#include <torch/torch.h>

#include "io/npz.h"

namespace sw {

/// Occ3D semantics (200, 200, 16) uint8 as a tensor (copy).
torch::Tensor occ_to_tensor(const Occ3DLabels& l);

struct OccPoints {
  torch::Tensor points;  ///< (N, 3) float32, voxel centres, metres
  torch::Tensor labels;  ///< (N,) int64, 0..16
  torch::Tensor stamps;  ///< (N, F+1) uint8 0/1 multi-hot over t = 0..F (stacked GT only; undefined otherwise)
};

/// Single-frame GT (`get_sparse_voxels`): every voxel with label != 17 of a (200, 200, 16) uint8 grid, as its
/// centre (-40 + 0.4(i+.5), -40 + 0.4(j+.5), -1 + 0.4(k+.5)) in that frame's ego coordinates (float32), in
/// C order of (i, j, k).
OccPoints occ_points(const torch::Tensor& semantics);

/// Extended grid of the stacked GT: x in [-80, 80), y in [-60, 60), z in [-3, 6.6), 0.4 m -> 400 x 300 x 24.
constexpr int kStackX = 400, kStackY = 300, kStackZ = 24;

/// Stacked multi-frame GT (`get_sparse_voxels_stack` + `temporal_reweight`, docs/model.md §6.3).
/// occ: (F+1, 200, 200, 16) uint8, frame 0 = current, t = future frame t in its own ego frame.
/// fut2cur: (F, 4, 4) float32, T_{t->0} for t = 1..F.
/// Frames are written in the order t = 0, F, F-1, ..., 1 (a later write overwrites: label priority
/// 1 > 2 > ... > F > 0); within one frame the last voxel in C order wins. All arithmetic in float32 as the
/// reference (q = R·p + t, index = floor((q - min) / 0.4)).
/// With `temporal_filter`, keeps only the points with stamp_0 = 1, or x > 40, or (x > 35 and stamp_2 = 1), or
/// (x > 30 and stamp_1 = 1) (stamps beyond F count as 0). Points: (N, 3) centres of the stacked voxels in the
/// current ego frame, C order of (a, b, c).
OccPoints stacked_gt(const torch::Tensor& occ, const torch::Tensor& fut2cur, bool temporal_filter = true);

/// The same from the F+1 single-frame sets of occ_points (frames[t] for t = 0..F), which the loader builds anyway:
/// each grid is scanned once. At most 32 frames.
OccPoints stacked_gt(const std::vector<OccPoints>& frames, const torch::Tensor& fut2cur, bool temporal_filter = true);

/// The first implementation, written with tensor operations (nonzero, index) and a byte per stamp: the oracle of
/// the tests and the baseline of `bench --mode loader` (gt_points_ms_reference). Same results, bit for bit.
namespace reference {
OccPoints occ_points(const torch::Tensor& semantics);
OccPoints stacked_gt(const torch::Tensor& occ, const torch::Tensor& fut2cur, bool temporal_filter = true);
}  // namespace reference

}  // namespace sw
