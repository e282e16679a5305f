// DataLoader: deterministic order/content independent of worker count, epoch shuffle, rank sharding,
// corrupt-sample policy.
#include <ATen/Parallel.h>

#include <filesystem>
#include <set>
#include <thread>

#include "core/error.h"
#include "data/loader.h"
#include "io/npz.h"
#include "data_fixtures.h"
#include "test_util.h"

using namespace sw;
using sw::test::TempDir;

namespace {

struct LoaderFixture {
  TempDir d;
  std::shared_ptr<OccDataset> ds;
  LoaderFixture() {
    sw::test::write_tiny_tables(d / "v1.0-synth", 30);  // 18 samples
    for (int f = 0; f < 30; ++f) {
      std::vector<uint8_t> sem(occ::kGridVoxels, occ::kFree);
      sem[f] = 4;
      write_occ3d_labels(occ_path(d / "gts", "scene-0001", "s" + std::to_string(f)), sem, false);
    }
    auto t = std::make_shared<NuScenesTables>(NuScenesTables::load(d.path.string(), "v1.0-synth"));
    DataConfig cfg;
    cfg.dataroot = d.path.string();
    ds = std::make_shared<OccDataset>(t, cfg, TemporalOptions{5, 6}, "all", /*train=*/true);
    ds->options().load_images = false;
  }
};

std::vector<SampleBatch> drain(DataLoader& l, int64_t epoch) {
  l.start_epoch(epoch);
  std::vector<SampleBatch> out;
  while (auto b = l.next()) out.push_back(std::move(*b));
  return out;
}

}  // namespace

TEST(Loader, DeterministicAcrossWorkerCounts) {
  LoaderFixture fx;
  ASSERT_EQ(fx.ds->size(), 18u);
  LoaderOptions o;
  o.batch_size = 4;
  o.shuffle = true;
  o.seed = 3;
  DataLoader serial(fx.ds, o);
  o.num_workers = 3;
  o.prefetch = 1;
  DataLoader threaded(fx.ds, o);
  auto a = drain(serial, 0), b = drain(threaded, 0);
  ASSERT_EQ(a.size(), 5u);  // 18 / 4 -> 4 full + 1 partial
  ASSERT_EQ(b.size(), 5u);
  EXPECT_EQ(a.back().size(), 2);
  std::set<std::string> seen;
  for (size_t i = 0; i < a.size(); ++i) {
    EXPECT_EQ(a[i].tokens, b[i].tokens);
    EXPECT_TRUE(torch::equal(a[i].ego2img, b[i].ego2img));  // same augmentation draws
    EXPECT_TRUE(torch::equal(a[i].occ, b[i].occ));
    for (auto& t : a[i].tokens) seen.insert(t);
  }
  EXPECT_EQ(seen.size(), 18u);
  // another epoch reshuffles; the same epoch replays exactly
  auto c = drain(serial, 1), a2 = drain(serial, 0);
  EXPECT_NE(c[0].tokens, a[0].tokens);
  EXPECT_EQ(a2[0].tokens, a[0].tokens);
  EXPECT_TRUE(torch::equal(a2[0].ego2img, a[0].ego2img));
}

TEST(Loader, RankShardingAndDropLast) {
  LoaderFixture fx;
  LoaderOptions o;
  o.shuffle = true;
  o.seed = 9;
  o.world_size = 4;
  std::multiset<size_t> all;
  for (int r = 0; r < 4; ++r) {
    o.rank = r;
    DataLoader l(fx.ds, o);
    auto idx = l.epoch_indices(2);
    EXPECT_EQ(idx.size(), 5u);  // ceil(18 / 4), padded by wrapping
    all.insert(idx.begin(), idx.end());
  }
  std::set<size_t> distinct(all.begin(), all.end());
  EXPECT_EQ(distinct.size(), 18u);
  EXPECT_EQ(all.size(), 20u);
  o.rank = 0;
  o.world_size = 1;
  o.batch_size = 4;
  o.drop_last = true;
  DataLoader l(fx.ds, o);
  EXPECT_EQ(l.num_batches(), 4u);
  EXPECT_EQ(drain(l, 0).size(), 4u);
}

TEST(Loader, CorruptSamplePolicy) {
  LoaderFixture fx;
  // s22 is the current or a future frame of c = 16..22: 7 of the 18 samples (c = 5..22) cannot load
  sw::test::write_file(occ_path(fx.d / "gts", "scene-0001", "s22"), "garbage");
  LoaderOptions o;
  o.batch_size = 6;
  o.num_workers = 2;
  DataLoader skip(fx.ds, o);
  auto b = drain(skip, 0);
  int64_t n = 0;
  for (auto& x : b) n += x.size();
  EXPECT_EQ(n, 11);
  EXPECT_EQ(skip.skipped(), 7);
  o.skip_corrupt = false;
  DataLoader fail(fx.ds, o);
  fail.start_epoch(0);
  EXPECT_NO_THROW(fail.next());         // c = 5..10
  EXPECT_THROW(fail.next(), DataError);  // c = 11..16 contains c = 16
}

// A loader thread's intra-op thread count is its own: setting it to 1 there leaves the calling thread's alone.
TEST(Loader, IntraOpThreadsAreSetPerThread) {
  const int before = at::get_num_threads();
  at::set_num_threads(3);  // the process-wide setting a new thread starts from (ATen's lazy per-thread init)
  const int main_threads = at::get_num_threads();
  int in_worker = -1, fresh_thread = -1;
  std::thread probe([&] { fresh_thread = at::get_num_threads(); });
  probe.join();
  bool set = false;
  std::thread t([&] {
    set = set_intra_op_threads_of_this_thread(1);
    in_worker = at::get_num_threads();
  });
  t.join();
  const int main_after = at::get_num_threads();
  at::set_num_threads(before);
  if (!set) GTEST_SKIP() << "this LibTorch has no OpenMP runtime";
  EXPECT_EQ(main_threads, 3);
  EXPECT_EQ(fresh_thread, 3);  // without the setting a worker would open 3-thread teams
  EXPECT_EQ(in_worker, 1);
  EXPECT_EQ(main_after, 3);    // the calling thread keeps its own
}
