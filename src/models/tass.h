// Temporal-Aware Self-Scheduling (TASS, docs/model.md §7) and the per-epoch training phase (§7.4, §8.3, §8.4).
//
// Every query gets a timestamp ("stamp") in 0..F: 0 = current frame, k = future frame k. TASS learns the
// stamps from a statistics matrix M (N x (F+1), int64, initialised to ones): each training iteration, every
// predicted point whose nearest stacked-GT point has a static label adds that GT point's 7-bit stamp
// vector to its query's row; the stamps are then the max-proportion prioritised assignment of M under the
// bucket capacities [N_0, n_1, ..., n_F] = [720, 60, 60, 60, 60, 40, 40].
#pragma once
#include <torch/torch.h>

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "core/choice.h"

namespace sw {

/// train.scheduling (docs/model.md §7; ablation): TASS, no temporal difference (every query stamp 0), or the
/// manually specified capacities in order.
enum class SchedulingMode { kTass, kNone, kManual };
/// train.tass_distributed: M summed over the ranks before the assignment, or each rank's own M ([QUIRK] of the
/// reference).
enum class TassReduce { kAllreduce, kPerRank };

template <>
struct ChoiceNames<SchedulingMode> {
  static constexpr Named<SchedulingMode> list[] = {
      {SchedulingMode::kTass, "tass"}, {SchedulingMode::kNone, "none"}, {SchedulingMode::kManual, "manual"}};
};
template <>
struct ChoiceNames<TassReduce> {
  static constexpr Named<TassReduce> list[] = {{TassReduce::kAllreduce, "allreduce"}, {TassReduce::kPerRank, "per_rank"}};
};

/// Occ3D classes the reference calls "static": 0 others, 1 barrier, 11..16 (docs/model.md §0).
bool is_static_class(int64_t label);
/// Element-wise is_static_class of an int64 tensor (any shape, any device) -> bool tensor.
torch::Tensor static_class_mask(const torch::Tensor& labels);

/// M at initialisation and after every reset: ones (num_queries, num_stamps) int64 on `device`.
torch::Tensor tass_initial_counts(int64_t num_queries, int64_t num_stamps, torch::Device device = torch::kCPU);

/// Accumulation rule (docs/model.md §7.1), in place: counts[q, :] += sum_r [static(labels[q, r])] * stamps[q, r, :].
/// counts: (N, T) int64; matched_labels: (N, R) int64, the label of the nearest GT point of each of the R
/// predicted points of query q; matched_stamps: (N, R, T) bool/integer 0/1, that GT point's stamp vector.
/// One predicted point can increment several columns (a stacked voxel can carry several stamps).
void tass_accumulate(torch::Tensor& counts, const torch::Tensor& matched_labels, const torch::Tensor& matched_stamps);

/// The same from the matching of one sample's flattened point set (query-major, R points per query):
/// pred_to_gt (N*R,) int64 nearest-GT indices (PointSetLossResult::pred_to_gt), gt_labels (Ng,) int64,
/// gt_stamps (Ng, T) stamp vectors of the filtered stacked GT (docs/model.md §6.3).
void tass_accumulate_matches(torch::Tensor& counts, const torch::Tensor& pred_to_gt, const torch::Tensor& gt_labels,
                             const torch::Tensor& gt_stamps);

/// Max-proportion prioritised assignment (docs/model.md §7.2):
///   F[q, t] = M[q, t] / sum_t M[q, t]  (float32, as the reference's int64 true division);
///   queries ordered by max_t F[q, t] descending; each takes its first-maximum column; when a bucket
///   fills, its column is removed for every waiting query and the waiting queue is re-ordered.
/// Deterministic tie rule: every (re-)sort is by (max proportion descending, query index ascending) — the
/// reference's sort is unstable, so its tie order is arbitrary. Full buckets are masked below every real
/// proportion (the reference zeroes them: identical while M > 0, and still capacity-exact when a row has
/// zeros); a bucket of capacity 0 is full from the start. Every bucket gets exactly its capacity.
/// counts: N rows of T non-negative values, each row with a positive sum; capacities: T values summing to
/// N. Returns stamp(q) in 0..T-1 for q = 0..N-1.
std::vector<int64_t> assign_max_proportion(const std::vector<std::vector<int64_t>>& counts,
                                           const std::vector<int64_t>& capacities);
/// Tensor overload: counts (N, T) integer, any device.
std::vector<int64_t> assign_max_proportion(const torch::Tensor& counts, const std::vector<int64_t>& capacities);

/// Ablation "manually specified": stamps by index, the first capacities[0] queries -> 0, the next
/// capacities[1] -> 1, ...
std::vector<int64_t> assign_manual(const std::vector<int64_t>& capacities);

/// Ablation "no temporal difference": every query is stamped 0 (current). Consumers then treat all N
/// queries as current queries: the temporal attention mask masks nothing, the finetune decoder loss
/// supervises all N queries against the current frame, and SCF forecasts every future frame from all N
/// queries (no scene augmentation), so every query is supervised by every frame.
std::vector<int64_t> assign_none(int64_t num_queries);

/// Stamps as an int64 tensor (N,) on `device`.
torch::Tensor stamps_tensor(const std::vector<int64_t>& stamps, torch::Device device = torch::kCPU);

/// Read a counts matrix from a CSV file: one query per line, comma-separated non-negative integers, the
/// same number on every line; blank lines are skipped. Throws DataError naming the file, line and value
/// (unreadable file, bad value, ragged row, a row summing to zero, no rows).
std::vector<std::vector<int64_t>> read_counts_csv(const std::string& path);

/// Parse "720,60,60" into capacities; throws ConfigError naming the bad element.
std::vector<int64_t> parse_capacities(const std::string& text);

/// Human-readable summary of a statistics matrix and its assignment (`sparseworld tass show`):
///   the matrix shape and grand total; per stamp t: the column total sum_q M[q, t], its excess over the
///   initial ones (sum_q (M[q, t] - 1)) and how many queries have t as their first-maximum column (the
///   per-query argmax histogram); the assignment under `capacities` for `mode` (tass, manual, none): how
///   many queries got each stamp, and how many of them got their own argmax; then the first `first_rows`
///   rows (query, counts, argmax, stamp). `in_use` (may be empty) are the stamps stored with the matrix
///   (a training checkpoint's meta/stamps); when given, the number of queries where they differ from the
///   recomputed assignment is reported. counts: (N, T) integer; capacities: T values summing to N.
std::string tass_summary(const torch::Tensor& counts, const std::vector<int64_t>& capacities, SchedulingMode mode,
                         int64_t first_rows = 10, const std::vector<int64_t>& in_use = {});

/// What the epoch logic switches (docs/model.md §7.4, §8.3, §8.4).
struct TrainPhase {
  int64_t epoch = 0;
  bool pretrain = true;               ///< epoch < finetune_epoch
  int64_t forecast_steps = 1;         ///< K = max(1, min(e - finetune_epoch + 1, F))
  int64_t traj_steps = 1;             ///< K': 1 in pretraining, else min(K + 1, F) (K with no extra step)
  bool reset_stats = true;            ///< M <- ones at the start of the epoch (pretraining only)
  bool assign_every_iteration = true; ///< pretraining: stamps from the live M at every forward pass
  bool assign_at_epoch_start = false; ///< finetuning: stamps computed once at the start of the epoch
  bool install_temporal_mask = false; ///< finetuning: TS-MHSA mask from the epoch's stamps
  double forecast_loss_weight = 0.0;  ///< the pretraining forecast step is computed and multiplied by 0
  int64_t stats_decoder_layers = 6;   ///< decoder layers (from layer 0) whose outputs update M, besides P_0
};

/// epoch in [0, epochs); num_future = F (6); extra_plan_step = model.extra_plan_step; num_layers = 6.
TrainPhase train_phase(int64_t epoch, int64_t finetune_epoch, int64_t epochs, int64_t num_future,
                       bool extra_plan_step = true, int64_t num_layers = 6);

/// Holds M and produces the stamps for the configured scheduling mode.
class TemporalScheduler {
 public:
  /// In-place sum of a tensor over all ranks (e.g. a NCCL all-reduce supplied by the trainer).
  using AllReduceFn = std::function<void(torch::Tensor&)>;

