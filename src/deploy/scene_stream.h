// `sparseworld infer`: streaming inference over one scene in time order (docs/deploy.md §3).
//
// Every key frame of the scene becomes the current frame once (boundary clipping of the temporal sample as in
// data/temporal.h: at the scene start the missing previous frames repeat the first one). The backbone runs
// only on the V images of key frames not in the FrameFeatureCache, i.e. once per key frame; the cache keeps the
// frames of the current history (the last T: current + T-1 previous). Then the head, all F SCF steps and the
// voxelisation run as in deploy/inference_path.h, which is what evaluate_model() computes.
//
// Output folder:
//   predictions/<k>/<sample_token>.npz   Occ3D format (semantics uint8 200x200x16, mask_lidar / mask_camera all
//                                        ones), k = 0..F horizon index (0 = current, k = key frame c+k in its ego frame)
//   trajectories.json                    {"frame": "ego", "units": "m", "waypoints": "cumulative", "step_s": 0.5,
//                                         "trajectories": {"<sample_token>": [[x, y] x F]}}: cumulative waypoints
//                                        in the current EGO frame (x forward, y left), metres (the model plans in
//                                        the LiDAR frame; converted with the sample's lidar2ego). The trajectory
//                                        file of eval/plan_eval.h: `eval-plan --pred` and `visualize` read it
//   latency.csv                          token,backbone_ms,head_ms,total_ms (compute only, no disk I/O)
#pragma once
#include <torch/torch.h>

#include <memory>
#include <string>
#include <vector>

#include "config/config.h"
#include "data/dataset.h"
#include "deploy/frame_cache.h"
#include "deploy/inference_path.h"
#include "models/sparse_world.h"

namespace sw {

struct StreamSampleResult {
  std::string token;
  InferenceResult result;        ///< B = 1, on the CPU
  torch::Tensor ego2lidar;       ///< (4, 4) current ego -> current LiDAR
  int64_t frames_computed = 0;   ///< key frames that went through the backbone for this sample
  double backbone_ms = 0, head_ms = 0, total_ms = 0, load_ms = 0;
};

class SceneStreamer {
 public:
  /// model: weights loaded, on its device. use_cache = false runs the backbone on all T*V images of every
  /// sample (the non-streaming path, for comparison and timing).
  SceneStreamer(SparseWorld& model, const Config& cfg, bool use_cache = true);

  /// Key frames (sample indices into tables()) of scene `name` in time order. Throws DataError if unknown.
  std::vector<int32_t> scene_samples(const std::string& name) const;
  /// Run the sample whose current key frame is `sample`.
  StreamSampleResult step(int32_t sample);

  const NuScenesTables& tables() const { return *tables_; }
  /// The test-time sample-load options (what OccDataset uses for evaluation), images and GT not loaded.
  const SampleLoadOptions& load_options() const { return opts_; }
  const FrameFeatureCache& cache() const { return cache_; }

 private:
  /// V images paths[first .. first+V) decoded with the test transform -> (V, 3, H, W)
  torch::Tensor load_frame_images(const std::vector<std::string>& paths, size_t first, const ImageAug& aug) const;

  SparseWorld model_;
  Config cfg_;
  bool use_cache_;
  std::shared_ptr<const NuScenesTables> tables_;
  SampleLoadOptions opts_;
  std::shared_ptr<EgoStateTable> ego_table_;
  InferenceSettings settings_;
  FrameFeatureCache cache_;
  torch::Device device_;
};

struct InferOptions {
  std::string scene;
  std::string out_dir;
  bool use_cache = true;
  bool write_predictions = true;
};

struct InferSummary {
  int64_t samples = 0;
  double mean_backbone_ms = 0, mean_head_ms = 0, mean_total_ms = 0;
  int64_t frames_computed = 0;  ///< backbone runs (key frames) over the scene
};

/// Run a whole scene and write the output folder described above.
InferSummary infer_scene(SparseWorld& model, const Config& cfg, const InferOptions& o);

/// Occ3D-format prediction files and trajectories of one sample (the layout above).
void write_sample_outputs(const std::string& out_dir, const StreamSampleResult& r);

/// Cumulative LiDAR-frame waypoints (F, 2) -> current ego frame (F, 2) with ego2lidar (4, 4) (z = 0 in LiDAR):
/// plan_lidar_to_ego (eval/plan_eval.h) with the inverse of ego2lidar, as `eval --save-predictions` converts them.
torch::Tensor waypoints_lidar_to_ego(const torch::Tensor& waypoints_lidar, const torch::Tensor& ego2lidar);

}  // namespace sw
