// Streaming inference: the frame-cache path equals the full (non-streaming) path on a synthetic scene; the
// backbone runs once per key frame; `sparseworld infer` writes the agreed output layout, whose trajectory file
// eval-plan scores as it is.
#include "deploy/scene_stream.h"

#include <torch/torch.h>

#include <cmath>
#include <fstream>
#include <random>

#include "io/json.h"
#include "io/npz.h"
#include "data/temporal.h"
#include "deploy/inference_path.h"
#include "deploy_test_util.h"
#include "eval/plan_eval.h"
#include "synth_fixture.h"
#include "test_util.h"
#include "io/checkpoint_file.h"

namespace sw {
namespace {

/// One synthetic scene of 6 key frames (96 x 54 images) for the whole binary.
const std::string& stream_dataset() { return test::synth_dataset(1, 6, 0, 11); }

std::vector<std::string> stream_overrides() {
  return {"data.dataroot=" + stream_dataset(), "data.version=v1.0-synth", "data.train_split=all", "data.val_split=all"};
}

Config stream_config(bool full_grid = false) { return test::deploy_config(stream_overrides(), full_grid); }

TEST(FrameCache, RetainAndFrameMajorAssembly) {
  FrameFeatureCache c;
  auto lv = [](float v) { return FrameFeatureCache::Levels{torch::full({6, 4, 2, 3}, v), torch::full({6, 4, 1, 2}, v)}; };
  c.put("a", lv(1));
  c.put("b", lv(2));
  c.put("c", lv(3));
  auto x = c.assemble({"c", "b", "b"});
  ASSERT_EQ(x.size(), 2u);
  EXPECT_EQ(x[0].sizes(), (std::vector<int64_t>{18, 4, 2, 3}));
  EXPECT_EQ(x[1].sizes(), (std::vector<int64_t>{18, 4, 1, 2}));
  EXPECT_EQ(x[0][0][0][0][0].item<float>(), 3);  // frame 0 = current = "c"
  EXPECT_EQ(x[0][6][0][0][0].item<float>(), 2);
  EXPECT_EQ(x[1][17][0][0][0].item<float>(), 2);
  EXPECT_EQ(c.retain({"c", "b"}), 1u);
  EXPECT_FALSE(c.contains("a"));
  EXPECT_EQ(c.size(), 2u);
  EXPECT_THROW(c.get("a"), Error);
}

TEST(Stream, WaypointsLidarToEgo) {
  // nuScenes-like mounting: LiDAR x right = ego -y, LiDAR y forward = ego x, 0.9 m ahead, 1.8 m up
  auto lidar2ego = torch::tensor({0.f, 1.f, 0.f, 0.9f, -1.f, 0.f, 0.f, 0.f, 0.f, 0.f, 1.f, 1.8f, 0.f, 0.f, 0.f, 1.f})
                       .view({4, 4});
  auto wp = torch::tensor({1.f, 10.f, -2.f, 0.f}).view({2, 2});
  auto e = waypoints_lidar_to_ego(wp, torch::inverse(lidar2ego));
  EXPECT_NEAR(e[0][0].item<float>(), 10.9, 1e-5);
  EXPECT_NEAR(e[0][1].item<float>(), -1.0, 1e-5);
  EXPECT_NEAR(e[1][0].item<float>(), 0.9, 1e-5);
  EXPECT_NEAR(e[1][1].item<float>(), 2.0, 1e-5);
}

TEST(Stream, CachedStreamEqualsFullPathAndRunsBackboneOncePerFrame) {
  Config cfg = stream_config();
  SparseWorld model = test::deploy_model(cfg);
  SceneStreamer streamer(model, cfg, /*use_cache=*/true);
  const auto samples = streamer.scene_samples(streamer.tables().scenes[0].name);
  ASSERT_EQ(samples.size(), 6u);
  EXPECT_THROW(streamer.scene_samples("no-such-scene"), DataError);

  // the full path: every image of the sample through the backbone (as the evaluator does)
  SampleLoadOptions full_opts = streamer.load_options();
  full_opts.load_images = true;
  const auto settings = inference_settings(model, cfg);
  int64_t occupied = 0;
  for (size_t i = 0; i < samples.size(); ++i) {
    auto r = streamer.step(samples[i]);
    EXPECT_EQ(r.frames_computed, 1) << "sample " << i;  // only the new key frame goes through the backbone
    EXPECT_LE(streamer.cache().size(), static_cast<size_t>(cfg.model.num_frames));
    std::mt19937_64 rng(0);
    LoadedSample s = load_sample(streamer.tables(), samples[i], full_opts, rng);
    EXPECT_EQ(s.token, r.token);
    torch::NoGradGuard ng;
    auto full = run_inference(model, s.images.unsqueeze(0), s.ego2img.unsqueeze(0), s.ego_state.unsqueeze(0), settings);
    ASSERT_EQ(r.result.occupancy.sizes(), full.occupancy.sizes());
    EXPECT_EQ((r.result.occupancy != full.occupancy).sum().item<int64_t>(), 0) << "sample " << i;
    EXPECT_LT((r.result.trajectory - full.trajectory).abs().max().item<double>(), 1e-4) << "sample " << i;
    occupied += (full.occupancy != 17).sum().item<int64_t>();
    EXPECT_GE(r.backbone_ms, 0.0);
    EXPECT_GE(r.total_ms, r.head_ms);
  }
  EXPECT_GT(occupied, 100);  // the comparison is not between two all-free volumes
}

TEST(Stream, InferCommandWritesTheAgreedLayout) {
  if (!test::fs::exists(test::sw_bin())) GTEST_SKIP() << "the sparseworld program is not built (" << test::sw_bin() << ")";
  Config cfg = stream_config(/*full_grid=*/true);  // Occ3D files need the 200 x 200 x 16 grid
  SparseWorld model = test::deploy_model(cfg, 5);
  test::TempDir dir;
  CheckpointWriter w;
  w.put_module("model/", *model);
  w.commit(dir / "model.pt");
  const std::string scene = load_tables(cfg.data)->scenes[0].name;
  const std::string cmd = test::sw_bin() + " infer" +
                          test::deploy_cli_config({"data.version=v1.0-synth", "data.train_split=all", "data.val_split=all"}, true) +
                          " --checkpoint " + (dir / "model.pt") + " --dataroot " + stream_dataset() + " --scene " + scene +
                          " --out " + (dir / "out") + " --device cpu";
  auto res = test::run(cmd);
  ASSERT_EQ(res.code, 0) << res.output;
  EXPECT_NE(res.output.find("backbone"), std::string::npos) << res.output;  // per-sample latency printed

  SceneStreamer streamer(model, cfg);
  const auto samples = streamer.scene_samples(scene);
  const std::string traj = test::read_file(dir / "out/trajectories.json");
  const std::string lat = test::read_file(dir / "out/latency.csv");
  EXPECT_EQ(lat.rfind("token,backbone_ms,head_ms,total_ms\n", 0), 0u) << lat;
  EXPECT_EQ(std::count(lat.begin(), lat.end(), '\n'), static_cast<long>(samples.size() + 1));
  EXPECT_EQ(traj.rfind("{\n  \"frame\": \"ego\",\n  \"units\": \"m\",\n  \"waypoints\": \"cumulative\",\n"
                      "  \"step_s\": 0.5,\n  \"trajectories\": {", 0),
            0u) << traj.substr(0, 200);
  const PlanFile plans = read_plan_file(dir / "out/trajectories.json");
  EXPECT_EQ(plans.frame, PlanFrame::kEgo);
  EXPECT_EQ(plans.waypoints.size(), samples.size());
  for (size_t i = 0; i < samples.size(); ++i) {
    auto r = streamer.step(samples[i]);
    ASSERT_EQ(plans.waypoints.count(r.token), 1u) << r.token;
    EXPECT_LT((plans.waypoints.at(r.token) - waypoints_lidar_to_ego(r.result.trajectory[0], r.ego2lidar))
                  .abs().max().item<double>(), 1e-5) << r.token;
    for (int64_t k = 0; k <= 6; ++k) {
      const std::string f = dir / ("out/predictions/" + std::to_string(k) + "/" + r.token + ".npz");
      ASSERT_TRUE(test::fs::exists(f)) << f;
      auto labels = read_occ3d_labels(f);
      auto g = r.result.occupancy[0][k].contiguous();
      ASSERT_EQ(labels.semantics.size(), static_cast<size_t>(g.numel()));
      EXPECT_TRUE(std::equal(labels.semantics.begin(), labels.semantics.end(), g.data_ptr<uint8_t>())) << f;
      EXPECT_EQ(std::count(labels.mask_camera.begin(), labels.mask_camera.end(), 1), occ::kGridVoxels);
    }
  }
}

// eval-plan takes infer's trajectories.json without --frame: the header says "ego", and the waypoints are mapped
// back into the LiDAR frame, so the L2 is the one of the model's LiDAR-frame plan against the GT. A scene of 7
// key frames gives its first one the 6 future frames planning needs; the other tokens are left out by the filter.
TEST(Stream, EvalPlanScoresInfersTrajectoriesWithoutFrame) {
  SW_REQUIRE_CLI();
  const std::string world = test::synth_dataset(1, 7, 0, 11);
  const std::vector<std::string> extra = {"data.version=v1.0-synth", "data.train_split=all", "data.val_split=all"};
  std::vector<std::string> in_process = extra;
  in_process.push_back("data.dataroot=" + world);
  Config cfg = test::deploy_config(in_process);
  SparseWorld model = test::deploy_model(cfg, 5);
  test::TempDir dir;
  CheckpointWriter w;
  w.put_module("model/", *model);
  w.commit(dir / "model.pt");
  SceneStreamer streamer(model, cfg);
  const std::string scene = streamer.tables().scenes[0].name;
  const auto samples = streamer.scene_samples(scene);
  ASSERT_EQ(samples.size(), 7u);
  auto res = test::run(test::sw_bin() + " infer" + test::deploy_cli_config(extra) + " --checkpoint " +
                       (dir / "model.pt") + " --dataroot " + world + " --scene " + scene + " --out " + (dir / "out") +
                       " --device cpu --no-predictions");
  ASSERT_EQ(res.code, 0) << res.output;

  const auto first = streamer.step(samples[0]);
  test::write_file(dir / "filter.txt", first.token + "\n");
  res = test::run(test::sw_bin() + " eval-plan --pred " + (dir / "out/trajectories.json") + " --dataroot " + world +
                  " --version v1.0-synth --filter-tokens " + (dir / "filter.txt") + " --json " + (dir / "plan.json"));
  ASSERT_EQ(res.code, 0) << res.output;
  EXPECT_NE(res.output.find("ego-frame waypoints mapped"), std::string::npos) << res.output;
  // UniAD's L2 at 3 s is ||pred_6 - gt_6|| of the one sample, in the LiDAR frame the model plans in
  const TemporalSample ts = build_temporal_sample(streamer.tables(), samples[0], TemporalOptions{});
  const auto pred = first.result.trajectory[0];
  const double expected = std::hypot(pred[5][0].item<double>() - ts.waypoints[5].x(),
                                     pred[5][1].item<double>() - ts.waypoints[5].y());
  const auto doc = json::Document::from_file(dir / "plan.json");
  const json::Value* uniad = doc.root().find("uniad");
  ASSERT_NE(uniad, nullptr);
  const json::Value* l2 = uniad->find("l2_3s");
  ASSERT_NE(l2, nullptr);
  ASSERT_EQ(l2->type, json::Type::Number);
  EXPECT_NEAR(l2->number, expected, 1e-3);
  EXPECT_GT(expected, 0.0);
}

}  // namespace
}  // namespace sw
