#include "pyroclast/raymarcher.h"

#include "pyroclast/camera.h"
#include "pyroclast/image_io.h"
#include "pyroclast/render.h"
#include "pyroclast/test_images.h"
#include "pyroclast/test_dir.h"

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>

namespace pyroclast {
namespace {

// Optical depth ∫ρ ds of a chord at distance b from the centre: with h² = r² − b²,
// ∫_{−h}^{h} (h² − t²)/r² dt = 4h³/(3r²).
double chord_depth(double b, double r) {
    if (b >= r)
        return 0;
    const double h = std::sqrt(r * r - b * b);
    return 4 * h * h * h / (3 * r * r);
}

Scene closed_form_scene(double step) {
    Scene s;
    s.image.width = 48;
    s.image.height = 40;
    s.camera.fov = 50;
    s.march.step = s.march.shadow_step = step;
    s.march.kappa = 1.5;
    s.march.lighting = Lighting::Emissive;
    Puff p = smooth_puff({0.1, -0.05, -3}, 1.0);
    p.color = {1.0, 0.5, 0.25};
    s.puffs.push_back(p);
    return s;
}

// Largest difference, over every pixel and channel of an EXR render, from the closed form
// L = c·(1 − exp(−κτ))/κ, A = 1 − exp(−κτ) with τ the chord's optical depth.
double closed_form_max_error(double step) {
    const Scene scene = closed_form_scene(step);
    const std::filesystem::path path = test_dir() / "closed_form.exr";
    write_image(path, render(scene));
    const Image image = read_image(path).image;
    const Camera camera(scene.camera, scene.image.width, scene.image.height);
    const Puff &p = scene.puffs[0];
    const double kappa = scene.march.kappa;
    double max_error = 0;
    for (int y = 0; y < image.height(); ++y)
        for (int x = 0; x < image.width(); ++x) {
            const Ray ray = camera.ray(x + 0.5, y + 0.5);
            const double b = (p.center - ray.origin).cross(ray.dir).length();
            const double alpha = 1 - std::exp(-kappa * chord_depth(b, p.radius));
            const double expected[4] = {p.color.x * alpha / kappa, p.color.y * alpha / kappa,
                                        p.color.z * alpha / kappa, alpha};
            for (int c = 0; c < 4; ++c)
                max_error = std::max(max_error, std::abs(image.pixel(x, y)[c] - expected[c]));
        }
    return max_error;
}

TEST(RayMarcher, EmissiveMatchesClosedFormAndConvergesAtSecondOrder) {
    const double e1 = closed_form_max_error(0.04), e2 = closed_form_max_error(0.02), e3 = closed_form_max_error(0.01);
    // At Δs = 0.01 the midpoint rule's error is ~Δs²·|ρ''|·chord/24 plus the kink at the sphere's
    // edge: a few 1e-5 of a pixel value of at most 0.6.
    EXPECT_LT(e3, 2e-4);
    // Second order: halving Δs divides the error by about 4; at least 3 is the bound.
    EXPECT_GE(e1 / e2, 3.0) << e1 << " " << e2;
    EXPECT_GE(e2 / e3, 3.0) << e2 << " " << e3;
    RecordProperty("max_error_0.04", std::to_string(e1));
    RecordProperty("max_error_0.02", std::to_string(e2));
    RecordProperty("max_error_0.01", std::to_string(e3));
    std::printf("closed form max error: %.3g (0.04) %.3g (0.02) %.3g (0.01)\n", e1, e2, e3);
}

Scene two_point_scene(double shadow_step) {
    Scene s;
    s.march.step = s.march.shadow_step = shadow_step;
    s.march.kappa = 0.7;
    s.puffs.push_back(smooth_puff({0, 0, 0}, 1.0, 2.0));
    return s;
}

TEST(RayMarcher, LightBehindPuffGetsClosedFormQ) {
    const Scene s = two_point_scene(0.01);
    const RayMarcher marcher(s);
    MarchStats stats;
    for (double b : {0.0, 0.3, 0.8}) {
        // Q = exp(−κ · density · 4h³/(3r²)) for the chord at distance b.
        const double expected = std::exp(-s.march.kappa * 2.0 * chord_depth(b, 1.0));
        const double Q = marcher.light_transmittance({-2.5, b, 0}, {3, b, 0}, stats);
        // Midpoint rule at Δs' = 0.01: error ~1e-5 relative, well inside 1e-4.
        EXPECT_NEAR(Q, expected, 1e-4) << "b = " << b;
    }
    EXPECT_GT(stats.shadow_samples, 0u);
}

TEST(RayMarcher, ShadowRayThroughARowOfPuffsIsTheirClosedForm) {
    // Exact shadow rays find their sources a stretch at a time, sized from the thread's last
    // shadow ray: a short one after an opaque ray, then doubling. A light past 20 thin smooth
    // puffs in a row, asked after a ray into a dense puff (short stretches) and alone (the first
    // stretch), gives Q = exp(−κ·Σ density·4h³/(3r²)) and the same bits both ways.
    Scene s;
    s.march.step = s.march.shadow_step = 0.01;
    s.march.kappa = 0.7;
    for (int i = 0; i < 20; ++i)
        s.puffs.push_back(smooth_puff({double(i), 0, 0}, 0.45, 0.3));
    s.puffs.push_back(smooth_puff({0, 5, 0}, 1.0, 1000));
    const double b = 0.2;
    const double expected = std::exp(-s.march.kappa * 20 * 0.3 * chord_depth(b, 0.45));
    MarchStats stats;
    const RayMarcher first(s);
    const double alone = first.light_transmittance({-1, b, 0}, {25, b, 0}, stats);
    const RayMarcher second(s);
    EXPECT_LT(second.light_transmittance({-2, 5, 0}, {2, 5, 0}, stats), kMinTransmittance) << "the dense puff";
    const double after = second.light_transmittance({-1, b, 0}, {25, b, 0}, stats);
    EXPECT_NEAR(alone, expected, 1e-4); // the midpoint rule at Δs' = 0.01, as above
    EXPECT_EQ(alone, after) << "the stretches change no sample";
}

TEST(RayMarcher, ClippedLastShadowStepEndsAtTheLight) {
    // The light at the puff's centre: τ = density·∫_{−1}^{0}(1 − t²)dt = density·2/3. D = 2 is no
    // multiple of Δs' = 0.03, so the last step is clipped; a full last step would overshoot the
    // light by up to 0.03 into the densest part of the puff, an error of ~0.06 in τ.
    const Scene s = two_point_scene(0.03);
    const RayMarcher marcher(s);
    MarchStats stats;
    const double Q = marcher.light_transmittance({-2, 0, 0}, {0, 0, 0}, stats);
    EXPECT_NEAR(Q, std::exp(-s.march.kappa * 2.0 * 2.0 / 3.0), 2e-4);
}

TEST(RayMarcher, UnoccludedLightGivesQOne) {
    const Scene s = two_point_scene(0.01);
    const RayMarcher marcher(s);
    MarchStats stats;
    EXPECT_EQ(marcher.light_transmittance({-2, 2, 0}, {2, 2, 0}, stats), 1.0);
    // A light in front of the point, the puff behind it.
    EXPECT_EQ(marcher.light_transmittance({-1.5, 0, 0}, {-4, 0, 0}, stats), 1.0);
    EXPECT_EQ(stats.shadow_samples, 0u) << "no sample is spent outside the bounding spheres";
}

TEST(RayMarcher, EmptyRayIsTransparentAndTakesNoSamples) {
    const Scene s = two_point_scene(0.01);
    const RayMarcher marcher(s);
    MarchStats stats;
    const RaySample r = marcher.march({{0, 5, 0}, {1, 0, 0}}, 0.5, stats);
    EXPECT_EQ(r.T, 1.0);
    EXPECT_EQ(r.L, Color(0, 0, 0));
    EXPECT_EQ(stats.camera_samples, 0u);
}

TEST(RayMarcher, StopsEarlyOnceOpaque) {
    // A dense puff: T falls below kMinTransmittance within a few steps, and the ray stops there.
    Scene s = two_point_scene(0.01);
    s.puffs[0].density = 1000;
    const RayMarcher marcher(s);
    MarchStats stats;
    const RaySample r = marcher.march({{-3, 0, 0}, {1, 0, 0}}, 0.5, stats);
    EXPECT_LT(r.T, kMinTransmittance);
    // Densities are taken a batch of 32 at a time: one batch, where a full chord takes 200.
    EXPECT_LE(stats.camera_samples, 32u) << "a full chord would take 200 samples";
    // Emissive with c = 1: L = (1 − T)/κ.
    EXPECT_NEAR(r.L.x, (1 - r.T) / s.march.kappa, 1e-5);
}

TEST(RayMarcher, OverlappingPuffsAddDensityAndMixColours) {
    Scene s = two_point_scene(0.01);
    s.puffs[0].color = {1, 0, 0};
    Puff blue = s.puffs[0];
    blue.color = {0, 0, 1};
    s.puffs.push_back(blue);
    const RayMarcher marcher(s);
    const MediumSample m = marcher.medium().sample({0.2, 0.1, 0});
    const double rho1 = 2.0 * (1 - 0.05);
    EXPECT_NEAR(m.rho, 2 * rho1, 1e-5);
    EXPECT_NEAR(m.color().x, 0.5, 1e-6);
    EXPECT_NEAR(m.color().z, 0.5, 1e-6);
    // Same optical depth as one puff of twice the density: samples are not taken twice.
    MarchStats stats;
    const RaySample two = marcher.march({{-3, 0.2, 0}, {1, 0, 0}}, 0.5, stats);
    Scene single = two_point_scene(0.01);
    single.puffs[0].density = 4.0;
    MarchStats single_stats;
    const RaySample one = RayMarcher(single).march({{-3, 0.2, 0}, {1, 0, 0}}, 0.5, single_stats);
    EXPECT_NEAR(two.T, one.T, 1e-6);
    EXPECT_EQ(stats.camera_samples, single_stats.camera_samples);
}

} // namespace
} // namespace pyroclast
