// Image pipeline (see image.h; docs/data-eval.md §3).
#include "data/image.h"


#include <algorithm>
#include <atomic>
#include <cmath>
#if defined(__x86_64__) && (defined(__GNUC__) || defined(__clang__))
#include <immintrin.h>
#define SW_RESIZE_X86 1
#else
#define SW_RESIZE_X86 0
#endif
#include <cstdio>
#include <cstring>

#ifdef SW_HAVE_OPENCV
#include <opencv2/imgcodecs.hpp>
#endif

#include "core/error.h"
#include "data/uniform01.h"
#include "io/jpeg.h"
#include "io/json.h"

namespace sw {

// ---------------------------------------------------------------- JPEG (io/jpeg.h)

namespace {

ImageU8 image_of(JpegRows&& rows) {
  ImageU8 img;
  img.width = rows.width;
  img.height = rows.height;
  img.channels = 3;
  img.data = std::move(rows.data);
  return img;
}

}  // namespace

ImageU8 decode_jpeg_libjpeg(const std::string& bytes, const std::string& what) {
  ImageU8 img = image_of(decode_jpeg(bytes, what));
  for (size_t i = 0; i < img.data.size(); i += 3) std::swap(img.data[i], img.data[i + 2]);  // RGB -> BGR
  return img;
}

#ifdef SW_HAVE_OPENCV
ImageU8 decode_jpeg_opencv(const std::string& bytes, const std::string& what) {
  cv::Mat buf(1, static_cast<int>(bytes.size()), CV_8UC1, const_cast<char*>(bytes.data()));
  cv::Mat m = cv::imdecode(buf, cv::IMREAD_COLOR);
  if (m.empty()) SW_THROW(DataError, what, ": cannot decode JPEG (cv::imdecode failed)");
  ImageU8 img;
  img.height = m.rows;
  img.width = m.cols;
  img.channels = 3;
  img.data.resize(static_cast<size_t>(m.rows) * m.cols * 3);
  for (int y = 0; y < m.rows; ++y) std::memcpy(img.data.data() + static_cast<size_t>(y) * m.cols * 3, m.ptr(y), m.cols * 3);
  return img;
}
#endif

ImageU8 read_jpeg(const std::string& path) {
  std::string bytes;
  try {
    bytes = json::read_text_file(path);
  } catch (const DataError&) {
    SW_THROW(DataError, path, ": cannot open image");
  }
#ifdef SW_HAVE_OPENCV
  return decode_jpeg_opencv(bytes, path);
#else
  return decode_jpeg_libjpeg(bytes, path);
#endif
}

// ---------------------------------------------------------------- Pillow resample port

namespace {

constexpr int kPrecisionBits = 32 - 8 - 2;

double bicubic_filter(double x) {
  const double a = -0.5;
  if (x < 0.0) x = -x;
  if (x < 1.0) return ((a + 2.0) * x - (a + 3.0)) * x * x + 1;
  if (x < 2.0) return (((x - 5) * x + 8) * x - 4) * a;
  return 0.0;
}
constexpr double kBicubicSupport = 2.0;

// Pillow precompute_coeffs + normalize_coeffs_8bpc. Returns ksize; bounds = (xmin, xcount) per output.
int precompute_coeffs(int in_size, float in0, float in1, int out_size, std::vector<int>& bounds,
                      std::vector<int32_t>& kk) {
  double scale = static_cast<double>(in1 - in0) / out_size;
  double filterscale = scale < 1.0 ? 1.0 : scale;
  double support = kBicubicSupport * filterscale;
  int ksize = static_cast<int>(std::ceil(support)) * 2 + 1;
  std::vector<double> pre(static_cast<size_t>(out_size) * ksize, 0.0);
  bounds.assign(static_cast<size_t>(out_size) * 2, 0);
  for (int xx = 0; xx < out_size; ++xx) {
    double center = in0 + (xx + 0.5) * scale;
    double ww = 0.0;
    double ss = 1.0 / filterscale;
    int xmin = static_cast<int>(center - support + 0.5);
    if (xmin < 0) xmin = 0;
    int xmax = static_cast<int>(center + support + 0.5);
    if (xmax > in_size) xmax = in_size;
    xmax -= xmin;
    double* k = &pre[static_cast<size_t>(xx) * ksize];
    for (int x = 0; x < xmax; ++x) {
      double w = bicubic_filter((x + xmin - center + 0.5) * ss);
      k[x] = w;
      ww += w;
    }
    for (int x = 0; x < xmax; ++x)
      if (ww != 0.0) k[x] /= ww;
    bounds[xx * 2] = xmin;
    bounds[xx * 2 + 1] = xmax;
  }
  kk.resize(pre.size());
  for (size_t i = 0; i < pre.size(); ++i) {
    if (pre[i] < 0)
      kk[i] = static_cast<int32_t>(-0.5 + pre[i] * (1 << kPrecisionBits));
    else
      kk[i] = static_cast<int32_t>(0.5 + pre[i] * (1 << kPrecisionBits));
  }
  return ksize;
}

inline uint8_t clip8(int32_t v) {
  int32_t s = v >> kPrecisionBits;
  return static_cast<uint8_t>(s < 0 ? 0 : (s > 255 ? 255 : s));
}

}  // namespace

ImageU8 resize_bicubic_pillow(const ImageU8& in, int out_w, int out_h) {
  SW_CHECK(out_w > 0 && out_h > 0 && in.width > 0 && in.height > 0, "resize_bicubic_pillow: bad sizes ", in.width,
           "x", in.height, " -> ", out_w, "x", out_h);
  const int C = in.channels;
  if (out_w == in.width && out_h == in.height) return in;
  std::vector<int> bh, bv;
  std::vector<int32_t> kh, kv;
  const bool need_h = out_w != in.width;
  const bool need_v = out_h != in.height;
  int ksh = precompute_coeffs(in.width, 0.f, static_cast<float>(in.width), out_w, bh, kh);
  int ksv = precompute_coeffs(in.height, 0.f, static_cast<float>(in.height), out_h, bv, kv);
  const int ybox_first = bv[0];
  const int ybox_last = bv[out_h * 2 - 2] + bv[out_h * 2 - 1];

  ImageU8 tmp;
  const ImageU8* src = &in;
  int row_offset = 0;  // rows of `src` start at source row row_offset
  if (need_h) {
    tmp.width = out_w;
    tmp.height = ybox_last - ybox_first;
    tmp.channels = C;
    tmp.data.resize(static_cast<size_t>(tmp.width) * tmp.height * C);
    for (int yy = 0; yy < tmp.height; ++yy) {
      const uint8_t* row = in.data.data() + static_cast<size_t>(yy + ybox_first) * in.width * C;
      uint8_t* orow = tmp.data.data() + static_cast<size_t>(yy) * out_w * C;
      for (int xx = 0; xx < out_w; ++xx) {
        const int xmin = bh[xx * 2], xcnt = bh[xx * 2 + 1];
        const int32_t* k = &kh[static_cast<size_t>(xx) * ksh];
        for (int c = 0; c < C; ++c) {
          int32_t ss = 1 << (kPrecisionBits - 1);
          for (int x = 0; x < xcnt; ++x) ss += static_cast<int32_t>(row[(x + xmin) * C + c]) * k[x];
          orow[xx * C + c] = clip8(ss);
        }
      }
    }
    src = &tmp;
    row_offset = ybox_first;
  }
  if (!need_v) {
    // Pillow: only the horizontal pass; tmp spans all rows here (ybox covers the full height)
    return tmp;
  }
  ImageU8 out;
  out.width = src->width;
  out.height = out_h;
  out.channels = C;
  out.data.resize(static_cast<size_t>(out.width) * out_h * C);
  const int W = src->width;
  for (int yy = 0; yy < out_h; ++yy) {
    const int ymin = bv[yy * 2] - row_offset, ycnt = bv[yy * 2 + 1];
    const int32_t* k = &kv[static_cast<size_t>(yy) * ksv];
    uint8_t* orow = out.data.data() + static_cast<size_t>(yy) * W * C;
    for (int xc = 0; xc < W * C; ++xc) {
      int32_t ss = 1 << (kPrecisionBits - 1);
      for (int y = 0; y < ycnt; ++y)
        ss += static_cast<int32_t>(src->data[static_cast<size_t>(y + ymin) * W * C + xc]) * k[y];
      orow[xc] = clip8(ss);
    }
  }
  return out;
}

ImageU8 crop_zero_fill(const ImageU8& in, int x0, int y0, int w, int h) {
  ImageU8 out;
  out.width = w;
  out.height = h;
  out.channels = in.channels;
  out.data.assign(static_cast<size_t>(w) * h * in.channels, 0);
  const int C = in.channels;
  for (int y = 0; y < h; ++y) {
    int sy = y + y0;
    if (sy < 0 || sy >= in.height) continue;
    int xa = std::max(0, -x0), xb = std::min(w, in.width - x0);
    if (xb <= xa) continue;
    std::memcpy(out.data.data() + (static_cast<size_t>(y) * w + xa) * C,
                in.data.data() + (static_cast<size_t>(sy) * in.width + xa + x0) * C, static_cast<size_t>(xb - xa) * C);
  }
  return out;
}

void flip_horizontal(ImageU8& img) {
  const int C = img.channels;
  for (int y = 0; y < img.height; ++y) {
    uint8_t* row = img.data.data() + static_cast<size_t>(y) * img.width * C;
    for (int a = 0, b = img.width - 1; a < b; ++a, --b)
      for (int c = 0; c < C; ++c) std::swap(row[a * C + c], row[b * C + c]);
  }
}

// ---------------------------------------------------------------- fused decode + resize + crop (exact)

namespace {

// What of the Pillow resize a crop box keeps: the coefficient tables, the output region inside the resized
// image and the source rows it reads. Every output pixel of ImagingResample depends only on its own source
// window (horizontal pass per row, vertical pass per column), so computing a sub-rectangle is exact.
struct ResizePlan {
  bool need_h = false, need_v = false;
  int ksh = 0, ksv = 0;
  std::vector<int> bh, bv;
  std::vector<int32_t> kh, kv;
  int ox0 = 0, ox1 = 0, oy0 = 0, oy1 = 0;  // kept region of the resized image, [ox0, ox1) x [oy0, oy1)
  int sr0 = 0, sr1 = 0;                    // source rows read, [sr0, sr1)
  bool empty() const { return ox0 >= ox1 || oy0 >= oy1; }
};

ResizePlan plan_resize(int W, int H, const ImageAug& aug) {
  ResizePlan p;
  SW_CHECK(W > 0 && H > 0 && aug.resize_w > 0 && aug.resize_h > 0, "resize: bad sizes ", W, "x", H, " -> ",
           aug.resize_w, "x", aug.resize_h);
  p.need_h = aug.resize_w != W;
  p.need_v = aug.resize_h != H;
  if (p.need_h) p.ksh = precompute_coeffs(W, 0.f, static_cast<float>(W), aug.resize_w, p.bh, p.kh);
  if (p.need_v) p.ksv = precompute_coeffs(H, 0.f, static_cast<float>(H), aug.resize_h, p.bv, p.kv);
  p.ox0 = std::max(0, aug.crop_x);
  p.ox1 = std::min(aug.resize_w, aug.crop_x + aug.out_w);
  p.oy0 = std::max(0, aug.crop_y);
  p.oy1 = std::min(aug.resize_h, aug.crop_y + aug.out_h);
  if (p.empty()) return p;
  if (p.need_v) {
    p.sr0 = p.bv[2 * p.oy0];
    p.sr1 = p.bv[2 * (p.oy1 - 1)] + p.bv[2 * (p.oy1 - 1) + 1];  // window bounds are monotonic in the output row
  } else {
    p.sr0 = p.oy0;
    p.sr1 = p.oy1;
  }
  return p;
}

// The horizontal Pillow pass of one source row (3 channels) for output columns [x0, x1) of the plan, written to
// `orow` from column p.ox0 on: the scalar transcription of ImagingResampleHorizontal_8bpc.
void horizontal_row(const uint8_t* row, uint8_t* orow, const ResizePlan& p, int x0, int x1) {
  for (int xx = x0; xx < x1; ++xx) {
    const int xmin = p.bh[xx * 2], xcnt = p.bh[xx * 2 + 1];
    const int32_t* k = &p.kh[static_cast<size_t>(xx) * p.ksh];
    const uint8_t* px = row + xmin * 3;
    int32_t s0 = 1 << (kPrecisionBits - 1), s1 = s0, s2 = s0;
    for (int x = 0; x < xcnt; ++x) {
      s0 += static_cast<int32_t>(px[x * 3 + 0]) * k[x];
      s1 += static_cast<int32_t>(px[x * 3 + 1]) * k[x];
      s2 += static_cast<int32_t>(px[x * 3 + 2]) * k[x];
    }
    uint8_t* o = orow + (xx - p.ox0) * 3;
    o[0] = clip8(s0);
    o[1] = clip8(s1);
    o[2] = clip8(s2);
  }
}

#if SW_RESIZE_X86
// the AVX2 horizontal pass: supported by this CPU
bool cpu_has_avx2() {
  static const bool has = __builtin_cpu_supports("avx2");
  return has;
}

// Pairs of taps per kept output column: column xx - ox0 owns pairs_of(p) blocks of 8 int32
// [k_2j k_2j k_2j 0 k_2j+1 k_2j+1 k_2j+1 0], taps at or beyond the column's count zero.
int pairs_of(const ResizePlan& p) { return (p.ksh + 1) / 2; }
std::vector<int32_t> pair_coefficients(const ResizePlan& p) {
  const int np = pairs_of(p);
  std::vector<int32_t> kp(static_cast<size_t>(p.ox1 - p.ox0) * np * 8, 0);
  for (int xx = p.ox0; xx < p.ox1; ++xx) {
    const int xcnt = p.bh[xx * 2 + 1];
    const int32_t* k = &p.kh[static_cast<size_t>(xx) * p.ksh];
    int32_t* d = &kp[static_cast<size_t>(xx - p.ox0) * np * 8];
    for (int x = 0; x < xcnt; ++x)
      for (int c = 0; c < 3; ++c) d[(x / 2) * 8 + (x % 2) * 4 + c] = k[x];
  }
  return kp;
}

// Channels of a two-tap accumulator (lanes 0-2 even taps + rounding, lanes 4-6 odd taps + rounding again) ->
// clip8 of each, stored as 4 bytes at `o` (the 4th byte is the next column's first, written after this one).
__attribute__((target("avx2"))) inline void store_pixel_avx2(__m256i acc, uint8_t* o) {
  const __m128i round4 = _mm_set1_epi32(1 << (kPrecisionBits - 1));
  __m128i sum = _mm_sub_epi32(_mm_add_epi32(_mm256_castsi256_si128(acc), _mm256_extracti128_si256(acc, 1)), round4);
  sum = _mm_srai_epi32(sum, kPrecisionBits);
  const __m128i b = _mm_packus_epi16(_mm_packs_epi32(sum, sum), _mm_setzero_si128());
  const int32_t v = _mm_cvtsi128_si32(b);
  std::memcpy(o, &v, 4);
}

// The same pass, two taps per step: the 6 bytes of taps 2j, 2j+1 spread to lanes [B G R 0 B G R 0] as int32,
// multiplied by the pair's coefficients and summed, for R consecutive source rows at once (one coefficient load for
// all). Integer sums in another order are the same integers (the partial sums stay far inside int32: |sum| <= 2^21 +
// 255 * sum|k| < 2^31), and >> 22 with signed saturation to int16 then to uint8 is clip8, so the result equals
// horizontal_row's byte for byte. Rows are `stride` bytes apart in the source and `ostride` in the output. A column
// whose 8-byte loads would read past `buf_end`, and the last column (its 4-byte store would pass the row's end), run
// the scalar code.
template <int R>
__attribute__((target("avx2"))) void horizontal_rows_avx2(const uint8_t* row0, size_t stride, const uint8_t* buf_end,
                                                          uint8_t* orow0, size_t ostride, const ResizePlan& p,
                                                          const int32_t* kp) {
  const int np = pairs_of(p);
  const __m128i spread = _mm_setr_epi8(0, 1, 2, -1, 3, 4, 5, -1, -1, -1, -1, -1, -1, -1, -1, -1);
  const __m256i round = _mm256_set1_epi32(1 << (kPrecisionBits - 1));
  const uint8_t* last = row0 + (R - 1) * stride;
  for (int xx = p.ox0; xx < p.ox1; ++xx) {
    const int xmin = p.bh[xx * 2];
    if (xx == p.ox1 - 1 || last + xmin * 3 + 6 * (np - 1) + 8 > buf_end) {
      for (int i = 0; i < R; ++i) horizontal_row(row0 + i * stride, orow0 + i * ostride, p, xx, xx + 1);
      continue;
    }
    const int32_t* k = kp + static_cast<size_t>(xx - p.ox0) * np * 8;
    const uint8_t* px = row0 + xmin * 3;
    __m256i acc[R];
    for (int i = 0; i < R; ++i) acc[i] = round;
    for (int j = 0; j < np; ++j) {
      const __m256i kk = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(k + 8 * j));
      for (int i = 0; i < R; ++i) {
        const __m128i b = _mm_loadl_epi64(reinterpret_cast<const __m128i*>(px + i * stride + 6 * j));
        acc[i] = _mm256_add_epi32(acc[i], _mm256_mullo_epi32(_mm256_cvtepu8_epi32(_mm_shuffle_epi8(b, spread)), kk));
      }
    }
    for (int i = R - 1; i >= 0; --i) store_pixel_avx2(acc[i], orow0 + i * ostride + (xx - p.ox0) * 3);
  }
}
#endif

// The vertical pass's inner loops. The plain ones are the baseline build's (SSE2); the target_clones wrappers inline
// them into an AVX2 clone, which has the 32-bit multiply SSE2 lacks. Integer arithmetic: all compute the same bytes.
inline void vertical_accumulate_plain(int32_t* a, const uint8_t* srow, int32_t ky, int n) {
  for (int i = 0; i < n; ++i) a[i] += static_cast<int32_t>(srow[i]) * ky;
}
inline void vertical_store_plain(uint8_t* orow, const int32_t* a, int n) {
  for (int i = 0; i < n; ++i) orow[i] = clip8(a[i]);
}
__attribute__((target_clones("avx2", "default"))) void vertical_accumulate(int32_t* a, const uint8_t* srow, int32_t ky,
                                                                           int n) {
  vertical_accumulate_plain(a, srow, ky, n);
}
__attribute__((target_clones("avx2", "default"))) void vertical_store(uint8_t* orow, const int32_t* a, int n) {
  vertical_store_plain(orow, a, n);
}

// Source rows [p.sr0, p.sr1) in `rows` (row r of the image at rows.data row r - row_offset, full width) ->
// the augmented out_w x out_h image (zero outside the resized image, flipped if asked).
ImageU8 resize_crop_plan(const ImageU8& rows, int row_offset, const ResizePlan& p, const ImageAug& aug) {
  ImageU8 out;
  out.width = aug.out_w;
  out.height = aug.out_h;
  out.channels = 3;
  out.data.assign(static_cast<size_t>(aug.out_w) * aug.out_h * 3, 0);
  if (p.empty()) return out;
  SW_CHECK(rows.channels == 3 && row_offset <= p.sr0 && p.sr1 - row_offset <= rows.height, "resize: rows ",
           row_offset, "..", row_offset + rows.height, " do not cover ", p.sr0, "..", p.sr1);
  const int W = rows.width;
  const int ncol = p.ox1 - p.ox0;
  // horizontal pass: rows [sr0, sr1), output columns [ox0, ox1)
  std::vector<uint8_t> tmp;
  const uint8_t* src;        // row r of the pass input at src + (r - src_row0) * src_stride, column ox0 first
  size_t src_stride;         // bytes
  int src_row0;
  if (p.need_h) {
    const int nrow = p.sr1 - p.sr0;
    tmp.resize(static_cast<size_t>(nrow) * ncol * 3);
#if SW_RESIZE_X86
    if (aug.vector_passes && cpu_has_avx2()) {
      const uint8_t* buf_end = rows.data.data() + rows.data.size();
      const std::vector<int32_t> kp = pair_coefficients(p);
      auto src_row = [&](int r) { return rows.data.data() + static_cast<size_t>(r + p.sr0 - row_offset) * W * 3; };
      auto out_row = [&](int r) { return tmp.data() + static_cast<size_t>(r) * ncol * 3; };
      const size_t stride = static_cast<size_t>(W) * 3, ostride = static_cast<size_t>(ncol) * 3;
      int r = 0;
      for (; r + 3 < nrow; r += 4) horizontal_rows_avx2<4>(src_row(r), stride, buf_end, out_row(r), ostride, p, kp.data());
      for (; r < nrow; ++r) horizontal_rows_avx2<1>(src_row(r), stride, buf_end, out_row(r), ostride, p, kp.data());
    } else
#endif
    {
      for (int r = 0; r < nrow; ++r)
        horizontal_row(rows.data.data() + static_cast<size_t>(r + p.sr0 - row_offset) * W * 3,
                       tmp.data() + static_cast<size_t>(r) * ncol * 3, p, p.ox0, p.ox1);
    }
    src = tmp.data();
    src_stride = static_cast<size_t>(ncol) * 3;
    src_row0 = p.sr0;
  } else {
    src = rows.data.data() + static_cast<size_t>(p.ox0) * 3;
    src_stride = static_cast<size_t>(W) * 3;
    src_row0 = row_offset;
  }
  // vertical pass: output rows [oy0, oy1), straight into the crop
  const int n = ncol * 3;
  std::vector<int32_t> acc(static_cast<size_t>(n));
  for (int yy = p.oy0; yy < p.oy1; ++yy) {
    uint8_t* orow = out.data.data() + (static_cast<size_t>(yy - aug.crop_y) * aug.out_w + (p.ox0 - aug.crop_x)) * 3;
    if (!p.need_v) {
      std::memcpy(orow, src + static_cast<size_t>(yy - src_row0) * src_stride, static_cast<size_t>(n));
      continue;
    }
    const int ymin = p.bv[yy * 2], ycnt = p.bv[yy * 2 + 1];
    const int32_t* k = &p.kv[static_cast<size_t>(yy) * p.ksv];
    std::fill(acc.begin(), acc.end(), 1 << (kPrecisionBits - 1));
    int32_t* a = acc.data();
    const bool vec = aug.vector_passes;
    for (int y = 0; y < ycnt; ++y) {
      const uint8_t* srow = src + static_cast<size_t>(ymin + y - src_row0) * src_stride;
      vec ? vertical_accumulate(a, srow, k[y], n) : vertical_accumulate_plain(a, srow, k[y], n);
    }
    vec ? vertical_store(orow, a, n) : vertical_store_plain(orow, a, n);
  }
  if (aug.flip) flip_horizontal(out);
  return out;
}


}  // namespace

