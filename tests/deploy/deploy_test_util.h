// Shared fixtures of the deploy tests: a very small model config (tiny.yaml scaled down further) and a model
// whose class biases are perturbed so that the grids are not all free (random init predicts ~0.01 everywhere).
#pragma once
#include <torch/torch.h>

#include <string>
#include <vector>

#include "config/config.h"
#include "deploy/torchscript_export.h"
#include "models/sparse_world.h"

namespace sw::test {

inline std::vector<std::string> deploy_overrides(const std::vector<std::string>& extra = {}, bool full_grid = false) {
  std::vector<std::string> o = {"data.source_size=[54,96]", "data.input_size=[32,64]", "data.num_workers=0",
                                "model.num_query=24", "model.num_fu_query=[4,4,4,4,4,4]", "model.num_layers=2",
                                "model.num_refines=[1,4]", "model.embed_dims=32", "model.backbone.fpn_channels=32",
                                "model.num_heads=2", "model.ffn_dims=32", "data.cache_index=false"};
  // a 0.8 m grid (100 x 100 x 8) keeps the many voxelisations of the tests fast; the default 0.4 m grid
  // (200 x 200 x 16, Occ3D) is exercised by the CLI tests through full_grid = true
  if (!full_grid) o.push_back("model.voxel_size=0.8");
  o.insert(o.end(), extra.begin(), extra.end());
  return o;
}

inline Config deploy_config(const std::vector<std::string>& extra = {}, bool full_grid = false) {
  return load_config(std::string(SW_SOURCE_DIR) + "/configs/tiny.yaml", deploy_overrides(extra, full_grid));
}

/// The same config as command-line arguments: " --config tiny.yaml --set k=v ...".
inline std::string deploy_cli_config(const std::vector<std::string>& extra = {}, bool full_grid = false) {
  std::string s = " --config " + std::string(SW_SOURCE_DIR) + "/configs/tiny.yaml";
  for (const auto& o : deploy_overrides(extra, full_grid)) s += " --set " + o;
  return s;
}

/// Random-init model (seeded) in eval mode with class biases raised so that some voxels are occupied, and a
/// non-uniform TASS matrix (so that the stamps are not the block schedule).
inline SparseWorld deploy_model(const Config& c, int64_t seed = 7) {
  torch::manual_seed(seed);
  SparseWorld m(c.model, c.data.input_size[0], c.data.input_size[1]);
  torch::NoGradGuard ng;
  for (auto& p : m->named_parameters())
    if (p.key().find("cls_branch") != std::string::npos && p.key().find("bias") != std::string::npos)
      p.value().copy_(torch::randn_like(p.value()) * 2.0);
  m->num_stamps_all.copy_(torch::randint(1, 20, m->num_stamps_all.sizes(), torch::kLong));
  m->eval();
  return m;
}

/// One module exported from deploy_model(deploy_config()) for the whole binary.
struct Exported {
  Config cfg = deploy_config();
  SparseWorld model = deploy_model(cfg);
  torch::jit::Module module;
  Exported() {
    ExportOptions o;
    o.checkpoint = "random-init";
    module = export_torchscript(model, cfg, o);
  }
};

inline Exported& exported() {
  static Exported e;
  return e;
}

}  // namespace sw::test
