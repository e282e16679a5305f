// Image pipeline: JPEG decoders agree, Pillow-exact BICUBIC resize (against Debian's python3-pil when
// present), crop/flip semantics, augmentation draws and the IDA matrix, normalisation.
#include <cstdio>
#include <filesystem>
#include <random>


#include "core/error.h"
#include "data/image.h"
#include "io/jpeg.h"
#include "test_util.h"

using namespace sw;
using sw::test::TempDir;

namespace {

std::string front_image(const std::string& shared) {
  return shared +
         "/realdata/nuScenes-Minimal-Visualization/data/samples/CAM_FRONT/"
         "n015-2018-10-08-15-36-50+0800__CAM_FRONT__1538984233512470.jpg";
}

bool have_pil() {
  static int ok = -1;
  if (ok < 0) ok = sw::test::run(std::string(SW_PYTHON) + " -c 'import PIL.Image'").code == 0;
  return ok == 1;
}

/// Resize raw HxWx3 bytes with Pillow's Image.resize(size, BICUBIC) (default filter) and read the result back.
std::string pil_resize(const TempDir& d, const ImageU8& img, int w, int h) {
  std::string in = d / "in.raw", out = d / "out.raw";
  sw::test::write_file(in, std::string(img.data.begin(), img.data.end()));
  std::string cmd = std::string(SW_PYTHON) + " -c \"from PIL import Image; im = Image.frombytes('RGB', (" +
                    std::to_string(img.width) + ", " + std::to_string(img.height) + "), open('" + in +
                    "', 'rb').read()); open('" + out + "', 'wb').write(im.resize((" + std::to_string(w) + ", " +
                    std::to_string(h) + "), Image.BICUBIC).tobytes())\"";
  auto r = sw::test::run(cmd);
  EXPECT_EQ(r.code, 0) << r.output;
  return sw::test::read_file(out);
}

ImageU8 pattern(int w, int h) {
  ImageU8 img;
  img.width = w;
  img.height = h;
  img.data.resize(static_cast<size_t>(w) * h * 3);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x)
      for (int c = 0; c < 3; ++c) img.at(y, x, c) = static_cast<uint8_t>(((x * 37) ^ (y * 91) ^ (c * 53)) & 255);
  return img;
}

}  // namespace

TEST(Image, DecodersAgreeOnRealJpeg) {
  SW_REQUIRE_REALDATA(shared);
  std::string bytes = sw::test::read_file(front_image(shared));
  ImageU8 a = decode_jpeg_libjpeg(bytes, "front.jpg");
  EXPECT_EQ(a.width, 1600);
  EXPECT_EQ(a.height, 900);
#ifdef SW_HAVE_OPENCV
  ImageU8 b = decode_jpeg_opencv(bytes, "front.jpg");
  ASSERT_EQ(b.data.size(), a.data.size());
  EXPECT_TRUE(a.data == b.data) << "libjpeg and OpenCV decodes differ";
#endif
  ImageU8 c = read_jpeg(front_image(shared));
  EXPECT_TRUE(c.data == a.data);
}

TEST(Image, CorruptJpegIsDataError) {
  SW_REQUIRE_REALDATA(shared);
  std::string bytes = sw::test::read_file(front_image(shared));
  try {
    decode_jpeg_libjpeg(bytes.substr(0, bytes.size() / 3), "cut.jpg");
    FAIL() << "truncated JPEG accepted";
  } catch (const DataError& e) {
    EXPECT_NE(std::string(e.what()).find("cut.jpg: cannot decode JPEG"), std::string::npos) << e.what();
  }
  EXPECT_THROW(decode_jpeg_libjpeg("not a jpeg at all", "x.jpg"), DataError);
  EXPECT_THROW(read_jpeg("/nonexistent/a.jpg"), DataError);
}

