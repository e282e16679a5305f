// `sparseworld eval --config C --checkpoint K [--split val] --out DIR`: run a model and write the tables.
#include <spdlog/spdlog.h>
#include <torch/torch.h>

#include "cli/registry.h"
#include "config/config.h"
#include "core/device.h"
#include "core/error.h"
#include "train/checkpoint.h"
#include "train/evaluator.h"

namespace {

struct EvalArgs {
  std::string checkpoint, device = "auto";
  sw::EvalRunOptions run;
};

sw::cli::Register register_eval{{"eval", "Evaluate a checkpoint: 4D occupancy forecasting and planning tables",
                       [](CLI::App& app) -> std::function<int()> {
                         auto cfg = std::make_shared<sw::cli::ConfigOptions>();
                         auto a = std::make_shared<EvalArgs>();
                         cfg->add_to(app);
                         app.add_option("--checkpoint,-k", a->checkpoint, "checkpoint (training or imported)")->required();
                         app.add_option("--split", a->run.split, "split to evaluate (default data.val_split)");
                         app.add_option("--out,-o", a->run.out_dir, "output folder for metrics.json and tables")->required();
                         app.add_flag("--save-predictions", a->run.save_predictions,
                                      "also write Occ3D-format predictions (<out>/predictions/<offset>/<token>.npz, "
                                      "for eval-occ and visualize) and <out>/trajectories.json (ego frame, for "
                                      "eval-plan and visualize)");
                         app.add_option("--max-samples", a->run.max_samples, "evaluate N samples spread evenly over the split (every scene, drive order)");
                         app.add_option("--device", a->device, "cpu, cuda or auto")->capture_default_str();
                         app.add_flag("!--no-progress", a->run.progress, "no progress bar");
                         return [cfg, a]() {
                           sw::Config c = sw::load_config(cfg->paths, cfg->overrides);
                           const torch::Device dev = sw::parse_device(a->device);
                           sw::SparseWorld model(c.model, c.data.input_size[0], c.data.input_size[1]);
                           sw::CheckpointReader r(a->checkpoint);
                           r.load_module("model/", *model);
                           model->to(dev);
                           a->run.checkpoint_name = a->checkpoint;
                           auto s = sw::evaluate_model(model, c, a->run);
                           spdlog::info("eval: wrote {}", s.metrics_json_path);
                           return 0;
                         };
                       }}};

}  // namespace
