// Evaluation and inference post-processing (docs/model.md §9, docs/data-eval.md §5).
#pragma once
#include <string>
#include <vector>

#include "core/config_schema.h"
#include "eval/eval_modes.h"

namespace sw {

struct EvalConfig {
  std::vector<double> score_thr = {0.35, 0.35, 0.35, 0.35, 0.35, 0.35, 0.35, 0.35, 0.35,
                                   0.35, 0.35, 0.35, 0.35, 0.35, 0.35, 0.25, 0.30};
  double ctr_dist_thr = 3.0;      ///< drop points farther than this from their query centroid (m)
  bool padding = true;            ///< morphological closing with restore (docs/model.md §9 step 5)
  double spread_thr = 0.1;        ///< manmade/vegetation spread suppression, normalised units
  VisibilityMask mask = VisibilityMask::kNone;  ///< none (paper), camera or lidar (standard Occ3D)
  std::vector<int64_t> horizons = {0, 2, 4, 6};  ///< key-frame offsets reported as 0/1/2/3 s
  std::string plan_filter_tokens; ///< optional token list for planning evaluation

  template <class V> void visit(V& v) {
    v.field("score_thr", score_thr, "per-class score thresholds (17)", cfg::between(0, 1));
    v.field("ctr_dist_thr", ctr_dist_thr, "max distance of a point from its query centroid (m)", cfg::positive());
    v.field("padding", padding, "morphological closing with restore (docs/model.md §9 step 5)");
    v.field("spread_thr", spread_thr, "spread suppression radius in normalised units (docs/model.md §9 step 2)",
            cfg::positive());
    v.choice("mask", mask, "visibility mask used in occupancy metrics");
    v.field("horizons", horizons, "key-frame offsets evaluated (0 = current)", cfg::between(0, 6));
    v.field("plan_filter_tokens", plan_filter_tokens, "token list file restricting planning evaluation");
  }
  void validate(const std::string& path) const {
    if (score_thr.size() != 17) SW_THROW(ConfigError, "config key '", path, ".score_thr': needs 17 values, got ", score_thr.size());
  }
};

}  // namespace sw
