// The image formats of io/ (io/jpeg.h, io/png.h): round trips and the errors on damaged files.
#include <gtest/gtest.h>

#include <cstdlib>

#include "core/error.h"
#include "io/jpeg.h"
#include "io/png.h"

namespace sw {
namespace {

std::vector<uint8_t> gradient(int w, int h) {
  std::vector<uint8_t> rgb(size_t(w) * h * 3);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      uint8_t* p = &rgb[(size_t(y) * w + x) * 3];
      p[0] = uint8_t(x * 5), p[1] = uint8_t(y * 7), p[2] = uint8_t((x + y) * 3);  // smooth: no wrap-around
    }
  return rgb;
}

TEST(IoImages, JpegRoundTripRgbAndBgrAndWindowedRows) {
  const int w = 48, h = 32;
  const auto rgb = gradient(w, h);
  JpegEncodeOptions o;
  o.quality = 95;
  const std::string bytes = encode_jpeg(rgb.data(), w, h, o);
  ASSERT_EQ(uint8_t(bytes[0]), 0xff);
  ASSERT_EQ(uint8_t(bytes[1]), 0xd8);
  const JpegRows full = decode_jpeg(bytes, "gradient.jpg");
  ASSERT_EQ(full.width, w);
  ASSERT_EQ(full.height, h);
  double err = 0;
  for (size_t i = 0; i < rgb.size(); ++i) err += std::abs(int(full.data[i]) - int(rgb[i]));
  EXPECT_LT(err / rgb.size(), 3.0);
  // BGR is the same decode with the channels swapped
  const JpegRows bgr = decode_jpeg(bytes, "gradient.jpg", /*bgr=*/true);
  for (size_t i = 0; i < rgb.size(); i += 3) {
    ASSERT_EQ(bgr.data[i], full.data[i + 2]);
    ASSERT_EQ(bgr.data[i + 2], full.data[i]);
  }
  // rows [10, 20) of a windowed decode equal those rows of the full decode
  JpegRows part;
  std::string msg;
  int fw = 0, fh = 0;
  ASSERT_TRUE(decode_jpeg_rows(bytes, part, msg, false, 10, 20, &fw, &fh)) << msg;
  EXPECT_EQ(fw, w);
  EXPECT_EQ(fh, h);
  ASSERT_EQ(part.height, 10);
  EXPECT_TRUE(std::equal(part.data.begin(), part.data.end(), full.data.begin() + size_t(10) * w * 3));
}

TEST(IoImages, DamagedJpegIsAnErrorNamingTheSource) {
  const auto rgb = gradient(40, 40);
  const std::string bytes = encode_jpeg(rgb.data(), 40, 40);
  try {
    decode_jpeg(bytes.substr(0, bytes.size() / 2), "cam/front.jpg");  // truncated: libjpeg only warns
    FAIL() << "expected DataError";
  } catch (const DataError& e) {
    EXPECT_NE(std::string(e.what()).find("cam/front.jpg: cannot decode JPEG"), std::string::npos) << e.what();
  }
  EXPECT_THROW(decode_jpeg("not a jpeg", "x.jpg"), DataError);
}

TEST(IoImages, PngRoundTripIsExactAndCrcIsChecked) {
  const int w = 37, h = 21;
  const auto rgb = gradient(w, h);
  const std::string png = encode_png(rgb.data(), w, h);
  const PngImage back = decode_png(png, "g.png");
  ASSERT_EQ(back.width, w);
  ASSERT_EQ(back.height, h);
  EXPECT_EQ(back.rgb, rgb);
  std::string bad = png;
  bad[40] = char(bad[40] ^ 0x55);  // inside IDAT
  EXPECT_THROW(decode_png(bad, "g.png"), DataError);
}

}  // namespace
}  // namespace sw
