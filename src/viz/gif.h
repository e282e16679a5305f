// Animations of Canvas frames as GIF (the format itself: io/gif.h).
//
// Palette (gif_palette()): the 18 Occ3D class colours first (index = label), then the overlay colours of
// palette.h, then a 6x6x6 colour cube and a grey ramp up to 256 entries. A pixel is written as the EXACT
// palette entry when its colour is in the table, else the nearest entry (squared RGB distance), so the BEV
// pictures (flat class colours) survive the GIF losslessly.
#pragma once
#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "io/gif.h"
#include "viz/canvas.h"

namespace sw::viz {

/// The 256 colours of the global table.
const std::array<Rgb, 256>& gif_palette();

class GifWriter {
 public:
  /// All frames must be width x height; delay in 1/100 s per frame.
  GifWriter(int width, int height, int delay_cs = 50);
  void add_frame(const Canvas& frame);
  int frames() const { return encoder_.frames(); }
  /// The complete file (header, frames, trailer).
  std::string bytes() const { return encoder_.bytes(); }
  void write(const std::string& path) const;

 private:
  int w_, h_;
  GifEncoder encoder_;
};

/// The colour of palette entry `index` of a decoded GIF.
Rgb gif_colour(const GifImage& g, uint8_t index);

}  // namespace sw::viz
