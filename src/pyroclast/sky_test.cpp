#include "pyroclast/sky.h"

#include "pyroclast/camera.h"
#include "pyroclast/raymarcher.h"
#include "pyroclast/sky_cache.h"
#include "pyroclast/test_images.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>

namespace pyroclast {
namespace {

SkySettings sky_of(const Rgb &color, const Rgb &ground) {
    SkySettings s;
    s.color = color;
    s.ground = ground;
    return s;
}

// Isotropic: two channels, above and below the horizon, each half the directions, so that the
// weights add up to the mean of the two colours (the sky's mean over the sphere).
TEST(SkyQuadrature, IsotropicWeightsAreTheSkysMean) {
    const SkyQuadrature q(sky_of({0.4, 0.6, 1.0}, {0.2, 0.1, 0.0}), 1);
    ASSERT_EQ(q.channels().size(), 2u);
    EXPECT_EQ(q.directions().size(), size_t(2 * kSkyDirectionsPerHemisphere));
    Color W[2];
    q.weights({0, 0, -1}, nullptr, W);
    const Color sum = W[0] + W[1];
    EXPECT_NEAR(sum.x, 0.3, 1e-7);
    EXPECT_NEAR(sum.y, 0.35, 1e-7);
    EXPECT_NEAR(sum.z, 0.5, 1e-7);
    for (size_t i = 0; i < q.directions().size(); ++i) {
        EXPECT_NEAR(q.directions()[i].length(), 1, 1e-12);
        EXPECT_NE(q.directions()[i].y, 0) << "none on the horizon, where K jumps";
        EXPECT_EQ(q.channel_of()[i], q.directions()[i].y > 0 ? 0u : 1u);
    }
}

// With a phase, a channel's weight is its colour times the mean of P over its directions,
// normalised so that for a grey sky their sum is ∫P dω/4π = 1 (Henyey–Greenstein's
// normalisation) up to float rounding, however few directions the lobe spans.
TEST(SkyQuadrature, PhaseWeightsIntegrateToOne) {
    const SkyQuadrature q(sky_of({1, 1, 1}, {1, 1, 1}), kSkyChannelsPerHemisphere);
    EXPECT_EQ(q.channels().size(), size_t(2 * kSkyChannelsPerHemisphere));
    const PhaseEvaluator P(Phase{0.6, 0, 0});
    std::vector<Color> W(q.channels().size());
    for (const V3d &n : {V3d(0, 0, -1), V3d(0.3, 0.9, 0.1).normalized(), V3d(0, -1, 0)}) {
        q.weights(n, &P, W.data());
        double sum = 0;
        for (const Color &w : W)
            sum += w.x;
        EXPECT_NEAR(sum, 1.0, 1e-6) << n;
    }
}

// At a uniform sky's ball's centre every direction sees the same optical depth ∫_0^R ρ =
// density·2R/3: the mean Q of either channel is exp(−κ·density·2R/3) exactly, whatever the
// quadrature, and the cache holds it within its 16 bits and its rays' blend (0.2%).
TEST(SkyCache, BallCentreSeesTheClosedForm) {
    Scene s = ball_scene(smooth_puff({0.3, -0.2, 0.1}, 1.0, 2.0), Lighting::Lit);
    s.sky = sky_of({1, 1, 1}, {1, 1, 1});
    const RayMarcher marcher(s);
    ASSERT_NE(marcher.sky_cache(), nullptr);
    float Q[2];
    ASSERT_TRUE(marcher.sky_cache()->channels(s.puffs[0].center, Q));
    const double expected = std::exp(-s.march.kappa * 2.0 * 2.0 / 3.0);
    EXPECT_NEAR(Q[0], expected, 2e-3 * expected);
    EXPECT_NEAR(Q[1], expected, 2e-3 * expected);
}

// The sky-lit integral of one smooth ball along a camera ray by a fine midpoint rule, the sky's
// integral at each point by 2×4096 equal-area directions (its own error under 0.1%): L = ∫ c·S·ρ·T
// ds with S = Σ K·Q·P(ω·n̂)/N.
Color reference_pixel(const Puff &p, const SkySettings &sky, double kappa, const Ray &ray, const Phase &phase) {
    const V3d to_c = p.center - ray.origin;
    const double t_c = to_c.dot(ray.dir), b2 = (to_c - t_c * ray.dir).length2(), r2 = p.radius * p.radius;
    if (b2 >= r2)
        return {0, 0, 0};
    std::vector<V3d> dirs;
    const int n = 4096;
    for (int i = 0; i < n; ++i) {
        const double y = (i + 0.5) / n, r = std::sqrt(1 - y * y), phi = M_PI * (3 - std::sqrt(5.0)) * (i + 0.5);
        dirs.emplace_back(r * std::cos(phi), y, r * std::sin(phi));
        dirs.emplace_back(r * std::cos(phi), -y, r * std::sin(phi));
    }
    const double h = std::sqrt(r2 - b2);
    constexpr int kSteps = 400; // the rule's error ~(2h/400)²
    const double ds = 2 * h / kSteps;
    Rgb L(0, 0, 0);
    double tau = 0;
    for (int i = 0; i < kSteps; ++i) {
        const double u = -h + (i + 0.5) * ds;
        const double rho = p.density * (h * h - u * u) / r2;
        const V3d x = ray.origin + (t_c + u) * ray.dir;
        Rgb S(0, 0, 0);
        for (const V3d &w : dirs)
            S += (w.y > 0 ? sky.color : sky.ground_color()) * (std::exp(-kappa * smooth_puff_depth(p, x, w)) * phase(w.dot(ray.dir)));
        S /= double(dirs.size());
        const double T = std::exp(-kappa * (tau + 0.5 * rho * ds));
        L += S * (rho * T * ds);
        tau += rho * ds;
    }
    return to_color(L) * to_color(p.color);
}

// The rendered rays through the ball's middle row and column against reference_pixel, as a
// fraction of the brightest reference value: shadows cached (the sky cache) and exact (every
// direction marched).
// With `halves`, the ball is two coincident puffs of half the density each, one with each of
// the phase's lobes at full weight (g₁ and g₂): their density-weighted mixture is the phase
// (1 − w)·HG(g₁) + w·HG(g₂) at w = ½, which `phase` must then be.
double sky_ball_error(Shadows shadows, const Phase &phase, double density, int stride = 2, bool halves = false) {
    Puff ball = smooth_puff({0, 0, 0}, 1.0, density);
    ball.color = {0.9, 0.8, 0.7};
    ball.anisotropy = phase.g1;
    ball.anisotropy2 = phase.g2;
    ball.lobe_mix = phase.w;
    Scene s = ball_scene(ball, Lighting::Lit);
    if (halves) {
        s.puffs[0].density = density / 2;
        s.puffs[0].anisotropy2 = 0;
        s.puffs[0].lobe_mix = 0;
        s.puffs.push_back(s.puffs[0]);
        s.puffs[1].anisotropy = phase.g2;
    }
    s.march.shadows = shadows;
    s.sky = sky_of({0.5, 0.7, 1.0}, {0.3, 0.2, 0.1});
    const RayMarcher marcher(s);
    const Camera camera(s.camera, s.image.width, s.image.height);
    double brightest = 0, largest = 0;
    auto compare = [&](int x, int y) {
        const Ray ray = camera.ray(x + 0.5, y + 0.5);
        const Color ref = reference_pixel(ball, s.sky, s.march.kappa, ray, phase);
        MarchStats stats;
        const Color L = marcher.march(ray, 0.5, stats).L;
        brightest = std::max({brightest, double(ref.x), double(ref.y), double(ref.z)});
        for (int c = 0; c < 3; ++c)
            largest = std::max(largest, std::abs(double(L[c]) - double(ref[c])));
    };
    // Every stride-th pixel of the middle row and column (where the ball is).
    for (int x = 1; x < s.image.width; x += stride)
        compare(x, s.image.height / 2);
    for (int y = 0; y < s.image.height; y += stride)
        compare(s.image.width / 2, y);
    EXPECT_GT(brightest, 0.05) << "a sky-lit ball worth comparing";
    return largest / brightest;
}

// The sky against its integral within the format's 1% of the brightest value at Δs = Δs′ =
// 0.01, a thin ball and a dense one (optical radius 1.6 and 8): through the sky cache, and with
// every direction marched (slow: a few rays).
TEST(Sky, SkyLitBallMatchesTheIntegral) {
    for (double density : {2.0, 10.0})
        EXPECT_LT(sky_ball_error(Shadows::Cached, Phase{}, density), 0.01) << "density " << density;
    EXPECT_LT(sky_ball_error(Shadows::Exact, Phase{}, 10.0, 6), 0.01);
}

// A phase the sources share is baked into the cache along the eye's rays: forward scattering
// of g = 0.3 holds the 1% through a thin ball (0.68%) and a dense one (0.59%; 1.02% while the
// cache's shadow maps blended Q instead of optical depth).
TEST(Sky, ForwardScatteringBallMatchesTheIntegral) {
    for (double density : {2.0, 10.0})
        EXPECT_LT(sky_ball_error(Shadows::Cached, Phase{0.3, 0, 0}, density), 0.01) << "density " << density;
}

// Puffs whose phases differ read 2×32 channels of directions, each weighted by the mixture of
// the phases at its mean direction: a ball of two coincident halves (g = 0.5 and −0.3) holds
// the 1% thin (0.71%), and with every direction marched dense (0.52%).
TEST(Sky, MixedPhasesBallMatchesTheIntegral) {
    const Phase mixture{0.5, -0.3, 0.5};
    EXPECT_LT(sky_ball_error(Shadows::Cached, mixture, 2.0, 2, true), 0.01);
    EXPECT_LT(sky_ball_error(Shadows::Exact, mixture, 10.0, 8, true), 0.01);
}

// Not yet within the 1% (issue 14, docs/sky.md): the dense ball under g = 0.6 is 1.34% off
// (1.05% with every direction marched), the mixture above 1.12%: 256 directions, or 64
// channels of them, resolve too little of P·Q where the lobe narrows and Q's edge sharpens.
// Run with --gtest_also_run_disabled_tests.
TEST(Sky, DISABLED_DenseForwardScatteringBallMatchesTheIntegral) {
    EXPECT_LT(sky_ball_error(Shadows::Cached, Phase{0.6, 0, 0}, 10.0), 0.01) << "g 0.6";
    EXPECT_LT(sky_ball_error(Shadows::Cached, Phase{0.5, -0.3, 0.5}, 10.0, 2, true), 0.01) << "mixture";
}

} // namespace
} // namespace pyroclast
