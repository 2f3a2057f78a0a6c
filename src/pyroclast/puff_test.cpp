#include "pyroclast/puff.h"

#include <gtest/gtest.h>

#include <cmath>
#include <random>

namespace pyroclast {
namespace {

V3f random_direction(std::mt19937 &rng) {
    std::normal_distribution<float> n;
    V3f v(n(rng), n(rng), n(rng));
    return v.normalized();
}

Puff default_puff() {
    Puff p;
    p.center = {0.5, -0.25, 2};
    p.radius = 1.3;
    return p;
}

TEST(Puff, BoundingRadiusIsTheFormats) {
    const Puff p = default_puff();
    // r·sqrt(a + B·Σ_{ℓ=1..6} 0.55^(ℓ−1)).
    double sum = 0;
    for (int l = 0; l < 6; ++l)
        sum += std::pow(0.55, l);
    EXPECT_NEAR(bounding_radius(p), 1.3 * std::sqrt(0.6 + 1.04 * sum), 1e-12);
    Puff thin = p;
    thin.thickness = -5;
    EXPECT_EQ(bounding_radius(thin), 0.0) << "max(0, ·): a puff that is nowhere has no bounds";
}

TEST(Puff, DensityZeroOutsideBoundingSphere) {
    for (uint32_t seed : {0u, 1u, 9u}) {
        Puff p = default_puff();
        p.seed = seed;
        const PuffDensity puff(p);
        const double R = puff.bounding_radius();
        std::mt19937 rng(seed);
        std::uniform_real_distribution<double> scale(1.0, 3.0);
        for (int i = 0; i < 20000; ++i) {
            const V3f dir = random_direction(rng);
            const V3d ws_p = p.center + V3d(dir.x, dir.y, dir.z) * (R * scale(rng));
            ASSERT_EQ(puff.density(ws_p), 0.0f) << "seed " << seed;
        }
    }
}

TEST(Puff, DensityNeverAboveScaleAndReachesIt) {
    Puff p = default_puff();
    p.density = 3.5;
    const PuffDensity puff(p);
    std::mt19937 rng(4);
    std::uniform_real_distribution<double> radius(0.0, puff.bounding_radius());
    float max_rho = 0;
    for (int i = 0; i < 50000; ++i) {
        const V3f dir = random_direction(rng);
        const float rho = puff.density(p.center + V3d(dir.x, dir.y, dir.z) * radius(rng));
        ASSERT_GE(rho, 0.0f);
        ASSERT_LE(rho, 3.5f);
        max_rho = std::max(max_rho, rho);
    }
    EXPECT_EQ(max_rho, 3.5f) << "the ramp saturates inside the puff";
}

TEST(Puff, DensityIsTheFormulaOfTheFormat) {
    // ρ = density · clamp((|fBm(u)| + a − d²/r²)/softness, 0, 1), evaluated here in double.
    Puff p = default_puff();
    p.seed = 5;
    const PuffDensity puff(p);
    const PermutationTable perm = make_permutation(5);
    const FbmParams params{p.amplitude, p.frequency, p.octaves};
    std::mt19937 rng(5);
    int ramp = 0;
    for (int i = 0; i < 20000; ++i) {
        const V3f dir = random_direction(rng);
        const double d = p.radius * (0.5 + 0.9 * i / 20000.0);
        const V3d u(dir.x, dir.y, dir.z);
        const double f = std::abs(fbm<double>(perm, params, u.x, u.y, u.z)) + p.thickness - d * d / (p.radius * p.radius);
        const double expected = p.density * std::clamp(f / p.softness, 0.0, 1.0);
        // Float evaluation: the ramp's slope density/softness = 80 amplifies ~1e-6 of noise error.
        EXPECT_NEAR(puff.density(p.center + u * d), expected, 2e-4) << "d = " << d;
        ramp += expected > 0 && expected < p.density;
    }
    EXPECT_GT(ramp, 100) << "the test must cover the edge ramp";
}

TEST(Puff, CentreUsesUpDirection) {
    // At d = 0 the format takes u = (0,0,1): f = |fBm(0,0,1)| + a.
    Puff p = default_puff();
    p.thickness = -0.3; // so that the centre is not in the saturated core
    p.softness = 10;
    const PuffDensity puff(p);
    const double f = std::abs(fbm<double>(make_permutation(p.seed), {p.amplitude, p.frequency, p.octaves}, 0, 0, 1)) +
                     p.thickness;
    EXPECT_NEAR(puff.density(p.center), p.density * std::clamp(f / 10, 0.0, 1.0), 1e-5);
}

} // namespace
} // namespace pyroclast