ImageU8 augment_rows(const ImageU8& rows, int row_offset, int full_h, const ImageAug& aug) {
  ResizePlan p = plan_resize(rows.width, full_h, aug);
  return resize_crop_plan(rows, row_offset, p, aug);
}

bool vector_resize_supported() {
#if SW_RESIZE_X86
  return cpu_has_avx2();
#else
  return false;
#endif
}

ImageU8 decode_augmented_jpeg(const std::string& bytes, const std::string& what, const ImageAug& aug) {
  std::string message;
  int W = 0, H = 0;
  if (!jpeg_size(bytes, &W, &H, message)) SW_THROW(DataError, what, ": cannot decode JPEG: ", message);
  ResizePlan p = plan_resize(W, H, aug);
  JpegRows rows;
  int fw = 0, fh = 0;
  // at least one row is decoded, so that a stream corrupt from its start is reported even for an empty crop
  const int r0 = p.empty() ? 0 : p.sr0, r1 = p.empty() ? 1 : p.sr1;
  if (!decode_jpeg_rows(bytes, rows, message, /*bgr=*/true, r0, r1, &fw, &fh))
    SW_THROW(DataError, what, ": cannot decode JPEG: ", message);
  return resize_crop_plan(image_of(std::move(rows)), r0, p, aug);
}

