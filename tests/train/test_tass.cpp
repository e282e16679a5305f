// Temporal-Aware Self-Scheduling (docs/model.md §7): statistics, assignment, ablations, phases, CSV and CLI.
#include <gtest/gtest.h>
#include <torch/torch.h>

#include <algorithm>
#include <array>
#include <numeric>
#include <random>
#include <sstream>

#include "core/error.h"
#include "losses/loss_options.h"
#include "test_util.h"
#include "config/config.h"
#include "train/checkpoint.h"
#include "models/tass.h"
#include "config/train_config.h"

namespace sw {
namespace {

using Rows = std::vector<std::vector<int64_t>>;

std::vector<int64_t> bucket_sizes(const std::vector<int64_t>& stamps, size_t t) {
  std::vector<int64_t> n(t, 0);
  for (int64_t s : stamps) {
    EXPECT_GE(s, 0);
    EXPECT_LT(s, static_cast<int64_t>(t));
    if (s >= 0 && s < static_cast<int64_t>(t)) ++n[s];
  }
  return n;
}

TEST(TassAssign, HandComputedSixQueries) {
  // capacities 3, 2, 1
  //   q0 [8,1,1] -> F = (.8,.1,.1)   q1 [7,2,1] -> (.7,.2,.1)   q2 [6,3,1] -> (.6,.3,.1)
  //   q3 [5,1,4] -> (.5,.1,.4)       q4 [4,3,3] -> (.4,.3,.3)   q5 [1,3,6] -> (.1,.3,.6)
  // sorted by max proportion (ties by index): q0 .8, q1 .7, q2 .6, q5 .6, q3 .5, q4 .4
  //   q0 -> 0, q1 -> 0, q2 -> 0: bucket 0 full (3). Column 0 removed for q5, q3, q4:
  //     q5 (-,.3,.6) .6;  q3 (-,.1,.4) .4;  q4 (-,.3,.3) .3  -> order q5, q3, q4
  //   q5 -> 2: bucket 2 full (1). Column 2 removed: q3 (-,.1,-) .1;  q4 (-,.3,-) .3 -> order q4, q3
  //   q4 -> 1, q3 -> 1 (bucket 1: 2)
  // q3 wanted stamp 2 (0.4 > 0.1) but q5's more peaked histogram took the only slot.
  const Rows m = {{8, 1, 1}, {7, 2, 1}, {6, 3, 1}, {5, 1, 4}, {4, 3, 3}, {1, 3, 6}};
  EXPECT_EQ(assign_max_proportion(m, {3, 2, 1}), (std::vector<int64_t>{0, 0, 0, 1, 1, 2}));
}

TEST(TassAssign, ReSortAfterABucketFillsDecidesTheOutcome) {
  // capacities 2, 1, 1
  //   q0 [8,1,1] .8   q1 [7,2,1] .7   q2 [6,3,1] .6   q3 [5,4,1] .5   (all prefer stamp 0)
  //   q0 -> 0, q1 -> 0: bucket 0 full. Without column 0: q2 (-,.3,.1) .3, q3 (-,.4,.1) .4
  //   re-sorted: q3 first -> 1 (bucket 1 full), then q2: (-,-,.1) -> 2
  // (without the re-sort q2 would take stamp 1 and q3 stamp 2)
  const Rows m = {{8, 1, 1}, {7, 2, 1}, {6, 3, 1}, {5, 4, 1}};
  EXPECT_EQ(assign_max_proportion(m, {2, 1, 1}), (std::vector<int64_t>{0, 0, 2, 1}));
}

TEST(TassAssign, FirstMaximumAndIndexOrderOnTies) {
  // All rows equal (as after a reset): every key ties, so the queries go in index order and each takes the
  // first non-full column: the manual assignment.
  const Rows ones(10, std::vector<int64_t>(3, 1));
  EXPECT_EQ(assign_max_proportion(ones, {5, 3, 2}), assign_manual({5, 3, 2}));
  // q0 [2,2,1]: first maximum -> 0 even though column 1 ties
  const Rows m = {{2, 2, 1}, {1, 1, 1}};
  EXPECT_EQ(assign_max_proportion(m, {1, 1, 0}), (std::vector<int64_t>{0, 1}));
}

TEST(TassAssign, ZeroCountsAndZeroCapacityStillFillEveryBucketExactly) {
  // q1 has zeros in the free columns when bucket 0 fills: it must still go to a non-full bucket.
  //   keys: q0 [5,0,0] 1.0, q1 [3,0,0] 1.0 -> q0 -> 0 (full); q1: (-,0,0) -> first non-full column 1
  const Rows m = {{5, 0, 0}, {3, 0, 0}};
  EXPECT_EQ(assign_max_proportion(m, {1, 1, 0}), (std::vector<int64_t>{0, 1}));
  EXPECT_EQ(assign_max_proportion(m, {1, 0, 1}), (std::vector<int64_t>{0, 2}));
}

// Straight transcription of the spec's pseudocode (zeroing full columns, M > 0), re-sorted by
// (max desc, index asc): the oracle for random matrices.
std::vector<int64_t> oracle(const Rows& m, const std::vector<int64_t>& cap) {
  const size_t n = m.size(), t = cap.size();
  std::vector<std::vector<float>> f(n, std::vector<float>(t));
  for (size_t q = 0; q < n; ++q) {
    const int64_t s = std::accumulate(m[q].begin(), m[q].end(), int64_t(0));
    for (size_t k = 0; k < t; ++k) f[q][k] = static_cast<float>(m[q][k]) / static_cast<float>(s);
  }
  auto mx = [&](size_t q) { return *std::max_element(f[q].begin(), f[q].end()); };
  std::vector<size_t> list(n);
  std::iota(list.begin(), list.end(), 0);
  auto resort = [&](size_t from) {
    std::sort(list.begin() + from, list.end(), [&](size_t a, size_t b) { return mx(a) != mx(b) ? mx(a) > mx(b) : a < b; });
  };
  resort(0);
  std::vector<int64_t> stamp(n), count(t, 0);
  for (size_t i = 0; i < n; ++i) {
    const size_t q = list[i];
    const size_t ts = std::max_element(f[q].begin(), f[q].end()) - f[q].begin();
    stamp[q] = static_cast<int64_t>(ts);
    if (++count[ts] == cap[ts]) {
      for (size_t j = i + 1; j < n; ++j) f[list[j]][ts] = 0;
      resort(i + 1);
    }
  }
  return stamp;
}

TEST(TassAssign, RandomMatricesMatchTheSpecPseudocodeAndFillEveryBucket) {
  std::mt19937_64 rng(7);
  const std::vector<int64_t> cap = {720, 60, 60, 60, 60, 40, 40};
  for (int trial = 0; trial < 3; ++trial) {
    Rows m(1040, std::vector<int64_t>(7));
    for (auto& row : m) {
      const int64_t peak = static_cast<int64_t>(rng() % 7);
      for (int64_t k = 0; k < 7; ++k) row[k] = 1 + static_cast<int64_t>(rng() % 200) + (k == peak ? 2000 : 0) * (trial > 0);
    }
    const auto stamps = assign_max_proportion(m, cap);
    EXPECT_EQ(bucket_sizes(stamps, 7), cap);
    EXPECT_EQ(stamps, oracle(m, cap));
    // the tensor overload agrees
    torch::Tensor t = torch::empty({1040, 7}, torch::kLong);
    for (int64_t q = 0; q < 1040; ++q)
      for (int64_t k = 0; k < 7; ++k) t[q][k] = m[q][k];
    EXPECT_EQ(assign_max_proportion(t, cap), stamps);
  }
}

TEST(TassAssign, PermutingQueriesPermutesStamps) {
  // Without ties the assignment is equivariant: stamp'(perm[q]) == stamp(q). (With ties the index rule
  // decides, e.g. the all-ones matrix stays in index order whatever the permutation.)
  std::mt19937_64 rng(9);
  const std::vector<int64_t> cap = {100, 40, 30, 30};
  Rows m(200, std::vector<int64_t>(4));
  for (auto& row : m)
    for (auto& x : row) x = 1 + static_cast<int64_t>(rng() % 1000000);
  std::vector<size_t> perm(200);
  std::iota(perm.begin(), perm.end(), 0);
  std::shuffle(perm.begin(), perm.end(), rng);
  Rows pm(200);
  for (size_t q = 0; q < 200; ++q) pm[perm[q]] = m[q];
  const auto a = assign_max_proportion(m, cap), b = assign_max_proportion(pm, cap);
  for (size_t q = 0; q < 200; ++q) EXPECT_EQ(b[perm[q]], a[q]) << "query " << q;
  EXPECT_EQ(bucket_sizes(a, 4), cap);
}

TEST(TassAssign, RejectsBadInput) {
  EXPECT_THROW(assign_max_proportion(Rows{{1, 1}}, {1, 1}), ConfigError);           // capacities sum 2 != 1 row
  EXPECT_THROW(assign_max_proportion(Rows{{1, 1}, {1}}, {1, 1}), DataError);        // ragged
  EXPECT_THROW(assign_max_proportion(Rows{{0, 0}, {1, 1}}, {1, 1}), DataError);     // zero row
  EXPECT_THROW(assign_max_proportion(Rows{{-1, 3}, {1, 1}}, {1, 1}), DataError);    // negative
  EXPECT_THROW(assign_max_proportion(Rows{}, {}), DataError);                       // no rows
  EXPECT_THROW(assign_max_proportion(torch::ones({2, 2}), {1, 1}), Error);          // float counts
}

TEST(TassAblations, ManualAndNone) {
  const auto manual = assign_manual({720, 60, 60, 60, 60, 40, 40});
  ASSERT_EQ(manual.size(), 1040u);
  EXPECT_EQ(manual[0], 0);
  EXPECT_EQ(manual[719], 0);
  EXPECT_EQ(manual[720], 1);
  EXPECT_EQ(manual[779], 1);
  EXPECT_EQ(manual[780], 2);
  EXPECT_EQ(manual[960], 5);
  EXPECT_EQ(manual[1039], 6);
  const auto none = assign_none(1040);
  EXPECT_EQ(none.size(), 1040u);
  EXPECT_TRUE(std::all_of(none.begin(), none.end(), [](int64_t s) { return s == 0; }));
}

TEST(TassStatistics, StaticClassMask) {
  const torch::Tensor l = torch::arange(-1, 19, torch::kLong);
  const torch::Tensor m = static_class_mask(l);
  for (int64_t i = 0; i < l.size(0); ++i) EXPECT_EQ(m[i].item<bool>(), is_static_class(l[i].item<int64_t>())) << i;
  EXPECT_TRUE(is_static_class(0) && is_static_class(1) && is_static_class(11) && is_static_class(16));
  EXPECT_FALSE(is_static_class(2) || is_static_class(10) || is_static_class(17));
}

TEST(TassStatistics, AccumulationAddsStampVectorsOfStaticMatchesOnly) {
  // 3 queries x 2 points, T = 3; start from ones.
  //   q0: point labels 4 (car, moving: ignored), 11 (static) with stamps [1,0,1] -> row 1+[1,0,1] = [2,1,2]
  //   q1: labels 0 and 16, stamps [1,1,0] and [0,1,1]                         -> [2,3,2]
  //   q2: labels 7 and 2 (both moving)                                        -> [1,1,1]
  torch::Tensor counts = tass_initial_counts(3, 3);
  const torch::Tensor labels = torch::tensor({4, 11, 0, 16, 7, 2}, torch::kLong).reshape({3, 2});
  const torch::Tensor stamps =
      torch::tensor({1, 1, 1, 1, 0, 1, 1, 1, 0, 0, 1, 1, 1, 1, 1, 1, 1, 1}, torch::kUInt8).reshape({3, 2, 3});
  tass_accumulate(counts, labels, stamps);
  EXPECT_TRUE(torch::equal(counts, torch::tensor({2, 1, 2, 2, 3, 2, 1, 1, 1}, torch::kLong).reshape({3, 3}))) << counts;
}

TEST(TassStatistics, AccumulateFromMatches) {
  // 2 queries x 2 points (query-major), GT of 3 points: labels [13, 5, 1], stamps [[1,0],[1,1],[0,1]]
  //   pi = [0, 0, 1, 2]: q0 gets GT0 twice -> +[2,0]; q1 gets GT1 (moving, ignored) and GT2 -> +[0,1]
  torch::Tensor counts = tass_initial_counts(2, 2);
  tass_accumulate_matches(counts, torch::tensor({0, 0, 1, 2}, torch::kLong), torch::tensor({13, 5, 1}, torch::kLong),
                          torch::tensor({true, false, true, true, false, true}).reshape({3, 2}));
  EXPECT_TRUE(torch::equal(counts, torch::tensor({3, 1, 1, 2}, torch::kLong).reshape({2, 2}))) << counts;
  EXPECT_THROW(tass_accumulate_matches(counts, torch::tensor({0, 0, 1}, torch::kLong), torch::tensor({13, 5, 1}, torch::kLong),
                                       torch::zeros({3, 2}, torch::kBool)),
               Error);  // 3 points for 2 queries
}

TEST(TassScheduler, ModesResetAndAllReduce) {
  TemporalScheduler s(SchedulingMode::kTass, {2, 1, 1});
  EXPECT_TRUE(torch::equal(s.counts(), torch::ones({4, 3}, torch::kLong)));
  s.counts().copy_(torch::tensor({8, 1, 1, 7, 2, 1, 6, 3, 1, 5, 4, 1}, torch::kLong).reshape({4, 3}));
  EXPECT_EQ(s.assign(), (std::vector<int64_t>{0, 0, 2, 1}));  // the hand-computed case above
  s.reset();
  EXPECT_TRUE(torch::equal(s.counts(), torch::ones({4, 3}, torch::kLong)));

  // Two simulated ranks: the hook adds the other rank's excess (M - 1).
  const torch::Tensor other = torch::tensor({0, 0, 9, 0, 0, 0, 0, 0, 0, 0, 0, 0}, torch::kLong).reshape({4, 3});
  auto hook = [other](torch::Tensor& t) { t.add_(other); };
  TemporalScheduler a(SchedulingMode::kTass, {2, 1, 1}, TassReduce::kAllreduce, hook);
  EXPECT_TRUE(torch::equal(a.assignment_counts(), torch::ones({4, 3}, torch::kLong) + other));
  EXPECT_EQ(a.assign()[0], 2);  // q0 [1,1,10] goes to stamp 2
  EXPECT_TRUE(torch::equal(a.counts(), torch::ones({4, 3}, torch::kLong)));  // the local M is untouched
  TemporalScheduler p(SchedulingMode::kTass, {2, 1, 1}, TassReduce::kPerRank, hook);
  EXPECT_TRUE(torch::equal(p.assignment_counts(), torch::ones({4, 3}, torch::kLong)));

  EXPECT_EQ(TemporalScheduler(SchedulingMode::kManual, {2, 1, 1}).assign(), (std::vector<int64_t>{0, 0, 1, 2}));
  EXPECT_EQ(TemporalScheduler(SchedulingMode::kNone, {2, 1, 1}).assign(), (std::vector<int64_t>{0, 0, 0, 0}));
  EXPECT_THROW(TemporalScheduler(SchedulingMode::kTass, {0, 0, 0}), ConfigError);  // no query to schedule
  TemporalScheduler r(SchedulingMode::kTass, {2, 1, 1});
  const torch::Tensor loaded = torch::tensor({8, 1, 1, 7, 2, 1, 6, 3, 1, 5, 4, 1}, torch::kLong).reshape({4, 3});
  r.set_counts(loaded);
  EXPECT_EQ(r.assign(), (std::vector<int64_t>{0, 0, 2, 1}));
  EXPECT_THROW(r.set_counts(torch::ones({4, 2}, torch::kLong)), Error);
}

TEST(TrainPhaseTest, ReferenceSchedule) {
  // finetune_epoch 5, 64 epochs, F = 6 (docs/model.md §7.4, §8.4)
  for (int64_t e = 0; e < 5; ++e) {
    const TrainPhase p = train_phase(e, 5, 64, 6);
    EXPECT_TRUE(p.pretrain && p.reset_stats && p.assign_every_iteration && !p.install_temporal_mask);
    EXPECT_EQ(p.forecast_steps, 1);
    EXPECT_EQ(p.traj_steps, 1);
    EXPECT_EQ(p.forecast_loss_weight, 0.0);
    EXPECT_EQ(p.stats_decoder_layers, 6);
  }
  // epoch -> (K, K'): 5 -> (1, 2), 6 -> (2, 3), 7 -> (3, 4), 8 -> (4, 5), 9 -> (5, 6), >= 10 -> (6, 6)
  const std::vector<std::array<int64_t, 3>> expect = {{5, 1, 2}, {6, 2, 3}, {7, 3, 4}, {8, 4, 5}, {9, 5, 6}, {10, 6, 6}, {63, 6, 6}};
  for (const auto& [e, k, kp] : expect) {
    const TrainPhase p = train_phase(e, 5, 64, 6);
    EXPECT_FALSE(p.pretrain || p.reset_stats || p.assign_every_iteration) << e;
    EXPECT_TRUE(p.assign_at_epoch_start && p.install_temporal_mask) << e;
    EXPECT_EQ(p.forecast_steps, k) << e;
    EXPECT_EQ(p.traj_steps, kp) << e;
    EXPECT_EQ(p.forecast_loss_weight, 1.0);
    EXPECT_EQ(p.stats_decoder_layers, 1);
    EXPECT_EQ(train_phase(e, 5, 64, 6, /*extra_plan_step=*/false).traj_steps, k);
  }
  EXPECT_THROW(train_phase(64, 5, 64, 6), Error);
  EXPECT_FALSE(train_phase(0, 0, 3, 6).pretrain);  // no pretraining at all
}

TEST(TassCsv, ReadsAndRejectsWithFileAndLine) {
  test::TempDir dir;
  const std::string good = dir / "m.csv";
  test::write_file(good, "8,1,1\n 7 , 2,1\r\n\n6,3,1\n5,4,1\n");
  EXPECT_EQ(read_counts_csv(good), (Rows{{8, 1, 1}, {7, 2, 1}, {6, 3, 1}, {5, 4, 1}}));
  auto message = [&](const std::string& text) {
    const std::string p = dir / "bad.csv";
    test::write_file(p, text);
    try {
      read_counts_csv(p);
    } catch (const DataError& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  EXPECT_NE(message("1,2\n3,x\n").find("bad.csv:2: value 2 'x'"), std::string::npos) << message("1,2\n3,x\n");
  EXPECT_NE(message("1,2\n3,-4\n").find("'-4'"), std::string::npos);
  EXPECT_NE(message("1,2\n3,1.5\n").find("'1.5'"), std::string::npos);
  EXPECT_NE(message("1,2\n\n3\n").find("bad.csv:3: 1 values, but line 1 has 2"), std::string::npos) << message("1,2\n\n3\n");
  EXPECT_NE(message("1,2\n0,0\n").find("bad.csv:2: the counts sum to zero"), std::string::npos);
  EXPECT_NE(message("\n\n").find("has no rows"), std::string::npos);
  EXPECT_NE(message("99999999999999999999,1\n").find("not a non-negative integer"), std::string::npos);
  EXPECT_THROW(read_counts_csv(dir / "missing.csv"), DataError);
  EXPECT_EQ(parse_capacities("720, 60,60"), (std::vector<int64_t>{720, 60, 60}));
  EXPECT_THROW(parse_capacities("720,,60"), ConfigError);
  EXPECT_THROW(parse_capacities("7a"), ConfigError);
}

TEST(TassCli, AssignPrintsOneStampPerLine) {
  SW_REQUIRE_CLI();
  test::TempDir dir;
  const std::string csv = dir / "m.csv";
  test::write_file(csv, "8,1,1\n7,2,1\n6,3,1\n3,4,1\n");
  // q3 = [3,4,1] -> (.375,.5,.125). Keys: q0 .8, q1 .7, q2 .6, q3 .5; q0, q1 -> 0 (bucket 0 full);
  // then q2 (-,.3,.1) .3 and q3 (-,.5,.125) .5: q3 -> 1 (full), q2 -> 2
  auto r = test::run(test::sw_bin() + " tass assign --counts " + csv + " --capacities 2,1,1");
  EXPECT_EQ(r.code, 0) << r.output;
  EXPECT_EQ(r.output, "0\n0\n2\n1\n");

  r = test::run(test::sw_bin() + " tass assign --counts " + csv + " --capacities 2,1,2");
  EXPECT_EQ(r.code, 2) << r.output;
  EXPECT_NE(r.output.find("--capacities sum to 5 but '" + csv + "' has 4 rows"), std::string::npos) << r.output;

  r = test::run(test::sw_bin() + " tass assign --counts " + csv + " --capacities 3,1");
  EXPECT_EQ(r.code, 2) << r.output;
  EXPECT_NE(r.output.find("2 values but"), std::string::npos) << r.output;

  r = test::run(test::sw_bin() + " tass assign --counts " + csv + " --capacities 2,one,1");
  EXPECT_EQ(r.code, 2) << r.output;
  EXPECT_NE(r.output.find("'one'"), std::string::npos) << r.output;

  const std::string bad = dir / "bad.csv";
  test::write_file(bad, "1,1,1\n1,1,z\n");
  r = test::run(test::sw_bin() + " tass assign --counts " + bad + " --capacities 1,1,0");
  EXPECT_EQ(r.code, 1) << r.output;
  EXPECT_NE(r.output.find(bad + ":2: value 3 'z'"), std::string::npos) << r.output;

  r = test::run(test::sw_bin() + " tass assign --counts " + (dir / "nope.csv") + " --capacities 1");
  EXPECT_EQ(r.code, 1) << r.output;
  EXPECT_NE(r.output.find("cannot open counts file"), std::string::npos) << r.output;
}

/// The whitespace-separated fields of the first line of `text` that starts with `prefix` (after spaces).
std::vector<std::string> fields_of_line(const std::string& text, const std::string& prefix) {
  std::istringstream in(text);
  std::string line;
  while (std::getline(in, line)) {
    const size_t b = line.find_first_not_of(' ');
    if (b == std::string::npos || line.compare(b, prefix.size(), prefix) != 0) continue;
    std::istringstream ls(line);
    std::vector<std::string> f;
    std::string w;
    while (ls >> w) f.push_back(w);
    return f;
  }
  return {};
}

TEST(TassShow, SummarisesMatrixAndAssignment) {
  // rows [8,1,1] [7,2,1] [6,3,1] [3,4,1], capacities 2,1,1 -> stamps 0,0,2,1 (as TassCli.AssignPrintsOneStampPerLine)
  const torch::Tensor m = torch::tensor({8, 1, 1, 7, 2, 1, 6, 3, 1, 3, 4, 1}, torch::kLong).reshape({4, 3});
  const std::string s = tass_summary(m, {2, 1, 1}, SchedulingMode::kTass, 2, {0, 1, 2, 1});
  EXPECT_NE(s.find("4 queries x 3 stamps, total 38 (26 accumulated over the initial ones)"), std::string::npos) << s;
  // stamp capacity column_total accumulated argmax_queries assigned assigned_own_argmax
  using F = std::vector<std::string>;
  EXPECT_EQ(fields_of_line(s, "0 "), (F{"0", "2", "24", "20", "3", "2", "2"})) << s;
  EXPECT_EQ(fields_of_line(s, "1 "), (F{"1", "1", "10", "6", "1", "1", "1"})) << s;
  EXPECT_EQ(fields_of_line(s, "2 "), (F{"2", "1", "4", "0", "0", "1", "0"})) << s;
  EXPECT_NE(s.find("assignment (tass): stamp counts [2, 1, 1]"), std::string::npos) << s;
  // stored stamps 0,1,2,1 vs recomputed 0,0,2,1: one differs
  EXPECT_NE(s.find("1 of 4 queries differ"), std::string::npos) << s;
  EXPECT_NE(s.find("first 2 rows"), std::string::npos) << s;
  EXPECT_NE(s.find("  0: [8, 1, 1] -> 0, 0 (0)\n"), std::string::npos) << s;
  EXPECT_NE(s.find("  1: [7, 2, 1] -> 0, 0 (1)\n"), std::string::npos) << s;
  EXPECT_EQ(s.find("  2: ["), std::string::npos) << s;
  // the ablation modes assign without M
  EXPECT_NE(tass_summary(m, {2, 1, 1}, SchedulingMode::kManual, 0).find("assignment (manual): stamp counts [2, 1, 1]"), std::string::npos);
  EXPECT_NE(tass_summary(m, {2, 1, 1}, SchedulingMode::kNone, 0).find("assignment (none): stamp counts [4, 0, 0]"), std::string::npos);
  EXPECT_THROW(tass_summary(m, {2, 2}, SchedulingMode::kTass), Error);
  EXPECT_THROW(tass_summary(m.to(torch::kFloat), {2, 1, 1}, SchedulingMode::kTass), Error);
}

TEST(TassCli, ShowReadsATrainingCheckpoint) {
  SW_REQUIRE_CLI();
  // capacities [96, 16, 16, 16, 16, 8, 8] (the tiny config's future queries); M = ones except rows 100..115 with 50
  // in column 3
  test::TempDir dir;
  const Config cfg = load_config(std::string(SW_SOURCE_DIR) + "/configs/tiny.yaml", {"model.num_query=96"});
  torch::Tensor m = torch::ones({176, 7}, torch::kLong);
  m.narrow(0, 100, 16).select(1, 3).fill_(50);
  const auto manual = assign_manual({96, 16, 16, 16, 16, 8, 8});
  CheckpointWriter w;
  w.put("meta/config_yaml", to_yaml(cfg));
  w.put("meta/tass_counts", m);
  w.put("meta/stamps", stamps_tensor(manual));
  const std::string ckpt = dir / "c.pt";
  w.commit(ckpt);
  auto r = test::run(test::sw_bin() + " tass show --checkpoint " + ckpt + " --rows 101");
  ASSERT_EQ(r.code, 0) << r.output;
  // rows 100..115 (max proportion 50/56) fill bucket 3 first; the all-ones rows then go by index:
  // 0..95 -> 0, 96..99 and 116..127 -> 1, 128..143 -> 2, 144..159 -> 4, 160..167 -> 5, 168..175 -> 6
  EXPECT_NE(r.output.find("176 queries x 7 stamps, total 2016 (784 accumulated"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("stamp counts [96, 16, 16, 16, 16, 8, 8]"), std::string::npos) << r.output;
  using F = std::vector<std::string>;
  EXPECT_EQ(fields_of_line(r.output, "0 "), (F{"0", "96", "176", "0", "160", "96", "96"})) << r.output;
  EXPECT_EQ(fields_of_line(r.output, "3 "), (F{"3", "16", "960", "784", "16", "16", "16"})) << r.output;
  // stored (manual) vs recomputed: 100..111 (1 vs 3), 112..115 (2 vs 3), 116..127 (2 vs 1), 128..143 (3 vs 2)
  EXPECT_NE(r.output.find("44 of 176 queries differ"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("  99: [1, 1, 1, 1, 1, 1, 1] -> 0, 1 (1)\n"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("  100: [1, 1, 1, 50, 1, 1, 1] -> 3, 3 (1)\n"), std::string::npos) << r.output;

  r = test::run(test::sw_bin() + " tass show --checkpoint " + (dir / "missing.pt"));
  EXPECT_NE(r.code, 0) << r.output;
  EXPECT_NE(r.output.find("missing.pt"), std::string::npos) << r.output;
}

TEST(LossOptions, FilledFromTrainLossConfig) {
  // train.loss defaults equal the loss library's defaults (docs/model.md §6.1), and every key is carried over
  LossConfig c;
  const PointSetLossOptions d = loss_options_from(c), ref;
  EXPECT_EQ(d.chamfer, ref.chamfer);
  EXPECT_EQ(d.pts_beta, ref.pts_beta);
  EXPECT_EQ(d.pts_weight, ref.pts_weight);
  EXPECT_EQ(d.cls_weight, ref.cls_weight);
  EXPECT_EQ(d.focal_gamma, ref.focal_gamma);
  EXPECT_EQ(d.focal_alpha, ref.focal_alpha);
  EXPECT_EQ(d.empty_dist_thr, ref.empty_dist_thr);
  EXPECT_EQ(d.empty_weight, ref.empty_weight);
  EXPECT_EQ(d.cls_weights, ref.cls_weights);
  EXPECT_EQ(d.half_weight_labels, ref.half_weight_labels);
  EXPECT_EQ(d.half_weight, ref.half_weight);
  EXPECT_EQ(d.nn.chunk(), ref.nn.chunk());
  c.chamfer = PointLoss::kSquaredL2;
  c.empty_weight = 5;
  c.half_weight_labels = {4, 15};
  c.half_weight = 2.0;
  c.nn_chunk = 128;
  const PointSetLossOptions o = loss_options_from(c);
  EXPECT_EQ(o.chamfer, PointLoss::kSquaredL2);
  EXPECT_EQ(o.empty_weight, 5.0);
  EXPECT_EQ(o.half_weight_labels, (std::vector<int64_t>{4, 15}));
  EXPECT_EQ(o.half_weight, 2.0);
  EXPECT_EQ(o.nn.chunk(), 128);
}

}  // namespace
}  // namespace sw
