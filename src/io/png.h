// PNG writing and reading on zlib alone (no libpng): 8-bit RGB, non-interlaced. The writer picks per row the
// filter (None, Sub, Up, Average, Paeth) with the least sum of absolute differences, the usual heuristic; the reader
// accepts any filter, colour types 0 (grey), 2 (RGB) and 6 (RGBA, alpha dropped), bit depth 8, and checks every
// chunk CRC. Errors are sw::DataError naming the source.
#pragma once
#include <cstdint>
#include <string>
#include <vector>

namespace sw {

/// An 8-bit RGB image, row-major, 3 bytes a pixel.
struct PngImage {
  int width = 0, height = 0;
  std::vector<uint8_t> rgb;
};

std::string encode_png(const uint8_t* rgb, int width, int height, int zlib_level = 6);
PngImage decode_png(const std::string& bytes, const std::string& what = "png");

}  // namespace sw
