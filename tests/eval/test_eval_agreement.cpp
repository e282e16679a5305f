// `eval`, `eval-plan` and `eval-occ` on the same predictions agree. A micro model (configs/tiny.yaml scaled down)
// trained for one step on a small synthetic world is evaluated with --save-predictions; eval-plan then scores the
// trajectories.json that eval wrote (ego frame, mapped back with the LIDAR_TOP calibration) and eval-occ scores
// its predictions/ folder. metrics.json holds percent, named in its "units" record, like the tables.
#include <gtest/gtest.h>

#include <cstdio>
#include <filesystem>
#include <string>
#include <vector>

#include "io/json.h"
#include "test_util.h"

namespace {

namespace fs = std::filesystem;
using sw::test::TempDir;

const std::vector<std::string>& micro_overrides() {
  static const std::vector<std::string> o = {
      "data.source_size=[54,96]", "data.input_size=[32,64]", "data.num_workers=0", "model.num_query=16",
      "model.num_fu_query=[4,4,4,4,4,4]", "model.num_layers=2", "model.num_refines=[1,4]", "model.embed_dims=32",
      "model.backbone.fpn_channels=32", "model.num_heads=2", "model.ffn_dims=32", "data.cache_index=false"};
  return o;
}

double number(const sw::json::Value& obj, const std::string& key) {
  const sw::json::Value* v = obj.find(key);
  if (v == nullptr || v->type != sw::json::Type::Number) {
    ADD_FAILURE() << "no number '" << key << "'";
    return -1;
  }
  return v->number;
}

std::string string_of(const sw::json::Value& obj, const std::string& key) {
  const sw::json::Value* v = obj.find(key);
  return v != nullptr && v->type == sw::json::Type::String ? std::string(v->str) : "<none>";
}

std::string pct2(double v) {
  char buf[32];
  std::snprintf(buf, sizeof(buf), "%.2f", v);
  return buf;
}

TEST(EvalAgreement, EvalPlanAndEvalOccReproduceEvalsFigures) {
  SW_REQUIRE_CLI();
  const std::string bin = sw::test::sw_bin();
  TempDir d;
  const std::string world = d / "world", run = d / "run", out = d / "eval";
  auto r = sw::test::run(bin + " synth --out " + world +
                         " --scenes 2 --samples-per-scene 14 --image-size 96x54 --seed 11 --val-scenes 1 --threads 1");
  ASSERT_EQ(r.code, 0) << r.output;
  std::string cfg = " --config " + std::string(SW_SOURCE_DIR) + "/configs/tiny.yaml --set data.dataroot=" + world +
                    " --set work_dir=" + run;
  for (const auto& o : micro_overrides()) cfg += " --set " + o;
  r = sw::test::run(bin + " train" + cfg + " --max-steps 1 --device cpu --no-progress");
  ASSERT_EQ(r.code, 0) << r.output;
  std::string ckpt = run + "/checkpoints/latest.pt";
  if (!fs::exists(ckpt))
    for (const auto& e : fs::directory_iterator(run + "/checkpoints"))
      if (e.path().extension() == ".pt") ckpt = e.path().string();
  // thresholds far below the default, so that the barely trained model occupies some voxels to compare
  std::string thr = "0.001";
  for (int c = 1; c < 17; ++c) thr += ",0.001";
  r = sw::test::run(bin + " eval" + cfg + " --set 'eval.score_thr=[" + thr + "]' --checkpoint " + ckpt + " --out " +
                    out + " --save-predictions --max-samples 1 --device cpu --no-progress");
  ASSERT_EQ(r.code, 0) << r.output;
  EXPECT_NE(r.output.find("model / copy current frame / most frequent class"), std::string::npos) << r.output;

  const auto mdoc = sw::json::Document::from_file(out + "/metrics.json");
  const sw::json::Value* units = mdoc.root().find("units");
  const sw::json::Value* m = mdoc.root().find("metrics");
  ASSERT_NE(units, nullptr);
  ASSERT_NE(m, nullptr);
  EXPECT_EQ(string_of(*units, "miou/0s"), "percent");
  EXPECT_EQ(string_of(*units, "plan/col_stp3/1s"), "percent");
  EXPECT_EQ(string_of(*units, "plan/l2_stp3/1s"), "m");
  EXPECT_EQ(string_of(*units, "occupied_voxels/gt/0s"), "voxels per sample");
  EXPECT_EQ(units->members.size(), m->members.size());
  // percent: the most-frequent-class IoU is the occupied share of the grid, in percent
  EXPECT_NEAR(number(*m, "baseline_most_frequent/iou/0s"), 100 * number(*m, "occupied_voxels/gt/0s") / 640000.0, 1e-6);

  // the forecast table shows both baselines next to the model, with metrics.json's numbers
  const std::string table = sw::test::read_file(out + "/forecast_table.md");
  EXPECT_NE(table.find("| mIoU | " + pct2(number(*m, "miou/0s")) + " | " + pct2(number(*m, "miou/1s"))),
            std::string::npos) << table;
  EXPECT_NE(table.find("| mIoU, copy current frame | " + pct2(number(*m, "baseline_copy/miou/0s")) + " | " +
                       pct2(number(*m, "baseline_copy/miou/1s"))),
            std::string::npos) << table;
  EXPECT_NE(table.find("| mIoU, most frequent class | " + pct2(number(*m, "baseline_most_frequent/miou/0s"))),
            std::string::npos) << table;
  EXPECT_NE(table.find("| IoU, copy current frame |"), std::string::npos) << table;

  // eval-plan on eval's own trajectories.json: the same L2 and collision rates
  const std::string traj = sw::test::read_file(out + "/trajectories.json");
  EXPECT_NE(traj.find("\"frame\": \"ego\""), std::string::npos) << traj.substr(0, 200);
  const std::string plan_json = d / "plan.json";
  r = sw::test::run(bin + " eval-plan --pred " + out + "/trajectories.json --dataroot " + world +
                    " --version v1.0-synth --json " + plan_json);
  ASSERT_EQ(r.code, 0) << r.output;
  const auto pdoc = sw::json::Document::from_file(plan_json);
  const sw::json::Value* stp3 = pdoc.root().find("stp3");
  const sw::json::Value* uniad = pdoc.root().find("uniad");
  ASSERT_NE(stp3, nullptr);
  ASSERT_NE(uniad, nullptr);
  for (const char* h : {"1s", "2s", "3s"}) {
    const std::string t(h);
    EXPECT_NEAR(number(*stp3, "l2_" + t), number(*m, "plan/l2_stp3/" + t), 1e-4) << t;
    EXPECT_NEAR(number(*uniad, "l2_" + t), number(*m, "plan/l2_uniad/" + t), 1e-4) << t;
    EXPECT_NEAR(number(*stp3, "col_" + t), number(*m, "plan/col_stp3/" + t), 1e-6) << t;  // both percent
    EXPECT_NEAR(number(*uniad, "col_" + t), number(*m, "plan/col_uniad/" + t), 1e-6) << t;
  }
  EXPECT_GT(number(*m, "plan/l2_stp3/3s"), 0.0);  // the comparison is not between two empty results

  // eval-occ on eval's prediction folder: the same mIoU / IoU and baselines per horizon
  const std::string occ_json = d / "occ.json";
  r = sw::test::run(bin + " eval-occ --pred-dir " + out + " --gt-root " + world + "/gts --json " + occ_json);
  ASSERT_EQ(r.code, 0) << r.output;
  EXPECT_NE(r.output.find("| mIoU, copy current frame |"), std::string::npos) << r.output;
  const auto odoc = sw::json::Document::from_file(occ_json);
  const sw::json::Value* hz = odoc.root().find("horizons");
  const sw::json::Value* copy = odoc.root().find("baseline_copy");
  const sw::json::Value* mf = odoc.root().find("baseline_most_frequent");
  ASSERT_NE(hz, nullptr);
  ASSERT_NE(copy, nullptr);
  ASSERT_NE(mf, nullptr);
  for (const char* h : {"0s", "1s", "2s", "3s"}) {
    const std::string t(h);
    const sw::json::Value *e = hz->find(t), *c = copy->find(t), *f = mf->find(t);
    ASSERT_TRUE(e != nullptr && c != nullptr && f != nullptr) << t;
    EXPECT_NEAR(number(*e, "miou"), number(*m, "miou/" + t), 1e-6) << t;
    EXPECT_NEAR(number(*e, "iou"), number(*m, "iou/" + t), 1e-6) << t;
    EXPECT_NEAR(number(*c, "miou"), number(*m, "baseline_copy/miou/" + t), 1e-6) << t;
    EXPECT_NEAR(number(*f, "iou"), number(*m, "baseline_most_frequent/iou/" + t), 1e-6) << t;
  }
  EXPECT_NEAR(number(odoc.root(), "miou_avg"), number(*m, "miou/avg"), 1e-6);
}

}  // namespace
