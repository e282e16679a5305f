// The table writers of the reproduction and ablation scripts (scripts/paper_tables.py, scripts/ablation_tables.py,
// standard-library Python) on hand-made metrics.json files, and ablate.sh's argument checks.
#include <gtest/gtest.h>

#include <string>
#include <utility>
#include <vector>

#include "test_util.h"

namespace sw {
namespace {

std::string py() { return std::string(SW_PYTHON).empty() ? "python3" : SW_PYTHON; }
std::string script(const std::string& name) { return std::string(SW_SOURCE_DIR) + "/scripts/" + name; }

std::string metrics_json(double miou1, double iou1, double l2_1, double col_1) {
  return std::string("{\"protocol\": \"test protocol\", \"split\": \"val\", \"num_samples\": 3, \"config_hash\": \"abc\", ") +
         "\"checkpoint\": \"k.pt\", \"metrics\": {" + "\"miou/0s\": 0.2, \"miou/1s\": " + std::to_string(miou1) +
         ", \"miou/2s\": 0.1, \"miou/3s\": 0.05, \"miou/avg\": 0.1, \"iou/0s\": 0.5, \"iou/1s\": " + std::to_string(iou1) +
         ", \"iou/2s\": 0.3, \"iou/3s\": 0.2, \"iou/avg\": 0.3, \"plan/l2_stp3/1s\": " + std::to_string(l2_1) +
         ", \"plan/l2_stp3/2s\": 0.5, \"plan/l2_stp3/3s\": 0.9, \"plan/col_stp3/1s\": " + std::to_string(col_1) +
         ", \"plan/col_stp3/2s\": 0.002, \"plan/col_stp3/3s\": 0.004}}";
}

// The same figures as metrics_json() as `eval` writes them now: percent (L2 in m), named in "units".
std::string metrics_json_percent(double miou1, double iou1, double l2_1, double col_1) {
  const std::vector<std::pair<std::string, double>> m = {
      {"iou/0s", 50},          {"iou/1s", 100 * iou1},   {"iou/2s", 30},          {"iou/3s", 20},
      {"iou/avg", 30},         {"miou/0s", 20},          {"miou/1s", 100 * miou1}, {"miou/2s", 10},
      {"miou/3s", 5},          {"miou/avg", 10},         {"plan/col_stp3/1s", 100 * col_1},
      {"plan/col_stp3/2s", 0.2}, {"plan/col_stp3/3s", 0.4}, {"plan/l2_stp3/1s", l2_1},
      {"plan/l2_stp3/2s", 0.5}, {"plan/l2_stp3/3s", 0.9}};
  std::string units, metrics;
  for (const auto& [k, v] : m) {
    units += std::string(units.empty() ? "" : ", ") + "\"" + k + "\": \"" + (k.rfind("plan/l2", 0) == 0 ? "m" : "percent") + "\"";
    metrics += std::string(metrics.empty() ? "" : ", ") + "\"" + k + "\": " + std::to_string(v);
  }
  return "{\"protocol\": \"test protocol\", \"split\": \"val\", \"num_samples\": 3, \"config_hash\": \"abc\", "
         "\"checkpoint\": \"k.pt\", \"units\": {" + units + "}, \"metrics\": {" + metrics + "}}";
}

TEST(PaperTables, PrintsOursPaperAndTheDifference) {
  test::TempDir d;
  test::write_file(d / "metrics.json", metrics_json(0.1612, 0.4, 0.25, 0.001));
  test::write_file(d / "published.json",
                   R"({"table1_forecast": {"protocol": "P1", "miou": {"1s": 14.93}, "iou": {},
                        "source": {"miou/1s": "test source"}},
                       "table2_planning": {"protocol": "P2", "l2": {"1s": 0.19}, "col": {"1s": 0.11}, "source": {}}})");
  auto r = test::run(py() + " " + script("paper_tables.py") + " " + (d / "metrics.json") + " --published " +
                     (d / "published.json") + " --out " + (d / "t.md"));
  ASSERT_EQ(r.code, 0) << r.output;
  const std::string t = test::read_file(d / "t.md");
  EXPECT_NE(t.find("| miou ours | 20.00 | 16.12 | 10.00 | 5.00 | 10.00 |"), std::string::npos) << t;
  EXPECT_NE(t.find("| miou paper | — | 14.93 |"), std::string::npos) << t;
  EXPECT_NE(t.find("| miou ours − paper | — | +1.19 |"), std::string::npos) << t;  // 16.12 - 14.93
  // L2 in metres, the ST-P3 average of the three horizons (0.25 + 0.5 + 0.9) / 3 = 0.55; collisions in percent
  EXPECT_NE(t.find("| L2 (m) ours stp3 | 0.25 | 0.50 | 0.90 | 0.55 |"), std::string::npos) << t;
  EXPECT_NE(t.find("| L2 (m) ours stp3 − paper | +0.06 |"), std::string::npos) << t;
  EXPECT_NE(t.find("| collision (%) ours stp3 | 0.10 | 0.20 | 0.40 | 0.23 |"), std::string::npos) << t;
  EXPECT_NE(t.find("test source"), std::string::npos) << t;
  EXPECT_NE(t.find("Ours: test protocol. Paper: P1."), std::string::npos) << t;
}