TEST(Image, ResizeMatchesPillowOnRealImage) {
  SW_REQUIRE_REALDATA(shared);
  if (!have_pil()) GTEST_SKIP() << "python3-pil absent";
  TempDir d;
  ImageU8 img = read_jpeg(front_image(shared));
  // test scale 0.44 and the two ends of the training range
  for (auto wh : {std::pair<int, int>{704, 396}, {608, 342}, {880, 495}}) {
    ImageU8 r = resize_bicubic_pillow(img, wh.first, wh.second);
    std::string ref = pil_resize(d, img, wh.first, wh.second);
    ASSERT_EQ(ref.size(), r.data.size());
    size_t diff = 0;
    for (size_t i = 0; i < ref.size(); ++i) diff += static_cast<uint8_t>(ref[i]) != r.data[i];
    EXPECT_EQ(diff, 0u) << wh.first << "x" << wh.second << ": " << diff << " bytes differ from Pillow";
  }
}

TEST(Image, ResizeMatchesPillowUpscaleAndOneAxis) {
  if (!have_pil()) GTEST_SKIP() << "python3-pil absent";
  TempDir d;
  ImageU8 img = pattern(37, 23);
  for (auto wh : {std::pair<int, int>{100, 61}, {37, 50}, {15, 23}, {5, 3}}) {
    ImageU8 r = resize_bicubic_pillow(img, wh.first, wh.second);
    std::string ref = pil_resize(d, img, wh.first, wh.second);
    ASSERT_EQ(ref.size(), r.data.size());
    EXPECT_TRUE(std::equal(ref.begin(), ref.end(), r.data.begin(),
                           [](char a, uint8_t b) { return static_cast<uint8_t>(a) == b; }))
        << wh.first << "x" << wh.second;
  }
}

TEST(Image, ResizeOfConstantImageIsConstant) {
  ImageU8 img;
  img.width = 40;
  img.height = 30;
  img.data.assign(40 * 30 * 3, 200);
  ImageU8 r = resize_bicubic_pillow(img, 17, 11);
  for (uint8_t v : r.data) EXPECT_EQ(v, 200);
}

TEST(Image, CropFlipAndIda) {
  ImageU8 img = pattern(10, 6);
  ImageU8 c = crop_zero_fill(img, 7, 4, 5, 3);  // runs past the right and bottom edges
  EXPECT_EQ(c.at(0, 0, 1), img.at(4, 7, 1));
  EXPECT_EQ(c.at(1, 2, 0), img.at(5, 9, 0));
  EXPECT_EQ(c.at(0, 3, 0), 0);  // x = 10 is outside
  EXPECT_EQ(c.at(2, 0, 2), 0);  // y = 6 is outside
  ImageU8 f = img;
  flip_horizontal(f);
  EXPECT_EQ(f.at(2, 0, 0), img.at(2, 9, 0));
  EXPECT_EQ(f.at(2, 9, 2), img.at(2, 0, 2));

  ImageAug t = test_augmentation(900, 1600, 256, 704);
  EXPECT_DOUBLE_EQ(t.resize, 0.44);
  EXPECT_EQ(t.resize_w, 704);
  EXPECT_EQ(t.resize_h, 396);
  EXPECT_EQ(t.crop_x, 0);
  EXPECT_EQ(t.crop_y, 140);
  Eigen::Vector4d p = t.ida() * Eigen::Vector4d(800 * 5.0, 450 * 5.0, 5.0, 1.0);  // (u d, v d, d, 1)
  EXPECT_NEAR(p.x() / p.z(), 352.0, 1e-9);
  EXPECT_NEAR(p.y() / p.z(), 58.0, 1e-9);
  ImageAug fl = t;
  fl.flip = true;
  Eigen::Vector4d q = fl.ida() * Eigen::Vector4d(100 * 2.0, 450 * 2.0, 2.0, 1.0);
  EXPECT_NEAR(q.x() / q.z(), 704 - 44.0, 1e-9);  // u' = W - u, not W - 1 - u
  EXPECT_NEAR(q.y() / q.z(), 58.0, 1e-9);
  // tiny config sizes
  ImageAug tiny = test_augmentation(198, 352, 96, 256);
  EXPECT_EQ(tiny.resize_w, 256);
  EXPECT_EQ(tiny.resize_h, 144);
  EXPECT_EQ(tiny.crop_y, 48);
}

