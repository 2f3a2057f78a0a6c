#include "pyroclast/light_cache.h"

#include "pyroclast/noise.h"

#include "pyroclast/render.h"
#include "pyroclast/scene_file.h"
#include "pyroclast/test_images.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <memory>
#include <random>

namespace pyroclast {
namespace {

// Three overlapping default puffs lit by two lights from different sides.
Scene three_puffs(double step) {
    Scene s = parse_scene(R"(
[image]
width = 64
height = 40
[camera]
position = [0, 0.5, 7]
look_at = [0, 0.2, 0]
fov = 42
[[light]]
position = [5, 6, 4]
color = [1, 0.9, 0.7]
[[light]]
position = [-6, 0, 2]
color = [0.3, 0.4, 0.6]
[[puff]]
center = [-1.3, 0, 0]
[[puff]]
center = [1.1, 0.1, -0.5]
radius = 1.1
[[puff]]
center = [0, 1.3, -1]
radius = 0.8
)",
                          "three_puffs.toml");
    s.march.step = s.march.shadow_step = step;
    return s;
}

// The scene rendered with shadows "exact" and with "cached": how far apart the two images are.
ImageDifference cached_against_exact(Scene s, RenderStats *exact_stats = nullptr, RenderStats *cached_stats = nullptr) {
    s.march.shadows = Shadows::Exact;
    const Image exact = render(s, {}, exact_stats);
    s.march.shadows = Shadows::Cached;
    RenderStats stats;
    const Image cached = render(s, {}, &stats);
    // The comparison is of the cache: a plan that marched a light instead would compare nothing.
    for (const std::string &layout : stats.light_cache_layout)
        EXPECT_NE(layout, "exact");
    EXPECT_GT(stats.light_cache_bytes, 0u);
    if (cached_stats)
        *cached_stats = stats;
    return image_difference(exact, cached);
}

TEST(LightCache, WithinOnePercentOfExactShadows) {
    // The issue's bound: at Δs = 0.01 no pixel of the cached render differs from the exact one
    // by more than 1% of the exact image's brightest value.
    Scene s = three_puffs(0.01);
    RenderStats stats;
    const ImageDifference d = cached_against_exact(s, nullptr, &stats);
    EXPECT_GT(d.brightest, 0.3) << "a lit scene worth comparing";
    EXPECT_LT(d.relative(), 0.01);
    EXPECT_GT(stats.light_cache_bytes, 0u);
    std::printf("cached vs exact: max diff %.4f of brightest %.3f (%.2f%%), cache %zu bytes\n", d.largest, d.brightest,
                100 * d.relative(), stats.light_cache_bytes);
}

TEST(LightCache, WithinOnePercentOfExactForStrongExtinctionAndBrightLights) {
    // κ = 3 makes Q change three times faster across the cache's rays, and a light of colour 2
    // doubles what an error of Q costs the pixel: the cache's agreement follows both.
    Scene s = three_puffs(0.01);
    s.march.kappa = 3;
    s.lights[0].color = {2.0, 1.8, 1.4};
    // Opaque sooner, shadow rays cost less, and the cache's rays lie closer (a quarter of an
    // extinction length apart): at 128×80 marching them is cheaper than a cache, and the plan
    // marches them; at 256×160 the cache pays and is what this compares.
    s.image.width = 256;
    s.image.height = 160;
    const ImageDifference d = cached_against_exact(s);
    EXPECT_GT(d.brightest, 0.2);
    EXPECT_LT(d.relative(), 0.01);
    std::printf("kappa 3, bright key: max diff %.2f%% of the brightest %.3f\n", 100 * d.relative(), d.brightest);
}

TEST(LightCache, WithinOnePercentOfExactForAFarLight) {
    // A sun-like point light 1000 units off: each window is about 0.15° wide and its rays'
    // steps are counted from 10⁵ steps away, while the lookups work in float (from the puff's
    // centre, so that neither costs them precision).
    Scene s = three_puffs(0.01);
    s.lights[0].position = 1000.0 * s.lights[0].position.normalized();
    const ImageDifference d = cached_against_exact(s);
    EXPECT_GT(d.brightest, 0.3);
    EXPECT_LT(d.relative(), 0.01);
    std::printf("far light: max diff %.2f%% of the brightest %.3f\n", 100 * d.relative(), d.brightest);
}

TEST(LightCache, WithinOnePercentOfExactForASunAndASpot) {
    // Format 5's lights through the cache: a directional key light (an orthographic window
    // over each puff, its rays from the plane where the medium begins) and an inverse-square
    // spot whose soft edge crosses the puffs (V is exact, the cache holds only Q).
    Scene s = three_puffs(0.01);
    s.format = kLooksFormat;
    s.lights[0].type = LightType::Directional;
    s.lights[0].direction = {5, 6, 4};
    s.lights[1].type = LightType::Spot;
    s.lights[1].look_at = {0.5, 0.5, -0.5};
    s.lights[1].cone = 20;
    s.lights[1].cone_softness = 8;
    s.lights[1].falloff = Falloff::InverseSquare;
    s.lights[1].color = {12, 16, 24}; // at a distance of about 6: 1/D² ≈ 0.03
    const ImageDifference d = cached_against_exact(s);
    EXPECT_GT(d.brightest, 0.3);
    EXPECT_LT(d.relative(), 0.01);
    std::printf("sun and spot: max diff %.2f%% of the brightest %.3f\n", 100 * d.relative(), d.brightest);
}

TEST(LightCache, WithinOnePercentOfExactForASunAlone) {
    // One light's errors all fall on its own pixels (with two they spread): the agreement is
    // set for this (0.055 put a lone sun on the demo 1.28% off; this scene 1.03% at 128×80).
    Scene s = three_puffs(0.01);
    s.format = kLooksFormat;
    s.image.width = 128;
    s.image.height = 80;
    s.lights.resize(1);
    s.lights[0].type = LightType::Directional;
    s.lights[0].direction = {5, 6, 4};
    const ImageDifference d = cached_against_exact(s);
    EXPECT_GT(d.brightest, 0.3);
    EXPECT_LT(d.relative(), 0.01);
    std::printf("sun alone: max diff %.2f%% of the brightest %.3f\n", 100 * d.relative(), d.brightest);
}

TEST(LightCache, ASpotThatReachesOnlyARaysTailIsLookedUpThere) {
    // A narrow spot from the side lights a slab deep in a dense puff, where camera rays are past
    // T = 0.002 (their tail keeps the last Q found) and no earlier sample of theirs was in its
    // cone: the tail must find a Q of its own (it once read "none yet", a NaN, into the pixel).
    Scene s = parse_scene(R"(format = 5
[image]
width = 96
height = 96
[camera]
position = [0, 0, 6]
look_at = [0, 0, 0]
fov = 24
[[light]]
type = "directional"
direction = [0.3, 1, 1]
[[light]]
type = "spot"
position = [5, 0, -0.1]
look_at = [0, 0, -0.1]
cone = 3
cone_softness = 1
color = [3, 3, 3]
[[puff]]
center = [0, 0, 0]
[march]
step = 0.01
)",
                          "tail.toml");
    s.march.shadows = Shadows::Cached;
    const Image cached = render(s);
    for (float v : cached.data())
        ASSERT_TRUE(std::isfinite(v));
    const ImageDifference d = cached_against_exact(s);
    EXPECT_LT(d.relative(), 0.01);
}

