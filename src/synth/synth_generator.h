// `sparseworld synth`: writes a synthetic dataset in the nuScenes v1.0 + Occ3D on-disk layout (docs/synth.md):
//   <out>/v1.0-synth/*.json, <out>/samples/CAM_*/*.jpg, <out>/gts/<scene>/<sample_token>/labels.npz,
//   optionally <out>/samples/LIDAR_TOP/*.pcd.bin, <out>/splits/{train,val}.txt (scene names), and per camera image
//   a semantic map <out>/semantic/samples/CAM_*/*.npz (the image's path with .npz for .jpg; height x width members
//   `semantics`, uint8, the Occ3D class of the surface each pixel sees, 17 = sky, and `depth`, uint16, that
//   surface's camera-frame depth in decimetres, 0 = sky), the 2-D labels of `sparseworld pretrain-backbone`.
// The world is written into a new folder next to <out> (<out>.tmp-XXXXXX, same file system) and moved into place
// when complete, so <out> never holds half a world or a mix of two.
#pragma once
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "synth/synth_occupancy.h"

namespace sw::synth {

struct SynthOptions {
  std::string out = "data/synth";
  std::string version = "v1.0-synth";  ///< name of the table folder
  int scenes = 8;
  int samples_per_scene = 40;
  int width = 352, height = 198;
  uint64_t seed = 1;
  int threads = 0;  ///< 0 = hardware concurrency
  int jpeg_quality = 90;
  bool lidar_files = false;  ///< write samples/LIDAR_TOP/*.pcd.bin (float32 x 5 per point, lidar frame)
  int lidar_azimuth_steps = 1024;
  bool semantic_maps = true;  ///< write semantic/samples/CAM_*/*.npz (per-pixel class and depth of each camera image)
  /// `--gt observed`: an occupied voxel stays occupied only when a camera or the lidar saw its surface at some key
  /// frame of the scene (synth_occupancy.h, SceneObservations), as in Occ3D; false (the default, `--gt complete`):
  /// every voxel the primitives fill.
  bool observed_gt = false;
  int val_scenes = -1;  ///< last scenes listed in splits/val.txt (the others in train.txt); -1 = ceil(scenes / 4) (0 for one scene)
  /// Replace a synthetic world already in `out`. Without it a non-empty `out` is a ConfigError. With it, `out` may
  /// hold only what a world consists of (table folders whose log.json sparseworld synth wrote, samples/, sweeps/,
  /// gts/, semantic/, splits/, .demo_* files): anything else is a ConfigError and nothing is changed.
  bool overwrite = false;
  /// Called after each key frame is written with (key frames written, total), in order, on the calling thread (a
  /// scene's key frames once its GT files are written). An exception it throws stops the run and propagates from
  /// generate(); `out` stays as it was.
  std::function<void(int done, int total)> on_progress;
};

/// Path (relative to the dataset root) of the semantic map of a camera image at `image_filename` (a sample_data
/// filename, samples/CAM_*/<name>.jpg): semantic/<image_filename with .npz for its extension>.
std::string semantic_map_filename(const std::string& image_filename);

/// Key-frame spacing (s) and the timestamp (µs) of key frame k of a scene.
constexpr double kKeyFrameDt = 0.5;
int64_t key_frame_timestamp(int scene, int k);

/// Ego pose (ego -> world) of a world at time t: flat ground, yaw only.
Pose ego_pose_at(const World& world, double t);

/// Everything made for one key frame, in memory.
struct SampleRender {
  Pose ego2world;
  std::vector<Camera> cams;
  std::vector<CameraImage> images;  ///< cams order
  std::vector<LidarPoint> lidar;
  OccupancyGT gt;
  std::vector<int32_t> owner;  ///< per voxel, the annotated object that labels it (voxelize()), -1 otherwise
  struct Annotation {
    int object;
    int num_lidar_pts;
    double visible_fraction;  ///< of 27 box sample points, seen by some camera
  };
  std::vector<Annotation> annotations;  ///< objects within 60 m seen by the lidar or a camera, in object order
};

/// Key frame k of `world` with the complete GT (every voxel the primitives fill).
SampleRender render_sample(const World& world, int k, const SynthOptions& opt);

/// Every key frame of `world` as generate() writes it: render_sample() for each; with opt.observed_gt, the GT then
/// reduced to what the sensors saw over all key frames (keep_observed()) and mask_camera recomputed on it.
/// `on_rendered(k, r)` runs on a worker thread after frame k is rendered and before its GT is reduced: it may write
/// the frame's files and release what the rest does not read (with opt.observed_gt that is all but ego2world, cams,
/// the images' `dist`, gt and owner; without it, everything); `threads` workers (>= 1).
std::vector<SampleRender> render_scene(const World& world, const SynthOptions& opt, int threads,
                                       const std::function<void(int k, SampleRender& r)>& on_rendered = {});

/// The world of scene `scene` (deterministic in opt.seed).
World scene_world(const SynthOptions& opt, int scene);

struct SynthStats {
  int samples = 0;
  double seconds = 0;
};
/// Writes the world of `opt` to opt.out (see the top of this file and SynthOptions::overwrite). Throws ConfigError
/// for bad options or an `out` it may not replace, DataError when writing fails; either way `out` is unchanged.
SynthStats generate(const SynthOptions& opt);

/// 32-hex-character token of a record (deterministic hash of the seed, a kind and indices).
std::string make_token(uint64_t seed, const std::string& kind, int64_t a = 0, int64_t b = 0, int64_t c = 0);

/// A picture of one key frame for the docs: the 6 cameras (2 rows of 3) above a bird's-eye view of the GT.
std::vector<uint8_t> sample_picture(const SampleRender& s, int* width, int* height);

}  // namespace sw::synth
