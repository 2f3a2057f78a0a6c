#include "pyroclast/puff.h"

#include <algorithm>
#include <cmath>

namespace pyroclast {

PuffDensity::PuffDensity(const Puff &puff)
    : perm_(make_permutation(puff.seed)), fbm_{puff.amplitude, puff.frequency, puff.octaves},
      center_(puff.center), color_(float(puff.color.x), float(puff.color.y), float(puff.color.z)), bound_radius_(pyroclast::bounding_radius(puff)),
      bound_radius2_(static_cast<float>(bound_radius_ * bound_radius_)),
      inv_r2_(static_cast<float>(1.0 / (puff.radius * puff.radius))), thickness_(static_cast<float>(puff.thickness)),
      density_(static_cast<float>(puff.density)), inv_softness_(static_cast<float>(1.0 / puff.softness)),
      core2_(static_cast<float>(puff.thickness - puff.softness)) {}

float PuffDensity::density(const V3d &ws_p) const {
    const V3d ls_p = ws_p - center_;
    return density_local(V3f(static_cast<float>(ls_p.x), static_cast<float>(ls_p.y), static_cast<float>(ls_p.z)));
}

float PuffDensity::density_local(const V3f &ls_p) const {
    const float d2 = ls_p.length2();
    if (!(d2 < bound_radius2_))
        return 0.0f;
    const float q = d2 * inv_r2_; // d²/r²
    // Inside r·sqrt(a − softness), f ≥ softness whatever |fBm| is: the ramp is saturated.
    if (q <= core2_)
        return density_;
    float noise = 0.0f;
    if (fbm_.octaves > 0) {
        const float d = std::sqrt(d2);
        // ns_p: the unit direction from the centre, so the displacement depends on it alone.
        const V3f ns_p = d > 0.0f ? ls_p / d : V3f(0, 0, 1);
        noise = std::abs(fbm<float>(perm_, fbm_, ns_p.x, ns_p.y, ns_p.z));
    }
    const float f = noise + thickness_ - q;
    return density_ * std::clamp(f * inv_softness_, 0.0f, 1.0f);
}

} // namespace pyroclast
