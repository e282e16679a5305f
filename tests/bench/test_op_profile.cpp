// LibTorch's profiler behind `bench --profile` (bench/op_profile.h): counts and tables of a known workload.
#include <gtest/gtest.h>
#include <torch/torch.h>

#include <filesystem>

#include "core/error.h"
#include "bench/op_profile.h"

namespace {

TEST(OpProfile, CountsTheOperatorsOfAKnownWorkload) {
  ASSERT_TRUE(sw::op_profiler_compiled()) << "the CMake check SW_HAVE_TORCH_PROFILER failed for this LibTorch";
  const auto a = torch::randn({64, 64}), b = torch::randn({64, 64});
  int calls = 0;
  const sw::ProfileSummary s = sw::profile_calls(
      [&] {
        ++calls;
        torch::Tensor x = a;
        for (int i = 0; i < 4; ++i) x = torch::mm(x, b);
        (void)x.sum().item<float>();
      },
      3, /*cuda=*/false);
  EXPECT_EQ(calls, 3);
  EXPECT_EQ(s.iterations, 3);
  EXPECT_GT(s.wall_ms_per_iter, 0.0);
  EXPECT_EQ(s.device_events, 0);  // a CPU workload
  EXPECT_EQ(s.device_busy_ms_per_iter, 0.0);
  int64_t mm = -1, sum = -1;
  for (const auto& r : s.rows) {
    EXPECT_FALSE(r.device) << r.name;
    EXPECT_GE(r.total_us, 0.0);
    if (r.name == "aten::mm") mm = r.calls;
    if (r.name == "aten::sum") sum = r.calls;
  }
  EXPECT_EQ(mm, 12);  // 4 per call, 3 calls
  EXPECT_GE(sum, 3);  // x.sum() records aten::sum twice in 1.13 (the overload dispatches to the dim form)
  for (size_t i = 1; i < s.rows.size(); ++i) EXPECT_GE(s.rows[i - 1].total_us, s.rows[i].total_us);
  const std::string t = s.table(5);
  EXPECT_NE(t.find("3 profiled calls"), std::string::npos) << t;
  EXPECT_NE(t.find("| CPU operator (inclusive) |"), std::string::npos) << t;
  EXPECT_EQ(t.find("| device kernel"), std::string::npos) << t;  // no device rows, no device table
  // a requested trace is either written or its failure reported (Debian's 1.13 has no Kineto to save one)
  const auto trace = std::filesystem::temp_directory_path() / "sw_op_profile_trace.json";
  std::filesystem::remove(trace);
  const sw::ProfileSummary st = sw::profile_calls([&] { (void)torch::mm(a, b).sum().item<float>(); }, 1, false,
                                                  trace.string());
  EXPECT_NE(std::filesystem::exists(trace), !st.trace_error.empty()) << st.trace_error;
  EXPECT_EQ(st.trace_error.find('\n'), std::string::npos);
  std::filesystem::remove(trace);
  // the profiler is off again afterwards, and a throwing call leaves it off too
  EXPECT_THROW(sw::profile_calls([] { SW_THROW(sw::Error, "boom"); }, 1, false), sw::Error);
  EXPECT_NO_THROW(sw::profile_calls([] {}, 1, false));
  EXPECT_THROW(sw::profile_calls([] {}, 0, false), sw::Error);
}

}  // namespace
