// For the tests: how far a render lies from a reference, in the terms of the scene format's
// "cached" bound (1% of the reference's brightest value).
#pragma once

#include "pyroclast/image.h"
#include "pyroclast/scene.h"

#include <algorithm>
#include <cmath>
#include <limits>

namespace pyroclast {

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
