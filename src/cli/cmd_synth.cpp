// `sparseworld synth`: write a procedural synthetic dataset in the nuScenes v1.0 + Occ3D layout (docs/synth.md).
#include <spdlog/spdlog.h>

#include <cstdio>
#include <memory>

#include "cli/registry.h"
#include "core/error.h"
#include "synth/synth_generator.h"

namespace {

sw::cli::Register register_synth{
    {"synth", "Generate a synthetic driving dataset in the nuScenes v1.0 + Occ3D on-disk layout",
     [](CLI::App& app) -> std::function<int()> {
       auto opt = std::make_shared<sw::synth::SynthOptions>();
       auto size = std::make_shared<std::string>("352x198");
       auto gt = std::make_shared<std::string>("complete");
       app.add_option("--out", opt->out,
                      "output folder (v1.0-synth/, samples/, gts/): absent or empty, unless --overwrite")
           ->capture_default_str();
       app.add_option("--scenes", opt->scenes, "number of scenes")->capture_default_str();
       app.add_option("--samples-per-scene", opt->samples_per_scene, "key frames per scene (0.5 s apart)")
           ->capture_default_str();
       app.add_option("--image-size", *size, "camera image size WxH")->capture_default_str();
       app.add_option("--seed", opt->seed, "random seed (the output is a deterministic function of it)")
           ->capture_default_str();
       app.add_option("--threads", opt->threads, "worker threads (0 = all cores)")->capture_default_str();
       app.add_option("--jpeg-quality", opt->jpeg_quality, "JPEG quality 1..100")->capture_default_str();
       app.add_option("--version-name", opt->version, "name of the metadata folder")->capture_default_str();
       app.add_option("--val-scenes", opt->val_scenes,
                      "last scenes listed in splits/val.txt, the rest in train.txt (-1: a quarter, none for one scene)")
           ->capture_default_str();
       app.add_flag("!--no-semantic-maps", opt->semantic_maps,
                    "do not write semantic/samples/CAM_*/*.npz (the per-pixel classes and depths pretrain-backbone "
                    "learns from)");
       app.add_option("--gt", *gt,
                      "Occ3D semantics: 'complete' every voxel the objects fill, 'observed' only the occupied voxels a "
                      "camera or the lidar saw at some key frame of the scene (like Occ3D's accumulated lidar)")
           ->check(CLI::IsMember({"complete", "observed"}))
           ->capture_default_str();
       app.add_flag("--lidar", opt->lidar_files, "also write samples/LIDAR_TOP/*.pcd.bin (float32 x 5, lidar frame)");
       app.add_flag("--overwrite", opt->overwrite,
                    "replace the synthetic world in a non-empty --out (refused if the folder holds anything else)");
       return [opt, size, gt]() {
         opt->observed_gt = *gt == "observed";
         int w = 0, h = 0;
         char tail = 0;
         if (std::sscanf(size->c_str(), "%dx%d%c", &w, &h, &tail) != 2)
           SW_THROW(sw::ConfigError, "--image-size must look like 352x198 (W x H), got '", *size, "'");
         opt->width = w;
         opt->height = h;
         sw::synth::SynthStats st = sw::synth::generate(*opt);
         spdlog::info("synth: wrote {} key frames ({} scenes) to {} in {:.1f} s ({:.2f} samples/s)", st.samples,
                      opt->scenes, opt->out, st.seconds, st.samples / std::max(1e-9, st.seconds));
         return 0;
       };
     }}};

}  // namespace