TEST(LightCache, MemoryDoesNotFollowTheStep) {
    // Sized from the puffs' features, not the step: halving Δs leaves the cache about the same
    // (its rays keep their spacing, and their steps are at least half of it).
    // (The cache itself, without a plan: a tiny image's plan would march every shadow ray.)
    const Scene s = three_puffs(0.01);
    Medium medium(s);
    medium.build_cache_tables();
    std::vector<LightPlace> lights;
    for (const Light &l : s.lights)
        lights.push_back(l.position);
    const LightCache coarse(medium, lights, 0.01, s.march.kappa);
    const LightCache fine(medium, lights, 0.005, s.march.kappa);
    ASSERT_GT(coarse.memory_bytes(), 0u);
    EXPECT_LT(double(fine.memory_bytes()), 1.5 * double(coarse.memory_bytes()));
    EXPECT_EQ(light_cache_spacing(Medium(three_puffs(0.01))), light_cache_spacing(Medium(three_puffs(0.005))));
}

TEST(LightCache, UnoccludedFrustumIsOneAndOpaqueOneIsZero) {
    // A light looking at a smooth dense ball: the near side of the ball sees Q = 1 just outside,
    // the far side Q ≈ 0.
    const std::vector<Puff> puffs = {smooth_puff({0, 0, 0}, 1, 50)};
    Medium medium(scene_of(puffs));
    medium.build_cache_tables();
    const ShadowFrustum f(medium, {0, 0, 5}, puffs[0].center, 1.0, 0.02, 0.01, 1.0);
    double spread = -1;
    EXPECT_NEAR(f.transmittance({0.1, 0.1, 0.999}, spread), 1.0, 0.01) << "in front of the ball";
    EXPECT_LE(spread, 0.05) << "the four rays there see the same smooth ball";
    EXPECT_LT(f.transmittance({0.1, 0.1, -0.9}, spread), 1e-3) << "behind it";
    EXPECT_LE(spread, 0.05);
    // Along the axis: Q = exp(−κ·density·∫(1 − z²)dz) from z = 1 down to z0, about 0.30.
    const double z0 = 0.84, expected = std::exp(-50 * ((1 - z0) - (1 - z0 * z0 * z0) / 3));
    const double Q = f.transmittance({0, 0, z0}, spread);
    std::printf("Q on the axis %.5f, expected %.5f\n", Q, expected);
    // Linear in Q between step ends errs by at most (κρΔs')²/8·Q ≈ 8e-4 here (ρ ≤ 14.7); the
    // midpoint rule's error is far smaller.
    EXPECT_NEAR(Q, expected, 1e-3);
}

