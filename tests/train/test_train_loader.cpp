// The trainer's data path: DataLoader epochs are deterministic and resumable mid-epoch (start_epoch with a
// first batch hands exactly the batches an uninterrupted epoch hands from there), and the per-epoch cap
// (end batch) ends the epoch early; the workers build the losses' GT point sets (and page-lock batches where CUDA
// can) with exactly the values the training thread would compute.
#include <torch/torch.h>

#include "config/config.h"
#include "data/loader.h"
#include "train/sparse_world_loss.h"
#include "test_util.h"
#include "train_fixtures.h"

namespace sw {
namespace {

std::shared_ptr<const OccDataset> train_dataset() {
  Config c = load_config(std::string(SW_SOURCE_DIR) + "/configs/tiny.yaml",
                         {"data.dataroot=" + test::small_synth_dataset(), "data.train_split=all",
                          "data.source_size=[54,96]", "data.input_size=[32,64]"});
  auto tables = load_tables(c.data);
  TemporalOptions t;
  t.num_frames = static_cast<int>(c.model.num_frames);
  t.num_future = static_cast<int>(c.model.num_future_frames());
  return std::make_shared<const OccDataset>(tables, c.data, t, "all", /*train=*/true);
}

std::vector<SampleBatch> drain(DataLoader& l) {
  std::vector<SampleBatch> out;
  while (auto b = l.next()) out.push_back(std::move(*b));
  return out;
}

void expect_same(const SampleBatch& a, const SampleBatch& b, const std::string& what) {
  EXPECT_EQ(a.tokens, b.tokens) << what;
  EXPECT_TRUE(torch::equal(a.images, b.images)) << what << ": images (augmentation) differ";
  EXPECT_TRUE(torch::equal(a.ego2img, b.ego2img)) << what;
  EXPECT_TRUE(torch::equal(a.occ, b.occ)) << what;
}

TEST(TrainLoader, LossTermsReadInOneCopyEqualPerTermReads) {
  // the trainer reads the step's loss terms once after the update (add_loss_terms) instead of item() per term
  const std::vector<std::pair<std::string, torch::Tensor>> terms{
      {"pts", torch::tensor(0.3f)}, {"cls", torch::tensor(1.7f)}, {"pts", torch::tensor(2.9f)},
      {"traj", torch::tensor(1e-7, torch::kDouble)}};
  std::map<std::string, double> got{{"total", 5.0}}, want{{"total", 5.0}};
  add_loss_terms(terms, 3.0, got);
  for (const auto& [k, v] : terms) want[k] += v.item<double>() / 3.0;
  ASSERT_EQ(got.size(), 4u);
  for (const auto& [k, v] : want) EXPECT_EQ(got.at(k), v) << k;  // the same doubles, bit for bit
  EXPECT_DOUBLE_EQ(got.at("pts"), (double(0.3f) / 3.0) + (double(2.9f) / 3.0));
  add_loss_terms({}, 1.0, got);  // nothing to read: unchanged
  EXPECT_EQ(got.size(), 4u);
}

TEST(TrainLoader, ResumesMidEpochWithIdenticalBatches) {
  auto ds = train_dataset();
  ASSERT_EQ(ds->size(), 4u);
  LoaderOptions o;
  o.batch_size = 1;
  o.shuffle = true;
  o.seed = 7;
  o.num_workers = 2;
  o.prefetch = 1;
  o.drop_last = true;
  DataLoader full(ds, o);
  full.start_epoch(3);
  auto a = drain(full);
  ASSERT_EQ(a.size(), 4u);

  DataLoader resumed(ds, o);  // a fresh loader, as after a restart
  resumed.start_epoch(3, /*first_batch=*/2);
  auto b = drain(resumed);
  ASSERT_EQ(b.size(), 2u);
  expect_same(a[2], b[0], "batch 2");
  expect_same(a[3], b[1], "batch 3");

  resumed.start_epoch(3, 1, /*end_batch=*/3);  // a per-epoch iteration cap
  auto c = drain(resumed);
  ASSERT_EQ(c.size(), 2u);
  expect_same(a[1], c[0], "batch 1");
  expect_same(a[2], c[1], "batch 2");

  // another epoch has another order (the test would be vacuous if the permutation were fixed)
  full.start_epoch(4);
  auto d = drain(full);
  std::vector<std::string> ta, td;
  for (auto& x : a) ta.push_back(x.tokens[0]);
  for (auto& x : d) td.push_back(x.tokens[0]);
  EXPECT_NE(ta, td);
  EXPECT_THROW(resumed.start_epoch(3, 5), Error);
}

TEST(TrainLoader, RankShardsInterleaveTheGlobalBatch) {
  // rank r of W with batch b takes elements r, r + W, ... of the epoch permutation: together the ranks' k-th
  // batches hold exactly the k-th batch of one process with batch W * b
  auto ds = train_dataset();
  LoaderOptions one;
  one.batch_size = 2;
  one.shuffle = true;
  one.seed = 3;
  one.drop_last = true;
  DataLoader l1(ds, one);
  std::vector<std::vector<size_t>> ranks;
  for (int r = 0; r < 2; ++r) {
    LoaderOptions o = one;
    o.batch_size = 1;
    o.rank = r;
    o.world_size = 2;
    ranks.push_back(DataLoader(ds, o).epoch_indices(5));
  }
  const auto global = l1.epoch_indices(5);
  ASSERT_EQ(global.size(), 4u);
  ASSERT_EQ(ranks[0].size(), 2u);
  for (size_t k = 0; k < 2; ++k) {
    EXPECT_EQ(ranks[0][k], global[2 * k]);
    EXPECT_EQ(ranks[1][k], global[2 * k + 1]);
  }
}

void expect_same_points(const OccPoints& a, const OccPoints& b, const std::string& what) {
  EXPECT_TRUE(torch::equal(a.points, b.points)) << what << ": points";
  EXPECT_TRUE(torch::equal(a.labels, b.labels)) << what << ": labels";
  ASSERT_EQ(a.stamps.defined(), b.stamps.defined()) << what;
  if (a.stamps.defined()) EXPECT_TRUE(torch::equal(a.stamps, b.stamps)) << what << ": stamps";
}

TEST(TrainLoader, WorkersBuildTheGtPointSetsTheTrainingThreadWould) {
  auto ds = train_dataset();
  LoaderOptions o;
  o.batch_size = 2;
  o.shuffle = true;
  o.seed = 5;
  o.num_workers = 2;
  DataLoader plain(ds, o);
  o.build_gt_points = true;
  o.pin_memory = true;  // a no-op where CUDA cannot page-lock (this CPU build)
  DataLoader with_gt(ds, o);
  plain.start_epoch(1);
  with_gt.start_epoch(1);
  auto a = drain(plain), b = drain(with_gt);
  ASSERT_EQ(a.size(), 2u);
  ASSERT_EQ(b.size(), 2u);
  const torch::Device cpu(torch::kCPU);
  for (size_t i = 0; i < a.size(); ++i) {
    expect_same(a[i], b[i], "batch " + std::to_string(i));
    EXPECT_TRUE(a[i].gt_stacked.empty());  // not asked for: the trainer's fallback builds them
    ASSERT_EQ(b[i].gt_stacked.size(), 2u);
    ASSERT_EQ(b[i].gt_frames.size(), 2u);
    const BatchGt from_thread = build_batch_gt(a[i], cpu), from_workers = build_batch_gt(b[i], cpu);
    for (int64_t s = 0; s < 2; ++s) {
      const std::string w = "batch " + std::to_string(i) + " sample " + std::to_string(s);
      EXPECT_GT(b[i].gt_stacked[s].points.size(0), 1000) << w;  // the synthetic world is populated
      expect_same_points(from_thread.stacked[s], from_workers.stacked[s], w + " stacked");
      expect_same_points(b[i].gt_stacked[s], stacked_gt(a[i].occ[s], a[i].fut2cur[s], true), w + " stacked (direct)");
      ASSERT_EQ(from_workers.frames[s].size(), static_cast<size_t>(a[i].occ.size(1))) << w;
      for (size_t t = 0; t < from_workers.frames[s].size(); ++t)
        expect_same_points(from_thread.frames[s][t], from_workers.frames[s][t], w + " frame " + std::to_string(t));
    }
    EXPECT_EQ(b[i].images.is_pinned(), can_pin_memory());
    if (can_pin_memory()) {
      EXPECT_TRUE(b[i].occ.is_pinned());
      EXPECT_TRUE(b[i].gt_stacked[0].points.is_pinned());
    }
  }
  // a prebuilt set that does not fit the batch's grids is refused by name, not silently used
  SampleBatch bad = b[0];
  bad.gt_frames[1].pop_back();
  EXPECT_THROW(
      {
        try {
          build_batch_gt(bad, cpu);
        } catch (const Error& e) {
          EXPECT_NE(std::string(e.what()).find("prebuilt GT frames"), std::string::npos) << e.what();
          throw;
        }
      },
      Error);
}

}  // namespace
}  // namespace sw
