#include "io/jpeg.h"

#include <jpeglib.h>

#include <algorithm>
#include <csetjmp>
#include <cstdio>
#include <cstdlib>

#include "core/error.h"

namespace sw {
namespace {

struct JpegErr {
  jpeg_error_mgr mgr;
  std::jmp_buf jump;
  char message[JMSG_LENGTH_MAX];
};

void jpeg_error_exit(j_common_ptr cinfo) {
  JpegErr* e = reinterpret_cast<JpegErr*>(cinfo->err);
  (*cinfo->err->format_message)(cinfo, e->message);
  std::longjmp(e->jump, 1);
}

void jpeg_quiet(j_common_ptr cinfo, int level) {
  if (level < 0) cinfo->err->num_warnings++;  // a warning (e.g. premature end of data); trace messages ignored
}

// After jpeg_start_decompress: rows [row0, row1) into `out`. A separate function so that nothing it modifies
// lives in the frame that called setjmp.
void read_rows(jpeg_decompress_struct* cinfo, JpegRows& out, int row0, int row1) {
  const int W = static_cast<int>(cinfo->output_width), H = static_cast<int>(cinfo->output_height);
  if (row1 < 0 || row1 > H) row1 = H;
  row0 = std::max(0, std::min(row0, row1));
  out.width = W;
  out.height = row1 - row0;
  out.data.resize(static_cast<size_t>(out.width) * out.height * 3);
  if (row0 > 0) jpeg_skip_scanlines(cinfo, static_cast<JDIMENSION>(row0));
  while (static_cast<int>(cinfo->output_scanline) < row1) {
    JSAMPROW row = out.data.data() + static_cast<size_t>(static_cast<int>(cinfo->output_scanline) - row0) * W * 3;
    jpeg_read_scanlines(cinfo, &row, 1);
  }
}

// The error manager of a decompression: libjpeg's errors longjmp back to the caller's setjmp, its warnings are
// counted (a warning, e.g. premature end of data, is treated as corrupt).
void install_error_manager(jpeg_decompress_struct* cinfo, JpegErr* err) {
  cinfo->err = jpeg_std_error(&err->mgr);
  err->mgr.error_exit = jpeg_error_exit;
  err->mgr.emit_message = jpeg_quiet;
}

// Called with the caller's setjmp active: errors in here jump back there.
void open_stream(jpeg_decompress_struct* cinfo, const std::string& bytes) {
  jpeg_create_decompress(cinfo);
  jpeg_mem_src(cinfo, reinterpret_cast<const unsigned char*>(bytes.data()), static_cast<unsigned long>(bytes.size()));
  jpeg_read_header(cinfo, TRUE);
}

// Opens `bytes` with the error manager installed and the setjmp point in this frame, then runs
// body(cinfo, err) (true: success). libjpeg's errors jump back here: neither this frame nor `body` may hold C++
// objects with destructors between the setjmp and the end of `body`.
template <class Body>
bool with_decompressor(const std::string& bytes, char* message, Body body) {
  jpeg_decompress_struct cinfo;
  JpegErr err;
  install_error_manager(&cinfo, &err);
  if (setjmp(err.jump)) {
    std::snprintf(message, JMSG_LENGTH_MAX, "%s", err.message);
    jpeg_destroy_decompress(&cinfo);
    return false;
  }
  open_stream(&cinfo, bytes);
  const bool ok = body(&cinfo, &err);
  jpeg_destroy_decompress(&cinfo);
  return ok;
}

bool decode_rows_c(const std::string& bytes, JpegRows& out, char* message, J_COLOR_SPACE space, int row0, int row1,
                   int* full_w, int* full_h) {
  return with_decompressor(bytes, message, [&](jpeg_decompress_struct* cinfo, JpegErr* err) {
    cinfo->out_color_space = space;
    jpeg_start_decompress(cinfo);
    *full_w = static_cast<int>(cinfo->output_width);
    *full_h = static_cast<int>(cinfo->output_height);
    read_rows(cinfo, out, row0, row1);
    if (err->mgr.num_warnings > 0) {
      std::snprintf(message, JMSG_LENGTH_MAX, "corrupt or truncated JPEG data (%ld libjpeg warnings)",
                    err->mgr.num_warnings);
      return false;
    }
    if (cinfo->output_scanline < cinfo->output_height)
      jpeg_abort_decompress(cinfo);  // the rows below are not needed
    else
      jpeg_finish_decompress(cinfo);
    return true;
  });
}

bool jpeg_size_c(const std::string& bytes, int* w, int* h, char* message) {
  return with_decompressor(bytes, message, [&](jpeg_decompress_struct* cinfo, JpegErr*) {
    *w = static_cast<int>(cinfo->image_width);
    *h = static_cast<int>(cinfo->image_height);
    return true;
  });
}

}  // namespace

std::string encode_jpeg(const uint8_t* pixels, int width, int height, const JpegEncodeOptions& opt) {
  SW_CHECK(width > 0 && height > 0, "encode_jpeg: empty ", width, "x", height, " image");
  SW_CHECK(opt.quality >= 1 && opt.quality <= 100, "encode_jpeg: quality must be in 1..100, got ", opt.quality);
  jpeg_compress_struct c;
  jpeg_error_mgr err;
  c.err = jpeg_std_error(&err);
  jpeg_create_compress(&c);
  unsigned char* buf = nullptr;
  unsigned long size = 0;
  jpeg_mem_dest(&c, &buf, &size);
  c.image_width = static_cast<JDIMENSION>(width);
  c.image_height = static_cast<JDIMENSION>(height);
  c.input_components = 3;
  c.in_color_space = opt.bgr ? JCS_EXT_BGR : JCS_RGB;
  jpeg_set_defaults(&c);
  jpeg_set_quality(&c, opt.quality, TRUE);
  c.comp_info[0].h_samp_factor = opt.h_samp;
  c.comp_info[0].v_samp_factor = opt.v_samp;
  jpeg_start_compress(&c, TRUE);
  const size_t stride = static_cast<size_t>(width) * 3;
  while (c.next_scanline < c.image_height) {
    JSAMPROW row = const_cast<uint8_t*>(pixels) + static_cast<size_t>(c.next_scanline) * stride;
    jpeg_write_scanlines(&c, &row, 1);
  }
  jpeg_finish_compress(&c);
  jpeg_destroy_compress(&c);
  std::string out(reinterpret_cast<char*>(buf), size);
  std::free(buf);
  return out;
}

bool decode_jpeg_rows(const std::string& bytes, JpegRows& out, std::string& message, bool bgr, int row0, int row1,
                      int* full_w, int* full_h) {
  char msg[JMSG_LENGTH_MAX] = {0};
  const bool ok = decode_rows_c(bytes, out, msg, bgr ? JCS_EXT_BGR : JCS_RGB, row0, row1, full_w, full_h);
  if (!ok) message = msg;
  return ok;
}

bool jpeg_size(const std::string& bytes, int* width, int* height, std::string& message) {
  char msg[JMSG_LENGTH_MAX] = {0};
  const bool ok = jpeg_size_c(bytes, width, height, msg);
  if (!ok) message = msg;
  return ok;
}

JpegRows decode_jpeg(const std::string& bytes, const std::string& what, bool bgr) {
  JpegRows out;
  std::string message;
  int w = 0, h = 0;
  if (!decode_jpeg_rows(bytes, out, message, bgr, 0, -1, &w, &h))
    SW_THROW(DataError, what, ": cannot decode JPEG: ", message);
  return out;
}

}  // namespace sw
