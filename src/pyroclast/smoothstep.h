// The smoothstep ramp that the scene format uses for a spot's edge, the blackbody's fade-in and
// smooth keyframes.
#pragma once

#include <algorithm>

namespace pyroclast {

/// smoothstep(e0, e1, t) = s²(3 − 2s), s = clamp((t − e0)/(e1 − e0), 0, 1); a step (1 where
/// t ≥ e0) when e1 = e0.
inline double smoothstep(double e0, double e1, double t) {
    if (!(e1 != e0))
        return t >= e0 ? 1.0 : 0.0;
    const double s = std::clamp((t - e0) / (e1 - e0), 0.0, 1.0);
    return s * s * (3 - 2 * s);
}

} // namespace pyroclast
