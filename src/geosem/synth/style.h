// Camera / domain styles applied to rendered RGB (`geosem synth --style`), for transfer
// experiments (docs/baselines.md): the same gardens, labels and depth, another look.
//   default   the renderer's output unchanged
//   real2017  like the real 3DRMS 2017 camera (shared/data/3drms/real-2017-sample): a warm,
//             yellow colour cast with weak blues, lower contrast and darker mid-tones, strong
//             vignetting, and other surface texture (a low-frequency multiplicative pattern plus
//             fine grain over every surface, so the procedural textures look different)
// Deterministic in (style, seed); labels and depth are untouched.
#pragma once

#include <cstdint>
#include <string>

#include "geosem/core/image.h"

namespace geosem::synth {

bool KnownStyle(const std::string& style);
// Throws geosem::Error for an unknown style.
void ApplyStyle(const std::string& style, uint64_t seed, ImageRgb* rgb);

}  // namespace geosem::synth
