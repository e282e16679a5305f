// Image pipeline (docs/data-eval.md §3): JPEG decode, Pillow-exact antialiased BICUBIC resize, zero-filled crop,
// horizontal flip, the augmentation draw and its 4x4 image-augmentation (IDA) matrix, normalisation.
#pragma once
#include <torch/torch.h>

#include <Eigen/Dense>
#include <cstdint>
#include <random>
#include <string>
#include <vector>

namespace sw {

/// 8-bit interleaved image, row-major H x W x C (C = 3, BGR after decoding, as cv2/mmcv).
struct ImageU8 {
  int height = 0, width = 0, channels = 3;
  std::vector<uint8_t> data;
  uint8_t& at(int y, int x, int c) { return data[(static_cast<size_t>(y) * width + x) * channels + c]; }
  uint8_t at(int y, int x, int c) const { return data[(static_cast<size_t>(y) * width + x) * channels + c]; }
};

/// Decode JPEG bytes to BGR with libjpeg(-turbo) defaults (JDCT_ISLOW, fancy upsampling). `what` names the
/// source in errors (DataError on a corrupt or truncated stream).
ImageU8 decode_jpeg_libjpeg(const std::string& bytes, const std::string& what);
#ifdef SW_HAVE_OPENCV
/// Decode with cv::imdecode(IMREAD_COLOR) (BGR).
ImageU8 decode_jpeg_opencv(const std::string& bytes, const std::string& what);
#endif
/// Read and decode a JPEG file to BGR: OpenCV when built with it (SW_HAVE_OPENCV), else libjpeg.
ImageU8 read_jpeg(const std::string& path);

/// Exact port of Pillow's Image.resize(size, BICUBIC) for 8-bit images (ImagingResample: a = -0.5, support
/// 2 * max(1, scale), separable horizontal then vertical pass, fixed-point coefficients with PRECISION_BITS =
/// 32 - 8 - 2, rounding and clipping to uint8 after each pass).
ImageU8 resize_bicubic_pillow(const ImageU8& in, int out_width, int out_height);

/// PIL crop((x0, y0, x0 + w, y0 + h)): pixels outside the source are 0.
ImageU8 crop_zero_fill(const ImageU8& in, int x0, int y0, int w, int h);
/// PIL transpose(FLIP_LEFT_RIGHT), in place.
void flip_horizontal(ImageU8& img);

/// One augmentation draw, shared by all images of a sample (docs/data-eval.md §3.2).
struct ImageAug {
  double resize = 1;            ///< nominal scale r (the IDA uses r, not resize_w / W)
  int resize_w = 0, resize_h = 0;  ///< (int(W r), int(H r)) with the nominal source size (H, W)
  int crop_x = 0, crop_y = 0;   ///< crop box origin in the resized image; the box is input_w x input_h
  int out_w = 0, out_h = 0;     ///< network input size
  bool flip = false;
  /// the resize passes' AVX2 code where the CPU has it (byte-identical to the scalar passes, tested); false: the
  /// scalar passes (`bench --mode loader` times both, `--scalar-resize` runs the whole loader on them)
  bool vector_passes = true;
  /// 4x4 IDA: [0:2, 0:2] = A, [0:2, 2] = b with A = r I, b = -(crop_x, crop_y); flip: u' = out_w - u.
  Eigen::Matrix4d ida() const;
};

/// Test-time transform: r = max(in_h / H, in_w / W), bottom crop, horizontally centred
/// (crop_x = int(max(0, newW - in_w) / 2)), no flip. Sizes are (H, W).
ImageAug test_augmentation(int src_h, int src_w, int in_h, int in_w);
/// Training draw: r ~ U(lo, hi), crop_y = newH - in_h (bottom), crop_x = int(U(0, max(0, newW - in_w))),
/// flip with p = 0.5 if `rand_flip`. Draw order: resize, crop_x, flip (deterministic for a given rng state).
ImageAug train_augmentation(int src_h, int src_w, int in_h, int in_w, double lo, double hi, bool rand_flip,
                            std::mt19937_64& rng);

/// How the training resize range relates to the test transform for one source/input size (docs/data-eval.md §3.2):
/// the test scale r_test = max(in_h / H, in_w / W) should lie inside [lo, hi], or the network is evaluated at a
/// scale it never saw in training; a training scale below r_test leaves part of the input box outside the resized
/// image (zero fill). The reference's range [0.38, 0.55] is for 1600 x 900 -> 704 x 256 (r_test = 0.44): a source
/// of another size needs the same relative range, r_test * [0.38, 0.55] / 0.44.
struct ResizeRangeCheck {
  double test_scale = 0;       ///< r_test
  bool test_scale_in_range = false;
  double max_zero_fill = 0;    ///< share of the input box that is zero fill at r = lo (0 when the image covers it)
  double suggested_lo = 0, suggested_hi = 0;  ///< r_test * 0.38 / 0.44, r_test * 0.55 / 0.44
  /// A one-line explanation naming `key` (the config key of the range) when the test scale is outside the range;
  /// empty otherwise.
  std::string warning;
};
ResizeRangeCheck check_resize_range(int src_h, int src_w, int in_h, int in_w, double lo, double hi,
                                    const std::string& key = "data.augment.resize_lim");

/// resize -> crop -> flip of one decoded image (the image is first resized to (resize_w, resize_h) whatever
/// its real size, as PIL does with the nominal dims).
ImageU8 apply_augmentation(const ImageU8& img, const ImageAug& aug);

/// Decode + apply_augmentation in one step, computing only what the crop keeps: the source rows above the
/// crop's window are skipped (jpeg_skip_scanlines), those below are not decoded, and the Pillow passes run only
/// on the kept region. Byte-identical to apply_augmentation(decode, aug) (tested); decodes with libjpeg-turbo
/// (bit-identical to OpenCV, tested). DataError naming `what` / `path` on a corrupt or unreadable file.
/// The fused path's resize passes use AVX2 where the CPU has it and aug.vector_passes is set.
/// Whether this CPU runs the vector passes (AVX2).
bool vector_resize_supported();
ImageU8 decode_augmented_jpeg(const std::string& bytes, const std::string& what, const ImageAug& aug);
ImageU8 load_augmented_image(const std::string& path, const ImageAug& aug);
/// The same resize/crop/flip on already decoded rows: `rows` holds image rows [row_offset, row_offset +
/// rows.height) of an image `full_h` rows high (full width); they must cover the rows the crop needs.
ImageU8 augment_rows(const ImageU8& rows, int row_offset, int full_h, const ImageAug& aug);

/// Normalisation constants (docs/data-eval.md §3.5), per R, G, B.
inline constexpr float kImageMeanRGB[3] = {123.675f, 116.28f, 103.53f};
inline constexpr float kImageStdRGB[3] = {58.395f, 57.12f, 57.375f};

/// BGR uint8 -> three float planes R, G, B (values 0..255) at `out` (3 * H * W floats).
void bgr_to_rgb_planes(const ImageU8& bgr, float* out);
/// In place: (x - [123.675, 116.28, 103.53]) / [58.395, 57.12, 57.375] per R, G, B plane.
void normalize_planes(float* rgb, size_t plane);
/// normalize_image into preallocated memory (3 * H * W floats).
void normalize_image_into(const ImageU8& bgr, float* out);
/// (3, H, W) float32: BGR -> RGB, then (x - [123.675, 116.28, 103.53]) / [58.395, 57.12, 57.375] per RGB channel.
torch::Tensor normalize_image(const ImageU8& bgr);

}  // namespace sw
