// Occupancy metrics (docs/data-eval.md §5.2, `Metric_mIoU_Temporal`): a dataset-level 18x18 confusion matrix
// hist[gt, pred] accumulated over samples, per-class IoU, mIoU over the 17 semantic classes 0..16 (free
// excluded, classes with an empty union dropped as NaN) and the geometric IoU (occupied vs free), for the
// current frame and for each forecast horizon.
#pragma once
#include <torch/torch.h>

#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "core/occ_labels.h"

namespace sw {



class OccConfusion {
 public:
  /// num_classes includes free, which is the last label (num_classes - 1).
  explicit OccConfusion(int64_t num_classes = occ::kNumLabels);

  /// Add one sample. gt, pred: same shape (e.g. (200, 200, 16)), any integer dtype, values in
  /// [0, num_classes); mask (optional, same shape): only voxels with mask != 0 are counted. Tensors may live on
  /// any device (counted there with bincount). `what` names the sample in error messages.
  /// Throws DataError on a shape mismatch or an out-of-range label.
  void add(const torch::Tensor& gt, const torch::Tensor& pred, const torch::Tensor& mask = {},
           const std::string& what = "sample");
  void merge(const OccConfusion& other);

  int64_t num_classes() const { return n_; }
  int64_t num_samples() const { return samples_; }
  /// hist[gt * n + pred]
  const std::vector<int64_t>& hist() const { return hist_; }
  int64_t at(int64_t gt, int64_t pred) const { return hist_[static_cast<size_t>(gt * n_ + pred)]; }

  /// IoU of every label 0..n-1 as a fraction in [0, 1]; NaN where the union is 0.
  std::vector<double> per_class_iou() const;
  /// nanmean of the IoU of the semantic classes 0..n-2 (fraction; NaN when all are NaN).
  double miou() const;
  /// occupied (label != free) vs free: TP / (TP + FP + FN) of "occupied" (fraction; NaN if 0 / 0).
  double geometric_iou() const;

  /// Ground-truth voxels of each label (row sums of hist; with a mask, the masked voxels only).
  std::vector<int64_t> gt_counts() const;
  /// The semantic class (0 .. n-2) with the most ground-truth voxels; the lowest index on a tie.
  int64_t most_frequent_gt_class() const;
  /// The confusion of predicting `label` at every counted voxel of the same samples (a trivial baseline; it
  /// needs only the ground-truth counts, so any confusion of those samples gives it).
  OccConfusion constant_prediction(int64_t label) const;

 private:
  int64_t n_;
  int64_t samples_ = 0;
  std::vector<int64_t> hist_;
};

/// One confusion accumulator per horizon; horizon h is the key-frame offset (0, 2, 4, 6 = 0, 1, 2, 3 s).
class ForecastOccEvaluator {
 public:
  explicit ForecastOccEvaluator(std::vector<int64_t> offsets = {0, 2, 4, 6}, int64_t num_classes = occ::kNumLabels);

  const std::vector<int64_t>& offsets() const { return offsets_; }
  /// Index of `offset` in offsets(); throws Error when it is not evaluated.
  size_t index_of(int64_t offset) const;
  void add(int64_t offset, const torch::Tensor& gt, const torch::Tensor& pred, const torch::Tensor& mask = {},
           const std::string& what = "sample");
  const OccConfusion& at(int64_t offset) const { return acc_[index_of(offset)]; }
  OccConfusion& at(int64_t offset) { return acc_[index_of(offset)]; }

  /// "Avg." of the paper: arithmetic mean over the horizons with offset > 0 (1/2/3 s) of the unrounded
  /// fractions; NaN when there is no such horizon.
  double average_miou() const;
  double average_iou() const;

 private:
  std::vector<int64_t> offsets_;
  std::vector<OccConfusion> acc_;
};

/// Key-frame offset -> column title: 0 -> "0 s", 2 -> "1 s", 3 -> "1.5 s" (0.5 s per key frame).
std::string horizon_label(int64_t offset);
/// The same without the space, as in metric keys and CSV columns: 0 -> "0s", 2 -> "1s", 3 -> "1.5s".
std::string horizon_key(int64_t offset);

}  // namespace sw
