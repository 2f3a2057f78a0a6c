#include "pyroclast/phase.h"

#include <gtest/gtest.h>

#include <vector>

#include <cmath>

namespace pyroclast {
namespace {

// ∫ f(μ) dω/4π = ½ ∫_{−1}^{1} f(μ) dμ, by Simpson's rule on n intervals.
template <class F> double sphere_mean(F f, int n = 200000) {
    const double h = 2.0 / n;
    double sum = f(-1.0) + f(1.0);
    for (int i = 1; i < n; ++i)
        sum += (i % 2 ? 4 : 2) * f(-1 + i * h);
    return 0.5 * sum * h / 3;
}

TEST(Phase, HenyeyGreensteinHasMeanOneAndMeanCosineG) {
    // The forward peak of g = 0.95, HG(1) = (1 + g)/(1 − g)² = 780, halves within 8·10⁻⁴ of
    // μ = 1: Simpson's rule at steps of 10⁻⁵ resolves it far below the 1e-6 asked.
    for (double g : {-0.9, -0.3, 0.0, 0.3, 0.7, 0.95}) {
        EXPECT_NEAR(sphere_mean([g](double mu) { return henyey_greenstein(mu, g); }), 1, 1e-6) << g;
        EXPECT_NEAR(sphere_mean([g](double mu) { return mu * henyey_greenstein(mu, g); }), g, 1e-6) << g;
    }
}

TEST(Phase, HenyeyGreensteinKnownValues) {
    // Forward and backward: (1 − g²)/(1 ∓ g)³ = (1 ± g)/(1 ∓ g)².
    const double g = 0.6;
    EXPECT_NEAR(henyey_greenstein(1, g), 1.6 / (0.4 * 0.4), 1e-12);
    EXPECT_NEAR(henyey_greenstein(-1, g), 0.4 / (1.6 * 1.6), 1e-12);
    // At g = 0, exactly 1 everywhere; g and −g mirror each other.
    for (double mu : {-1.0, -0.2, 0.0, 0.5, 1.0}) {
        EXPECT_EQ(henyey_greenstein(mu, 0), 1.0);
        EXPECT_DOUBLE_EQ(henyey_greenstein(mu, -0.4), henyey_greenstein(-mu, 0.4));
    }
}

TEST(Phase, TwoLobesMixLinearly) {
    const Phase p{0.8, -0.3, 0.25};
    EXPECT_FALSE(p.isotropic());
    EXPECT_NEAR(sphere_mean([&](double mu) { return p(mu); }), 1, 1e-6);
    EXPECT_NEAR(sphere_mean([&](double mu) { return mu * p(mu); }), p.mean_cosine(), 1e-6);
    EXPECT_DOUBLE_EQ(p.mean_cosine(), 0.75 * 0.8 + 0.25 * -0.3);
    EXPECT_NEAR(sphere_mean([&](double mu) { return (3 * mu * mu - 1) / 2 * p(mu); }), p.second_moment(), 1e-6);
    EXPECT_DOUBLE_EQ(p.second_moment(), 0.75 * 0.8 * 0.8 + 0.25 * 0.3 * 0.3);
    for (double mu : {-1.0, 0.0, 0.7, 1.0})
        EXPECT_DOUBLE_EQ(p(mu), 0.75 * henyey_greenstein(mu, 0.8) + 0.25 * henyey_greenstein(mu, -0.3));
}

TEST(Phase, DefaultsAreIsotropicToTheBit) {
    // Format 5's defaults must leave every earlier image's bits: P is exactly 1, not 1 ± an ulp.
    EXPECT_TRUE(Phase{}.isotropic());
    EXPECT_TRUE((Phase{0.0, 0.7, 0.0}.isotropic())) << "the second lobe has no weight";
    EXPECT_TRUE((Phase{0.7, 0.0, 1.0}.isotropic())) << "the first lobe has no weight";
    for (double mu : {-1.0, 0.3, 1.0})
        EXPECT_EQ(Phase{}(mu), 1.0);
}

TEST(Phase, BatchGivesTheScalarBits) {
    // The SIMD batch does the scalar evaluator's operations lane by lane: the same doubles, at
    // every count (whole vectors and a padded tail), for one lobe and for two; for cosines that
    // differ, one cosine throughout (a sun's along a camera ray) and one whose last differs.
    for (const Phase &p : {Phase{0.6, 0, 0}, Phase{0.8, -0.3, 0.25}, Phase{0.2, 0.9, 1.0}}) {
        const PhaseEvaluator P(p);
        for (size_t n : {1, 3, 8, 13, 32})
            for (int kind = 0; kind < 3; ++kind) {
                std::vector<double> mu(n), out(n);
                for (size_t i = 0; i < n; ++i)
                    mu[i] = std::cos(0.37 * double(kind == 0 ? i * i + 1 : 1));
                if (kind == 2)
                    mu[n - 1] = -0.5;
                P.batch(mu.data(), n, out.data());
                for (size_t i = 0; i < n; ++i)
                    EXPECT_EQ(out[i], P(mu[i])) << "n = " << n << ", kind " << kind << ", i = " << i;
            }
    }
}

} // namespace
} // namespace pyroclast
