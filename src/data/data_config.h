// Dataset and input-pipeline configuration (docs/data-eval.md §1-§4).
#pragma once
#include <string>
#include <vector>

#include "core/config_schema.h"

namespace sw {

/// data.ego_state: the 21-D ego-state vector computed from the ego poses, or read from a table of 21 floats per
/// sample token (docs/data-eval.md §1.2).
enum class EgoStateSource { kComputed, kTable };
/// data.on_corrupt_image: a sample whose image does not decode is skipped in training (logged, counted) or stops
/// the run.
enum class CorruptImagePolicy { kSkip, kFail };

template <>
struct ChoiceNames<EgoStateSource> {
  static constexpr Named<EgoStateSource> list[] = {{EgoStateSource::kComputed, "computed"}, {EgoStateSource::kTable, "table"}};
};
template <>
struct ChoiceNames<CorruptImagePolicy> {
  static constexpr Named<CorruptImagePolicy> list[] = {{CorruptImagePolicy::kSkip, "skip"}, {CorruptImagePolicy::kFail, "fail"}};
};

struct AugmentConfig {
  std::vector<double> resize_lim = {0.38, 0.55};  ///< training scale r ~ U(lo, hi) (docs/data-eval.md §3.2)
  bool rand_flip = true;                          ///< horizontal flip with p = 0.5 in training
  bool photometric = true;                        ///< brightness/contrast/saturation/hue/channel swap
  double brightness_delta = 32;                   ///< photometric: x += U(-d, d) (0..255 scale)
  std::vector<double> contrast_range = {0.5, 1.5};    ///< photometric: x *= U(lo, hi)
  std::vector<double> saturation_range = {0.5, 1.5};  ///< photometric: S *= U(lo, hi)
  double hue_delta = 18;                          ///< photometric: H += U(-d, d) degrees
  bool resize_lim_mismatch_ok = false;            ///< the test scale outside resize_lim is deliberate: no warning

  template <class V> void visit(V& v) {
    v.field("resize_lim", resize_lim, "training resize range [lo, hi] of the scale r", cfg::between(0.01, 10));
    v.field("rand_flip", rand_flip, "random horizontal flip (p = 0.5) in training");
    v.field("photometric", photometric,
            "photometric jitter in training, an independent draw per image (docs/data-eval.md §3.4; "
            "src/data/photometric.h)");
    v.field("brightness_delta", brightness_delta, "photometric: brightness offset U(-d, d) on 0..255 values, p = 0.5",
            cfg::between(0, 255));
    v.field("contrast_range", contrast_range, "photometric: contrast factor U(lo, hi), p = 0.5", cfg::between(0, 10));
    v.field("saturation_range", saturation_range, "photometric: saturation factor U(lo, hi), p = 0.5",
            cfg::between(0, 10));
    v.field("hue_delta", hue_delta, "photometric: hue shift U(-d, d) in degrees, p = 0.5", cfg::between(0, 180));
    v.field("resize_lim_mismatch_ok", resize_lim_mismatch_ok,
            "the test-time scale lies outside resize_lim on purpose: train logs it at debug level, not as a warning");
  }
  void validate(const std::string& path) const {
    if (resize_lim.size() != 2 || resize_lim[0] > resize_lim[1])
      SW_THROW(ConfigError, "config key '", path, ".resize_lim': needs [lo, hi] with lo <= hi");
    for (const auto* r : {&contrast_range, &saturation_range})
      if (r->size() != 2 || (*r)[0] > (*r)[1])
        SW_THROW(ConfigError, "config key '", path, r == &contrast_range ? ".contrast_range" : ".saturation_range",
                 "': needs [lo, hi] with lo <= hi");
  }
};

struct DataConfig {
  std::string dataroot = "data/nuscenes";   ///< folder holding v1.0-*/ and samples/
  std::string version = "v1.0-trainval";    ///< table folder name
  std::string occ_root;                     ///< Occ3D gts/ root; empty = <dataroot>/gts
  std::string train_split = "train";        ///< "train", "val", "mini_train", ... or a scene-list file
  std::string val_split = "val";
  std::vector<int64_t> source_size = {900, 1600};  ///< nominal source image size (H, W) (docs/data-eval.md §3.2)
  std::vector<int64_t> input_size = {256, 704};    ///< network input (H, W)
  AugmentConfig augment;
  EgoStateSource ego_state = EgoStateSource::kComputed;  ///< computed from ego poses, or table (21 floats per token)
  std::string ego_state_table;              ///< file for ego_state = table
  int64_t num_workers = 4;
  int64_t prefetch = 2;                     ///< batches prepared ahead per worker
  bool cache_index = true;                  ///< cache the parsed table index next to the tables
  CorruptImagePolicy on_corrupt_image = CorruptImagePolicy::kSkip;

  template <class V> void visit(V& v) {
    v.field("dataroot", dataroot, "nuScenes root (v1.0-*/ tables and samples/)");
    v.field("version", version, "nuScenes table folder, e.g. v1.0-trainval or v1.0-mini");
    v.field("occ_root", occ_root, "Occ3D gts/ root (default <dataroot>/gts)");
    v.field("train_split", train_split, "training scenes: official split name or a scene-list file");
    v.field("val_split", val_split, "validation scenes: official split name or a scene-list file");
    v.field("source_size", source_size, "nominal source image size [H, W] used by the augmentation", cfg::between(1, 100000));
    v.field("input_size", input_size, "network input size [H, W]", cfg::between(1, 100000));
    v.section("augment", augment, "training-time image augmentation (docs/data-eval.md §3)");
    v.choice("ego_state", ego_state, "ego-state vector source (docs/data-eval.md §1.2)");
    v.field("ego_state_table", ego_state_table, "token -> 21 floats table for ego_state = table");
    v.field("num_workers", num_workers, "loader worker threads", cfg::between(0, 256));
    v.field("prefetch", prefetch, "batches prepared ahead per worker", cfg::between(1, 64));
    v.field("cache_index", cache_index, "cache the parsed table index as a binary file");
    v.choice("on_corrupt_image", on_corrupt_image, "a corrupt JPEG in training: skip or fail");
  }
  void validate(const std::string& path) const {
    if (source_size.size() != 2) SW_THROW(ConfigError, "config key '", path, ".source_size': needs [H, W]");
    if (input_size.size() != 2) SW_THROW(ConfigError, "config key '", path, ".input_size': needs [H, W]");
    if (ego_state == EgoStateSource::kTable && ego_state_table.empty())
      SW_THROW(ConfigError, "config key '", path, ".ego_state_table': required when ego_state is 'table'");
  }
};

}  // namespace sw
