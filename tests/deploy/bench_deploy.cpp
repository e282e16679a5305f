// Timings for docs/deploy.md §4 (not part of the normal run):
//   build/tests/test_deploy --gtest_also_run_disabled_tests --gtest_filter='*DISABLED_Bench*'
// configs/tiny.yaml as it is (ResNet-18, 64-d, 3 frames x 6 cameras of 96 x 256, 320 + 80 queries, 200 x 200 x 16
// grid), random-init weights; streaming on a synthetic scene of 10 key frames with the tiny config's image size.
#include <chrono>

#include "deploy/inference_path.h"
#include "deploy/scene_stream.h"
#include "deploy/torchscript_export.h"
#include "synth/synth_generator.h"
#include "test_util.h"

namespace sw {
namespace {

using Clock = std::chrono::steady_clock;
double ms(Clock::time_point t0) { return std::chrono::duration<double, std::milli>(Clock::now() - t0).count(); }

TEST(DeployBench, DISABLED_BenchTinyConfig) {
  test::TempDir dir;
  synth::SynthOptions so;
  so.out = dir / "synth";
  so.scenes = 1;
  so.samples_per_scene = 10;
  so.width = 352;
  so.height = 198;
  so.seed = 2;
  so.threads = 2;
  so.val_scenes = 0;
  synth::generate(so);
  Config cfg = load_config(std::string(SW_SOURCE_DIR) + "/configs/tiny.yaml",
                           {"data.dataroot=" + so.out, "data.version=v1.0-synth", "data.cache_index=false"});
  torch::manual_seed(1);
  SparseWorld model(cfg.model, cfg.data.input_size[0], cfg.data.input_size[1]);
  model->eval();
  const auto settings = inference_settings(model, cfg);

  auto t0 = Clock::now();
  auto jm = export_torchscript(model, cfg, {});
  const double export_ms = ms(t0);
  jm.save(dir / "m.pt");
  auto loaded = torch::jit::load(dir / "m.pt");
  const auto in = example_inputs(cfg, 1, 3);
  torch::NoGradGuard ng;
  const int n = 5;
  auto bench = [&](const std::function<void()>& fn) {
    fn();
    fn();
    auto t = Clock::now();
    for (int i = 0; i < n; ++i) fn();
    return ms(t) / n;
  };
  const double eager = bench([&] { (void)run_inference(model, in[0], in[1], in[2], settings); });
  const double script = bench([&] { (void)loaded.forward({in[0], in[1], in[2]}); });

  std::map<bool, std::vector<double>> total, backbone;
  for (bool cache : {true, false}) {
    SceneStreamer s(model, cfg, cache);
    for (auto idx : s.scene_samples(s.tables().scenes[0].name)) {
      auto r = s.step(idx);
      total[cache].push_back(r.total_ms);
      backbone[cache].push_back(r.backbone_ms);
    }
  }
  auto mean = [](const std::vector<double>& v) {  // skip the first sample (warm-up)
    double sum = 0;
    for (size_t i = 1; i < v.size(); ++i) sum += v[i];
    return sum / static_cast<double>(v.size() - 1);
  };
  std::printf("BENCH export (trace forward + forward_points) %.0f ms\n", export_ms);
  std::printf("BENCH per sample: eager %.0f ms, TorchScript %.0f ms (%d runs after 2 warm-up)\n", eager, script, n);
  std::printf("BENCH streaming: total %.0f ms (backbone %.0f ms); full path: total %.0f ms (backbone %.0f ms); "
              "mean over samples 2..10\n",
              mean(total[true]), mean(backbone[true]), mean(total[false]), mean(backbone[false]));
}

}  // namespace
}  // namespace sw