TEST(LightCache, CubeMapAroundALightInsideABall) {
    // A smooth ball of ρ = D·(1 − d²/r²) with the light at its centre: along any direction
    // Q(t) = exp(−κ·D·(t − t³/3)), on every face of the cube map and across its edges.
    const std::vector<Puff> puffs = {smooth_puff({0, 0, 0}, 1, 3)};
    Medium medium(scene_of(puffs));
    medium.build_cache_tables();
    const LightCache cache(medium, {V3d(0, 0, 0)}, 0.01, 1.0);
    EXPECT_GT(cache.memory_bytes(), 0u);
    const V3d dirs[] = {{1, 0, 0}, {-1, 0, 0}, {0, 1, 0}, {0, -1, 0}, {0, 0, 1}, {0, 0, -1},
                        {1, 1, 0}, {1, 1, 1}, {-1, 0.3, 0.99}, {0.2, -0.7, 0.5}};
    for (const V3d &d : dirs)
        for (double t : {0.2, 0.5, 0.8}) {
            double Q = -1, spread = -1;
            ASSERT_TRUE(cache.transmittance(0, t * d.normalized(), Q, spread));
            // The cache steps by a tenth of the extinction length here (its rays are 0.5 apart,
            // the ball's feature): linear in Q between step ends errs by (0.1)²/8·Q ≈ 3e-4 at
            // t = 0.5, the midpoint rule by Δs²/24·|ρ''|·t ≈ 3e-4 in τ; the bilinear blend across
            // rays sees the same ball on each.
            EXPECT_NEAR(Q, std::exp(-3 * (t - t * t * t / 3)), 1e-3) << d << " at " << t;
        }
}