ImageU8 load_augmented_image(const std::string& path, const ImageAug& aug) {
  std::string bytes;
  try {
    bytes = json::read_text_file(path);
  } catch (const DataError&) {
    SW_THROW(DataError, path, ": cannot open image");
  }
  return decode_augmented_jpeg(bytes, path, aug);
}

// ---------------------------------------------------------------- augmentation

Eigen::Matrix4d ImageAug::ida() const {
  Eigen::Matrix2d A = resize * Eigen::Matrix2d::Identity();
  Eigen::Vector2d b(-crop_x, -crop_y);
  if (flip) {
    Eigen::Matrix2d F;
    F << -1, 0, 0, 1;
    A = F * A;
    b = F * b + Eigen::Vector2d(out_w, 0);
  }
  Eigen::Matrix4d m = Eigen::Matrix4d::Identity();
  m.topLeftCorner<2, 2>() = A;
  m.block<2, 1>(0, 2) = b;
  return m;
}

ImageAug test_augmentation(int src_h, int src_w, int in_h, int in_w) {
  ImageAug a;
  a.resize = std::max(static_cast<double>(in_h) / src_h, static_cast<double>(in_w) / src_w);
  a.resize_w = static_cast<int>(src_w * a.resize);
  a.resize_h = static_cast<int>(src_h * a.resize);
  a.crop_y = a.resize_h - in_h;
  a.crop_x = static_cast<int>(std::max(0, a.resize_w - in_w) / 2.0);
  a.out_w = in_w;
  a.out_h = in_h;
  return a;
}

