// `sparseworld train --config C [--set k=v] [--resume auto|PATH]`
#include "cli/registry.h"
#include "config/config.h"
#include "train/trainer.h"

namespace {

sw::cli::Register register_train{{"train", "Train (or resume) a model from a YAML config",
                       [](CLI::App& app) -> std::function<int()> {
                         auto cfg = std::make_shared<sw::cli::ConfigOptions>();
                         auto o = std::make_shared<sw::TrainOptions>();
                         cfg->add_to(app);
                         app.add_option("--resume", o->resume, "auto (the newest checkpoint in <work_dir>/checkpoints, which latest.pt names) or a checkpoint path");
                         app.add_flag("--allow-config-change", o->allow_config_change,
                                      "resume even though the config differs from the checkpoint's");
                         app.add_option("--device", o->device, "cpu, cuda or auto")->capture_default_str();
                         app.add_option("--max-steps", o->max_steps, "stop (with a checkpoint) after this many steps");
                         app.add_flag("!--no-progress", o->progress, "no progress bar");
                         return [cfg, o]() {
                           sw::Config c = sw::load_config(cfg->paths, cfg->overrides);
                           // train() ends with the line that says what was done and names the last checkpoint
                           return sw::train(c, *o).interrupted ? 130 : 0;
                         };
                       }}};

}  // namespace
