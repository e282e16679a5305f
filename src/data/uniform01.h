// U[0, 1) from one mt19937_64 draw, shared by the image augmentation (image.cpp) and the photometric jitter
// (photometric.cpp): both follow numpy's random_sample (docs/data.md, "Image pipeline").
#pragma once
#include <random>

namespace sw {

/// The top 53 bits of one draw scaled to [0, 1), as numpy's random_sample.
inline double uniform01(std::mt19937_64& rng) { return static_cast<double>(rng() >> 11) * (1.0 / 9007199254740992.0); }

}  // namespace sw
