// Per-key-frame cache of backbone features for streaming inference (docs/model.md §2 at test time): the ResNet + FPN
// output of the V images of one key frame does not depend on which sample uses the frame as its current or a
// previous frame (the test transform is deterministic and the projection matrices enter only after the
// backbone), so each new sample computes only its newest frame and reuses the T-1 previous ones.
#pragma once
#include <torch/torch.h>

#include <map>
#include <string>
#include <vector>

namespace sw {

class FrameFeatureCache {
 public:
  /// Features of one frame: num_levels maps (V, D, H_l, W_l), views in camera order.
  using Levels = std::vector<torch::Tensor>;

  bool contains(const std::string& sample_token) const { return frames_.count(sample_token) > 0; }
  /// Throws sw::Error when absent.
  const Levels& get(const std::string& sample_token) const;
  void put(const std::string& sample_token, Levels levels);
  /// Keep only the frames of `tokens` (the current sample's history: c, c-1, .., c-T+1); returns how many
  /// frames were dropped.
  size_t retain(const std::vector<std::string>& tokens);
  size_t size() const { return frames_.size(); }

  /// Frame-major assembly of the T frames of `history_tokens` (t = 0 current) into the per-level
  /// (T*V, D, H_l, W_l) batch that SparseWorld::to_kernel_layout(levels, 1) expects.
  Levels assemble(const std::vector<std::string>& history_tokens) const;

 private:
  std::map<std::string, Levels> frames_;
};

}  // namespace sw