// A metrics.json in percent with its "units" record and an older one in fractions give the same tables.
TEST(PaperTables, PercentAndFractionFilesGiveTheSameTables) {
  test::TempDir d;
  test::write_file(d / "old.json", metrics_json(0.1612, 0.4, 0.25, 0.001));
  test::write_file(d / "new.json", metrics_json_percent(0.1612, 0.4, 0.25, 0.001));
  const std::string pub = std::string(SW_SOURCE_DIR) + "/configs/paper/published_results.json";
  auto a = test::run(py() + " " + script("paper_tables.py") + " " + (d / "old.json") + " --published " + pub);
  auto b = test::run(py() + " " + script("paper_tables.py") + " " + (d / "new.json") + " --published " + pub);
  ASSERT_EQ(a.code, 0) << a.output;
  ASSERT_EQ(b.code, 0) << b.output;
  EXPECT_EQ(a.output, b.output);
  EXPECT_NE(b.output.find("| miou ours | 20.00 | 16.12 | 10.00 | 5.00 | 10.00 |"), std::string::npos) << b.output;
  EXPECT_NE(b.output.find("| collision (%) ours stp3 | 0.10 | 0.20 | 0.40 | 0.23 |"), std::string::npos) << b.output;
  EXPECT_NE(b.output.find("| L2 (m) ours stp3 | 0.25 | 0.50 | 0.90 | 0.55 |"), std::string::npos) << b.output;
}

TEST(AblationTables, PercentAndFractionFilesGiveTheSameTables) {
  test::TempDir d;
  for (const char* v : {"old", "new"}) {
    const bool pct = std::string(v) == "new";
    const std::string dir = d / v;
    test::write_file(dir + "/full/eval/metrics.json",
                     pct ? metrics_json_percent(0.15, 0.40, 0.3, 0.0) : metrics_json(0.15, 0.40, 0.3, 0.0));
    test::write_file(dir + "/no_ego_state/eval/metrics.json",
                     pct ? metrics_json_percent(0.14, 0.38, 0.6, 0.01) : metrics_json(0.14, 0.38, 0.6, 0.01));
  }
  auto a = test::run(py() + " " + script("ablation_tables.py") + " " + (d / "old"));
  auto b = test::run(py() + " " + script("ablation_tables.py") + " " + (d / "new"));
  ASSERT_EQ(a.code, 0) << a.output;
  ASSERT_EQ(b.code, 0) << b.output;
  EXPECT_EQ(a.output, b.output);
  EXPECT_NE(b.output.find("| no ego-state input (`no_ego_state`) | 10.00 | 30.00 | 0.60 |"), std::string::npos)
      << b.output;
}

TEST(PaperTables, RejectsAFileThatIsNotAnEvalOutput) {
  test::TempDir d;
  test::write_file(d / "m.json", "{\"miou\": 1}");
  auto r = test::run(py() + " " + script("paper_tables.py") + " " + (d / "m.json"));
  EXPECT_NE(r.code, 0);
  EXPECT_NE(r.output.find("has no 'metrics' object"), std::string::npos) << r.output;
}

TEST(AblationTables, PaperLayoutFromTheRunsPresent) {
  test::TempDir d;
  test::write_file(d / "full/eval/metrics.json", metrics_json(0.15, 0.40, 0.3, 0.0));
  test::write_file(d / "no_pe_4d/eval/metrics.json", metrics_json(0.12, 0.35, 0.3, 0.0));
  test::write_file(d / "no_ego_state/eval/metrics.json", metrics_json(0.14, 0.38, 0.6, 0.01));
  test::write_file(d / "timings.csv", "full,300,60\nno_pe_4d,310,61\n");
  auto r = test::run(py() + " " + script("ablation_tables.py") + " " + d.path.string() + " --out " + (d / "a.md"));
  ASSERT_EQ(r.code, 0) << r.output;
  const std::string t = test::read_file(d / "a.md");
  EXPECT_NE(t.find("### Model components (paper Table 3 layout)"), std::string::npos) << t;
  EXPECT_NE(t.find("| w/o 4D PE in SCF (`no_pe_4d`) | 20.00 | 12.00 |"), std::string::npos) << t;
  EXPECT_NE(t.find("| SparseWorld (all components) (`full`) | 20.00 | 15.00 |"), std::string::npos) << t;
  // Table 4 layout: planning columns (L2 in m, collisions in %)
  EXPECT_NE(t.find("| no ego-state input (`no_ego_state`) | 10.00 | 30.00 | 0.60 |"), std::string::npos) << t;
  // a table with only the full run is left out
  EXPECT_EQ(t.find("Training strategy"), std::string::npos) << t;
  EXPECT_NE(t.find("full 300/60"), std::string::npos) << t;
}

TEST(Ablate, RejectsUnknownAblationAndMissingData) {
  SW_REQUIRE_CLI();  // ablate.sh checks for the program before its arguments
  test::TempDir d;
  auto r = test::run("SW_BIN=" + test::sw_bin() + " bash " + script("ablate.sh") + " " + d.path.string() +
                     " --only full,no_such_thing --out " + (d / "out"));
  EXPECT_EQ(r.code, 2) << r.output;
  EXPECT_NE(r.output.find("unknown ablation 'no_such_thing'"), std::string::npos) << r.output;
  r = test::run("SW_BIN=" + test::sw_bin() + " bash " + script("ablate.sh") + " " + (d / "missing"));
  EXPECT_EQ(r.code, 2) << r.output;
  EXPECT_NE(r.output.find("not found"), std::string::npos) << r.output;
}

}  // namespace
}  // namespace sw
