#include "pyroclast/scene.h"

#include "pyroclast/noise.h"

#include <algorithm>
#include <cmath>
#include <sstream>

namespace pyroclast {

double bounding_radius(const Puff &puff) {
    const FbmParams params{puff.amplitude, puff.frequency, puff.octaves};
    const double B = puff.evolve != 0 ? kPerlin4Bound : kPerlinBound;
    return puff.radius * std::sqrt(std::max(0.0, puff.thickness + fbm_bound(params, B)));
}

std::string albedo_excess(const Rgb &c, double kappa) {
    if (std::max({c.x, c.y, c.z}) <= kappa)
        return {};
    std::ostringstream os;
    os << "[" << c.x << ", " << c.y << ", " << c.z << "] exceeds kappa = " << kappa
       << ": scattering = \"multiple\" needs c <= kappa in every channel (an albedo c/kappa above 1 would create "
          "light)";
    return os.str();
}

const char *to_string(BackgroundBlend v) { return v == BackgroundBlend::Over ? "over" : "add"; }
const char *to_string(Lighting v) { return v == Lighting::Emissive ? "emissive" : "lit"; }
const char *to_string(Shadows v) { return v == Shadows::Cached ? "cached" : "exact"; }
const char *to_string(Scattering v) { return v == Scattering::Single ? "single" : "multiple"; }
const char *to_string(Ease v) { return v == Ease::Linear ? "linear" : "smooth"; }
const char *to_string(LightType v) {
    return v == LightType::Point ? "point" : v == LightType::Directional ? "directional" : "spot";
}
const char *to_string(Falloff v) { return v == Falloff::None ? "none" : "inverse_square"; }

} // namespace pyroclast