  /// mode: train.scheduling; capacities [N_0, n_1..n_F]; distributed: train.tass_distributed; all_reduce may
  /// be empty (one process).
  TemporalScheduler(SchedulingMode mode, std::vector<int64_t> capacities,
                    TassReduce distributed = TassReduce::kAllreduce, AllReduceFn all_reduce = {},
                    torch::Device device = torch::kCPU);

  /// This rank's M (N, F+1) int64; register it as a buffer to save it in checkpoints (shares storage).
  torch::Tensor& counts() { return counts_; }
  /// Rebind M (e.g. to the buffer a checkpoint loader replaced); must be (N, F+1) int64 with N = sum(capacities).
  void set_counts(torch::Tensor counts);
  const std::vector<int64_t>& capacities() const { return capacities_; }
  SchedulingMode mode() const { return mode_; }
  int64_t num_queries() const { return counts_.size(0); }

  void reset();  ///< M <- ones (start of every pretraining epoch)
  void accumulate(const torch::Tensor& pred_to_gt, const torch::Tensor& gt_labels, const torch::Tensor& gt_stamps) {
    tass_accumulate_matches(counts_, pred_to_gt, gt_labels, gt_stamps);
  }
  /// M used for the assignment: with "allreduce" and a hook, (sum over ranks of (M - 1)) + 1 — the M a
  /// single process would have accumulated from all ranks' data; otherwise this rank's M ([QUIRK] of the
  /// reference: every rank assigns from its own M). Collective when it all-reduces: call on every rank.
  torch::Tensor assignment_counts() const;
  /// Stamps (N,) for the mode: tass -> assign_max_proportion(assignment_counts()), manual, none.
  std::vector<int64_t> assign() const;

 private:
  SchedulingMode mode_;
  std::vector<int64_t> capacities_;
  TassReduce distributed_;
  AllReduceFn all_reduce_;
  torch::Tensor counts_;
};

}  // namespace sw
