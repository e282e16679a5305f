// `sparseworld visualize --pred DIR --dataroot D [--gt-root G] --out DIR`: BEV pictures (prediction vs GT, every
// horizon, trajectories), camera pictures with the predicted occupancy projected, and a GIF per scene
// (src/viz/visualize.h; docs/visualize.md).
#include <spdlog/spdlog.h>

#include <cstdio>
#include <iostream>

#include "cli/registry.h"
#include "data/table_version.h"
#include "viz/visualize.h"

namespace {

sw::cli::Register register_visualize{
    {"visualize", "Pictures of saved predictions vs GT: BEV per horizon, trajectories, cameras, animated GIF",
     [](CLI::App& app) -> std::function<int()> {
       auto o = std::make_shared<sw::viz::VisualizeOptions>();
       app.add_option("--pred", o->pred_dir,
                      "prediction folder: predictions/<k>/<token>.npz (k = 0..6) and optional trajectories.json")
           ->required();
       app.add_option("--dataroot", o->dataroot, "nuScenes root (holds <version>/*.json and samples/)")->required();
       app.add_option("--version", o->version, "table folder (default: the only v1.0-* folder under --dataroot)");
       app.add_option("--gt-root", o->gt_root, "Occ3D gts/ root (default <dataroot>/gts)");
       app.add_option("--out,-o", o->out_dir, "output folder")->required();
       app.add_option("--scale", o->scale, "BEV pixels per voxel in the PNGs")
           ->capture_default_str()
           ->check(CLI::Range(1, 8));
       app.add_option("--gif-scale", o->gif_scale, "BEV pixels per voxel in the GIF")
           ->capture_default_str()
           ->check(CLI::Range(1, 8));
       app.add_option("--gif-delay", o->gif_delay_cs, "GIF frame time in 1/100 s")
           ->capture_default_str()
           ->check(CLI::Range(1, 6000));
       app.add_option("--camera-width", o->camera_width,
                      "max width of each camera image (px; images are never enlarged)")
           ->capture_default_str()
           ->check(CLI::Range(16, 4000));
       app.add_flag("!--no-cameras", o->cameras, "skip the camera pictures");
       app.add_flag("!--no-gif", o->gif, "skip the animation");
       app.add_option("--max-samples", o->max_samples, "only the first N samples (drive order)")
           ->check(sw::cli::at_least(0));
       return [o]() {
         o->version = sw::resolve_table_version(o->dataroot, o->version);
         const sw::viz::VisualizeResult r = sw::viz::visualize_predictions(*o);
         for (const auto& p : r.bev_pngs) std::cout << p << "\n";
         for (const auto& p : r.camera_pngs) std::cout << p << "\n";
         for (const auto& p : r.gifs) std::cout << p << "\n";
         spdlog::info("visualize: {} samples, {:.2f} s per sample ({:.1f} s total)", r.samples, r.seconds_per_sample,
                      r.seconds_total);
         return 0;
       };
     }}};

}  // namespace