TEST(Image, TrainAugmentationDraws) {
  std::mt19937_64 a(5), b(5);
  int flips = 0;
  for (int i = 0; i < 400; ++i) {
    ImageAug x = train_augmentation(900, 1600, 256, 704, 0.38, 0.55, true, a);
    ImageAug y = train_augmentation(900, 1600, 256, 704, 0.38, 0.55, true, b);
    EXPECT_EQ(x.resize, y.resize);  // deterministic per seed
    EXPECT_GE(x.resize, 0.38);
    EXPECT_LT(x.resize, 0.55);
    EXPECT_EQ(x.resize_w, static_cast<int>(1600 * x.resize));
    EXPECT_EQ(x.crop_y, x.resize_h - 256);
    EXPECT_GE(x.crop_x, 0);
    EXPECT_LE(x.crop_x, std::max(0, x.resize_w - 704));
    flips += x.flip;
  }
  EXPECT_GT(flips, 150);
  EXPECT_LT(flips, 250);
  std::mt19937_64 c(1);
  EXPECT_FALSE(train_augmentation(900, 1600, 256, 704, 0.38, 0.55, false, c).flip);
}

TEST(Image, ResizeRangeCheckFlagsATrainingRangeThatMissesTheTestScale) {
  // the reference: 1600 x 900 -> 704 x 256, r_test = max(256 / 900, 704 / 1600) = 0.44 inside [0.38, 0.55];
  // at r = 0.38 the image is 608 x 342: 608 / 704 of the box's width is covered -> 96 / 704 = 13.6 % zero fill
  ResizeRangeCheck ref = check_resize_range(900, 1600, 256, 704, 0.38, 0.55);
  EXPECT_DOUBLE_EQ(ref.test_scale, 0.44);
  EXPECT_TRUE(ref.test_scale_in_range);
  EXPECT_NEAR(ref.max_zero_fill, 96.0 / 704.0, 1e-12);
  EXPECT_TRUE(ref.warning.empty()) << ref.warning;
  EXPECT_NEAR(ref.suggested_lo, 0.38, 1e-12);
  EXPECT_NEAR(ref.suggested_hi, 0.55, 1e-12);
  // the same absolute range on 352 x 198 -> 256 x 96: r_test = 256 / 352 = 0.7273 is outside; at r = 0.38 the image
  // is int(133.76) x int(75.24) = 133 x 75: covered (133 / 256) * (75 / 96) = 0.4059 of the box
  ResizeRangeCheck tiny = check_resize_range(198, 352, 96, 256, 0.38, 0.55, "data.augment.resize_lim");
  EXPECT_NEAR(tiny.test_scale, 256.0 / 352.0, 1e-12);
  EXPECT_FALSE(tiny.test_scale_in_range);
  EXPECT_NEAR(tiny.max_zero_fill, 1.0 - (133.0 / 256.0) * (75.0 / 96.0), 1e-12);
  EXPECT_NEAR(tiny.suggested_lo, 256.0 / 352.0 * 0.38 / 0.44, 1e-12);
  EXPECT_NEAR(tiny.suggested_hi, 256.0 / 352.0 * 0.55 / 0.44, 1e-12);
  EXPECT_NE(tiny.warning.find("data.augment.resize_lim [0.380, 0.550]"), std::string::npos) << tiny.warning;
  EXPECT_NE(tiny.warning.find("0.727"), std::string::npos) << tiny.warning;
  EXPECT_NE(tiny.warning.find("59 % of a training input is zero fill"), std::string::npos) << tiny.warning;
  EXPECT_NE(tiny.warning.find("[0.628, 0.909]"), std::string::npos) << tiny.warning;
  // the suggested range passes; a range above the test scale is flagged without zero fill
  EXPECT_TRUE(check_resize_range(198, 352, 96, 256, tiny.suggested_lo, tiny.suggested_hi).warning.empty());
  ResizeRangeCheck high = check_resize_range(198, 352, 96, 256, 0.8, 1.0);
  EXPECT_FALSE(high.test_scale_in_range);
  EXPECT_EQ(high.max_zero_fill, 0.0);
  EXPECT_EQ(high.warning.find("zero fill"), std::string::npos) << high.warning;
  EXPECT_THROW(check_resize_range(0, 352, 96, 256, 0.5, 0.6), Error);
}

