// `sparseworld eval-plan`: planning L2 / collision of predicted trajectories against GT waypoints and ST-P3
// obstacle maps regenerated from the nuScenes tables (docs/data-eval.md §5.4; docs/evaluation.md).
#include <iostream>

#include <spdlog/spdlog.h>

#include "cli/registry.h"
#include "config/config.h"
#include "core/error.h"
#include "data/table_version.h"
#include "eval/metric_tables.h"
#include "eval/plan_eval.h"

namespace {

struct EvalPlanArgs {
  std::string pred, dataroot, version, filter, json_out, csv_out, split, checkpoint;
  std::string frame;  ///< --frame: lidar, ego or "" (the file's header)
  bool admlp_variant = false;
  sw::cli::ConfigOptions cfg;
};

sw::cli::Register register_eval_plan{
    {"eval-plan", "Score predicted ego trajectories: L2 and collision at 1/2/3 s (ST-P3 and UniAD protocols)",
     [](CLI::App& app) -> std::function<int()> {
       auto a = std::make_shared<EvalPlanArgs>();
       app.add_option("--pred", a->pred,
                      "trajectory file: {\"frame\": \"lidar\"|\"ego\", ..., \"trajectories\": {token: [[x, y] x 6]}} "
                      "as `eval --save-predictions` writes, or {token: [[x, y] x 6]} with --frame")
           ->required();
       app.add_option("--frame", a->frame,
                      "frame of a --pred file that does not name one: lidar (current LiDAR frame, x right, y forward; "
                      "the reference's output_data.pkl) or ego (current ego frame, x forward, y left)")
           ->check(CLI::IsMember({"lidar", "ego"}));
       app.add_option("--dataroot", a->dataroot, "nuScenes root (holds <version>/*.json)")->required();
       app.add_option("--version", a->version, "table folder under --dataroot (default: the only v1.0-* folder there)");
       app.add_option("--filter-tokens", a->filter,
                      "token list (.txt, one per line; e.g. ST-P3 filter_token.txt); default: eval.plan_filter_tokens");
       app.add_flag("--admlp-variant", a->admlp_variant,
                    "AD-MLP PlanningMetric_3: zero near-stationary predictions, mirrored lateral axis, no obj_col");
       app.add_option("--json", a->json_out, "write the metrics as JSON to this file");
       app.add_option("--csv", a->csv_out, "write the table as CSV to this file");
       app.add_option("--split", a->split, "split name printed with the table (e.g. val)");
       app.add_option("--checkpoint", a->checkpoint, "checkpoint name printed with the table");
       a->cfg.add_to(app, /*required=*/false);
       return [a]() {
         const sw::Config cfg = sw::load_config(a->cfg.paths, a->cfg.overrides);
         const std::string filter_path = a->filter.empty() ? cfg.eval.plan_filter_tokens : a->filter;
         const sw::PlanFile preds = sw::read_plan_file(a->pred);
         sw::PlanFrame frame = preds.frame;
         if (!a->frame.empty()) {
           const sw::PlanFrame given = sw::parse_plan_frame(a->frame, "--frame");
           if (frame != sw::PlanFrame::kUnknown && frame != given)
             SW_THROW(sw::ConfigError, "--frame ", a->frame, " contradicts '", a->pred, "', whose header says \"frame\": \"",
                      sw::plan_frame_name(frame), "\"");
           frame = given;
         }
         if (frame == sw::PlanFrame::kUnknown)
           SW_THROW(sw::DataError, "'", a->pred, "' does not say which frame its waypoints are in (a file without the "
                    "header): pass --frame lidar (current LiDAR frame, x right, y forward, as the reference's "
                    "output_data.pkl) or --frame ego (current ego frame, x forward, y left), or write it as "
                    "{\"frame\": \"lidar\", \"trajectories\": {<the token map>}} (docs/evaluation.md)");
         const std::vector<std::string> filter =
             filter_path.empty() ? std::vector<std::string>{} : sw::read_token_list(filter_path);
         sw::NuScenesLoadOptions lo;
         lo.annotations = true;
         const sw::NuScenesTables tables = sw::NuScenesTables::load(a->dataroot, sw::resolve_table_version(a->dataroot, a->version), lo);
         sw::PlanningOptions po;
         po.admlp_variant = a->admlp_variant;
         const sw::PlanEvalReport rep = sw::evaluate_planning(tables, preds.waypoints, filter, po, frame);
         if (frame == sw::PlanFrame::kEgo)
           spdlog::info("eval-plan: ego-frame waypoints mapped into each sample's LiDAR frame (LIDAR_TOP calibration)");
         if (rep.filter_without_pred)
           spdlog::warn("{} of {} filter tokens have no prediction and are skipped (intersection: {} samples)",
                        rep.filter_without_pred, rep.num_filter, rep.result.num_samples);
         if (rep.pred_outside_filter)
           spdlog::warn("{} predictions are not in the filter list and are ignored", rep.pred_outside_filter);
         const sw::ReportInfo info{"", a->split, sw::config_hash(cfg), a->checkpoint};
         std::cout << sw::plan_table_markdown(rep.result, info);
         if (!a->json_out.empty()) sw::cli::write_text_file(a->json_out, sw::plan_result_json(rep));
         if (!a->csv_out.empty()) sw::cli::write_text_file(a->csv_out, sw::plan_table_csv(rep.result, info));
         return 0;
       };
     }}};

}  // namespace
