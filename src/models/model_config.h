// Model configuration (docs/model.md). Defaults = the paper's main configuration
// (the reference's sparseworld-traj-finetune.py). Switches marked [compat] select between the authors'
// released code (default, needed to load their checkpoint) and the paper's formulation.
#pragma once
#include <string>
#include <vector>

#include "core/config_schema.h"
#include "models/model_modes.h"

namespace sw {

struct BackboneConfig {
  int64_t depth = 50;            ///< ResNet depth: 18, 34, 50, 101
  int64_t frozen_stages = 1;     ///< stem + this many stages frozen (requires_grad = false, eval mode)
  bool norm_eval = true;         ///< every BatchNorm uses its running statistics in training
  bool with_cp = true;           ///< activation checkpointing per residual block (memory only)
  int64_t fpn_channels = 256;    ///< FPN output channels (= embed_dims)
  bool channels_last = false;    ///< channels-last memory format (GPU speed)
  std::string pretrained;        ///< optional checkpoint with torchvision/mmdet ResNet weights

  template <class V> void visit(V& v) {
    v.field("depth", depth, "ResNet depth (18, 34, 50 or 101)", cfg::between(18, 152));
    v.field("frozen_stages", frozen_stages, "stem + this many stages frozen (docs/model.md §2)", cfg::between(-1, 4));
    v.field("norm_eval", norm_eval, "all BatchNorms use frozen running statistics (docs/model.md §2)");
    v.field("with_cp", with_cp, "activation checkpointing per bottleneck (memory only)");
    v.field("fpn_channels", fpn_channels, "FPN output channels", cfg::between(8, 4096));
    v.field("channels_last", channels_last, "channels-last backbone (GPU speed; no numerical effect)");
    v.field("pretrained", pretrained,
            "ResNet weights loaded into the image backbone when a training run starts fresh: a sparseworld "
            "checkpoint (model/img_backbone.*) or a torch.save'd {name: tensor} dict (torchvision / mmdet names, "
            "optional img_backbone. or backbone. prefix); empty: the backbone's own random init");
  }
  void validate(const std::string& path) const {
    if (depth != 18 && depth != 34 && depth != 50 && depth != 101)
      SW_THROW(ConfigError, "config key '", path, ".depth': ", depth, " is not one of {18, 34, 50, 101}");
  }
};

struct ModelConfig {
  // geometry and sizes (docs/model.md §0)
  int64_t embed_dims = 256;
  int64_t num_query = 720;                              ///< current-time queries N_0
  std::vector<int64_t> num_fu_query = {60, 60, 60, 60, 40, 40};  ///< queries per future frame
  int64_t num_frames = 5;                               ///< input key frames (current + history)
  int64_t num_views = 6;
  int64_t num_levels = 4;
  int64_t num_groups = 4;
  int64_t num_points = 4;
  int64_t num_layers = 6;
  std::vector<int64_t> num_refines = {1, 4, 16, 24, 32, 48};
  int64_t num_heads = 8;
  int64_t ffn_dims = 512;
  int64_t mixing_out_points = 32;
  double dropout = 0.1;
  double reg_scale = 0.5;
  int64_t ego_state_dim = 21;
  double ego_state_scale = 1.0;     ///< multiplies the ego-state vector before MLP_plan (1: reference)
  std::vector<double> pc_range = {-40, -40, -1, 40, 40, 5.4};
  double voxel_size = 0.4;
  BackboneConfig backbone;

  // ablations of the paper (Tables 3-5)
  bool adaptive_scaling = true;     ///< gamma from the ego state; off: gamma = 1
  bool temporal_mask = true;        ///< install the TS-MHSA temporal mask in finetuning and test
  bool pe_4d = true;                ///< SCF 4-D position encoding term
  bool state_condition = true;      ///< SCF adds the ego query to every scene query
  bool spatial_cross_attn = true;   ///< ego cross-attention with distance bias; off: plain MHA
  EgoStateInput ego_state_input = EgoStateInput::kUsed;  ///< used (dagger) or zeroed

  // reference-compatibility switches (docs/model.md §13) [compat]
  LevelWeightPairing level_weight_pairing = LevelWeightPairing::kReference;  ///< models/model_modes.h
  DistanceBias distance_bias = DistanceBias::kUnsquared;
  TauConstraint tau_constraint = TauConstraint::kNone;
  ScalingOrigin scaling_origin = ScalingOrigin::kRangeCorner;
  EgoCrossBias ego_cross_bias = EgoCrossBias::kReference;
  bool ego_query_recurrence = false;               ///< paper: q^{t+1} from q^t; reference: always initial
  ScfTime scf_time = ScfTime::kFlag;
  bool velocity_term = true;                       ///< SCF velocity branch for predicted moving classes
  bool extra_plan_step = true;                     ///< [QUIRK] extra planning step during the curriculum