ImageAug train_augmentation(int src_h, int src_w, int in_h, int in_w, double lo, double hi, bool rand_flip,
                            std::mt19937_64& rng) {
  ImageAug a;
  a.resize = lo + (hi - lo) * uniform01(rng);
  a.resize_w = static_cast<int>(src_w * a.resize);
  a.resize_h = static_cast<int>(src_h * a.resize);
  a.crop_y = a.resize_h - in_h;
  a.crop_x = static_cast<int>(uniform01(rng) * std::max(0, a.resize_w - in_w));
  a.flip = rand_flip && uniform01(rng) < 0.5;
  a.out_w = in_w;
  a.out_h = in_h;
  return a;
}

ResizeRangeCheck check_resize_range(int src_h, int src_w, int in_h, int in_w, double lo, double hi,
                                    const std::string& key) {
  SW_CHECK(src_h > 0 && src_w > 0 && in_h > 0 && in_w > 0, "check_resize_range: bad sizes ", src_h, "x", src_w, " -> ",
           in_h, "x", in_w);
  ResizeRangeCheck c;
  c.test_scale = test_augmentation(src_h, src_w, in_h, in_w).resize;
  c.test_scale_in_range = lo <= c.test_scale && c.test_scale <= hi;
  // the resized image at r = lo, placed in the input box as train_augmentation crops it
  const double w_lo = static_cast<int>(src_w * lo), h_lo = static_cast<int>(src_h * lo);
  c.max_zero_fill = 1.0 - std::min(1.0, w_lo / in_w) * std::min(1.0, h_lo / in_h);
  c.suggested_lo = c.test_scale * 0.38 / 0.44;
  c.suggested_hi = c.test_scale * 0.55 / 0.44;
  if (!c.test_scale_in_range) {
    auto f = [](double v, int digits) {
      char b[32];
      std::snprintf(b, sizeof b, "%.*f", digits, v);
      return std::string(b);
    };
    c.warning = key + " [" + f(lo, 3) + ", " + f(hi, 3) + "] does not contain the test-time scale " + f(c.test_scale, 3) +
                " of " + std::to_string(src_w) + "x" + std::to_string(src_h) + " -> " + std::to_string(in_w) + "x" +
                std::to_string(in_h) + " images: the network is trained at scales it is never evaluated at" +
                (c.max_zero_fill > 0 ? ", and up to " + f(100 * c.max_zero_fill, 0) + " % of a training input is zero fill"
                                     : std::string()) +
                "; the reference's relative range is [" + f(c.suggested_lo, 3) + ", " + f(c.suggested_hi, 3) +
                "] (docs/data.md, \"Image pipeline\")";
  }
  return c;
}

