// PNG through libpng (io/png.h; docs/architecture.md, "File formats: ours or a library", for why libpng).
#include "io/png.h"

#include <png.h>

#include <algorithm>
#include <csetjmp>
#include <cstdio>
#include <cstring>

#include "core/error.h"

namespace sw {
namespace {

constexpr size_t kMessage = 256;

// libpng reports errors by calling this and never returning: the message is kept and control goes back to the
// setjmp of the frame that runs libpng (png_jmpbuf). Warnings (e.g. an unknown ancillary chunk) are ignored.
struct PngErr {
  char message[kMessage] = "unknown libpng error";
};

void png_error_fn(png_structp p, png_const_charp msg) {
  auto* e = static_cast<PngErr*>(png_get_error_ptr(p));
  std::snprintf(e->message, kMessage, "%s", msg ? msg : "unknown libpng error");
  png_longjmp(p, 1);
}
void png_warning_fn(png_structp, png_const_charp) {}

void append(png_structp p, png_bytep data, png_size_t n) {
  static_cast<std::string*>(png_get_io_ptr(p))->append(reinterpret_cast<const char*>(data), n);
}
void no_flush(png_structp) {}

struct Reader {
  const std::string* bytes;
  size_t at = 0;
};
void read_fn(png_structp p, png_bytep out, png_size_t n) {
  auto* r = static_cast<Reader*>(png_get_io_ptr(p));
  if (r->at + n > r->bytes->size()) png_error(p, "truncated PNG");
  std::memcpy(out, r->bytes->data() + r->at, n);
  r->at += n;
}

// The frames that call setjmp hold no C++ objects that libpng's longjmp could skip: the output string and the
// image are the caller's.
bool encode_c(const uint8_t* rgb, int width, int height, int level, std::string* out, PngErr* err) {
  png_structp p = png_create_write_struct(PNG_LIBPNG_VER_STRING, err, png_error_fn, png_warning_fn);
  if (!p) return false;
  png_infop info = png_create_info_struct(p);
  if (setjmp(png_jmpbuf(p))) {
    png_destroy_write_struct(&p, &info);
    return false;
  }
  if (!info) png_error(p, "out of memory");
  png_set_write_fn(p, out, append, no_flush);
  png_set_IHDR(p, info, static_cast<png_uint_32>(width), static_cast<png_uint_32>(height), 8, PNG_COLOR_TYPE_RGB,
               PNG_INTERLACE_NONE, PNG_COMPRESSION_TYPE_DEFAULT, PNG_FILTER_TYPE_DEFAULT);
  png_set_compression_level(p, level);
  png_set_filter(p, 0, PNG_ALL_FILTERS);  // per row the filter of least sum of absolute differences
  png_write_info(p, info);
  for (int y = 0; y < height; ++y) png_write_row(p, const_cast<png_bytep>(rgb + static_cast<size_t>(y) * width * 3));
  png_write_end(p, nullptr);
  png_destroy_write_struct(&p, &info);
  return true;
}

bool decode_c(const std::string& bytes, PngImage* img, PngErr* err) {
  png_structp p = png_create_read_struct(PNG_LIBPNG_VER_STRING, err, png_error_fn, png_warning_fn);
  if (!p) return false;
  png_infop info = png_create_info_struct(p);
  Reader r{&bytes};
  if (setjmp(png_jmpbuf(p))) {
    png_destroy_read_struct(&p, &info, nullptr);
    return false;
  }
  if (!info) png_error(p, "out of memory");
  if (bytes.size() < 8 || png_sig_cmp(reinterpret_cast<png_const_bytep>(bytes.data()), 0, 8) != 0)
    png_error(p, "not a PNG file");
  png_set_read_fn(p, &r, read_fn);
  png_read_info(p, info);
  const png_uint_32 w = png_get_image_width(p, info), h = png_get_image_height(p, info);
  if (w == 0 || h == 0 || w > (1u << 16) || h > (1u << 16)) png_error(p, "image size out of range");
  // every colour type and bit depth to 8-bit RGB: palette and grey expanded, 16 bits stripped, alpha dropped
  png_set_expand(p);
  png_set_strip_16(p);
  png_set_strip_alpha(p);
  png_set_gray_to_rgb(p);
  const int passes = png_set_interlace_handling(p);
  png_read_update_info(p, info);
  if (png_get_rowbytes(p, info) != static_cast<size_t>(w) * 3) png_error(p, "unexpected row size after conversion");
  img->width = static_cast<int>(w);
  img->height = static_cast<int>(h);
  img->rgb.resize(static_cast<size_t>(w) * h * 3);
  for (int pass = 0; pass < passes; ++pass)  // row by row into the caller's image: no row-pointer array here
    for (png_uint_32 y = 0; y < h; ++y) png_read_row(p, img->rgb.data() + static_cast<size_t>(y) * w * 3, nullptr);
  png_read_end(p, nullptr);
  png_destroy_read_struct(&p, &info, nullptr);
  return true;
}

}  // namespace

std::string encode_png(const uint8_t* rgb, int width, int height, int zlib_level) {
  SW_CHECK(width > 0 && height > 0, "cannot encode an empty ", width, "x", height, " image");
  SW_CHECK(zlib_level >= 0 && zlib_level <= 9, "PNG zlib level must be in 0..9, got ", zlib_level);
  std::string out;
  PngErr err;
  SW_CHECK(encode_c(rgb, width, height, zlib_level, &out, &err), "PNG encoding failed: ", err.message);
  return out;
}

PngImage decode_png(const std::string& bytes, const std::string& what) {
  PngImage img;
  PngErr err;
  SW_CHECK_DATA(decode_c(bytes, &img, &err), what, ": ", err.message);
  return img;
}

}  // namespace sw
