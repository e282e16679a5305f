// PNG through libpng. The writer: 8-bit RGB, non-interlaced, per row the filter (None, Sub, Up, Average, Paeth)
// with the least sum of absolute differences (libpng's adaptive heuristic). The reader: any PNG (every colour type
// and bit depth, interlaced or not) converted to 8-bit RGB (palette and grey expanded, 16 bits stripped, alpha
// dropped), chunk CRCs checked. Errors are sw::DataError naming the source.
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
