// The mode keys of `model` (docs/config.md) as enums: the reference's behaviour first, the paper's variant
// behind it (docs/model.md §13). The schema (models/model_config.h) decodes them by these tables; the modules
// take the enums.
#pragma once
#include "core/choice.h"

namespace sw {

/// model.ego_state_input (ablation, docs/model.md §5.1): the ego-state vector fed to MLP_plan, or zeros.
enum class EgoStateInput { kUsed, kZeroed };
/// model.level_weight_pairing [compat]: level weights of (t, g) from group floor((t*G+g)/T) (reference) or g
/// (paper), docs/model.md §4.2 step 6.
enum class LevelWeightPairing { kReference, kPaper };
/// model.distance_bias [compat]: TS-MHSA bias -tau*||ci-cj|| (reference) or -tau*||ci-cj||^2 (paper), §4.4.
enum class DistanceBias { kUnsquared, kSquared };
/// model.tau_constraint [compat]: TS-MHSA tau as predicted (reference) or through softplus (paper).
enum class TauConstraint { kNone, kSoftplus };
/// model.scaling_origin [compat]: Adaptive Scaling in normalised coordinates about the range corner
/// (reference) or about the ego (paper), §3.3.
enum class ScalingOrigin { kRangeCorner, kEgo };
/// model.ego_cross_bias [compat]: +softplus(tau)exp(-d/40) (reference) or -softplus(tau)||p||^2 (paper), §5.2.
enum class EgoCrossBias { kReference, kPaper };
/// model.scf_time [compat]: the 4-D PE time channel, flag 0 / 0.5 (reference) or frame time k * 0.5, §5.3.
enum class ScfTime { kFlag, kFrameTime };

template <>
struct ChoiceNames<EgoStateInput> {
  static constexpr Named<EgoStateInput> list[] = {{EgoStateInput::kUsed, "used"}, {EgoStateInput::kZeroed, "zeroed"}};
};
template <>
struct ChoiceNames<LevelWeightPairing> {
  static constexpr Named<LevelWeightPairing> list[] = {{LevelWeightPairing::kReference, "reference"},
                                                       {LevelWeightPairing::kPaper, "paper"}};
};
template <>
struct ChoiceNames<DistanceBias> {
  static constexpr Named<DistanceBias> list[] = {{DistanceBias::kUnsquared, "unsquared"},
                                                 {DistanceBias::kSquared, "squared"}};
};
template <>
struct ChoiceNames<TauConstraint> {
  static constexpr Named<TauConstraint> list[] = {{TauConstraint::kNone, "none"}, {TauConstraint::kSoftplus, "softplus"}};
};
template <>
struct ChoiceNames<ScalingOrigin> {
  static constexpr Named<ScalingOrigin> list[] = {{ScalingOrigin::kRangeCorner, "range_corner"},
                                                  {ScalingOrigin::kEgo, "ego"}};
};
template <>
struct ChoiceNames<EgoCrossBias> {
  static constexpr Named<EgoCrossBias> list[] = {{EgoCrossBias::kReference, "reference"},
                                                 {EgoCrossBias::kPaper, "paper"}};
};
template <>
struct ChoiceNames<ScfTime> {
  static constexpr Named<ScfTime> list[] = {{ScfTime::kFlag, "flag"}, {ScfTime::kFrameTime, "frame_time"}};
};

}  // namespace sw
