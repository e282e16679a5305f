// scripts/sweep.sh and scripts/sweep_table.py: the table from hand-made runs, the checks made before anything
// trains, and one real two-run sweep on a tiny dataset whose overrides (per run, and --set for all, passed on
// through ablate.sh) reach the resolved config of each run.
#include <gtest/gtest.h>

#include <string>
#include <utility>
#include <vector>

#include "synth_fixture.h"
#include "test_util.h"
#include "train_fixtures.h"

namespace sw {
namespace {

std::string script(const std::string& name) { return std::string(SW_SOURCE_DIR) + "/scripts/" + name; }
std::string py() { return std::string(SW_PYTHON).empty() ? "python3" : SW_PYTHON; }

std::string metrics(double miou1, double copy1, double vox1) {
  return "{\"metrics\": {\"miou/0s\": 0.03, \"miou/1s\": " + std::to_string(miou1) +
         ", \"baseline_copy/miou/1s\": " + std::to_string(copy1) +
         ", \"miou/2s\": 0.01, \"miou/3s\": 0.005, \"miou/avg\": 0.02, \"iou/0s\": 0.3, \"iou/1s\": 0.25, "
         "\"baseline_copy/iou/1s\": 0.27, \"occupied_voxels/pred/1s\": " + std::to_string(vox1) +
         ", \"plan/l2_stp3/1s\": 0.3, \"plan/l2_stp3/2s\": 0.6, \"plan/l2_stp3/3s\": 1.2}}";
}

TEST(SweepTable, RowsPerSeedMeanAndTheMarginOverCopy) {
  test::TempDir d;
  test::write_file(d / "sweep.txt", "# comment\nbase\nfast  train.lr=2e-3   # faster\n");
  test::write_file(d / "base/seed17/full/eval/metrics.json", metrics(0.0211, 0.0227, 18420));
  test::write_file(d / "base/seed2/full/eval/metrics.json", metrics(0.0183, 0.0239, 16000));
  test::write_file(d / "fast/seed17/full/eval/metrics.json", metrics(0.0300, 0.0250, 21000));
  auto r = test::run(py() + " " + script("sweep_table.py") + " " + d.path.string() + " --out " + (d / "t.md"));
  ASSERT_EQ(r.code, 0) << r.output;
  const std::string t = test::read_file(d / "t.md");
  // seeds in numeric order, 1 s minus copy in points, kept occupancy in thousands, ST-P3 L2 average 0.70 m
  EXPECT_NE(t.find("| `base` | 2 | 3.00 | 1.83 | 2.39 | -0.56 |"), std::string::npos) << t;
  EXPECT_NE(t.find("| `base` | 17 | 3.00 | 2.11 | 2.27 | -0.16 |"), std::string::npos) << t;
  EXPECT_LT(t.find("| `base` | 2 |"), t.find("| `base` | 17 |")) << t;
  EXPECT_NE(t.find("| **`base` mean** | 2 | 3.00 | 1.97 | 2.33 | -0.36 |"), std::string::npos) << t;
  EXPECT_NE(t.find("| `fast` | 17 | 3.00 | 3.00 | 2.50 | +0.50 |"), std::string::npos) << t;
  EXPECT_EQ(t.find("`fast` mean"), std::string::npos) << t;  // one seed: no mean row
  EXPECT_NE(t.find("| 18.4k | 0.70 |"), std::string::npos) << t;
  EXPECT_NE(t.find("- `fast`: train.lr=2e-3"), std::string::npos) << t;
  EXPECT_NE(t.find("- `base`: (none)"), std::string::npos) << t;
}

// The same figures as metrics() as `eval` writes them now: percent (L2 in m, voxels per sample), named in "units".
std::string metrics_percent(double miou1, double copy1, double vox1) {
  const std::vector<std::pair<std::string, double>> m = {
      {"baseline_copy/iou/1s", 27},    {"baseline_copy/miou/1s", 100 * copy1}, {"iou/0s", 30},
      {"iou/1s", 25},                  {"miou/0s", 3},                         {"miou/1s", 100 * miou1},
      {"miou/2s", 1},                  {"miou/3s", 0.5},                       {"miou/avg", 2},
      {"occupied_voxels/pred/1s", vox1}, {"plan/l2_stp3/1s", 0.3}, {"plan/l2_stp3/2s", 0.6}, {"plan/l2_stp3/3s", 1.2}};
  std::string units, vals;
  for (const auto& [k, v] : m) {
    const std::string u = k.rfind("plan/l2", 0) == 0 ? "m" : k.rfind("occupied", 0) == 0 ? "voxels per sample" : "percent";
    units += std::string(units.empty() ? "" : ", ") + "\"" + k + "\": \"" + u + "\"";
    vals += std::string(vals.empty() ? "" : ", ") + "\"" + k + "\": " + std::to_string(v);
  }
  return "{\"units\": {" + units + "}, \"metrics\": {" + vals + "}}";
}

// metrics.json in percent with "units" (what eval writes) and in fractions (older runs) tabulate alike, also mixed
// in one sweep.
TEST(SweepTable, PercentAndFractionFilesGiveTheSameTable) {
  test::TempDir d;
  for (const char* v : {"old", "new", "mixed"}) {
    const std::string dir = d / v;
    const bool pct = std::string(v) == "new";
    test::write_file(dir + "/sweep.txt", "base\nfast train.lr=2e-3\n");
    test::write_file(dir + "/base/seed17/full/eval/metrics.json",
                     pct ? metrics_percent(0.0211, 0.0227, 18420) : metrics(0.0211, 0.0227, 18420));
    test::write_file(dir + "/base/seed2/full/eval/metrics.json",
                     pct || std::string(v) == "mixed" ? metrics_percent(0.0183, 0.0239, 16000)
                                                      : metrics(0.0183, 0.0239, 16000));
    test::write_file(dir + "/fast/seed17/full/eval/metrics.json",
                     pct ? metrics_percent(0.0300, 0.0250, 21000) : metrics(0.0300, 0.0250, 21000));
  }
  auto a = test::run(py() + " " + script("sweep_table.py") + " " + (d / "old"));
  auto b = test::run(py() + " " + script("sweep_table.py") + " " + (d / "new"));
  auto c = test::run(py() + " " + script("sweep_table.py") + " " + (d / "mixed"));
  ASSERT_EQ(a.code, 0) << a.output;
  ASSERT_EQ(b.code, 0) << b.output;
  ASSERT_EQ(c.code, 0) << c.output;
  EXPECT_EQ(a.output, b.output);
  EXPECT_EQ(a.output, c.output);
  EXPECT_NE(b.output.find("| **`base` mean** | 2 | 3.00 | 1.97 | 2.33 | -0.36 |"), std::string::npos) << b.output;
  EXPECT_NE(b.output.find("| 18.4k | 0.70 |"), std::string::npos) << b.output;
}

TEST(Sweep, ChecksEveryRunBeforeTraining) {
  SW_REQUIRE_CLI();
  test::TempDir d;
  test::write_file(d / "bad.txt", "ok train.lr=1e-3\ntypo train.lrr=1e-3\n");
  auto r = test::run("SW_BIN=" + test::sw_bin() + " bash " + script("sweep.sh") + " " + d.path.string() + " " +
                     (d / "bad.txt") + " --out " + (d / "out"));
  EXPECT_EQ(r.code, 2) << r.output;
  EXPECT_NE(r.output.find("run 'typo'"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("train.lrr"), std::string::npos) << r.output;  // the config's own error names the key
  EXPECT_FALSE(test::fs::exists(d / "out/ok")) << "a run started before the sweep file was checked";
  test::write_file(d / "dup.txt", "a\na train.lr=1e-3\n");
  r = test::run("SW_BIN=" + test::sw_bin() + " bash " + script("sweep.sh") + " " + d.path.string() + " " +
                (d / "dup.txt") + " --out " + (d / "out2"));
  EXPECT_EQ(r.code, 2) << r.output;
  EXPECT_NE(r.output.find("appears twice"), std::string::npos) << r.output;
}

TEST(Sweep, TrainsEachRunWithItsOverridesAndTabulates) {
  SW_REQUIRE_CLI();
  const std::string root = test::synth_dataset(2, 14, 1, 5);
  test::TempDir d;
  test::write_file(d / "s.txt", "plain\nheads train.lr_mult=[^cls_branch=3]\n");
  std::string sets;
  for (const auto& m : test::micro_model_overrides()) sets += " --set " + m;
  sets += " --set train.epochs=2 --set train.finetune_epoch=1 --set train.warmup_iters=2 --set train.max_iters_per_epoch=1";
  auto r = test::run("SW_BIN=" + test::sw_bin() + " bash " + script("sweep.sh") + " " + root + " " + (d / "s.txt") +
                     " --out " + (d / "out") + " --seeds 5 --jobs 2 --device cpu" + sets);
  ASSERT_EQ(r.code, 0) << r.output;
  const std::string plain = test::read_file(d / "out/plain/seed5/full/config.yaml");
  const std::string heads = test::read_file(d / "out/heads/seed5/full/config.yaml");
  EXPECT_NE(plain.find("seed: 5"), std::string::npos) << plain;
  EXPECT_NE(plain.find("max_iters_per_epoch: 1"), std::string::npos) << plain;  // --set reaches ablate.sh's run
  EXPECT_NE(heads.find("^cls_branch=3"), std::string::npos) << heads;           // the run's own override
  EXPECT_EQ(plain.find("^cls_branch=3"), std::string::npos) << plain;
  EXPECT_NE(test::read_file(d / "out/heads/seed5/full.train.log").find("lr x3"), std::string::npos);
  const std::string t = test::read_file(d / "out/sweep_table.md");
  EXPECT_NE(t.find("| `plain` | 5 |"), std::string::npos) << t;
  EXPECT_NE(t.find("| `heads` | 5 |"), std::string::npos) << t;
}

}  // namespace
}  // namespace sw
