// `sparseworld infer --config C --checkpoint K --dataroot D --scene NAME --out DIR [--device] [--no-cache]`:
// streaming inference over one scene with a backbone feature cache (docs/deploy.md).
#include <spdlog/spdlog.h>
#include <torch/torch.h>

#include "cli/registry.h"
#include "config/config.h"
#include "core/error.h"
#include "data/dataset.h"
#include "deploy/inference_path.h"
#include "deploy/scene_stream.h"

namespace {

struct InferArgs {
  std::string checkpoint, dataroot, device = "auto";
  sw::InferOptions run;
};

sw::cli::Register register_infer{
    {"infer", "Streaming inference over a scene: Occ3D predictions for every horizon, trajectories, latency",
     [](CLI::App& app) -> std::function<int()> {
       auto cfg = std::make_shared<sw::cli::ConfigOptions>();
       auto a = std::make_shared<InferArgs>();
       cfg->add_to(app);
       app.add_option("--checkpoint,-k", a->checkpoint, "checkpoint (training or imported)")->required();
       app.add_option("--dataroot", a->dataroot, "dataset root (overrides data.dataroot)");
       app.add_option("--scene", a->run.scene, "scene name (scene.json 'name')")->required();
       app.add_option("--out,-o", a->run.out_dir, "output folder")->required();
       app.add_option("--device", a->device, "cpu, cuda or auto")->capture_default_str();
       app.add_flag("!--no-cache", a->run.use_cache,
                    "run the backbone on all T x 6 images of every sample (non-streaming, for comparison)");
       app.add_flag("!--no-predictions", a->run.write_predictions, "do not write the predictions/ files");
       return [cfg, a]() {
         auto overrides = cfg->overrides;
         if (!a->dataroot.empty()) overrides.push_back("data.dataroot=" + a->dataroot);
         sw::Config c = sw::load_config(cfg->paths, overrides);
         // a wrong scene name fails before the checkpoint is loaded, listing the scenes there are (the tables come
         // from the index cache, data.cache_index, when the streamer loads them again)
         sw::require_scene(*sw::load_tables(c.data), a->run.scene);
         auto model = sw::load_inference_model(c, a->checkpoint, sw::parse_device(a->device));
         auto s = sw::infer_scene(model, c, a->run);
         spdlog::info("infer: wrote {} ({} samples)", a->run.out_dir, s.samples);
         return 0;
       };
     }}};

}  // namespace
