// Photometric jitter (see photometric.h; docs/data-eval.md §3.4).
#include "data/photometric.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <vector>

#include "data/uniform01.h"

namespace sw {

namespace {

bool coin(std::mt19937_64& rng) { return (rng() >> 63) != 0; }  // randint(2)
float uniform(std::mt19937_64& rng, double lo, double hi) { return static_cast<float>(lo + (hi - lo) * uniform01(rng)); }

// torch.remainder for floats: a - b * floor(a / b)
inline float remainder(float a, float b) { return a - b * std::floor(a / b); }

}  // namespace

PhotometricDraw draw_photometric(const AugmentConfig& a, std::mt19937_64& rng) {
  PhotometricDraw d;
  d.contrast_mode = coin(rng) ? 1 : 0;
  d.brightness = coin(rng);
  if (d.brightness) d.delta = uniform(rng, -a.brightness_delta, a.brightness_delta);
  d.contrast = coin(rng);
  if (d.contrast) d.alpha = uniform(rng, a.contrast_range[0], a.contrast_range[1]);
  d.saturation = coin(rng);
  if (d.saturation) d.sat = uniform(rng, a.saturation_range[0], a.saturation_range[1]);
  d.hue = coin(rng);
  if (d.hue) d.hue_shift = uniform(rng, -a.hue_delta, a.hue_delta);
  d.swap = coin(rng);
  if (d.swap) {  // uniform permutation (Fisher-Yates)
    for (int i = 2; i > 0; --i) std::swap(d.perm[i], d.perm[static_cast<int>(rng() % static_cast<uint64_t>(i + 1))]);
  }
  return d;
}

namespace {

// One pixel, in place (R, G, B on 0..255).
inline void jitter_pixel(float& r, float& g, float& b, const PhotometricDraw& d) {
  const float eps = 1e-8f;
  if (d.brightness) r += d.delta, g += d.delta, b += d.delta;
  if (d.contrast && d.contrast_mode == 0) r *= d.alpha, g *= d.alpha, b *= d.alpha;
  // rgb_to_hsv (the reference's kornia formulas, float32)
  r /= 255.0f, g /= 255.0f, b /= 255.0f;
  const float mx = std::max(r, std::max(g, b));
  const float mn = std::min(r, std::min(g, b));
  float delta = mx - mn;
  const float v = mx;
  float s = delta / (mx + eps);
  if (delta == 0) delta = 1;
  const float rc = mx - r, gc = mx - g, bc = mx - b;
  float h;
  if (r == mx) h = bc - gc;  // argmax picks the first maximum (the three branches agree on ties)
  else if (g == mx) h = (rc - bc) + 2.0f * delta;
  else h = (gc - rc) + 4.0f * delta;
  h = h / delta;
  h = remainder(h / 6.0f, 1.0f);
  h = h * 360.0f;
  const float V = v * 255.0f;
  if (d.saturation) s *= d.sat;
  if (d.hue) h += d.hue_shift;
  if (h > 360) h -= 360;
  if (h < 0) h += 360;
  // hsv_to_rgb
  const float hh = h / 360.0f;
  const float vv = V / 255.0f;
  const float hi = remainder(std::floor(hh * 6), 6);
  const float f = remainder(hh * 6, 6) - hi;
  const float p = vv * (1 - s);
  const float q = vv * (1 - f * s);
  const float t = vv * (1 - (1 - f) * s);
  switch (static_cast<int>(hi)) {
    case 0: r = vv, g = t, b = p; break;
    case 1: r = q, g = vv, b = p; break;
    case 2: r = p, g = vv, b = t; break;
    case 3: r = p, g = q, b = vv; break;
    case 4: r = t, g = p, b = vv; break;
    default: r = vv, g = p, b = q; break;
  }
  r *= 255.0f, g *= 255.0f, b *= 255.0f;
  if (d.contrast && d.contrast_mode == 1) r *= d.alpha, g *= d.alpha, b *= d.alpha;
  if (d.swap) {
    const float c[3] = {r, g, b};
    r = c[d.perm[0]], g = c[d.perm[1]], b = c[d.perm[2]];
  }
}

// The per-draw constants of the vector pass: identities where a step is not drawn (x + (-0) and x * 1 are exact for
// every x, -0 included, so the uniform arithmetic gives the same floats as the branches of jitter_pixel).
struct Consts {
  float delta, alpha0, alpha1, sat, hue;
};

Consts consts(const PhotometricDraw& d) {
  Consts c;
  c.delta = d.brightness ? d.delta : -0.0f;
  c.alpha0 = d.contrast && d.contrast_mode == 0 ? d.alpha : 1.0f;
  c.alpha1 = d.contrast && d.contrast_mode == 1 ? d.alpha : 1.0f;
  c.sat = d.saturation ? d.sat : 1.0f;
  c.hue = d.hue ? d.hue_shift : -0.0f;
  return c;
}

// jitter_pixel on 8 pixels at a time with GCC/Clang vector extensions (selects instead of branches), three planes in
// place; the AVX2 clone is picked at load time where the CPU has it, SSE2 otherwise. The channel permutation is left
// to the caller (it only renames planes). Same float operations in the same order as jitter_pixel (bit-identical,
// tested), including std::max / std::min's choice on ties, so -0 and +0 come out as in the scalar code.
// (-Wpsabi: the helpers pass 32-byte vectors by value; they are internal and inlined, so no ABI is crossed.)
#if defined(__GNUC__)
#pragma GCC diagnostic ignored "-Wpsabi"
#endif
typedef float f8 __attribute__((vector_size(32)));
typedef int32_t i8 __attribute__((vector_size(32)));

inline f8 splat(float v) { return f8{v, v, v, v, v, v, v, v}; }
inline f8 vmax(f8 a, f8 b) { return a < b ? b : a; }  // std::max(a, b)
inline f8 vmin(f8 a, f8 b) { return b < a ? b : a; }  // std::min(a, b)
// floor, exact for |x| < 2^31 (every argument here: hue fractions and sextants in a few units)
inline f8 vfloor(f8 x) {
  const f8 t = __builtin_convertvector(__builtin_convertvector(x, i8), f8);
  return t > x ? t - 1.0f : t;
}
inline f8 load8(const float* p) {
  f8 v;
  std::memcpy(&v, p, sizeof v);
  return v;
}
inline void store8(float* p, f8 v) { std::memcpy(p, &v, sizeof v); }

#if defined(__x86_64__) && defined(__GNUC__) && !defined(__clang__)
__attribute__((target_clones("avx2", "default")))
#endif
void jitter_planes(float* R, float* G, float* B, size_t n, const PhotometricDraw& d) {
  const Consts c = consts(d);
  const f8 eps = splat(1e-8f), zero = splat(0.0f), one = splat(1.0f);
  size_t i = 0;
  for (; i + 8 <= n; i += 8) {
    f8 r = (load8(R + i) + c.delta) * c.alpha0, g = (load8(G + i) + c.delta) * c.alpha0;
    f8 b = (load8(B + i) + c.delta) * c.alpha0;
    r = r / 255.0f, g = g / 255.0f, b = b / 255.0f;
    const f8 mx = vmax(r, vmax(g, b));
    const f8 mn = vmin(r, vmin(g, b));
    const f8 d0 = mx - mn;
    f8 s = d0 / (mx + eps);
    const f8 delta = d0 == zero ? one : d0;
    const f8 rc = mx - r, gc = mx - g, bc = mx - b;
    const f8 h_r = bc - gc, h_g = (rc - bc) + 2.0f * delta, h_b = (gc - rc) + 4.0f * delta;
    f8 h = r == mx ? h_r : (g == mx ? h_g : h_b);
    h = h / delta;
    const f8 h6 = h / 6.0f;
    h = h6 - 1.0f * vfloor(h6 / 1.0f);
    h = h * 360.0f;
    const f8 V = mx * 255.0f;
    s = s * c.sat;
    h = h + c.hue;
    h = h > 360.0f ? h - 360.0f : h;
    h = h < 0.0f ? h + 360.0f : h;
    const f8 hh6 = (h / 360.0f) * 6.0f;
    const f8 vv = V / 255.0f;
    const f8 fl = vfloor(hh6);
    const f8 hi = fl - 6.0f * vfloor(fl / 6.0f);
    const f8 f = (hh6 - 6.0f * vfloor(hh6 / 6.0f)) - hi;
    const f8 p = vv * (1.0f - s);
    const f8 q = vv * (1.0f - f * s);
    const f8 t = vv * (1.0f - (1.0f - f) * s);
    // hi in {0..5}; anything else (NaN input) takes the last case, as the switch's default
    const f8 ro = hi == 0.0f ? vv : hi == 1.0f ? q : hi == 2.0f ? p : hi == 3.0f ? p : hi == 4.0f ? t : vv;
    const f8 go = hi == 0.0f ? t : hi == 1.0f ? vv : hi == 2.0f ? vv : hi == 3.0f ? q : hi == 4.0f ? p : p;
    const f8 bo = hi == 0.0f ? p : hi == 1.0f ? p : hi == 2.0f ? t : hi == 3.0f ? vv : hi == 4.0f ? vv : q;
    store8(R + i, (ro * 255.0f) * c.alpha1);
    store8(G + i, (go * 255.0f) * c.alpha1);
    store8(B + i, (bo * 255.0f) * c.alpha1);
  }
  PhotometricDraw no_swap = d;
  no_swap.swap = false;
  for (; i < n; ++i) jitter_pixel(R[i], G[i], B[i], no_swap);
}

}  // namespace

void apply_photometric_reference(float* rgb, size_t plane, const PhotometricDraw& d) {
  float* R = rgb;
  float* G = rgb + plane;
  float* B = rgb + 2 * plane;
  for (size_t i = 0; i < plane; ++i) {
    float r = R[i], g = G[i], b = B[i];
    jitter_pixel(r, g, b, d);
    R[i] = r, G[i] = g, B[i] = b;
  }
}

void apply_photometric(float* rgb, size_t plane, const PhotometricDraw& d) {
  float* planes[3] = {rgb, rgb + plane, rgb + 2 * plane};
  jitter_planes(planes[0], planes[1], planes[2], plane, d);
  if (!d.swap) return;
  // output channel c = input channel perm[c]: a rotation of whole planes
  std::vector<float> tmp(planes[0], planes[0] + 3 * plane);
  for (int ch = 0; ch < 3; ++ch)
    std::copy_n(tmp.data() + static_cast<size_t>(d.perm[static_cast<size_t>(ch)]) * plane, plane, planes[ch]);
}

void photometric_normalize_bgr(const uint8_t* bgr, size_t plane, const PhotometricDraw& d, const float mean[3],
                               const float stdv[3], float* out) {
  // jittered source channel k (R, G, B) is output channel j with perm[j] = k, normalised with channel j's constants
  int dst[3] = {0, 1, 2};
  if (d.swap)
    for (int j = 0; j < 3; ++j) dst[d.perm[static_cast<size_t>(j)]] = j;
  float* R = out + static_cast<size_t>(dst[0]) * plane;
  float* G = out + static_cast<size_t>(dst[1]) * plane;
  float* B = out + static_cast<size_t>(dst[2]) * plane;
  for (size_t i = 0; i < plane; ++i) {
    B[i] = bgr[i * 3 + 0];
    G[i] = bgr[i * 3 + 1];
    R[i] = bgr[i * 3 + 2];
  }
  jitter_planes(R, G, B, plane, d);
  for (int j = 0; j < 3; ++j) {
    float* x = out + static_cast<size_t>(j) * plane;
    const float m = mean[j], sd = stdv[j];
    for (size_t i = 0; i < plane; ++i) x[i] = (x[i] - m) / sd;
  }
}

}  // namespace sw