TEST(Image, ApplyAndNormalize) {
  ImageU8 img;
  img.width = 160;
  img.height = 90;
  img.data.resize(160 * 90 * 3);
  for (size_t i = 0; i < img.data.size(); i += 3) {
    img.data[i] = 10;       // B
    img.data[i + 1] = 120;  // G
    img.data[i + 2] = 240;  // R
  }
  ImageAug aug = test_augmentation(90, 160, 32, 64);  // r = 0.4 -> 64 x 36, crop rows 4..36
  ImageU8 out = apply_augmentation(img, aug);
  EXPECT_EQ(out.width, 64);
  EXPECT_EQ(out.height, 32);
  torch::Tensor t = normalize_image(out);
  EXPECT_EQ(t.sizes(), (std::vector<int64_t>{3, 32, 64}));
  EXPECT_NEAR(t[0][5][5].item<float>(), (240 - 123.675f) / 58.395f, 1e-6);  // channel 0 is R
  EXPECT_NEAR(t[1][5][5].item<float>(), (120 - 116.28f) / 57.12f, 1e-6);
  EXPECT_NEAR(t[2][5][5].item<float>(), (10 - 103.53f) / 57.375f, 1e-6);
  // a crop past the right edge (r < 0.44 in training) is zero-filled before normalisation
  ImageAug wide = aug;
  wide.crop_x = 10;
  ImageU8 z = apply_augmentation(img, wide);
  EXPECT_EQ(z.at(0, 63, 0), 0);
  EXPECT_EQ(z.at(0, 53, 2), 240);
}

namespace {

/// Baseline JPEG of `img` (BGR): quality 90, chroma subsampling h x v (2x2 = 4:2:0, 1x1 = 4:4:4).
std::string encode_bgr_jpeg(const ImageU8& img, int h_samp, int v_samp) {
  JpegEncodeOptions o;
  o.quality = 90;
  o.bgr = true;
  o.h_samp = h_samp;
  o.v_samp = v_samp;
  return encode_jpeg(img.data.data(), img.width, img.height, o);
}

void expect_fused_equals_reference(const std::string& bytes, const ImageAug& aug, const std::string& what) {
  ImageU8 ref = apply_augmentation(decode_jpeg_libjpeg(bytes, what), aug);
  ImageU8 got = decode_augmented_jpeg(bytes, what, aug);
  ASSERT_EQ(got.width, ref.width) << what;
  ASSERT_EQ(got.height, ref.height) << what;
  size_t diff = 0;
  for (size_t i = 0; i < ref.data.size(); ++i) diff += ref.data[i] != got.data[i];
  EXPECT_EQ(diff, 0u) << what << ": r " << aug.resize << " crop " << aug.crop_x << "," << aug.crop_y << " flip "
                      << aug.flip;
}

}  // namespace

