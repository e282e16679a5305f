#include "viz/png.h"

#include "io/png.h"

namespace sw::viz {

std::string encode_png(const Canvas& img, int zlib_level) {
  return sw::encode_png(img.rgb().data(), img.width(), img.height(), zlib_level);
}

Canvas decode_png(const std::string& bytes, const std::string& what) {
  PngImage p = sw::decode_png(bytes, what);
  Canvas img(p.width, p.height);
  img.rgb() = std::move(p.rgb);
  return img;
}

void write_png(const std::string& path, const Canvas& img) { write_file_bytes(path, encode_png(img)); }

Canvas read_png(const std::string& path) { return decode_png(read_file_bytes(path), path); }

}  // namespace sw::viz
