// JPEG with libjpeg(-turbo): the one encoder (the synthetic world's camera images, test fixtures) and the one
// decoder (the loader's images, with a window of rows for the fused decode + augmentation of data/image.h).
// Decoding uses libjpeg's defaults (JDCT_ISLOW, fancy upsampling); a corrupt or truncated stream, including one
// libjpeg only warns about, is an error, never a silent partial image.
#pragma once
#include <cstdint>
#include <string>
#include <vector>

namespace sw {

struct JpegEncodeOptions {
  int quality = 75;     ///< 1..100 (75: libjpeg's default)
  bool bgr = false;     ///< the pixels are B, G, R (else R, G, B)
  int h_samp = 2;       ///< luma sampling factors: 2 x 2 = 4:2:0 chroma (libjpeg's default), 1 x 1 = 4:4:4
  int v_samp = 2;
};

/// Baseline JPEG of a row-major 3-byte-a-pixel image.
std::string encode_jpeg(const uint8_t* pixels, int width, int height, const JpegEncodeOptions& opt = {});

/// Decoded rows of an image: 3 bytes a pixel, `height` rows of `width` pixels.
struct JpegRows {
  int width = 0, height = 0;
  std::vector<uint8_t> data;
};

/// Rows [row0, row1) of the image (clamped; row1 < 0 = to the bottom), in RGB or (bgr) BGR order; the rows above
/// row0 are skipped (jpeg_skip_scanlines still decodes the context rows the upsampler needs, so the rows are
/// bit-identical to those of a full decode), those below are not decoded. `*full_w`, `*full_h` receive the image
/// size. Returns false with libjpeg's message in `message` on a corrupt or truncated stream.
bool decode_jpeg_rows(const std::string& bytes, JpegRows& out, std::string& message, bool bgr, int row0, int row1,
                      int* full_w, int* full_h);

/// The image size from the header alone; false with the message on a stream libjpeg cannot read.
bool jpeg_size(const std::string& bytes, int* width, int* height, std::string& message);

/// The whole image in RGB; throws sw::DataError naming `what` on a corrupt or truncated stream.
JpegRows decode_jpeg(const std::string& bytes, const std::string& what, bool bgr = false);

}  // namespace sw