TEST(LightCache, LightInsideAPuffWithinOnePercentOfExact) {
    // The glow of a fire inside its smoke: the cube-map cache against exact shadows.
    Scene s = three_puffs(0.01);
    s.lights[1].position = s.puffs[0].center;
    s.lights[1].color = {1.5, 0.6, 0.2};
    s.puffs[0].density = 2;
    RenderStats exact_stats, stats;
    const ImageDifference d = cached_against_exact(s, &exact_stats, &stats);
    EXPECT_GT(d.brightest, 0.3);
    EXPECT_LT(d.relative(), 0.01);
    // The shadow samples it still takes (hops where the cache's rays disagree) are a small part
    // of exact's: the inner light is cached, not marched.
    EXPECT_LT(10 * stats.samples.shadow_samples, exact_stats.samples.shadow_samples);
    std::printf("light inside: max diff %.4f of brightest %.3f (%.2f%%), shadow samples %llu (exact: %llu)\n", d.largest,
                d.brightest, 100 * d.relative(), (unsigned long long)stats.samples.shadow_samples,
                (unsigned long long)exact_stats.samples.shadow_samples);
}

TEST(LightCache, ComposedSourcesMultiplyTheirOwnTransmittance) {
    // Two smooth balls in a row towards the light, each frustum holding its own ball's Q alone:
    // ρ adds up, so τ does, and Q at a point is exp(−κ(τ_near + τ_far)) of the closed forms
    // along the segment to the light: for a point light, a sun and a light inside the near
    // ball (its cube map). A batch of points gives the bits of one by one.
    const std::vector<Puff> puffs = {smooth_puff({0.2, 0, 2}, 1, 2), smooth_puff({0, 0, -0.5}, 1.2, 1.5)};
    const LightPlace lights[] = {LightPlace(V3d(0.5, 0.3, 12)), LightPlace::toward(V3d(0.1, 0.05, 1).normalized()),
                                 LightPlace(V3d(0.3, 0.1, 2.2))};
    const char *names[] = {"point light", "sun", "light inside a ball"};
    for (size_t l = 0; l < 3; ++l) {
        const LightPlace &light = lights[l];
        Medium medium(scene_of(puffs));
        LightCachePlan plan = plan_light_cache(medium, {light}, 0.01, 1.0, {V3d(0, 0, 9), 1e-3}, {1e12}, 1e6);
        plan.layout[0] = CacheLayout::Composed;
        // Rays 0.02 apart: their blend across a smooth ball errs by its curvature, ~1e-4 here.
        plan.source_spacing.assign(puffs.size(), 0.02);
        medium.build_cache_tables(plan.source_coarsening);
        const LightCache cache(medium, {light}, 0.01, 1.0, &plan);
        const V3d points[] = {{0, 0, -0.5}, {0.3, -0.2, 0.1}, {-0.5, 0.4, -1.0}, {0.1, 0.6, 0.3}, {0.4, 0, 2.2}};
        constexpr size_t n = std::size(points);
        double worst = 0, Q[n], spread[n];
        for (size_t k = 0; k < n; ++k) {
            const V3d &x = points[k];
            ASSERT_TRUE(cache.transmittance(0, x, Q[k], spread[k])) << x;
            const V3d w = light.directional ? light.p : (light.p - x).normalized();
            const double D = light.directional ? std::numeric_limits<double>::infinity() : (light.p - x).length();
            const double tau = smooth_puff_depth(puffs[0], x, w, D) + smooth_puff_depth(puffs[1], x, w, D);
            // Each ray's Q is linear between step ends, (κρΔs')²/8·Q ≤ 5e-5 here; the blend
            // across rays 0.02 apart and the 16-bit table add ~1e-4: well under 2e-3.
            EXPECT_NEAR(Q[k], std::exp(-tau), 2e-3) << x << " (" << names[l] << ")";
            EXPECT_LT(spread[k], 0.05) << "smooth balls: the four rays agree";
            worst = std::max(worst, std::abs(Q[k] - std::exp(-tau)));
        }
        bool inside[n];
        double Q_batch[n], spread_batch[n];
        cache.transmittance_batch(0, points, n, inside, Q_batch, spread_batch);
        for (size_t k = 0; k < n; ++k) {
            EXPECT_TRUE(inside[k]);
            EXPECT_EQ(std::memcmp(&Q[k], &Q_batch[k], sizeof(double)), 0) << points[k] << " (" << names[l] << ")";
            EXPECT_EQ(std::memcmp(&spread[k], &spread_batch[k], sizeof(double)), 0);
        }
        std::printf("composed Q against the closed form: worst %.2e (%s)\n", worst, names[l]);
    }
}