// The fused decode (skipped top rows, no rows below the crop) + region-only Pillow passes is byte-identical to
// full decode -> full resize -> crop -> flip, for the test transform and many training draws (including
// r < 0.44, where the crop runs past the right edge, and flips), on real 1600x900 camera images.
TEST(Image, FusedDecodeResizeCropIsExactOnRealImages) {
  SW_REQUIRE_REALDATA(shared);
  const std::string dir = shared + "/realdata/nuScenes-Minimal-Visualization/data/samples/";
  std::vector<std::string> files;
  for (const char* cam : {"CAM_FRONT", "CAM_BACK_LEFT", "CAM_FRONT_RIGHT"}) {
    for (const auto& e : std::filesystem::directory_iterator(dir + cam)) {
      files.push_back(e.path().string());
      break;
    }
  }
  ASSERT_EQ(files.size(), 3u);
  std::mt19937_64 rng(5);
  for (const auto& f : files) {
    const std::string bytes = sw::test::read_file(f);
    expect_fused_equals_reference(bytes, test_augmentation(900, 1600, 256, 704), f);
    for (int k = 0; k < 4; ++k)
      expect_fused_equals_reference(bytes, train_augmentation(900, 1600, 256, 704, 0.38, 0.55, true, rng), f);
  }
  // load_augmented_image (the loader's path) reads the same
  ImageAug a = test_augmentation(900, 1600, 256, 704);
  ImageU8 ref = apply_augmentation(read_jpeg(files[0]), a);
  EXPECT_EQ(load_augmented_image(files[0], a).data, ref.data);
}

// Odd sizes, both chroma subsamplings, one-axis resizes, a crop above the bottom (rows below not decoded),
// upscaling, and a crop entirely outside the image.
TEST(Image, FusedDecodeResizeCropIsExactOnSyntheticJpegs) {
  for (int samp : {1, 2}) {
    ImageU8 img = pattern(333, 211);
    for (int y = 0; y < img.height; ++y)  // smooth + texture, so that the decoder's upsampling matters
      for (int x = 0; x < img.width; ++x) img.at(y, x, 1) = static_cast<uint8_t>((x + 2 * y) & 255);
    const std::string bytes = encode_bgr_jpeg(img, samp, samp);
    auto aug = [](int rw, int rh, int cx, int cy, int ow, int oh, bool flip) {
      ImageAug a;
      a.resize = static_cast<double>(rw) / 333;
      a.resize_w = rw, a.resize_h = rh, a.crop_x = cx, a.crop_y = cy, a.out_w = ow, a.out_h = oh, a.flip = flip;
      return a;
    };
    const std::string what = "synthetic 4:" + std::string(samp == 2 ? "2:0" : "4:4");
    expect_fused_equals_reference(bytes, aug(150, 95, 10, 95 - 64, 128, 64, false), what);   // bottom crop
    expect_fused_equals_reference(bytes, aug(150, 95, 40, 13, 128, 40, true), what);         // middle rows
    expect_fused_equals_reference(bytes, aug(333, 120, -5, 0, 340, 120, false), what);       // vertical only
    expect_fused_equals_reference(bytes, aug(200, 211, 0, 100, 200, 111, false), what);      // horizontal only
    expect_fused_equals_reference(bytes, aug(333, 211, 3, 7, 100, 50, true), what);          // no resize
    expect_fused_equals_reference(bytes, aug(500, 317, 100, 200, 256, 117, false), what);    // upscale
    expect_fused_equals_reference(bytes, aug(150, 95, 400, 0, 64, 32, false), what);         // outside: zeros
    expect_fused_equals_reference(bytes, aug(61, 40, 0, 0, 61, 40, true), what);             // strong downscale: 23 taps
  }
}

// A truncated or corrupt JPEG through the loader's path is a DataError naming the file.
TEST(Image, FusedDecodeRefusesCorruptJpeg) {
  TempDir d;
  ImageU8 img = pattern(320, 180);
  const std::string bytes = encode_bgr_jpeg(img, 2, 2);
  const ImageAug a = test_augmentation(180, 320, 64, 176);
  sw::test::write_file(d / "trunc.jpg", bytes.substr(0, bytes.size() * 6 / 10));
  sw::test::write_file(d / "garbage.jpg", "not a jpeg at all");
  for (const char* name : {"trunc.jpg", "garbage.jpg", "missing.jpg"}) {
    const std::string p = d / name;
    try {
      load_augmented_image(p, a);
      ADD_FAILURE() << name << " was accepted";
    } catch (const DataError& e) {
      EXPECT_NE(std::string(e.what()).find(p), std::string::npos) << e.what();
    }
  }
}
