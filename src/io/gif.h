// Animated GIF (GIF89a) with its own LZW coder: one global table of 256 colours, every frame a full-canvas image
// of palette indices, looped forever (NETSCAPE2.0 extension), no transparency. The reader decodes what the writer
// writes (a global table, full-size non-interlaced frames) and is used by the tests. Errors are sw::DataError
// naming the source. Which colours a picture uses is the caller's (viz/gif.h).
#pragma once
#include <cstdint>
#include <string>
#include <vector>

namespace sw {

class GifEncoder {
 public:
  /// All frames are width x height; palette_rgb: the 256 colours, 3 bytes (R, G, B) each; delay in 1/100 s per
  /// frame.
  GifEncoder(int width, int height, std::vector<uint8_t> palette_rgb, int delay_cs = 50);
  /// One frame: width * height palette indices, row-major.
  void add_frame(const std::vector<uint8_t>& indices);
  int frames() const { return frames_; }
  /// The complete file (header, frames, trailer).
  std::string bytes() const;

 private:
  int w_, h_, delay_;
  std::vector<uint8_t> palette_;
  int frames_ = 0;
  std::string body_;
};

/// LZW-compress palette indices with the GIF variant (variable code size from min_code_size + 1 up to 12 bits,
/// clear code when the table is full), returning the packed bit stream (not yet split into sub-blocks).
std::string gif_lzw_encode(const std::vector<uint8_t>& indices, int min_code_size = 8);
/// The inverse; throws DataError on a corrupt stream.
std::vector<uint8_t> gif_lzw_decode(const std::string& data, int min_code_size, size_t expected);

struct GifImage {
  int width = 0, height = 0;
  std::vector<uint8_t> palette_rgb;          ///< global colour table, 3 bytes an entry
  std::vector<std::vector<uint8_t>> frames;  ///< palette indices, width * height each
  std::vector<int> delays_cs;
  bool loops = false;  ///< NETSCAPE2.0 extension present
};
/// Decodes GIFs with a global colour table and full-size, non-interlaced frames (what GifEncoder writes).
GifImage decode_gif(const std::string& bytes, const std::string& what = "gif");

}  // namespace sw