TEST(ShadowFrustum, OpticalDepthIsTheLogOfTransmittance) {
    // A sun over a smooth dense ball, its map stored both ways (the sky's maps hold κτ): on the
    // axis, on a ray, the two agree with the closed form; between rays the blend of κτ gives
    // the geometric mean of the rays' Q, never more than Q's own (convex) blend.
    const std::vector<Puff> puffs = {smooth_puff({0, 0, 0}, 1, 50)};
    Medium medium(scene_of(puffs));
    medium.build_cache_tables();
    const V3d sun(0, 0, 1);
    const ShadowFrustum Q_map = ShadowFrustum::toward(medium, sun, puffs[0].center, 1.0, 2.0, 0.02, 0.01, 1.0);
    const ShadowFrustum tau_map = ShadowFrustum::toward(medium, sun, puffs[0].center, 1.0, 2.0, 0.02, 0.01, 1.0, {},
                                                        kEverySource, FrustumValue::optical_depth);
    double spread;
    const double z0 = 0.84, expected = std::exp(-50 * ((1 - z0) - (1 - z0 * z0 * z0) / 3));
    // Both within the linear blend's (κρΔs')²/8 ≈ 1e-3 of Q along the ray (as above).
    EXPECT_NEAR(Q_map.transmittance({0, 0, z0}, spread), expected, 1e-3);
    EXPECT_NEAR(std::exp(-tau_map.transmittance({0, 0, z0}, spread)), expected, 1e-3);
    EXPECT_EQ(tau_map.transmittance({0, 0, 1.5}, spread), 0.0) << "before the ball: no depth";
    std::mt19937 rng(5);
    std::uniform_real_distribution<double> c(-0.9, 0.9);
    int darker = 0;
    for (int k = 0; k < 200; ++k) {
        const V3d p(c(rng) * 0.6, c(rng) * 0.6, c(rng));
        const double Q = Q_map.transmittance(p, spread), tau = tau_map.transmittance(p, spread);
        // Quantisation: Q to 1/65535, κτ to 18.4/65535 (2.8e-4 of Q).
        EXPECT_LE(std::exp(-tau), Q * (1 + 3e-4) + 2e-5) << "at " << p.x << ", " << p.y << ", " << p.z;
        darker += std::exp(-tau) < Q - 1e-4;
    }
    EXPECT_GT(darker, 20) << "the blends differ where Q curves across the rays";
    // The batch lookup gives each point's bits on every SIMD target, as for Q.
    std::vector<float> x, y, z;
    for (int k = 0; k < 37; ++k) {
        x.push_back(float(c(rng)) * 0.6f);
        y.push_back(float(c(rng)) * 0.6f);
        z.push_back(float(c(rng)));
    }
    for (int64_t target : simd_targets()) {
        force_simd_target(target);
        std::vector<float> tau(x.size()), s(x.size());
        tau_map.transmittance_batch(x.data(), y.data(), z.data(), x.size(), tau.data(), s.data());
        for (size_t k = 0; k < x.size(); ++k) {
            float one_s;
            const float one = tau_map.transmittance(x[k], y[k], z[k], one_s);
            EXPECT_EQ(std::memcmp(&one, &tau[k], sizeof(float)), 0) << simd_target_name(target) << ", point " << k;
        }
    }
    force_simd_target(0);
}

