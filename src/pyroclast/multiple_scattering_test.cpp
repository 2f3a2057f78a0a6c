#include "pyroclast/multiple_scattering.h"

#include "pyroclast/camera.h"
#include "pyroclast/raymarcher.h"
#include "pyroclast/test_images.h"

#include <gtest/gtest.h>
#include <tbb/task_arena.h>

#include <cmath>

namespace pyroclast {
namespace {

// A smooth ball (closed-form density) that emits e per unit density and scatters nothing: the
// walks' tallies are then the emission's uncollided mean radiance, which at the centre is
// u = (e/κ)·(1 − exp(−κ·τ)) in every direction, τ = ∫_0^R ρ ds = 2·density·R/3.
TEST(ScatteringGrid, EmissionAtTheBallsCentreIsTheClosedForm) {
    const double kappa = 1.2, density = 3;
    Puff ball = smooth_puff({0, 0, 0}, 1.0, density);
    ball.color = {0, 0, 0};
    ball.emission = {1.0, 0.5, 0.25};
    const Medium medium(scene_of({ball}));
    const ScatteringGrid grid(medium, kappa, {ScatterSource{}}, nullptr, 7);
    const double u = (1 - std::exp(-kappa * 2 * density / 3)) / kappa;
    const Color at = grid.radiance({0, 0, 0}, {0, 0, -1});
    // Tolerance 3%: the tally at one grid point gathers about 10⁵ collisions (Monte-Carlo noise
    // under 1%); the nearest-point tally smooths u over a cell, which curves by h²/R² ~ 10⁻³.
    EXPECT_NEAR(at.x / u, 1.0, 0.03);
    EXPECT_NEAR(at.y / u, 0.5, 0.015);
    EXPECT_NEAR(at.z / u, 0.25, 0.0075);
}

// A white furnace: a medium that absorbs nothing (c = κ) under a sky of one colour K on the
// whole sphere is in equilibrium with it, L = K everywhere and in every direction, whatever its
// density and phase. The sky is not seen directly, so a camera ray gathers K·(1 − T): every
// order of scattering is needed (single scattering alone gives far less in a dense puff).
double furnace_error(Puff puff, double *single_error = nullptr) {
    const double kappa = 1.2;
    puff.color = {kappa, kappa, kappa};
    Scene s = ball_scene(puff, Lighting::Lit);
    s.march.kappa = kappa;
    s.march.step = s.march.shadow_step = 0.02;
    s.sky.color = {0.5, 0.5, 0.5};
    s.march.scattering = Scattering::Multiple;
    const RayMarcher marcher(s);
    s.march.scattering = Scattering::Single;
    const RayMarcher single(s);
    const Camera camera(s.camera, s.image.width, s.image.height);
    double largest = 0, largest_single = 0;
    for (int y = 0; y < s.image.height; y += 2)
        for (int x = 0; x < s.image.width; x += 2) {
            const Ray ray = camera.ray(x + 0.5, y + 0.5);
            MarchStats stats;
            const RaySample m = marcher.march(ray, 0.5, stats);
            const double expected = 0.5 * (1 - m.T);
            for (int c = 0; c < 3; ++c)
                largest = std::max(largest, std::abs(double(m.L[c]) - expected));
            largest_single = std::max(largest_single, std::abs(double(single.march(ray, 0.5, stats).L.x) - expected));
        }
    if (single_error)
        *single_error = largest_single / 0.5;
    return largest / 0.5;
}

// The smooth ball within 5% of K per pixel (measured 3.0% on this 40×32 camera: the walks'
// noise, on cells about three pixels wide).
TEST(MultipleScattering, WhiteBallUnderAUniformSkyIsInEquilibrium) {
    double single = 0;
    EXPECT_LT(furnace_error(smooth_puff({0, 0, 0}, 1.0, 8.0), &single), 0.05);
    EXPECT_GT(single, 0.2) << "single scattering alone is far from the equilibrium";
}

// The default puff within the format's 10% against a path tracer (measured 5.5%, and 5.3% with
// forward scattering, where the grid's P2 radiance stands in for the collided light's angular
// spread): at albedo 1 every order matters, the hardest case for the walks' noise.
TEST(MultipleScattering, WhitePuffUnderAUniformSkyIsInEquilibrium) {
    Puff puff;
    puff.density = 8;
    EXPECT_LT(furnace_error(puff), 0.1);
    puff.anisotropy = 0.3;
    EXPECT_LT(furnace_error(puff), 0.1) << "forward scattering";
}

// The light that scattering more than once adds to a white ball lit from behind by a sun, over
// the camera's pixels (every second one, as furnace_error), of two coincident halves of the
// ball with phases g1 and g2.
std::vector<double> back_lit_multiple(double g1, double g2) {
    const double kappa = 1.2;
    Puff half = smooth_puff({0, 0, 0}, 1.0, 4.0);
    half.color = {kappa, kappa, kappa};
    half.anisotropy = g1;
    Scene s = ball_scene(half, Lighting::Lit);
    half.anisotropy = g2;
    s.puffs.push_back(half);
    s.march.step = s.march.shadow_step = 0.02;
    Light sun;
    sun.type = LightType::Directional;
    sun.direction = {0.3, 0.2, -1}; // from behind the ball, towards which the camera looks
    s.lights = {sun};
    s.march.scattering = Scattering::Multiple;
    const RayMarcher multiple(s);
    s.march.scattering = Scattering::Single;
    const RayMarcher single(s);
    const Camera camera(s.camera, s.image.width, s.image.height);
    std::vector<double> added;
    for (int y = 0; y < s.image.height; y += 2)
        for (int x = 0; x < s.image.width; x += 2) {
            const Ray ray = camera.ray(x + 0.5, y + 0.5);
            MarchStats stats;
            added.push_back(double(multiple.march(ray, 0.5, stats).L.x - single.march(ray, 0.5, stats).L.x));
        }
    return added;
}

double largest_difference(const std::vector<double> &a, const std::vector<double> &b, double &brightest) {
    double d = 0;
    brightest = 0;
    for (size_t i = 0; i < a.size(); ++i) {
        d = std::max(d, std::abs(a[i] - b[i]));
        brightest = std::max(brightest, std::abs(b[i]));
    }
    return d;
}

// Where the puffs' phases differ the walks scatter by the mean cosine of their mixture: two
// halves of g = 0.6 and 0.6 + 10⁻⁶ scatter as one phase of g = 0.6 does, within the noise of
// walks whose draws part ways (measured 2.5% of the brightest value; two seeds differ by up to
// 4.5% on the demo, docs/multiple-scattering.md), and forward scattering matters here:
// isotropic walks, what differing phases took before, are 59% off.
TEST(MultipleScattering, DifferingPhasesScatterByTheirMixturesMeanCosine) {
    const std::vector<double> shared = back_lit_multiple(0.6, 0.6);
    double brightest = 0;
    const double mixed = largest_difference(back_lit_multiple(0.6, 0.6 + 1e-6), shared, brightest);
    EXPECT_LT(mixed, 0.05 * brightest);
    const double isotropic = largest_difference(back_lit_multiple(0, 0), shared, brightest);
    EXPECT_GT(isotropic, 0.3 * brightest);
}

// In a thin ball lit by a sun from ŝ, the collided light is first-order: at x its radiance
// along ω is σ_s·P(−ŝ·ω)/4π times ∫ρ back along −ω, and over a ball V concentric with the
// medium that integral's mean is the same for every ω (V and ρ are symmetric under rotation).
// So the mean over V of what a camera sample gains along dir is the in-scattering of a pure
// Henyey–Greenstein radiance, Σ (2l+1)·(g·g)^l·P_l(ŝ·dir), which the grid keeps to l = 2:
// 1 + 3a·μ + 5b·P₂(μ), a = g², b = g⁴. With g = 0.6 the ratios of dir = ŝ and dir = −ŝ to a
// perpendicular dir are 4.04 and 0.84 (P1 alone gives 2.08 and 0).
TEST(ScatteringGrid, ForwardScatteringKeepsTheSecondMoment) {
    const double g = 0.6, a = g * g, b = a * a;
    Puff ball = smooth_puff({0, 0, 0}, 1.0, 0.15);
    ball.color = {0.1, 0.1, 0.1};
    ball.anisotropy = g;
    const Medium medium(scene_of({ball}));
    const V3d s_hat = V3d(0.3, 1, 0.2).normalized();
    ScatterSource sun;
    sun.light = [](const V3d &) { return Color(1, 1, 1); };
    sun.place = LightPlace::toward(s_hat);
    const Phase phase{g, 0, 0};
    const ScatteringGrid grid(medium, 1.0, {sun}, &phase, 5);
    const V3d e1 = V3d(0, 0.2, -1).cross(s_hat).normalized(), e2 = s_hat.cross(e1);
    double toward = 0, away = 0, across = 0;
    const int n = 24;
    for (int k = 0; k < n; ++k)
        for (int j = 0; j < n; ++j)
            for (int i = 0; i < n; ++i) {
                const V3d x = V3d(i + 0.5, j + 0.5, k + 0.5) * (2.0 / n) - V3d(1, 1, 1);
                if (x.length2() > 0.9 * 0.9)
                    continue;
                toward += grid.radiance(x, s_hat).x;
                away += grid.radiance(x, -s_hat).x;
                across += 0.5 * (grid.radiance(x, e1).x + grid.radiance(x, e2).x);
            }
    // Tolerance 3% of each: measured within 0.4% on two seeds; the ball's optical radius 0.1
    // tilts the first collisions towards the sun by up to exp(−0.2), higher orders add about
    // 1% (albedo 0.1), and the grid smooths the ratios 3g·J/ū and B apart from u.
    const double forward = (1 + 3 * a + 5 * b) / (1 - 2.5 * b), backward = (1 - 3 * a + 5 * b) / (1 - 2.5 * b);
    EXPECT_NEAR(toward / across, forward, 0.03 * forward);
    EXPECT_NEAR(away / across, backward, 0.03 * backward);
}

TEST(ScatteringGrid, SameBitsWhateverTheThreadCount) {
    Puff puff;
    puff.color = {0.9, 0.8, 0.7};
    puff.emission = {0.1, 0.2, 0.3};
    const Medium medium(scene_of({puff}));
    ScatterSource sun, lamp;
    sun.light = [](const V3d &) { return Color(1, 1, 1); };
    sun.place = LightPlace::toward(V3d(0, 1, 0));
    lamp.light = [](const V3d &ws_x) { return Color(1, 0.5f, 0.25f) * float(1 / (ws_x - V3d(3, 0, 0)).length2()); };
    lamp.place = LightPlace(V3d(3, 0, 0));
    ScatterSource sky;
    sky.sky = [](const V3d &omega) { return omega.y > 0 ? Color(0.5f, 0.6f, 0.7f) : Color(0.1f, 0.1f, 0.1f); };
    sky.sky_mean = Color(0.3f, 0.35f, 0.4f);
    const std::vector<ScatterSource> sources = {sun, lamp, sky, ScatterSource{}};
    auto grid_with = [&](int threads) {
        tbb::task_arena arena(threads);
        std::vector<Color> u;
        arena.execute([&] {
            const Phase forward{0.5, -0.2, 0.3};
            const ScatteringGrid grid(medium, 1.0, sources, &forward, 3, {0.15, 0.3});
            for (int i = 0; i < 2000; ++i)
                u.push_back(grid.radiance(V3d(std::sin(i * 1.1), std::sin(i * 2.3), std::sin(i * 0.7)), V3d(0, 0, -1)));
        });
        return u;
    };
    const std::vector<Color> one = grid_with(1), two = grid_with(2);
    for (size_t i = 0; i < one.size(); ++i)
        ASSERT_EQ(one[i], two[i]) << i;
}

} // namespace
} // namespace pyroclast
