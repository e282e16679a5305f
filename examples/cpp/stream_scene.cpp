// Streaming inference over one scene from C++ against the installed SparseWorld package (docs/deploy.md,
// "From C++ with the library"): the same SceneStreamer that `sparseworld infer` runs.
//   stream_scene CONFIG CHECKPOINT SCENE [key=value ...] [--device cpu|cuda]
// Prints one line per key frame: the sample token, the occupied voxels of the current-frame grid and of the
// last forecast, and the last planned waypoint (current ego frame, metres).
#include "config/config.h"  // include/sparseworld/ of the installed package
#include "core/cpu_allocator.h"
#include "core/threads.h"
#include "deploy/inference_path.h"
#include "deploy/scene_stream.h"

#include <cstdio>
#include <iostream>
#include <string>
#include <vector>

int main(int argc, char** argv) {
  if (argc < 4) {
    std::cerr << "usage: " << argv[0] << " CONFIG CHECKPOINT SCENE [key=value ...] [--device cpu|cuda]\n";
    return 2;
  }
  std::vector<std::string> overrides;
  std::string device = "cpu";
  for (int i = 4; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--device" && i + 1 < argc) device = argv[++i];
    else overrides.push_back(a);
  }
  // before the first tensor, as the sparseworld program does: without it every large CPU tensor is mapped and
  // page-faulted afresh (the scene ran 6x slower on a 2-core VM; core/cpu_allocator.h)
  sw::install_cpu_caching_allocator();
  sw::configure_intra_op_threads();  // one thread per physical core, as the program (core/threads.h)
  try {
    const sw::Config cfg = sw::load_config(argv[1], overrides);
    sw::SparseWorld model = sw::load_inference_model(cfg, argv[2], torch::Device(device));
    sw::SceneStreamer stream(model, cfg);
    const std::vector<int32_t> samples = stream.scene_samples(argv[3]);
    std::printf("scene %s: %zu key frames\n", argv[3], samples.size());
    for (int32_t s : samples) {
      const sw::StreamSampleResult r = stream.step(s);
      const torch::Tensor occ = r.result.occupancy[0];  // (F+1, X, Y, Z), 17 = free
      const int64_t last = occ.size(0) - 1;
      const torch::Tensor wp = sw::waypoints_lidar_to_ego(r.result.trajectory[0], r.ego2lidar);
      std::printf("%s occupied_0s %lld occupied_last %lld waypoint_last %.3f %.3f\n", r.token.c_str(),
                  static_cast<long long>((occ[0] != 17).sum().item<int64_t>()),
                  static_cast<long long>((occ[last] != 17).sum().item<int64_t>()),
                  wp[wp.size(0) - 1][0].item<double>(), wp[wp.size(0) - 1][1].item<double>());
    }
  } catch (const std::exception& e) {
    std::cerr << "stream_scene: " << e.what() << "\n";
    return 1;
  }
  return 0;
}
