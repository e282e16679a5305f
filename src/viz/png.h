// PNG of a Canvas (the format itself: io/png.h).
#pragma once
#include <string>

#include "io/files.h"
#include "viz/canvas.h"

namespace sw::viz {

std::string encode_png(const Canvas& img, int zlib_level = 6);
Canvas decode_png(const std::string& bytes, const std::string& what = "png");

/// Writes encode_png(img) to `path` (parent folders created).
void write_png(const std::string& path, const Canvas& img);
Canvas read_png(const std::string& path);

}  // namespace sw::viz
