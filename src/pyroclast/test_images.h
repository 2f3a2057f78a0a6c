// For the tests: how far a render lies from a reference, in the terms of the scene format's
// "cached" bound (1% of the reference's brightest value).
#pragma once

#include "pyroclast/image.h"
#include "pyroclast/scene.h"

#include <algorithm>
#include <cmath>
#include <limits>

namespace pyroclast {

/// A puff whose density has a closed form: with octaves = 0, thickness = 1 and softness = 1,
/// ρ = density·(1 − d²/r²) inside r and 0 outside (bounding radius r), f = 1 − d²/r².
inline Puff smooth_puff(const V3d &center, double radius = 1, double density = 1) {
    Puff p;
    p.center = center;
    p.radius = radius;
    p.density = density;
    p.octaves = 0;
    p.thickness = 1;
    p.softness = 1;
    return p;
}

/// ∫ρ ds from x along the unit vector w over [0, D] (D may be ∞) through a smooth_puff: on the
/// line x + t·w, with t_c the parameter nearest the centre and h² = r² − b², ρ = density·(h² −
/// (t − t_c)²)/r² for |t − t_c| ≤ h, whose integral is (h²u − u³/3) in u = t − t_c.
inline double smooth_puff_depth(const Puff &p, const V3d &x, const V3d &w,
                                double D = std::numeric_limits<double>::infinity()) {
    const V3d to_c = p.center - x;
    const double t_c = to_c.dot(w);
    const double b2 = (to_c - t_c * w).length2();
    const double r2 = p.radius * p.radius;
    if (b2 >= r2)
        return 0;
    const double h = std::sqrt(r2 - b2);
    const double u0 = std::clamp(0.0 - t_c, -h, h), u1 = std::clamp(std::min(D, 1e300) - t_c, -h, h);
    auto F = [&](double u) { return h * h * u - u * u * u / 3; };
    return p.density * (F(u1) - F(u0)) / r2;
}

/// One puff, format 5, seen from 4 units away on +z by a 40×32 camera with a 40° view, at
/// Δs = Δs′ = 0.01 and κ = 1.2 in `lighting`: the scene the closed-form tests of the looks use.
inline Scene ball_scene(const Puff &p, Lighting lighting) {
    Scene s;
    s.format = kLooksFormat;
    s.image.width = 40;
    s.image.height = 32;
    s.camera.position = {0, 0, 4};
    s.camera.look_at = {0, 0, 0};
    s.camera.fov = 40;
    s.march.step = s.march.shadow_step = 0.01;
    s.march.kappa = 1.2;
    s.march.lighting = lighting;
    s.puffs.push_back(p);
    return s;
}

/// A scene of these puffs and the defaults of everything else.
inline Scene scene_of(std::vector<Puff> puffs) {
    Scene s;
    s.puffs = std::move(puffs);
    return s;
}

struct ImageDifference {
    double brightest = 0; ///< largest R, G or B of the reference
    double largest = 0;   ///< largest |reference − image| over every channel, alpha included

    /// largest / brightest.
    double relative() const { return brightest > 0 ? largest / brightest : 0; }
};

/// The largest difference of `image` from `reference` (the same size).
inline ImageDifference image_difference(const Image &reference, const Image &image) {
    ImageDifference d;
    for (size_t i = 0; i < reference.data().size(); ++i) {
        if (i % 4 != 3)
            d.brightest = std::max(d.brightest, double(reference.data()[i]));
        const double diff = std::abs(double(reference.data()[i]) - double(image.data()[i]));
        // A NaN or infinite pixel is as far off as can be (std::max would pass over a NaN).
        d.largest = std::isfinite(diff) ? std::max(d.largest, diff) : std::numeric_limits<double>::infinity();
    }
    return d;
}

} // namespace pyroclast
