#include "io/tensorboard.h"

#include "core/error.h"
#include "test_util.h"

namespace sw {
namespace {

TEST(TensorBoard, Crc32cKnownVectors) {
  // RFC 3720 / iSCSI check value of "123456789"
  EXPECT_EQ(crc32c("123456789", 9), 0xE3069283u);
  // 32 bytes of zeros (RFC 3720 B.4)
  std::string zeros(32, '\0');
  EXPECT_EQ(crc32c(zeros.data(), zeros.size()), 0x8A9136AAu);
}

TEST(TensorBoard, ScalarsRoundTripWithValidFraming) {
  test::TempDir d;
  std::string path;
  {
    TensorBoardWriter w(d / "tb");
    w.add_scalar("train/loss/total", 1.5, 10);
    w.add_scalar("val/miou/1s", 0.25, 20);
    path = w.path();
  }
  EXPECT_NE(path.find("events.out.tfevents."), std::string::npos);
  auto ev = read_scalar_events(path);
  ASSERT_EQ(ev.size(), 2u);  // the file_version event carries no summary
  EXPECT_EQ(ev[0].tag, "train/loss/total");
  EXPECT_FLOAT_EQ(ev[0].value, 1.5f);
  EXPECT_EQ(ev[0].step, 10);
  EXPECT_EQ(ev[1].tag, "val/miou/1s");
  EXPECT_EQ(ev[1].step, 20);
  // flipping one payload byte is detected by the CRC
  std::string bytes = test::read_file(path);
  bytes[bytes.size() - 8] ^= 0x40;
  test::write_file(d / "corrupt", bytes);
  EXPECT_THROW(read_scalar_events(d / "corrupt"), DataError);
}

}  // namespace
}  // namespace sw
