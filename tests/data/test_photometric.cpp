// Photometric jitter (docs/data-eval.md §3.4): the float formulas against the reference's torch implementation
// (GpuPhotoMetricDistortion with kornia's rgb_to_hsv / hsv_to_rgb, run here on CPU torch with fixed draws),
// the draw statistics, and the wiring in the sample loader (independent draw per image, reproducible per seed).
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <set>

#include "data/dataset.h"
#include "data/image.h"
#include "data/photometric.h"
#include "test_util.h"

using namespace sw;
using sw::test::TempDir;

namespace {

const char* kReferencePy = R"PY(
import sys, numpy as np, torch
n, h, w = (int(v) for v in sys.argv[1:4])
x = torch.from_numpy(np.fromfile(sys.argv[4], dtype=np.float32).reshape(n, 3, h, w).copy())
P = [l.split() for l in open(sys.argv[5]).read().strip().split('\n')]
def rgb_to_hsv(image, eps=1e-8):
    image = image / 255.0
    max_rgb, argmax_rgb = image.max(-3)
    min_rgb, argmin_rgb = image.min(-3)
    deltac = max_rgb - min_rgb
    v = max_rgb
    s = deltac / (max_rgb + eps)
    deltac = torch.where(deltac == 0, torch.ones_like(deltac), deltac)
    rc, gc, bc = torch.unbind((max_rgb.unsqueeze(-3) - image), dim=-3)
    h1 = bc - gc
    h2 = (rc - bc) + 2.0 * deltac
    h3 = (gc - rc) + 4.0 * deltac
    h = torch.stack((h1, h2, h3), dim=-3) / deltac.unsqueeze(-3)
    h = torch.gather(h, dim=-3, index=argmax_rgb.unsqueeze(-3)).squeeze(-3)
    h = (h / 6.0) % 1.0
    return torch.stack((h * 360.0, s, v * 255.0), dim=-3)
def hsv_to_rgb(image):
    h = image[..., 0, :, :] / 360.0
    s = image[..., 1, :, :]
    v = image[..., 2, :, :] / 255.0
    hi = torch.floor(h * 6) % 6
    f = ((h * 6) % 6) - hi
    one = torch.tensor(1.0, dtype=image.dtype)
    p = v * (one - s); q = v * (one - f * s); t = v * (one - (one - f) * s)
    hi = hi.long()
    indices = torch.stack([hi, hi + 6, hi + 12], dim=-3)
    out = torch.stack((v, q, p, p, t, v, t, v, v, q, p, p, p, p, t, v, v, q), dim=-3)
    return torch.gather(out, -3, indices) * 255.0
# per image: mode b delta c alpha s sat hflag hue swap p0 p1 p2
for i, p in enumerate(P):
    if int(p[1]): x[i] += float(p[2])
    if int(p[0]) == 0 and int(p[3]): x[i] *= float(p[4])
x = rgb_to_hsv(x)
for i, p in enumerate(P):
    if int(p[5]): x[i, 1] *= float(p[6])
    if int(p[7]): x[i, 0] += float(p[8])
x[:, 0][x[:, 0] > 360] -= 360
x[:, 0][x[:, 0] < 0] += 360
x = hsv_to_rgb(x)
for i, p in enumerate(P):
    if int(p[0]) == 1 and int(p[3]): x[i] *= float(p[4])
    if int(p[9]): x[i] = x[i, [int(p[10]), int(p[11]), int(p[12])]]
x.numpy().astype(np.float32).tofile(sys.argv[6])
)PY";

PhotometricDraw make(int mode, bool b, float delta, bool c, float alpha, bool s, float sat, bool h, float hue,
                     bool swap, std::array<int, 3> perm) {
  PhotometricDraw d;
  d.contrast_mode = mode;
  d.brightness = b, d.delta = delta, d.contrast = c, d.alpha = alpha, d.saturation = s, d.sat = sat;
  d.hue = h, d.hue_shift = hue, d.swap = swap, d.perm = perm;
  return d;
}

}  // namespace

