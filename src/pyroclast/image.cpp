#include "pyroclast/image.h"

#include <algorithm>
#include <cmath>

namespace pyroclast {

Color composite(const float *rgba, const Color &bg, BackgroundBlend blend) {
    const Color L(rgba[0], rgba[1], rgba[2]);
    const float T = 1.0f - rgba[3];
    return blend == BackgroundBlend::Over ? L + T * bg : L + bg;
}

float srgb_encode(float linear) {
    const float v = std::clamp(linear, 0.0f, 1.0f);
    return v <= 0.0031308f ? 12.92f * v : 1.055f * std::pow(v, 1.0f / 2.4f) - 0.055f;
}

unsigned char srgb_quantize(float linear) {
    return static_cast<unsigned char>(std::floor(255.0f * srgb_encode(linear) + 0.5f));
}

} // namespace pyroclast