TEST(LightCache, BatchLookupHasTheBitsOfOneByOneOnEveryTarget) {
    // The three puffs, a light far off (one window per puff) and one inside a puff (a cube
    // map): a camera batch's knots looked up a SIMD vector at a time must give each point's
    // bits, on every target and for every batch length (full vectors, tails, one point).
    const Scene s = three_puffs(0.01);
    Medium medium(s);
    medium.build_cache_tables();
    const LightCache cache(medium, {V3d(5, 6, 4), s.puffs[0].center}, 0.01, 1.0);
    std::mt19937 rng(11);
    std::uniform_real_distribution<double> c(-2.5, 2.5);
    std::vector<V3d> points;
    double Q0, spread0;
    while (points.size() < 301)
        if (const V3d p(c(rng), c(rng), c(rng)); cache.transmittance(0, p, Q0, spread0))
            points.push_back(p);
    for (size_t light = 0; light < 2; ++light) {
        std::vector<double> Q(points.size()), spread(points.size());
        std::vector<char> inside(points.size());
        for (size_t k = 0; k < points.size(); ++k)
            inside[k] = cache.transmittance(light, points[k], Q[k], spread[k]);
        for (int64_t target : simd_targets()) {
            force_simd_target(target);
            for (size_t count : {size_t(1), size_t(3), size_t(16), size_t(37), points.size()}) {
                std::vector<double> bQ(count), bspread(count);
                std::unique_ptr<bool[]> binside(new bool[count]);
                cache.transmittance_batch(light, points.data(), count, binside.get(), bQ.data(), bspread.data());
                for (size_t k = 0; k < count; ++k) {
                    ASSERT_EQ(binside[k], bool(inside[k]));
                    EXPECT_EQ(std::memcmp(&bQ[k], &Q[k], sizeof(double)), 0)
                        << simd_target_name(target) << ", light " << light << ", " << count << " points, point " << k;
                    EXPECT_EQ(std::memcmp(&bspread[k], &spread[k], sizeof(double)), 0)
                        << simd_target_name(target) << ", light " << light << ", " << count << " points, point " << k;
                }
            }
        }
        force_simd_target(0);
    }
}

} // namespace
} // namespace pyroclast

