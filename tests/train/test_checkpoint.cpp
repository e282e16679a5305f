#include "train/checkpoint.h"

#include <torch/nn/modules/linear.h>
#include <torch/optim/adamw.h>

#include <cmath>

#include "core/error.h"
#include "test_util.h"
#include "train/lr_schedule.h"

namespace sw {
namespace {

TEST(LrSchedule, MatchesMmcvCosineWithLinearWarmup) {
  LrScheduleOptions o;  // 2e-4, min ratio 1e-3, 64 epochs, 500 warm-up iters from 1/3
  // epoch 0, iteration 0: cosine at e=0 is lr0; warm-up factor 1 - (1 - 0)(2/3) = 1/3
  EXPECT_NEAR(scheduled_lr(o, 0, 0), 2e-4 / 3.0, 1e-15);
  // halfway through warm-up: 1 - 0.5 * 2/3 = 2/3
  EXPECT_NEAR(scheduled_lr(o, 0, 250), 2e-4 * 2.0 / 3.0, 1e-15);
  EXPECT_NEAR(scheduled_lr(o, 0, 500), 2e-4, 1e-15);
  // epoch 32 of 64: lr_min + (lr0 - lr_min)/2 with lr_min = 2e-7
  EXPECT_NEAR(scheduled_lr(o, 32, 100000), 2e-7 + 0.5 * (2e-4 - 2e-7), 1e-15);
  // epoch 64 (past the end) reaches lr_min
  EXPECT_NEAR(scheduled_lr(o, 64, 100000), 2e-7, 1e-15);
  o.warmup_iters = 0;
  EXPECT_NEAR(scheduled_lr(o, 0, 0), 2e-4, 1e-15);
}

struct Net : torch::nn::Module {
  Net() {
    fc = register_module("fc", torch::nn::Linear(3, 2));
    register_buffer("counts", torch::ones({4}, torch::kLong));
  }
  torch::nn::Linear fc{nullptr};
};

TEST(Checkpoint, RoundTripsModelOptimiserAndMeta) {
  test::TempDir d;
  torch::manual_seed(1);
  Net a;
  torch::optim::AdamW opt(a.parameters(), torch::optim::AdamWOptions(1e-2));
  auto loss = a.fc->forward(torch::randn({5, 3})).pow(2).sum();
  loss.backward();
  opt.step();
  a.named_buffers()["counts"].fill_(7);

  CheckpointWriter w;
  w.put_module("model/", a);
  w.put_optimizer("optim", opt);
  w.put("meta/epoch", int64_t{3});
  w.put("meta/lr", 0.125);
  w.put("meta/config_yaml", std::string("model:\n  num_layers: 6\n"));
  w.commit(d / "ck/epoch_3.pt");

  torch::manual_seed(2);
  Net b;
  torch::optim::AdamW opt_b(b.parameters(), torch::optim::AdamWOptions(1e-2));
  CheckpointReader r(d / "ck/epoch_3.pt");
  r.load_module("model/", b);
  r.load_optimizer("optim", opt_b);
  EXPECT_TRUE(torch::equal(a.fc->weight, b.fc->weight));
  EXPECT_TRUE(torch::equal(b.named_buffers()["counts"], torch::full({4}, 7, torch::kLong)));
  EXPECT_EQ(r.integer("meta/epoch"), 3);
  EXPECT_DOUBLE_EQ(r.real("meta/lr"), 0.125);
  EXPECT_EQ(r.text("meta/config_yaml"), "model:\n  num_layers: 6\n");
  EXPECT_FALSE(r.has("meta/absent"));
  // the restored optimiser continues exactly like the original
  auto x = torch::randn({5, 3});
  opt.zero_grad();
  opt_b.zero_grad();
  a.fc->forward(x).pow(2).sum().backward();
  b.fc->forward(x).pow(2).sum().backward();
  opt.step();
  opt_b.step();
  EXPECT_TRUE(torch::equal(a.fc->weight, b.fc->weight));
}

TEST(Checkpoint, StrictLoadListsMismatches) {
  test::TempDir d;
  Net a;
  CheckpointWriter w;
  w.put("model/fc.weight", torch::zeros({5, 5}));
  w.commit(d / "bad.pt");
  CheckpointReader r(d / "bad.pt");
  try {
    r.load_module("model/", a);
    FAIL() << "expected a mismatch error";
  } catch (const DataError& e) {
    std::string msg = e.what();
    EXPECT_NE(msg.find("fc.weight: checkpoint shape [5, 5] vs model [2, 3]"), std::string::npos) << msg;
    EXPECT_NE(msg.find("missing fc.bias"), std::string::npos) << msg;
    EXPECT_NE(msg.find("missing counts"), std::string::npos) << msg;
  }
}

TEST(Checkpoint, MissingOrCorruptFileIsAClearError) {
  test::TempDir d;
  EXPECT_THROW(CheckpointReader(d / "nope.pt"), DataError);
  test::write_file(d / "junk.pt", "this is not a zip archive");
  try {
    CheckpointReader r(d / "junk.pt");
    FAIL();
  } catch (const DataError& e) {
    EXPECT_NE(std::string(e.what()).find("junk.pt"), std::string::npos);
  }
}

TEST(Checkpoint, FailedCommitLeavesTheOldFileIntact) {
  test::TempDir d;
  CheckpointWriter good;
  good.put("meta/epoch", int64_t{1});
  good.commit(d / "c.pt");
  // a target whose folder cannot be created (a file is in the way) fails without touching c.pt
  test::write_file(d / "blocker", "x");
  CheckpointWriter w;
  w.put("meta/epoch", int64_t{2});
  EXPECT_ANY_THROW(w.commit(d / "blocker/c.pt"));
  CheckpointReader r(d / "c.pt");
  EXPECT_EQ(r.integer("meta/epoch"), 1);
  for (const auto& e : test::fs::directory_iterator(d.path))
    EXPECT_EQ(e.path().string().find(".tmp."), std::string::npos) << "temporary file left behind: " << e.path();
}

void write_epoch(const CheckpointManager& m, int64_t epoch) {
  CheckpointWriter w;
  w.put("meta/epoch", epoch);
  w.commit(m.epoch_path(epoch));
}

TEST(CheckpointManager, KeepsLastKAndFindsLatest) {
  test::TempDir d;
  CheckpointManager m(d / "ckpt", 2);
  EXPECT_EQ(m.latest(), "");
  for (int64_t e = 1; e <= 10; ++e) {
    write_epoch(m, e);
    m.on_saved(e);
  }
  EXPECT_FALSE(test::fs::exists(m.epoch_path(8)));
  EXPECT_TRUE(test::fs::exists(m.epoch_path(9)));
  EXPECT_EQ(m.latest(), m.epoch_path(10));  // numeric, not lexicographic order
  EXPECT_EQ(m.epoch_path(10), d / "ckpt/epoch_10.pt");
  EXPECT_FALSE(test::fs::exists(d / "ckpt/latest.txt"));
}

// latest.pt names the newest checkpoint written, loads as it, and is replaced without temporary files left over.
TEST(CheckpointManager, LatestPtNamesTheNewestCheckpoint) {
  test::TempDir d;
  CheckpointManager m(d / "ckpt", 2);
  for (int64_t e = 1; e <= 3; ++e) {
    write_epoch(m, e);
    m.on_saved(e);
    ASSERT_TRUE(test::fs::exists(m.latest_path())) << "after epoch " << e;
    EXPECT_EQ(CheckpointReader(m.latest_path()).integer("meta/epoch"), e);
    EXPECT_TRUE(test::fs::equivalent(m.latest_path(), m.epoch_path(e)));
  }
  EXPECT_EQ(m.latest_path(), d / "ckpt/latest.pt");
  if (test::fs::is_symlink(m.latest_path()))  // relative, so the run folder can be moved
    EXPECT_EQ(test::fs::read_symlink(m.latest_path()).string(), "epoch_3.pt");
  for (const auto& e : test::fs::directory_iterator(d / "ckpt"))
    EXPECT_EQ(e.path().string().find(".tmp"), std::string::npos) << "temporary file left behind: " << e.path();
  // a run resumed from an older checkpoint: latest.pt, not the highest number, is the newest
  CheckpointManager m3(d / "ckpt", 3);
  write_epoch(m3, 1);
  m3.on_saved(1);
  write_epoch(m3, 2);
  m3.on_saved(2);
  EXPECT_TRUE(test::fs::exists(m3.epoch_path(3)));
  EXPECT_EQ(m3.latest(), m3.epoch_path(2));
  // pruning never removes the checkpoint just written, whatever its number
  CheckpointManager m1(d / "ckpt", 1);
  write_epoch(m1, 1);
  m1.on_saved(1);
  EXPECT_TRUE(test::fs::exists(m1.epoch_path(1)));
  EXPECT_FALSE(test::fs::exists(m1.epoch_path(2)));
  EXPECT_FALSE(test::fs::exists(m1.epoch_path(3)));
  EXPECT_EQ(m1.latest(), m1.epoch_path(1));
}

// Run folders written before latest.pt (0-based epoch_0.pt ... and latest.txt) still resume from their newest file,
// and continue into the same folder.
TEST(CheckpointManager, FoldersOfZeroBasedNamesStillResume) {
  test::TempDir d;
  CheckpointManager m(d / "ckpt", 3);
  write_epoch(m, 0);
  EXPECT_EQ(m.latest(), m.epoch_path(0));
  write_epoch(m, 1);
  test::write_file(d / "ckpt/latest.txt", "epoch_1.pt\n");
  EXPECT_EQ(m.latest(), m.epoch_path(1));
  EXPECT_EQ(CheckpointReader(m.latest()).integer("meta/epoch"), 1);
  write_epoch(m, 3);  // the next epoch after a resume, named 1-based
  m.on_saved(3);
  EXPECT_EQ(m.latest(), m.epoch_path(3));
  EXPECT_FALSE(test::fs::exists(d / "ckpt/latest.txt"));
  EXPECT_TRUE(test::fs::exists(m.epoch_path(0)));  // 3 kept
}

TEST(CheckpointManager, BestFollowsTheMetricAndOutlivesPruning) {
  test::TempDir d;
  CheckpointManager m(d / "ckpt", 1);
  EXPECT_FALSE(m.best().has_value());
  write_epoch(m, 1);
  m.on_saved(1);
  EXPECT_TRUE(m.update_best(1, "miou/avg", 0.10, true));  // nothing recorded yet
  write_epoch(m, 2);
  m.on_saved(2);
  EXPECT_FALSE(test::fs::exists(m.epoch_path(1)));  // pruned, best.pt keeps its content
  EXPECT_FALSE(m.update_best(2, "miou/avg", 0.05, true));
  EXPECT_FALSE(m.update_best(2, "miou/avg", 0.10, true));  // a tie keeps the earlier one
  EXPECT_FALSE(m.update_best(2, "miou/avg", std::nan(""), true));
  EXPECT_EQ(CheckpointReader(m.best_path()).integer("meta/epoch"), 1);
  auto b = m.best();
  ASSERT_TRUE(b.has_value());
  EXPECT_EQ(b->metric, "miou/avg");
  EXPECT_DOUBLE_EQ(b->value, 0.10);
  EXPECT_TRUE(b->higher_is_better);
  EXPECT_EQ(b->epoch, 1);
  write_epoch(m, 3);
  m.on_saved(3);
  EXPECT_TRUE(m.update_best(3, "miou/avg", 0.25, true));
  EXPECT_EQ(CheckpointReader(m.best_path()).integer("meta/epoch"), 3);
  EXPECT_EQ(m.best()->epoch, 3);
  // lower is better for an error; another metric starts over
  EXPECT_TRUE(m.update_best(3, "plan/l2_stp3/3s", 2.5, false));
  write_epoch(m, 4);
  m.on_saved(4);
  EXPECT_FALSE(m.update_best(4, "plan/l2_stp3/3s", 2.6, false));
  EXPECT_TRUE(m.update_best(4, "plan/l2_stp3/3s", 2.4, false));
  EXPECT_EQ(CheckpointReader(m.best_path()).integer("meta/epoch"), 4);
  EXPECT_NE(test::read_file(d / "ckpt/best.json").find("\"checkpoint\": \"epoch_4.pt\""), std::string::npos)
      << test::read_file(d / "ckpt/best.json");
}

}  // namespace
}  // namespace sw
