// The Occ3D-nuScenes temporal dataset: table index + split + per-sample loading of images, matrices, GT
// (docs/data-eval.md §1-§4). Thread-safe for concurrent get() calls (all state is read-only after construction).
#pragma once
#include <functional>
#include <memory>
#include <optional>
#include <random>
#include <string>
#include <vector>

#include "data/data_config.h"
#include "data/nuscenes_tables.h"
#include "data/sample.h"
#include "data/temporal.h"

namespace sw {

/// Scenes of a split: "all" (every scene of the tables), a path to a text file with one scene name per line
/// ('#' comments allowed), or an official name (train, val, mini_train, mini_val, test) read from
/// <dataroot>/splits/<name>.txt. Unknown scene names -> DataError; missing split file -> ConfigError.
std::vector<int32_t> resolve_split(const NuScenesTables& t, const std::string& split);

struct SampleLoadOptions {
  TemporalOptions temporal;
  bool load_images = true;
  bool load_occ = true;
  std::string occ_root;  ///< <occ_root>/<scene>/<token>/labels.npz
  bool train = false;    ///< random augmentation draw instead of the test transform
  int src_h = 900, src_w = 1600, in_h = 256, in_w = 704;
  AugmentConfig augment;
  bool vector_resize = true;  ///< ImageAug::vector_passes of every image (false: the scalar resize passes)
  const EgoStateTable* ego_state_table = nullptr;  ///< used instead of the computed vector when set
};

/// The tables of data.dataroot / data.version, through the binary index cache when data.cache_index is on.
/// DataError listing the table folders that exist when data.version is not one of them.
std::shared_ptr<const NuScenesTables> load_tables(const DataConfig& cfg);

/// The index of the scene named `name` (scene.json 'name'); DataError naming the tables and listing their scenes
/// (the closest name suggested) when there is none.
int32_t require_scene(const NuScenesTables& t, const std::string& name);

/// Path of the Occ3D GT of a sample.
std::string occ_path(const std::string& occ_root, const std::string& scene, const std::string& token);

/// Load everything for the temporal sample whose current frame is `sample`.
LoadedSample load_sample(const NuScenesTables& t, int32_t sample, const SampleLoadOptions& o, std::mt19937_64& rng);

class OccDataset {
 public:
  /// `split` as resolve_split; `train` selects random augmentation.
  OccDataset(std::shared_ptr<const NuScenesTables> tables, const DataConfig& cfg, const TemporalOptions& temporal,
             const std::string& split, bool train);

  size_t size() const { return index_.size(); }
  int32_t sample_index(size_t i) const { return index_.at(i); }
  const std::string& token(size_t i) const { return tables_->samples[index_.at(i)].token; }
  const NuScenesTables& tables() const { return *tables_; }
  SampleLoadOptions& options() { return opts_; }
  /// Keep only the samples (table sample indices) for which `keep` is true; returns how many were dropped.
  size_t filter(const std::function<bool(int32_t sample)>& keep);

  /// Sample i; the augmentation draw is seeded by (seed, i), so results are reproducible in any order.
  LoadedSample get(size_t i, uint64_t seed = 0) const;

 private:
  std::shared_ptr<const NuScenesTables> tables_;
  std::vector<int32_t> index_;
  SampleLoadOptions opts_;
  std::shared_ptr<EgoStateTable> ego_table_;
};

}  // namespace sw