TEST(Photometric, MatchesReferenceTorchFormulas) {
  const std::string py = sw::test::python_with_torch();
  if (py.empty()) GTEST_SKIP() << "no Python with torch + numpy";
  const int H = 9, W = 13;
  const size_t plane = static_cast<size_t>(H) * W;
  std::vector<PhotometricDraw> draws = {
      make(0, true, 20.5f, true, 1.3f, true, 0.7f, true, 15.f, true, {2, 0, 1}),
      make(1, true, -31.f, true, 0.6f, true, 1.4f, true, -17.9f, false, {0, 1, 2}),
      make(0, false, 0, false, 1, false, 1, true, 17.5f, false, {0, 1, 2}),   // hue wraps past 360
      make(1, false, 0, false, 1, false, 1, true, -17.5f, true, {1, 2, 0}),   // hue wraps below 0
      make(0, true, -32.f, false, 1, true, 1.5f, false, 0, false, {0, 1, 2}),  // negative values (not clipped)
      make(0, false, 0, false, 1, false, 1, false, 0, false, {0, 1, 2}),      // only the HSV round trip
  };
  const int N = static_cast<int>(draws.size());
  std::vector<float> img(static_cast<size_t>(N) * 3 * plane);
  uint32_t st = 12345;
  for (auto& v : img) {
    st = st * 1664525u + 1013904223u;
    v = static_cast<float>((st >> 24) & 255);  // integer 0..255, as after decoding
  }
  for (size_t i = 0; i < plane; i += 7) img[i] = img[plane + i] = img[2 * plane + i] = 77;  // grey: delta = 0
  TempDir d;
  {
    std::ofstream f(d / "in.f32", std::ios::binary);
    f.write(reinterpret_cast<const char*>(img.data()), static_cast<std::streamsize>(img.size() * 4));
    std::ofstream p(d / "params.txt");
    for (const auto& x : draws)
      p << x.contrast_mode << ' ' << x.brightness << ' ' << x.delta << ' ' << x.contrast << ' ' << x.alpha << ' '
        << x.saturation << ' ' << x.sat << ' ' << x.hue << ' ' << x.hue_shift << ' ' << x.swap << ' ' << x.perm[0]
        << ' ' << x.perm[1] << ' ' << x.perm[2] << '\n';
    std::ofstream s(d / "ref.py");
    s << kReferencePy;
  }
  auto r = sw::test::run(py + " " + (d / "ref.py") + " " + std::to_string(N) + " " + std::to_string(H) + " " +
                         std::to_string(W) + " " + (d / "in.f32") + " " + (d / "params.txt") + " " + (d / "out.f32"));
  ASSERT_EQ(r.code, 0) << r.output;
  std::string ref = sw::test::read_file(d / "out.f32");
  ASSERT_EQ(ref.size(), img.size() * 4);
  const float* want = reinterpret_cast<const float*>(ref.data());
  for (int i = 0; i < N; ++i) {
    float* x = img.data() + static_cast<size_t>(i) * 3 * plane;
    apply_photometric(x, plane, draws[static_cast<size_t>(i)]);
    double worst = 0;
    for (size_t k = 0; k < 3 * plane; ++k)
      worst = std::max(worst, std::abs(static_cast<double>(x[k]) - want[static_cast<size_t>(i) * 3 * plane + k]));
    EXPECT_LT(worst, 2e-3) << "image " << i;
  }
  // the value range really left 0..255 (unclipped) in image 4
  float mn = 1e9f;
  for (size_t k = 0; k < 3 * plane; ++k) mn = std::min(mn, img[4 * 3 * plane + k]);
  EXPECT_LT(mn, 0.f);
}

// The vectorised passes (the loader's) give exactly the floats of the scalar transcription, for every kind of
// draw (all 2^5 step combinations x both contrast modes x every permutation) and awkward pixels: greys (delta 0),
// values below 0 and above 255 (unclipped), each channel the maximum in turn, hue wrapping both ways.
TEST(Photometric, VectorisedPassesAreBitIdenticalToTheScalarReference) {
  const size_t plane = 1000;  // not a multiple of any vector width: the scalar tail runs too
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<float> u(-40.f, 300.f);
  ImageU8 bgr;
  bgr.height = 1;
  bgr.width = static_cast<int>(plane);
  bgr.data.resize(plane * 3);
  for (auto& v : bgr.data) v = static_cast<uint8_t>(rng() & 255);
  for (size_t i = 0; i < plane; i += 9)
    bgr.data[3 * i] = bgr.data[3 * i + 1] = bgr.data[3 * i + 2] = static_cast<uint8_t>(i & 255);
  const std::array<std::array<int, 3>, 6> perms = {{{0, 1, 2}, {0, 2, 1}, {1, 0, 2}, {1, 2, 0}, {2, 0, 1}, {2, 1, 0}}};
  int cases = 0;
  for (int bits = 0; bits < 32; ++bits)
    for (int mode = 0; mode < 2; ++mode) {
      const auto& perm = perms[static_cast<size_t>(cases % 6)];
      const float hue = (cases % 3 == 0) ? 17.9f : (cases % 3 == 1 ? -17.9f : 3.f);
      PhotometricDraw d = make(mode, bits & 1, -31.5f + cases, bits & 2, 0.55f + 0.03f * cases, bits & 4,
                               1.45f - 0.02f * cases, bits & 8, hue, bits & 16, perm);
      ++cases;
      // float planes with unclipped values
      std::vector<float> x(3 * plane);
      for (auto& v : x) v = std::round(u(rng) * 4.f) / 4.f;
      for (size_t i = 0; i < plane; i += 11) x[i] = x[plane + i] = x[2 * plane + i];
      std::vector<float> want = x;
      apply_photometric_reference(want.data(), plane, d);
      apply_photometric(x.data(), plane, d);
      for (size_t k = 0; k < x.size(); ++k)
        ASSERT_EQ(std::memcmp(&x[k], &want[k], 4), 0) << "draw " << cases << " value " << k << ": " << x[k]
                                                      << " vs " << want[k];
      // the loader's fused pass vs decode planes -> scalar jitter -> normalise
      std::vector<float> fused(3 * plane), ref(3 * plane);
      photometric_normalize_bgr(bgr.data.data(), plane, d, kImageMeanRGB, kImageStdRGB, fused.data());
      bgr_to_rgb_planes(bgr, ref.data());
      apply_photometric_reference(ref.data(), plane, d);
      normalize_planes(ref.data(), plane);
      for (size_t k = 0; k < fused.size(); ++k)
        ASSERT_EQ(std::memcmp(&fused[k], &ref[k], 4), 0) << "draw " << cases << " value " << k;
    }
  EXPECT_EQ(cases, 64);
}

