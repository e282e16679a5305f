// Photometric jitter of the training images (docs/data-eval.md §3.4; the reference's GpuPhotoMetricDistortion,
// mmdet PhotoMetricDistortion semantics): on float RGB values in 0..255, never clipped, each of the T*6 images
// of a sample with its OWN draw (the spec: "applied to each of the 30 images independently"):
//   brightness  p = .5: x += U(-brightness_delta, brightness_delta)
//   contrast    p = .5: x *= U(contrast_lo, contrast_hi), before the HSV step (mode 0) or after it (mode 1)
//   RGB -> HSV (H in degrees, S = delta / (max + 1e-8), V in 0..255; the reference's float formulas)
//   saturation  p = .5: S *= U(saturation_lo, saturation_hi)
//   hue         p = .5: H += U(-hue_delta, hue_delta), then H > 360 -> H - 360, H < 0 -> H + 360
//   HSV -> RGB
//   channel permutation p = .5 (a uniform permutation of R, G, B)
// The draws come from the sample's RNG (seeded by (seed, sample index)), so a sample is reproducible in any
// order and worker count; they do not replay numpy's stream. Float32 arithmetic throughout, as on the GPU.
#pragma once
#include <array>
#include <cstddef>
#include <cstdint>
#include <random>

#include "data/data_config.h"

namespace sw {

struct PhotometricDraw {
  int contrast_mode = 0;  ///< 0: contrast before the HSV step, 1: after
  bool brightness = false, contrast = false, saturation = false, hue = false, swap = false;
  float delta = 0, alpha = 1, sat = 1, hue_shift = 0;
  std::array<int, 3> perm = {0, 1, 2};  ///< output channel c = input channel perm[c]
  bool identity() const { return !brightness && !contrast && !saturation && !hue && !swap; }
};

/// One image's draw, in the order mode, brightness (flag, value), contrast (flag, value), saturation, hue, swap
/// (flag, permutation). Every flag consumes one draw; a value is drawn only when its flag is set.
PhotometricDraw draw_photometric(const AugmentConfig& a, std::mt19937_64& rng);

/// Apply `d` in place to three float planes R, G, B of `plane` pixels each (values 0..255). Vectorised (an AVX2
/// clone where the CPU has it); the same floats as apply_photometric_reference (tested bit for bit).
void apply_photometric(float* rgb, size_t plane, const PhotometricDraw& d);

/// The scalar per-pixel transcription of the spec that the vectorised passes are checked against.
void apply_photometric_reference(float* rgb, size_t plane, const PhotometricDraw& d);

/// The loader's one pass: interleaved BGR uint8 pixels -> jitter -> (x - mean) / std into planes R, G, B at
/// `out`. Per pixel the same float operations as bgr_to_rgb_planes + apply_photometric + normalize_planes
/// (bit-identical, tested).
void photometric_normalize_bgr(const uint8_t* bgr, size_t plane, const PhotometricDraw& d, const float mean[3],
                               const float stdv[3], float* out);

}  // namespace sw