ImageU8 apply_augmentation(const ImageU8& img, const ImageAug& aug) {
  ImageU8 r = resize_bicubic_pillow(img, aug.resize_w, aug.resize_h);
  ImageU8 c = crop_zero_fill(r, aug.crop_x, aug.crop_y, aug.out_w, aug.out_h);
  if (aug.flip) flip_horizontal(c);
  return c;
}

namespace {
constexpr const float* kMean = kImageMeanRGB;
constexpr const float* kStd = kImageStdRGB;
}  // namespace

void bgr_to_rgb_planes(const ImageU8& bgr, float* out) {
  SW_CHECK(bgr.channels == 3, "bgr_to_rgb_planes: expected 3 channels, got ", bgr.channels);
  const size_t plane = static_cast<size_t>(bgr.height) * bgr.width;
  const uint8_t* p = bgr.data.data();
  float *r = out, *g = out + plane, *b = out + 2 * plane;
  for (size_t i = 0; i < plane; ++i) {
    b[i] = p[i * 3 + 0];
    g[i] = p[i * 3 + 1];
    r[i] = p[i * 3 + 2];
  }
}

void normalize_planes(float* rgb, size_t plane) {
  for (int c = 0; c < 3; ++c) {
    float* o = rgb + c * plane;
    for (size_t i = 0; i < plane; ++i) o[i] = (o[i] - kMean[c]) / kStd[c];
  }
}

void normalize_image_into(const ImageU8& bgr, float* out) {
  SW_CHECK(bgr.channels == 3, "normalize_image: expected 3 channels, got ", bgr.channels);
  const size_t plane = static_cast<size_t>(bgr.height) * bgr.width;
  const uint8_t* p = bgr.data.data();
  for (int c = 0; c < 3; ++c) {  // output RGB channel c comes from BGR channel 2 - c
    float* o = out + c * plane;
    const uint8_t* s = p + (2 - c);
    const float m = kMean[c], sd = kStd[c];
    for (size_t i = 0; i < plane; ++i) o[i] = (static_cast<float>(s[i * 3]) - m) / sd;
  }
}

torch::Tensor normalize_image(const ImageU8& bgr) {
  torch::Tensor out = torch::empty({3, bgr.height, bgr.width}, torch::kFloat);
  normalize_image_into(bgr, out.data_ptr<float>());
  return out;
}

}  // namespace sw
