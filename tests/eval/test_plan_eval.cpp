// eval-plan from nuScenes tables: the data tests' hand-made scene (car 10 m ahead of the ego in every frame,
// pedestrian 5 m to the left, barrier behind; ego drives ~2 m per key frame), and the real mini extract.
#include <gtest/gtest.h>
#include <torch/torch.h>

#include <filesystem>
#include <regex>

#include "core/error.h"
#include "data/data_fixtures.h"
#include "eval/plan_eval.h"
#include "test_util.h"

namespace {

namespace fs = std::filesystem;
using sw::test::TempDir;

struct Fixture {
  TempDir dir;
  std::string root;
  explicit Fixture(bool hide_ped = false) : root(dir / "nus") {
    sw::test::write_tiny_tables(root + "/v1.0-test", 20);
    if (hide_ped) {  // pedestrian invisible (visibility "1") in the receptive field of s10: frames 8, 9, 10
      std::string ann = sw::test::read_file(root + "/v1.0-test/sample_annotation.json");
      for (int f : {8, 9, 10}) {
        const std::string a = "\"ann" + std::to_string(f) + "_1\", \"sample_token\": \"s" + std::to_string(f) +
                              "\", \"instance_token\": \"inst_ped\", \"visibility_token\": \"4\"";
        const size_t at = ann.find(a);
        EXPECT_NE(at, std::string::npos);
        ann.replace(at + a.size() - 2, 1, "1");
      }
      sw::test::write_file(root + "/v1.0-test/sample_annotation.json", ann);
    }
  }
  sw::NuScenesTables tables() const { return sw::NuScenesTables::load(root, "v1.0-test"); }
};

// GT waypoints of s10 shifted by (dx, dy) in the current LiDAR frame (x right, y forward)
torch::Tensor shifted_gt(const sw::NuScenesTables& t, const std::string& token, float dx, float dy) {
  const auto s = sw::build_temporal_sample(t, t.sample_index(token), {});
  torch::Tensor p = torch::empty({6, 2});
  for (int k = 0; k < 6; ++k) {
    p[k][0] = static_cast<float>(s.waypoints[k].x()) + dx;
    p[k][1] = static_cast<float>(s.waypoints[k].y()) + dy;
  }
  return p;
}

TEST(PlanEval, SeenInstancesAndObstacleMaps) {
  Fixture fx;
  const auto t = fx.tables();
  const auto s = sw::build_temporal_sample(t, t.sample_index("s10"), {});
  const auto seen = sw::stp3_seen_instances(t, s);
  EXPECT_EQ(seen, (std::set<std::string>{"inst_car", "inst_ped"}));  // the barrier is not vehicle/human
  const torch::Tensor maps = sw::stp3_obstacle_maps(s, seen);
  ASSERT_EQ(maps.sizes(), (std::vector<int64_t>{6, 200, 200}));
  for (int k = 0; k < 6; ++k) {
    // car 4.5 x 1.9 m = 34 cells nominal, pedestrian 0.6 x 0.7 m: a few cells; both with inclusive edges
    const int64_t n = maps[k].sum().item<int64_t>();
    EXPECT_GT(n, 34) << "frame " << k;
    EXPECT_LT(n, 90) << "frame " << k;
    // the car is ahead of the ego: cells with row > 100 + 2 * (2 k + 7) exist (x > ~2k + 7 m)
    EXPECT_TRUE(maps[k].narrow(0, 100 + 2 * (2 * k + 7), 40).any().item<bool>()) << "frame " << k;
  }
  EXPECT_EQ(sw::stp3_obstacle_maps(s, {}).sum().item<int64_t>(), 0);
  Fixture hidden(true);
  const auto th = hidden.tables();
  EXPECT_EQ(sw::stp3_seen_instances(th, sw::build_temporal_sample(th, th.sample_index("s10"), {})),
            (std::set<std::string>{"inst_car"}));
}

TEST(PlanEval, GroundTruthScoresZeroAndCarAheadCollides) {
  Fixture fx;
  const auto t = fx.tables();
  std::map<std::string, torch::Tensor> preds = {{"s10", shifted_gt(t, "s10", 0, 0)}};
  auto rep = sw::evaluate_planning(t, preds, {}, {});
  ASSERT_EQ(rep.result.num_samples, 1);
  for (const auto& h : rep.result.horizons) {
    EXPECT_NEAR(h.l2_stp3, 0.0, 1e-6);
    EXPECT_EQ(h.col_stp3, 0.0);
  }
  // 10 m further ahead at every step: inside the car (which stays 10 m ahead of the ego) -> 100 %
  preds["s10"] = shifted_gt(t, "s10", 0, 10);
  rep = sw::evaluate_planning(t, preds, {}, {});
  for (const auto& h : rep.result.horizons) {
    EXPECT_NEAR(h.l2_stp3, 10.0, 1e-5);
    EXPECT_DOUBLE_EQ(h.col_stp3, 1.0);
    EXPECT_DOUBLE_EQ(h.col_uniad, 1.0);
  }
  const std::string js = sw::plan_result_json(rep);
  EXPECT_NE(js.find("\"col_3s\": 100"), std::string::npos) << js;
  EXPECT_NE(js.find("\"num_samples\": 1"), std::string::npos) << js;
}

TEST(PlanEval, InvisiblePedestrianIsNotAnObstacle) {
  // 5 m to the left = LiDAR x -5: onto the pedestrian when it was seen, free space when it was not
  for (bool hide : {false, true}) {
    Fixture fx(hide);
    const auto t = fx.tables();
    auto rep = sw::evaluate_planning(t, {{"s10", shifted_gt(t, "s10", -5, 0)}}, {}, {});
    const double col = rep.result.horizons[2].col_stp3;
    if (hide) EXPECT_EQ(col, 0.0);
    else EXPECT_GT(col, 0.0);
  }
}

TEST(PlanEval, FilterIntersectionAndErrors) {
  Fixture fx;
  const auto t = fx.tables();
  std::map<std::string, torch::Tensor> preds = {{"s10", shifted_gt(t, "s10", 0, 0)},
                                                {"s11", shifted_gt(t, "s11", 1, 0)}};
  auto rep = sw::evaluate_planning(t, preds, {"s10", "s9"}, {});
  EXPECT_EQ(rep.result.num_samples, 1);
  EXPECT_EQ(rep.filter_without_pred, 1);  // s9
  EXPECT_EQ(rep.pred_outside_filter, 1);  // s11
  EXPECT_NEAR(rep.result.horizons[0].l2_stp3, 0.0, 1e-6);
  EXPECT_THROW(sw::evaluate_planning(t, preds, {"s9"}, {}), sw::DataError);               // empty intersection
  EXPECT_THROW(sw::evaluate_planning(t, {{"nope", preds["s10"]}}, {}, {}), sw::DataError);  // unknown token
  EXPECT_THROW(sw::evaluate_planning(t, {{"s16", preds["s10"]}}, {}, {}), sw::DataError);   // 3 future frames

  TempDir d;
  sw::test::write_file(d / "p.json", "{\"s10\": [[0, 1], [0, 2], [0, 3], [0, 4], [0, 5], [0, 6.5]]}");
  auto p = sw::read_plan_predictions(d / "p.json");
  ASSERT_EQ(p.size(), 1u);
  EXPECT_FLOAT_EQ(p["s10"][5][1].item<float>(), 6.5f);
  sw::test::write_file(d / "bad.json", "{\"s10\": [[0, 1], [0, 2]]}");
  EXPECT_THROW(sw::read_plan_predictions(d / "bad.json"), sw::DataError);
  sw::test::write_file(d / "bad2.json", "{\"s10\": [[0, 1], [0, 2], [0, 3], [0, 4], [0, \"x\"], [0, 6]]}");
  try {
    sw::read_plan_predictions(d / "bad2.json");
    FAIL();
  } catch (const sw::DataError& e) {
    EXPECT_NE(std::string(e.what()).find("step 4"), std::string::npos) << e.what();
  }
  sw::test::write_file(d / "f.txt", "# ST-P3 tokens\ns10\n\n  s9  \n");
  EXPECT_EQ(sw::read_token_list(d / "f.txt"), (std::vector<std::string>{"s10", "s9"}));
}

TEST(PlanEval, RealFilterTokenList) {
  SW_REQUIRE_REALDATA(shared);
  const std::string f = shared + "/realdata/SparseWorld/AD-MLP/deps/stp3/stp3_val/filter_token.txt";
  if (!fs::exists(f)) GTEST_SKIP() << f << " is absent";
  const auto tokens = sw::read_token_list(f);
  EXPECT_EQ(tokens.size(), 4819u);
  for (const auto& tok : tokens) ASSERT_EQ(tok.size(), 32u) << tok;
}

TEST(PlanEval, RealMiniExtractGroundTruthScoresZero) {
  SW_REQUIRE_REALDATA(shared);
  const std::string root = shared + "/realdata/nuScenes-Minimal-Visualization/data";
  const auto t = sw::NuScenesTables::load(root, "v1.0-mini-extract");
  const int32_t scene = t.find_scene_by_name("scene-0916");
  ASSERT_GE(scene, 0);
  const auto& samples = t.scenes[scene].samples;
  std::map<std::string, torch::Tensor> preds;
  for (size_t f = 5; f + 8 < samples.size(); f += 5) {
    const std::string tok = t.samples[samples[f]].token;
    preds[tok] = shifted_gt(t, tok, 0, 0);
  }
  ASSERT_GE(preds.size(), 3u);
  auto rep = sw::evaluate_planning(t, preds, {}, {});
  EXPECT_EQ(rep.result.num_samples, static_cast<int64_t>(preds.size()));
  for (const auto& h : rep.result.horizons) {
    EXPECT_NEAR(h.l2_stp3, 0.0, 1e-6);
    EXPECT_EQ(h.col_stp3, 0.0);  // the GT footprint either is free or is excluded by the GT rule
  }
  // a real scene has vehicles around: the obstacle maps of the first sample are not empty
  const auto s = sw::build_temporal_sample(t, t.sample_index(preds.begin()->first), {});
  EXPECT_GT(sw::stp3_obstacle_maps(s, sw::stp3_seen_instances(t, s)).sum().item<int64_t>(), 0);
}

TEST(PlanEval, CommandLine) {
  const std::string bin = sw::test::sw_bin();
  if (!fs::exists(bin)) GTEST_SKIP() << "sparseworld binary not built at " << bin;
  Fixture fx;
  const auto t = fx.tables();
  const torch::Tensor p = shifted_gt(t, "s10", 0, 10);
  std::string js = "{\"s10\": [";
  for (int k = 0; k < 6; ++k)
    js += std::string(k ? ", " : "") + "[" + std::to_string(p[k][0].item<float>()) + ", " +
          std::to_string(p[k][1].item<float>()) + "]";
  js += "]}";
  sw::test::write_file(fx.dir / "pred.json", js);
  sw::test::write_file(fx.dir / "filter.txt", "s10\ns9\n");
  const std::string out = fx.dir / "plan.json";
  // a file without the header needs --frame
  auto r = sw::test::run(bin + " eval-plan --pred " + (fx.dir / "pred.json") + " --dataroot " + fx.root +
                         " --version v1.0-test --filter-tokens " + (fx.dir / "filter.txt") + " --json " + out +
                         " --frame lidar");
  ASSERT_EQ(r.code, 0) << r.output;
  EXPECT_NE(r.output.find("| L2 (m), ST-P3: avg up to T | 10.00 | 10.00 | 10.00 | 10.00 |"), std::string::npos)
      << r.output;
  EXPECT_NE(r.output.find("| Col. (%), ST-P3: avg up to T | 100.00 |"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("1 of 2 filter tokens have no prediction"), std::string::npos) << r.output;
  EXPECT_NE(sw::test::read_file(out).find("\"num_samples\": 1"), std::string::npos);
  r = sw::test::run(bin + " eval-plan --pred " + (fx.dir / "nope.json") + " --dataroot " + fx.root +
                    " --version v1.0-test");
  EXPECT_EQ(r.code, 1) << r.output;
  EXPECT_NE(r.output.find("nope.json"), std::string::npos) << r.output;
}

// The two frames of a trajectory file: eval-plan reads the header and maps ego-frame waypoints back into the LiDAR
// frame the metric scores; a file that does not say is refused with the ways to say it.
TEST(PlanEval, CommandLineReadsTheFrameOfTheFile) {
  SW_REQUIRE_CLI();
  const std::string bin = sw::test::sw_bin();
  Fixture fx;
  const auto t = fx.tables();
  const auto s = sw::build_temporal_sample(t, t.sample_index("s10"), {});
  const torch::Tensor lidar = shifted_gt(t, "s10", 0, 10);  // 10 m ahead: L2 10, inside the car
  sw::write_plan_file(fx.dir / "ego.json", {{"s10", sw::plan_lidar_to_ego(lidar, s.lidar2ego)}}, sw::PlanFrame::kEgo);
  sw::write_plan_file(fx.dir / "lidar.json", {{"s10", lidar}}, sw::PlanFrame::kLidar);
  const std::string base = bin + " eval-plan --dataroot " + fx.root + " --version v1.0-test --pred ";
  for (const char* f : {"ego.json", "lidar.json"}) {
    auto r = sw::test::run(base + (fx.dir / f));
    ASSERT_EQ(r.code, 0) << f << "\n" << r.output;
    EXPECT_NE(r.output.find("| L2 (m), ST-P3: avg up to T | 10.00 | 10.00 | 10.00 | 10.00 |"), std::string::npos)
        << f << "\n" << r.output;
    EXPECT_NE(r.output.find("| Col. (%), ST-P3: avg up to T | 100.00 |"), std::string::npos) << f << "\n" << r.output;
  }
  // the same ego-frame numbers without the header: refused, then accepted with --frame ego
  const std::string bare_js = sw::test::read_file(fx.dir / "ego.json");
  const size_t at = bare_js.find("\"s10\"");
  ASSERT_NE(at, std::string::npos) << bare_js;
  sw::test::write_file(fx.dir / "bare.json", "{" + bare_js.substr(at, bare_js.find("]]") + 2 - at) + "}");
  auto r = sw::test::run(base + (fx.dir / "bare.json"));
  EXPECT_EQ(r.code, 1) << r.output;
  EXPECT_NE(r.output.find("does not say which frame"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("--frame lidar"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("\"frame\": \"lidar\""), std::string::npos) << r.output;
  r = sw::test::run(base + (fx.dir / "bare.json") + " --frame ego");
  ASSERT_EQ(r.code, 0) << r.output;
  EXPECT_NE(r.output.find("| L2 (m), ST-P3: avg up to T | 10.00 | 10.00 | 10.00 | 10.00 |"), std::string::npos)
      << r.output;
  // read as LiDAR-frame positions they are far off: the mix-up the header prevents
  r = sw::test::run(base + (fx.dir / "bare.json") + " --frame lidar");
  ASSERT_EQ(r.code, 0) << r.output;
  EXPECT_EQ(r.output.find("| L2 (m), ST-P3: avg up to T | 10.00 |"), std::string::npos) << r.output;
  // --frame against the header
  r = sw::test::run(base + (fx.dir / "ego.json") + " --frame lidar");
  EXPECT_EQ(r.code, 2) << r.output;
  EXPECT_NE(r.output.find("contradicts"), std::string::npos) << r.output;
}

TEST(PlanEval, TrajectoryFileHeader) {
  TempDir d;
  const torch::Tensor wp = torch::tensor({1.5f, 2.f, 3.f, 4.25f, 5.f, 6.f, 7.f, 8.f, 9.f, 10.f, 11.f, 12.125f}).reshape({6, 2});
  sw::write_plan_file(d / "t.json", {{"tok", wp}}, sw::PlanFrame::kEgo);
  const std::string text = sw::test::read_file(d / "t.json");
  EXPECT_NE(text.find("\"frame\": \"ego\""), std::string::npos) << text;
  EXPECT_NE(text.find("\"units\": \"m\""), std::string::npos) << text;
  EXPECT_NE(text.find("\"waypoints\": \"cumulative\""), std::string::npos) << text;
  sw::PlanFile f = sw::read_plan_file(d / "t.json");
  EXPECT_EQ(f.frame, sw::PlanFrame::kEgo);
  EXPECT_FALSE(f.per_step);
  ASSERT_EQ(f.waypoints.count("tok"), 1u);
  EXPECT_TRUE(torch::equal(f.waypoints["tok"], wp));
  // per-step displacements are summed into positions
  sw::test::write_file(d / "steps.json", R"({"frame": "lidar", "units": "m", "waypoints": "per_step", "step_s": 0.5,
    "trajectories": {"tok": [[0, 1], [0, 1], [0, 1], [0, 1], [1, 1], [0, 1.5]]}})");
  f = sw::read_plan_file(d / "steps.json");
  EXPECT_EQ(f.frame, sw::PlanFrame::kLidar);
  EXPECT_TRUE(f.per_step);
  EXPECT_FLOAT_EQ(f.waypoints["tok"][5][0].item<float>(), 1.f);
  EXPECT_FLOAT_EQ(f.waypoints["tok"][5][1].item<float>(), 6.5f);
  // the header-less form: unknown frame
  sw::test::write_file(d / "bare.json", "{\"tok\": [[0, 1], [0, 2], [0, 3], [0, 4], [0, 5], [0, 6]]}");
  EXPECT_EQ(sw::read_plan_file(d / "bare.json").frame, sw::PlanFrame::kUnknown);
  // header errors name the key
  const std::string traj = R"("trajectories": {"tok": [[0, 1], [0, 2], [0, 3], [0, 4], [0, 5], [0, 6]]})";
  auto err = [&](const std::string& header) {
    sw::test::write_file(d / "bad.json", "{" + header + traj + "}");
    return sw::test::error_of<sw::DataError>([&] { sw::read_plan_file(d / "bad.json"); }, "<no DataError>");
  };
  EXPECT_NE(err(R"("frame": "world", )").find("\"frame\" must be"), std::string::npos);
  EXPECT_NE(err(R"("frame": "ego", "units": "cm", )").find("\"units\" must be \"m\""), std::string::npos);
  EXPECT_NE(err(R"("frame": "ego", "step_s": 1.0, )").find("step_s"), std::string::npos);
  EXPECT_NE(err(R"("frame": "ego", "waypoints": "deltas", )").find("per_step"), std::string::npos);
  EXPECT_NE(err(R"("frame": "ego", "fram": "x", )").find("unknown header key \"fram\""), std::string::npos);
  EXPECT_NE(err(R"("units": "m", )").find("no \"frame\""), std::string::npos);
  sw::test::write_file(d / "nolist.json", R"({"frame": "ego"})");
  EXPECT_THROW(sw::read_plan_file(d / "nolist.json"), sw::DataError);
}

// Ego-frame waypoints (the LiDAR frame of the fixture is the ego frame turned by -90 deg and moved 0.9 m forward)
// score exactly as their LiDAR-frame originals once the evaluator is told their frame.
TEST(PlanEval, EgoFrameWaypointsScoreAsTheirLidarOriginals) {
  Fixture fx;
  const auto t = fx.tables();
  const auto s = sw::build_temporal_sample(t, t.sample_index("s10"), {});
  const torch::Tensor lidar = shifted_gt(t, "s10", 0.3f, 4.f);
  const torch::Tensor ego = sw::plan_lidar_to_ego(lidar, s.lidar2ego);
  // x forward in the ego frame is y in the LiDAR frame, 0.9 m ahead
  EXPECT_NEAR(ego[0][0].item<float>(), lidar[0][1].item<float>() + 0.9f, 1e-4);
  EXPECT_NEAR(ego[0][1].item<float>(), -lidar[0][0].item<float>(), 1e-4);
  EXPECT_LT((sw::plan_ego_to_lidar(ego, s.lidar2ego) - lidar).abs().max().item<float>(), 1e-5);
  const auto a = sw::evaluate_planning(t, {{"s10", lidar}}, {}, {});
  const auto b = sw::evaluate_planning(t, {{"s10", ego}}, {}, {}, sw::PlanFrame::kEgo);
  const auto wrong = sw::evaluate_planning(t, {{"s10", ego}}, {}, {});  // ego numbers read as LiDAR ones
  for (size_t h = 0; h < a.result.horizons.size(); ++h) {
    EXPECT_NEAR(a.result.horizons[h].l2_stp3, b.result.horizons[h].l2_stp3, 1e-5) << h;
    EXPECT_NEAR(a.result.horizons[h].l2_uniad, b.result.horizons[h].l2_uniad, 1e-5) << h;
    EXPECT_DOUBLE_EQ(a.result.horizons[h].col_stp3, b.result.horizons[h].col_stp3) << h;
    EXPECT_GT(std::abs(wrong.result.horizons[h].l2_stp3 - a.result.horizons[h].l2_stp3), 1.0) << h;
  }
  EXPECT_THROW(sw::evaluate_planning(t, {{"s10", ego}}, {}, {}, sw::PlanFrame::kUnknown), sw::Error);
}

}  // namespace
