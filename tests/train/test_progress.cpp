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
