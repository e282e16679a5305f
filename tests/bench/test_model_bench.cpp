#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <iterator>

#include "config/config.h"
#include "bench/model_bench.h"

namespace sw {
namespace {

Config tiny_config() {
  return load_config(std::string(SW_SOURCE_DIR) + "/configs/tiny.yaml",
                     {"model.num_layers=2", "model.num_refines=[1,2]", "data.input_size=[64,128]"});
}

TEST(ModelBench, CpuRunsEveryVariantSideBySide) {
  ModelBenchOptions o;
  o.device = "cpu";
  o.steps = 1;
  o.warmup = 1;
  ModelBenchReport r = run_infer_bench(tiny_config(), o);
  ASSERT_EQ(r.rows.size(), infer_bench_variants("cpu").size());
  for (const auto& row : r.rows) {
    EXPECT_GT(row.mean_ms, 0) << row.name;
    EXPECT_NEAR(row.fps, 1000.0 / row.mean_ms, 1e-9) << row.name;
    EXPECT_FALSE(row.cuda_kernels);
    EXPECT_EQ(row.precision, "fp32");
  }
  EXPECT_TRUE(r.rows[1].streaming);
  EXPECT_FALSE(r.rows[0].caching_cpu_allocator);
  EXPECT_TRUE(r.rows[2].caching_cpu_allocator);
  EXPECT_NE(r.json().find("\"rows\": [{\"name\": \"c10-allocator/full\""), std::string::npos);
  EXPECT_NE(r.table().find("| caching-allocator/streaming |"), std::string::npos);
}

TEST(ModelBench, ProfileWritesTheOperatorTableOfEachVariant) {
  const auto dir = std::filesystem::temp_directory_path() / ("sw_bench_profile_" + std::to_string(::getpid()));
  std::filesystem::remove_all(dir);
  ModelBenchOptions o;
  o.device = "cpu";
  o.steps = 1;
  o.warmup = 0;
  o.variants = {"caching-allocator/streaming"};
  o.profile_dir = dir.string();
  o.profile_iters = 2;
  ModelBenchReport r = run_infer_bench(tiny_config(), o);
  ASSERT_EQ(r.rows.size(), 1u);
  EXPECT_GT(r.rows[0].profile_wall_ms, 0.0);
  EXPECT_EQ(r.rows[0].profile_busy_ms, 0.0);  // no device on the CPU
  std::ifstream f(dir / "caching-allocator_streaming.md");
  ASSERT_TRUE(f.good());
  const std::string md((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
  EXPECT_NE(md.find("2 profiled calls"), std::string::npos) << md;
  EXPECT_NE(md.find("| CPU operator (inclusive) |"), std::string::npos) << md;
  EXPECT_NE(md.find("| aten::"), std::string::npos) << md;  // LibTorch operators, 30 rows at most
  int64_t rows = 0;
  for (size_t at = md.find("\n| aten::"); at != std::string::npos; at = md.find("\n| aten::", at + 1)) ++rows;
  EXPECT_GE(rows, 10) << md;
  EXPECT_LE(rows, 30) << md;
  EXPECT_NE(r.json().find("\"profile_wall_ms\": "), std::string::npos);
  std::filesystem::remove_all(dir);
}

TEST(ModelBench, RejectsUnknownVariantAndDevice) {
  ModelBenchOptions o;
  o.device = "cpu";
  o.variants = {"warp-speed"};
  EXPECT_THROW(run_infer_bench(tiny_config(), o), ConfigError);
  o.variants.clear();
  o.device = "tpu";
  EXPECT_THROW(run_infer_bench(tiny_config(), o), ConfigError);
}

TEST(TrainBench, CpuRunsEveryVariantAndPhaseSideBySide) {
  ModelBenchOptions o;
  o.device = "cpu";
  o.steps = 1;
  o.warmup = 0;
  ModelBenchReport r = run_train_bench(tiny_config(), o);
  EXPECT_EQ(r.mode, "train");
  ASSERT_EQ(r.rows.size(), 2 * train_bench_variants("cpu").size());  // variant x {pretrain, finetune}
  for (size_t i = 0; i < r.rows.size(); ++i) {
    EXPECT_EQ(r.rows[i].phase, i % 2 == 0 ? "pretrain" : "finetune");
    EXPECT_GT(r.rows[i].mean_ms, 0) << r.rows[i].name;
    EXPECT_NEAR(r.rows[i].fps, 1000.0 / r.rows[i].mean_ms, 1e-9);
  }
  EXPECT_EQ(r.rows[0].name, "c10-allocator/fp32 pretrain");
  EXPECT_FALSE(r.rows[0].caching_cpu_allocator);
  EXPECT_TRUE(r.rows[2].caching_cpu_allocator);
  EXPECT_NE(r.json().find("{\"mode\": \"train\""), std::string::npos);
  EXPECT_NE(r.table().find("samples/s"), std::string::npos);
  // speed-ups compare rows of one phase: each phase's first row is 1.00x
  const std::string table = r.table();
  const size_t row = table.find("| c10-allocator/fp32 finetune |");
  ASSERT_NE(row, std::string::npos);
  EXPECT_NE(table.substr(row, table.find('\n', row) - row).find("| 1.00x |"), std::string::npos) << table;
}

TEST(TrainBench, RejectsUnknownVariantAndPhase) {
  ModelBenchOptions o;
  o.device = "cpu";
  o.variants = {"fast/bf16"};  // a CUDA variant
  EXPECT_THROW(run_train_bench(tiny_config(), o), ConfigError);
  o.variants.clear();
  o.phase = "warmup";
  EXPECT_THROW(run_train_bench(tiny_config(), o), ConfigError);
}

}  // namespace
}  // namespace sw