namespace pyroclast {
namespace {

// The cloud bank of bench/cloud_bank.py: n puffs of radius (3/n)^(1/3) in one box.
std::vector<Puff> cloud_bank(size_t n) {
    std::mt19937 rng{uint32_t(n)};
    std::uniform_real_distribution<double> x(-2.5, 2.5), y(-1, 1.5), z(-1.5, 0.5);
    std::vector<Puff> puffs;
    for (size_t i = 0; i < n; ++i) {
        Puff p;
        p.center = V3d(x(rng), y(rng), z(rng));
        p.radius = std::cbrt(3.0 / double(n));
        p.seed = uint32_t(i + 1);
        puffs.push_back(p);
    }
    return puffs;
}

LightCachePlan plan_for(const std::vector<Puff> &puffs, double pixel, const std::vector<double> &exact,
                        double budget = 1e15, double camera_samples = 1e6, double overlap = 1.0) {
    const Medium medium(scene_of(puffs), Medium::no_samples);
    return plan_light_cache(medium, {V3d(6, 7, 5)}, 0.01, 1.0, {V3d(0, 0.6, 9), pixel}, exact, camera_samples,
                            overlap, budget);
}

TEST(LightCachePlan, FewLargePuffsKeepAFrustumEach) {
    // The demo's case: three unit puffs, 1280×720 through a 40° lens, and marching every shadow
    // ray would cost a thousand times the cache: per puff, at the noise's own spacing.
    const std::vector<Puff> puffs = cloud_bank(3);
    const double pixel = 2 * std::tan(20 * M_PI / 180) / 720;
    const LightCachePlan plan = plan_for(puffs, pixel, {1e12});
    ASSERT_EQ(plan.layout.size(), 1u);
    EXPECT_EQ(plan.layout[0], CacheLayout::PerPuff);
    for (size_t i = 0; i < puffs.size(); ++i)
        EXPECT_EQ(plan.source_spacing[i], light_cache_spacing(Medium(scene_of(puffs), Medium::no_samples)))
            << "the footprint is finer than the noise here";
}

TEST(LightCachePlan, ManySmallPuffsShareOneFrustumOrAreMarched) {
    // 300 particles: a frustum per puff would march each one's rays through the whole bank.
    // (With 3000 the shared window would need more than kMaxResolution rays a side at twice the
    // noise's spacing, and is not taken.)
    const std::vector<Puff> puffs = cloud_bank(300);
    const double pixel = 2 * std::tan(20 * M_PI / 180) / 90; // a 160×90 thumbnail
    const LightCachePlan cached = plan_for(puffs, pixel, {1e12});
    EXPECT_EQ(cached.layout[0], CacheLayout::Shared);
    EXPECT_LT(cached.cost_shared[0], cached.cost_per_puff[0]);
    // The rays follow the camera's footprint, within twice the noise's spacing.
    const double h = light_cache_spacing(Medium(scene_of(puffs), Medium::no_samples));
    for (double s : cached.source_spacing) {
        EXPECT_GE(s, h);
        EXPECT_LE(s, 2 * h * (1 + 1e-12));
    }
    // And where marching costs less than either cache, nothing is built.
    const LightCachePlan marched = plan_for(puffs, pixel, {1e3});
    EXPECT_EQ(marched.layout[0], CacheLayout::Exact);
    // Nor where the cache would pass its memory budget.
    ASSERT_GT(cached.memory_bytes, 0);
    EXPECT_LE(cached.memory_bytes, kLightCacheMemoryBudget);
    const LightCachePlan bounded = plan_for(puffs, pixel, {1e12}, 0.5 * cached.memory_bytes);
    EXPECT_EQ(bounded.layout[0], CacheLayout::Exact);
    EXPECT_EQ(bounded.memory_bytes, 0);
    // And the 3000-puff bank, whose shared window would be too coarse, keeps a frustum per puff
    // or marches; it never takes a window wider than planned.
    EXPECT_NE(plan_for(cloud_bank(3000), pixel, {1e12}).layout[0], CacheLayout::Shared);
}

TEST(LightCachePlan, PuffsInARowComposeTheirOwnShadows) {
    // 30 small puffs in a column towards the light, seen by few camera samples: a frustum per
    // puff marches every puff in front of its own (N²/2 puffs' worth of rays), one holding each
    // puff's own density marches each once, and its few lookups compose the puffs in front.
    const V3d light(6, 7, 5), towards = -light.normalized();
    std::vector<Puff> puffs;
    for (int i = 0; i < 30; ++i) {
        Puff p;
        p.center = light + (6.0 + 0.3 * i) * towards;
        p.radius = 0.1;
        p.seed = uint32_t(i + 1);
        puffs.push_back(p);
    }
    const double pixel = 2 * std::tan(20 * M_PI / 180) / 90; // a 160×90 thumbnail
    const LightCachePlan plan = plan_for(puffs, pixel, {1e12}, 1e15, 1e4);
    EXPECT_EQ(plan.layout[0], CacheLayout::Composed);
    EXPECT_LT(plan.cost_composed[0], plan.cost_per_puff[0]);
    // With many camera samples each composing the column, the frustums that march it win.
    EXPECT_EQ(plan_for(puffs, pixel, {1e12}, 1e15, 1e8).layout[0], CacheLayout::PerPuff);
}

TEST(LightCache, ComposedWithinOnePercentOfExactOnABank) {
    // bench/cloud_bank.py's scene with 30 puffs at a thumbnail: the per-puff frustums would
    // march the bank in front of each puff, the shared one would cover the whole box; the plan
    // composes each puff's own Q along the shadow rays, within the 1% contract.
    Scene s = three_puffs(0.01);
    s.image.width = 160;
    s.image.height = 90;
    s.camera.position = V3d(0, 0.6, 9);
    s.camera.look_at = V3d(0, 0.3, 0);
    s.camera.fov = 40;
    s.lights[0].position = V3d(6, 7, 5);
    s.lights[0].color = {1.0f, 0.85f, 0.65f};
    s.lights[1].position = V3d(-7, 1, 3);
    s.lights[1].color = {0.2f, 0.28f, 0.45f};
    s.puffs = cloud_bank(30);
    RenderStats stats;
    const ImageDifference d = cached_against_exact(s, nullptr, &stats);
    for (const std::string &layout : stats.light_cache_layout)
        EXPECT_EQ(layout, "composed");
    EXPECT_GT(d.brightest, 0.1);
    EXPECT_LT(d.relative(), 0.01);
    std::printf("composed bank vs exact: %.2f%% of the brightest %.3f\n", 100 * d.relative(), d.brightest);
}

} // namespace
} // namespace pyroclast
