// GIF89a (io/gif.h): the LZW coder across code widths and table resets, the container written and read back,
// and the errors on damaged files.
#include <gtest/gtest.h>

#include <random>
#include <string>
#include <vector>

#include "core/error.h"
#include "io/gif.h"

namespace sw {
namespace {

TEST(IoGif, LzwRoundTripAcrossCodeWidthsAndTableResets) {
  std::mt19937 rng(7);
  // random bytes fill the 4096-entry table quickly (many resets); small alphabets hit every width change,
  // and every length 1..700 puts the end code at all positions relative to a width change
  std::vector<std::vector<uint8_t>> cases;
  cases.push_back(std::vector<uint8_t>(300000));
  for (auto& v : cases.back()) v = uint8_t(rng());
  cases.push_back(std::vector<uint8_t>(200000, 17));
  for (int n = 1; n <= 700; n += 1) {
    std::vector<uint8_t> v(n);
    for (auto& x : v) x = uint8_t(rng() % 3);
    cases.push_back(v);
  }
  for (int n = 1; n <= 3000; n += 37) {
    std::vector<uint8_t> v(n);
    for (auto& x : v) x = uint8_t(rng());
    cases.push_back(v);
  }
  for (const auto& v : cases) {
    const std::string z = gif_lzw_encode(v, 8);
    ASSERT_EQ(gif_lzw_decode(z, 8, v.size()), v) << "length " << v.size();
  }
  // flat data compresses: 200000 equal bytes in well under 1 %
  EXPECT_LT(gif_lzw_encode(cases[1], 8).size(), 2000u);
}

TEST(IoGif, FramesPaletteAndDelaysReadBack) {
  std::vector<uint8_t> pal(768);
  for (size_t i = 0; i < pal.size(); ++i) pal[i] = uint8_t(i * 7);
  GifEncoder g(5, 3, pal, 25);
  const std::vector<uint8_t> a = {0, 1, 2, 3, 4, 255, 254, 253, 252, 251, 9, 9, 9, 9, 9};
  std::vector<uint8_t> b(15, 128);
  g.add_frame(a);
  g.add_frame(b);
  EXPECT_EQ(g.frames(), 2);
  EXPECT_THROW(g.add_frame(std::vector<uint8_t>(14)), Error);  // not 5 x 3
  const std::string bytes = g.bytes();
  EXPECT_EQ(bytes.compare(0, 6, "GIF89a"), 0);
  EXPECT_EQ(bytes.back(), '\x3B');  // trailer
  const GifImage d = decode_gif(bytes, "t.gif");
  EXPECT_EQ(d.width, 5);
  EXPECT_EQ(d.height, 3);
  EXPECT_EQ(d.palette_rgb, pal);
  ASSERT_EQ(d.frames.size(), 2u);
  EXPECT_EQ(d.frames[0], a);
  EXPECT_EQ(d.frames[1], b);
  EXPECT_EQ(d.delays_cs, (std::vector<int>{25, 25}));
  EXPECT_TRUE(d.loops);

  EXPECT_THROW(GifEncoder(5, 3, std::vector<uint8_t>(767)), Error);  // not 256 colours
  EXPECT_THROW(GifEncoder(0, 3, pal), Error);
  // damaged files: a DataError naming the source
  for (const std::string& bad : {bytes.substr(0, 40), std::string("PNG89a") + bytes.substr(6), bytes.substr(0, bytes.size() - 1)}) {
    try {
      decode_gif(bad, "t.gif");
      ADD_FAILURE() << "no error for a damaged file of " << bad.size() << " bytes";
    } catch (const DataError& e) {
      EXPECT_NE(std::string(e.what()).find("t.gif"), std::string::npos) << e.what();
    }
  }
}

}  // namespace
}  // namespace sw
