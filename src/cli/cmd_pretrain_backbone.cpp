// `sparseworld pretrain-backbone --config C --out FILE`: the image backbone trained for per-pixel semantic
// segmentation on the synthetic world's camera images (src/train/backbone_pretrain.h); load it with
// --set model.backbone.pretrained=FILE.
#include <spdlog/spdlog.h>

#include <iostream>

#include "cli/registry.h"
#include "config/config.h"
#include "train/backbone_pretrain.h"

namespace {

sw::cli::Register register_pretrain_backbone{
    {"pretrain-backbone",
     "Train the config's ResNet for per-pixel semantic segmentation on the synthetic semantic maps (the stand-in "
     "for an ImageNet/nuImages backbone); writes weights for model.backbone.pretrained",
     [](CLI::App& app) -> std::function<int()> {
       auto cfg = std::make_shared<sw::cli::ConfigOptions>();
       auto o = std::make_shared<sw::BackbonePretrainOptions>();
       auto json = std::make_shared<std::string>();
       cfg->add_to(app);
       app.add_option("--out", o->out, "checkpoint to write (model/img_backbone.*)")->required();
       app.add_option("--steps", o->steps, "optimiser steps")->capture_default_str()->check(sw::cli::positive());
       app.add_option("--batch", o->batch, "images per step")->capture_default_str()->check(sw::cli::positive());
       app.add_option("--lr", o->lr, "peak learning rate (AdamW; weight decay train.weight_decay)")
           ->capture_default_str()->check(sw::cli::positive());
       app.add_option("--warmup", o->warmup, "linear warm-up steps")->capture_default_str()->check(sw::cli::at_least(0));
       app.add_option("--device", o->device, "cpu, cuda or auto")->capture_default_str();
       app.add_option("--log-every", o->log_every, "steps between progress lines")->capture_default_str()
           ->check(sw::cli::positive());
       app.add_option("--eval-images", o->eval_images, "held-out (data.val_split) images scored at the end; 0 = none")
           ->capture_default_str()->check(sw::cli::at_least(0));
       app.add_flag("!--no-photometric", o->photometric,
                    "no photometric jitter (by default the training images get data.augment's jitter, whatever "
                    "data.augment.photometric says)");
       app.add_option("--depth-weight", o->depth_weight,
                      "also train a depth head (per-cell camera-frame depth in log-spaced bins, from the semantic "
                      "maps' depth member) at this loss weight; 0 = none")
           ->capture_default_str()
           ->check(sw::cli::at_least(0.0));
       app.add_option("--json", *json, "also write the report (losses, held-out pixel accuracy and IoU) to this file");
       return [cfg, o, json]() {
         const sw::Config c = sw::load_config(cfg->paths, cfg->overrides);
         const sw::BackbonePretrainReport r = sw::pretrain_backbone(c, *o);
         if (!json->empty()) sw::cli::write_text_file(*json, r.json() + "\n");
         std::cout << r.json() << std::endl;
         return 0;
       };
     }}};

}  // namespace
