// The training objective of SparseWorld (docs/model.md §6.2-§6.7): which point sets are supervised against
// which GT in each phase, the statistics update of TASS (§7.1), and the per-term bookkeeping.
//
// Loss names (stable, logged as train/loss/<name>): init.loss_pts, d<l>.loss_cls, d<l>.loss_pts (decoder
// layer l), fu<k>.loss_cls, fu<k>.loss_pts (forecast step k = 1..K), loss_traj_<k> (planning step k) and
// loss_traj_extra (the [QUIRK] extra step of the curriculum).
#pragma once
#include <torch/torch.h>

#include <array>
#include <functional>
#include <map>
#include <string>
#include <vector>

#include "data/occ_gt.h"
#include "data/sample.h"
#include "losses/loss_options.h"
#include "losses/point_set_loss.h"
#include "models/model_config.h"
#include "models/sparse_world.h"
#include "models/tass.h"

namespace sw {

/// GT point sets of one batch, on CPU or the training device.
struct BatchGt {
  std::vector<OccPoints> stacked;              ///< per sample: filtered stacked GT (current ego frame, stamps)
  std::vector<std::vector<OccPoints>> frames;  ///< per sample: F+1 single-frame GT point sets (own ego frames)
};

/// From batch.occ (B, F+1, 200, 200, 16) uint8 and batch.fut2cur (B, F, 4, 4); moved to `device`.
BatchGt build_batch_gt(const SampleBatch& batch, const torch::Device& device);

struct LossTerms {
  std::map<std::string, torch::Tensor> terms;  ///< every named scalar term (already weighted)
  torch::Tensor total;                         ///< their sum
};

/// out[name] += value / divisor for every (name, 0-dim tensor) of `terms`, read from the device in one copy (one
/// wait instead of one per term); the same doubles as reading each with item<double>().
void add_loss_terms(const std::vector<std::pair<std::string, torch::Tensor>>& terms, double divisor,
                    std::map<std::string, double>& out);

/// Normalised points (..., 3) -> metres with pc_range [xmin, ymin, zmin, xmax, ymax, zmax].
torch::Tensor denormalize_points(const torch::Tensor& p, const std::vector<double>& pc_range);

/// Data-parallel normalisation of the point-set losses. The per-point terms of docs/model.md §6.1 are divided by
/// N_g / N_p, the point counts of the batch; with W processes of equal batches the per-rank counts are
/// summed over ranks (all_reduce, a collective: every rank makes the same calls) so that every rank divides
/// by the counts of the global batch, and the point-set terms are multiplied by W, so that the gradient
/// average over ranks (allreduce_gradients) equals the gradient of one process holding the whole global batch.
/// The trajectory terms (means over the batch) need neither: with equal batches the mean of the rank means
/// is the global mean.
struct GlobalNormalizer {
  std::function<void(torch::Tensor&)> all_reduce;  ///< in-place sum over ranks of a CPU float64 tensor
  int world_size = 1;
  bool enabled() const { return world_size > 1 && static_cast<bool>(all_reduce); }
};

/// point_set_loss over the global batch (see GlobalNormalizer): the local counts are all-reduced and the
/// difference is added as count-only samples (point_set_loss counts their points but they add no terms,
/// docs/model.md §6.1 / losses/point_set_loss.h), then the terms are scaled by W. The result's per-sample matchings
/// cover `sets` only. Without an enabled normaliser this is point_set_loss(sets, opts).
PointSetLossResult point_set_loss_global(const std::vector<PointSetSample>& sets, const PointSetLossOptions& opts,
                                         const GlobalNormalizer& norm);

/// The forward inputs of one training step: the batch's model inputs (already on the device), the stamps in use,
/// and what the phase asks for (temporal mask in finetuning, K forecast steps, the extra planning step).
SparseWorldInputs train_step_inputs(const SampleBatch& batch, const torch::Tensor& stamps, const TrainPhase& phase);

/// The matchings whose TASS statistics (docs/model.md §7.1) one step contributes, kept on the device until apply().
/// The trainer applies them once the step's update is queued: copying each to the host inside the loss made the
/// host wait for the device once per sample and matched layer (14 times per pretraining step at batch 2).
struct TassMatches {
  std::vector<std::array<torch::Tensor, 3>> items;  ///< (pred_to_gt, gt_labels, gt_stamps) per sample and layer
  /// The matching of all N queries (query-major) of every sample of `r` against the batch's stacked GT.
  void add(const PointSetLossResult& r, const BatchGt& gt);
  /// scheduler.accumulate(...) for every item, in the order added (the statistics an immediate update gives), then
  /// clears the list.
  void apply(TemporalScheduler& scheduler);
};

/// All terms for one forward output. `stamps` (N,) int64 are the stamps the forward used; `tass` (may be null)
/// collects the matchings of init points + the first phase.stats_decoder_layers layers for the TASS statistics;
/// `norm` (may be null: one process) makes the averages global over data-parallel ranks.
LossTerms sparse_world_loss(const SparseWorldOutput& out, const SampleBatch& batch, const BatchGt& gt,
                            const torch::Tensor& stamps, const TrainPhase& phase, const ModelConfig& model,
                            const PointSetLossOptions& loss_opts, double traj_weight, TassMatches* tass,
                            const GlobalNormalizer* norm = nullptr);

}  // namespace sw
