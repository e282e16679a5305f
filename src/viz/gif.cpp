// Canvas frames to GIF palette indices (viz/gif.h); the format itself is io/gif.h.
#include "viz/gif.h"

#include <unordered_map>

#include "core/error.h"
#include "io/files.h"
#include "viz/palette.h"

namespace sw::viz {

const std::array<Rgb, 256>& gif_palette() {
  static const std::array<Rgb, 256> pal = [] {
    std::array<Rgb, 256> p{};
    size_t n = 0;
    for (const Rgb& c : occ_palette()) p[n++] = c;
    for (Rgb c : {kPredTrajColour, kGtTrajColour, kMissingPanel, kPanelBorder}) p[n++] = c;
    for (int r = 0; r < 6; ++r)
      for (int g = 0; g < 6; ++g)
        for (int b = 0; b < 6; ++b) p[n++] = {uint8_t(51 * r), uint8_t(51 * g), uint8_t(51 * b)};
    // grey ramp in the remaining slots (the cube already has the 6 greys 0, 51, ..., 255)
    const size_t rest = 256 - n;
    for (size_t i = 0; i < rest; ++i) {
      const auto v = static_cast<uint8_t>(8 + (i * 240) / rest);
      p[n++] = {v, v, v};
    }
    return p;
  }();
  return pal;
}

namespace {
std::vector<uint8_t> palette_bytes() {
  std::vector<uint8_t> out;
  for (const Rgb& c : gif_palette()) out.insert(out.end(), {c.r, c.g, c.b});
  return out;
}
}  // namespace

GifWriter::GifWriter(int width, int height, int delay_cs)
    : w_(width), h_(height), encoder_(width, height, palette_bytes(), delay_cs) {}

void GifWriter::add_frame(const Canvas& frame) {
  SW_CHECK(frame.width() == w_ && frame.height() == h_, "GIF frame is ", frame.width(), "x", frame.height(),
           ", the animation is ", w_, "x", h_);
  const auto& pal = gif_palette();
  std::unordered_map<uint32_t, uint8_t> lut;
  for (size_t i = 256; i-- > 0;) lut[(uint32_t(pal[i].r) << 16) | (uint32_t(pal[i].g) << 8) | pal[i].b] = uint8_t(i);
  std::vector<uint8_t> idx(static_cast<size_t>(w_) * h_);
  const auto& px = frame.rgb();
  for (size_t i = 0; i < idx.size(); ++i) {
    const uint32_t key = (uint32_t(px[3 * i]) << 16) | (uint32_t(px[3 * i + 1]) << 8) | px[3 * i + 2];
    auto it = lut.find(key);
    if (it == lut.end()) {
      int best = 0;
      long best_d = -1;
      for (int j = 0; j < 256; ++j) {
        const long dr = long(px[3 * i]) - pal[j].r, dg = long(px[3 * i + 1]) - pal[j].g,
                   db = long(px[3 * i + 2]) - pal[j].b;
        const long d = dr * dr + dg * dg + db * db;
        if (best_d < 0 || d < best_d) {
          best_d = d;
          best = j;
        }
      }
      it = lut.emplace(key, static_cast<uint8_t>(best)).first;
    }
    idx[i] = it->second;
  }
  encoder_.add_frame(idx);
}

void GifWriter::write(const std::string& path) const { write_file_bytes(path, encoder_.bytes()); }

Rgb gif_colour(const GifImage& g, uint8_t index) {
  SW_CHECK(3 * size_t(index) + 2 < g.palette_rgb.size(), "GIF palette has no entry ", int(index));
  const uint8_t* p = g.palette_rgb.data() + 3 * size_t(index);
  return {p[0], p[1], p[2]};
}

}  // namespace sw::viz
