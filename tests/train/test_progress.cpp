#include "train/progress.h"

#include <csignal>

#include "test_util.h"
#include "train/stop_signal.h"

namespace sw {
namespace {

TEST(Progress, FormatsDurations) {
  EXPECT_EQ(Progress::format_duration(5.2), "5s");
  EXPECT_EQ(Progress::format_duration(125), "2m05s");
  EXPECT_EQ(Progress::format_duration(3723), "1h02m03s");
  EXPECT_EQ(Progress::format_duration(-1), "?");
}

TEST(Progress, GivesTheEtaOfTheEpochAndOfTheRun) {
  Progress p("epoch 2/3", 10, 1, /*enabled=*/false);
  // 5 of 10 iterations in 10 s: 0.5 it/s, 5 left in the epoch, 20 more in the third epoch
  EXPECT_EQ(p.status(5, 10.0, {}), "epoch 2/3 5/10 0.50 it/s ETA 10s");
  p.set_after(20);
  EXPECT_EQ(p.status(5, 10.0, {{"loss", 1.5}}), "epoch 2/3 5/10 0.50 it/s ETA 10s, run ETA 50s loss=1.5");
  // a resumed epoch: the 4 iterations done before do not count towards the rate (1 in 10 s)
  p.set_start(4);
  EXPECT_EQ(p.status(5, 10.0, {}), "epoch 2/3 5/10 0.10 it/s ETA 50s, run ETA 4m10s");
  // the last epoch: the run ends with it
  Progress last("epoch 3/3", 10, 1, false);
  last.set_after(0);
  EXPECT_EQ(last.status(5, 10.0, {}), "epoch 3/3 5/10 0.50 it/s ETA 10s, run ETA 10s");
}

TEST(StopSignal, FirstSignalOnlyRequestsAStop) {
  reset_stop_request();
  install_stop_handlers();
  EXPECT_FALSE(stop_requested());
  std::raise(SIGTERM);  // handled: the process keeps running
  EXPECT_TRUE(stop_requested());
  EXPECT_EQ(stop_signal(), SIGTERM);
  reset_stop_request();
  std::signal(SIGTERM, SIG_DFL);
  std::signal(SIGINT, SIG_DFL);
}

}  // namespace
}  // namespace sw