TEST(Photometric, DrawsFollowTheConfiguredDistribution) {
  AugmentConfig a;
  a.brightness_delta = 10;
  a.contrast_range = {0.8, 1.1};
  a.saturation_range = {0.5, 0.6};
  a.hue_delta = 5;
  std::mt19937_64 rng(3), rng2(3);
  const int n = 20000;
  int mode = 0, b = 0, c = 0, s = 0, h = 0, sw = 0;
  std::set<std::array<int, 3>> perms;
  for (int i = 0; i < n; ++i) {
    PhotometricDraw d = draw_photometric(a, rng);
    PhotometricDraw e = draw_photometric(a, rng2);  // same seed, same draws
    ASSERT_EQ(d.delta, e.delta);
    ASSERT_EQ(d.perm, e.perm);
    mode += d.contrast_mode, b += d.brightness, c += d.contrast, s += d.saturation, h += d.hue, sw += d.swap;
    if (d.brightness) ASSERT_TRUE(d.delta >= -10 && d.delta <= 10) << d.delta;
    if (d.contrast) ASSERT_TRUE(d.alpha >= 0.8f && d.alpha <= 1.1f) << d.alpha;
    if (d.saturation) ASSERT_TRUE(d.sat >= 0.5f && d.sat <= 0.6f) << d.sat;
    if (d.hue) ASSERT_TRUE(d.hue_shift >= -5 && d.hue_shift <= 5) << d.hue_shift;
    if (d.swap) perms.insert(d.perm);
  }
  for (int k : {mode, b, c, s, h, sw}) EXPECT_NEAR(k / static_cast<double>(n), 0.5, 0.02);
  EXPECT_EQ(perms.size(), 6u);  // every permutation of RGB occurs
}

// In the loader: training samples get an independent draw per image after the geometric draw; the result is a
// function of the RNG state (reproducible), equals the hand-composed pipeline, and the test transform and
// photometric = false leave the pixels alone.
TEST(Photometric, AppliedPerImageInTrainingSamples) {
  SW_REQUIRE_REALDATA(shared);
  const std::string root = shared + "/realdata/nuScenes-Minimal-Visualization/data";
  auto t = std::make_shared<NuScenesTables>(NuScenesTables::load(root, "v1.0-mini-extract"));
  const int32_t sample = t->sample_index("b5989651183643369174912bc5641d3b");  // scene-0916 frame 0
  const int32_t cur = t->scenes[t->samples[sample].scene].samples[6];         // frame 6: images of 5..6 exist
  SampleLoadOptions o;
  o.temporal = {2, 6};
  o.load_occ = false;
  o.train = true;
  std::mt19937_64 r1(99), r2(99), r3(99);
  LoadedSample a = load_sample(*t, cur, o, r1);
  LoadedSample b = load_sample(*t, cur, o, r2);
  ASSERT_EQ(a.images.size(0), 12);
  EXPECT_TRUE(torch::equal(a.images, b.images));
  // hand-composed: same geometric draw, then one photometric draw per image in image order
  ImageAug aug = train_augmentation(o.src_h, o.src_w, o.in_h, o.in_w, o.augment.resize_lim[0],
                                    o.augment.resize_lim[1], o.augment.rand_flip, r3);
  EXPECT_EQ(aug.crop_x, a.aug.crop_x);
  const size_t plane = static_cast<size_t>(o.in_h) * o.in_w;
  std::set<float> deltas;
  for (int i = 0; i < 12; ++i) {
    std::vector<float> x(3 * plane);
    bgr_to_rgb_planes(load_augmented_image(a.image_paths[static_cast<size_t>(i)], aug), x.data());
    PhotometricDraw d = draw_photometric(o.augment, r3);
    deltas.insert(d.brightness ? d.delta : 0.f);
    apply_photometric(x.data(), plane, d);
    normalize_planes(x.data(), plane);
    torch::Tensor want = torch::from_blob(x.data(), {3, o.in_h, o.in_w}, torch::kFloat);
    EXPECT_TRUE(torch::equal(a.images[i], want)) << "image " << i;
  }
  EXPECT_GT(deltas.size(), 2u);  // the images do not share one draw
  // photometric off: pixels are the plain normalised crop
  o.augment.photometric = false;
  std::mt19937_64 r4(99);
  LoadedSample c = load_sample(*t, cur, o, r4);
  EXPECT_EQ(c.aug.crop_x, a.aug.crop_x);
  EXPECT_TRUE(torch::equal(c.images[0], normalize_image(load_augmented_image(c.image_paths[0], c.aug))));
  EXPECT_FALSE(torch::equal(c.images, a.images));
}