  template <class V> void visit(V& v) {
    v.field("embed_dims", embed_dims, "query feature width D", cfg::between(8, 4096));
    v.field("num_query", num_query, "current-time queries N_0", cfg::between(1, 100000));
    v.field("num_fu_query", num_fu_query, "queries per future frame n_1..n_F", cfg::between(0, 100000));
    v.field("num_frames", num_frames, "input key frames T (current + history)", cfg::between(1, 16));
    v.field("num_views", num_views, "cameras per frame", cfg::between(1, 12));
    v.field("num_levels", num_levels, "FPN levels sampled", cfg::between(1, 4));
    v.field("num_groups", num_groups, "sampling groups G", cfg::between(1, 64));
    v.field("num_points", num_points, "sampling points per group P", cfg::between(1, 64));
    v.field("num_layers", num_layers, "decoder layers", cfg::between(1, 32));
    v.field("num_refines", num_refines, "output points per query of each decoder layer", cfg::between(1, 1024));
    v.field("num_heads", num_heads, "attention heads", cfg::between(1, 64));
    v.field("ffn_dims", ffn_dims, "FFN hidden width", cfg::between(1, 65536));
    v.field("mixing_out_points", mixing_out_points, "adaptive-mixing output points", cfg::between(1, 1024));
    v.field("dropout", dropout, "attention-probability and FFN dropout", cfg::between(0, 1));
    v.field("reg_scale", reg_scale, "scale of the regression offsets (metres)", cfg::positive());
    v.field("ego_state_dim", ego_state_dim, "width of the ego-state vector", cfg::between(1, 1024));
    v.field("ego_state_scale", ego_state_scale,
            "the ego-state vector (metres, m/s) is multiplied by this before MLP_plan; 1 = reference, which feeds "
            "it unscaled (input normalisation for small models, docs/training.md)", cfg::positive());
    v.field("pc_range", pc_range, "perception range [xmin, ymin, zmin, xmax, ymax, zmax] (m)");
    v.field("voxel_size", voxel_size, "occupancy voxel size (m)", cfg::positive());
    v.section("backbone", backbone, "ResNet + FPN image backbone (docs/model.md §2)");
    v.field("adaptive_scaling", adaptive_scaling,
            "ablation: Adaptive Scaling of the query positions (docs/model.md §3.3)");
    v.field("temporal_mask", temporal_mask, "ablation: temporal mask in decoder self-attention (docs/model.md §4.4)");
    v.field("pe_4d", pe_4d, "ablation: 4-D position encoding in forecasting (docs/model.md §5.3)");
    v.field("state_condition", state_condition,
            "ablation: ego-state conditioning of scene queries (docs/model.md §5.3)");
    v.field("spatial_cross_attn", spatial_cross_attn, "ablation: spatial (distance-biased) ego cross-attention");
    v.choice("ego_state_input", ego_state_input, "ablation: ego-state vector used or zeroed");
    v.choice("level_weight_pairing", level_weight_pairing,
             "[compat] level weights of (t, g) taken from group (t*G+g)/T (reference) or g (docs/model.md §4.2)");
    v.choice("distance_bias", distance_bias,
             "[compat] TS-MHSA distance term (docs/model.md §4.4)");
    v.choice("tau_constraint", tau_constraint, "[compat] sign constraint of TS-MHSA tau");
    v.choice("scaling_origin", scaling_origin,
             "[compat] Adaptive Scaling about the range corner (reference) or the ego (paper)");
    v.choice("ego_cross_bias", ego_cross_bias,
             "[compat] ego cross-attention bias: +softplus(tau)exp(-d/40) or -tau*||p||^2 (docs/model.md §5.2)");
    v.field("ego_query_recurrence", ego_query_recurrence, "[compat] paper: ego query q^{t+1} from q^t");
    v.choice("scf_time", scf_time, "[compat] 4-D PE time channel (docs/model.md §5.3 step 3)");
    v.field("velocity_term", velocity_term, "[compat] velocity branch for moving classes in forecasting");
    v.field("extra_plan_step", extra_plan_step,
            "[compat] extra planning step during the curriculum (docs/model.md §5.3)");
  }

  void validate(const std::string& path) const {
    if (static_cast<int64_t>(num_refines.size()) != num_layers)
      SW_THROW(ConfigError, "config key '", path, ".num_refines': has ", num_refines.size(),
               " entries but num_layers is ", num_layers);
    if (pc_range.size() != 6)
      SW_THROW(ConfigError, "config key '", path, ".pc_range': needs 6 values, got ", pc_range.size());
    if (embed_dims % num_heads != 0 || embed_dims % num_groups != 0)
      SW_THROW(ConfigError, "config key '", path, ".embed_dims': ", embed_dims,
               " must be divisible by num_heads (", num_heads, ") and num_groups (", num_groups, ")");
  }

  int64_t num_future_frames() const { return static_cast<int64_t>(num_fu_query.size()); }
  int64_t total_queries() const {
    int64_t n = num_query;
    for (auto k : num_fu_query) n += k;
    return n;
  }
  /// Queries per stamp, [num_query, num_fu_query...]: the TASS bucket sizes (docs/model.md §7.3).
  std::vector<int64_t> stamp_capacities() const {
    std::vector<int64_t> caps{num_query};
    caps.insert(caps.end(), num_fu_query.begin(), num_fu_query.end());
    return caps;
  }
};

}  // namespace sw
