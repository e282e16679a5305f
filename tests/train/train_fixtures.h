// A tiny synthetic dataset shared by the train tests of one binary (generated once, on first use).
#pragma once
#include <string>
#include <vector>

#include "synth_fixture.h"

namespace sw::test {

/// 2 scenes x 14 key frames of 96 x 54 images (2 temporal samples per scene; scene 2 is the val split).
inline const std::string& small_synth_dataset() { return synth_dataset(2, 14, 1, 11); }

/// Overrides that shrink configs/tiny.yaml to a model that trains in seconds on the 96 x 54 test datasets:
/// a 32 x 64 network input, 16 current + 24 future queries, 2 decoder layers of 32 channels, no loader threads.
inline std::vector<std::string> micro_model_overrides() {
  return {"data.source_size=[54,96]", "data.input_size=[32,64]", "data.num_workers=0",
          "model.num_query=16",       "model.num_fu_query=[4,4,4,4,4,4]", "model.num_layers=2",
          "model.num_refines=[1,4]",  "model.embed_dims=32",  "model.backbone.fpn_channels=32",
          "model.num_heads=2",        "model.ffn_dims=32"};
}

}  // namespace sw::test
