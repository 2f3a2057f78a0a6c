#include "pyroclast/puff.h"

#include "pyroclast/noise.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <vector>
#include <cstring>

#include <cmath>
#include <cstdio>
#include <random>

namespace pyroclast {
namespace {

V3f random_direction(std::mt19937 &rng) {
    std::normal_distribution<float> n;
    V3f v(n(rng), n(rng), n(rng));
    return v.normalized();
}

// `count` points uniform in the cube of half-side R around `center`, from the seed's stream.
std::vector<V3d> points_in_cube(const V3d &center, double R, size_t count, uint32_t seed) {
    std::mt19937 rng(seed);
    std::uniform_real_distribution<double> c(-R, R);
    std::vector<V3d> points(count);
    for (V3d &p : points)
        p = center + V3d(c(rng), c(rng), c(rng));
    return points;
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

TEST(Puff, DisplacementBoundSkipsOnlyWhatIsZero) {
    // The bound tightens the bounding radius and skips the noise where it proves ρ = 0; every
    // density stays the same float as without it, for still and evolving noise, and the bound
    // holds |fBm| at every point tried.
    for (const double evolve : {0.0, 2.0}) {
        Puff puff;
        puff.center = {0.3, -0.2, 0.1};
        puff.evolve = evolve;
        puff.noise_w = 1.37;
        const PuffDensity fast(puff), plain(puff, false);
        EXPECT_LT(fast.bounding_radius(), plain.bounding_radius() * 0.85) << "the bound is tighter than the format's";
        const std::vector<V3d> points = points_in_cube(puff.center, plain.bounding_radius(), 20000, 3);
        size_t skipped = 0;
        for (size_t b = 0; b < points.size(); b += PuffDensity::kMaxBatch) {
            // The last batch is a short one (20000 is not a multiple of 64: ASan caught the
            // read past the end).
            const size_t n = std::min(PuffDensity::kMaxBatch, points.size() - b);
            float a[PuffDensity::kMaxBatch], e[PuffDensity::kMaxBatch];
            fast.density_batch(&points[b], n, a);
            plain.density_batch(&points[b], n, e);
            for (size_t k = 0; k < n; ++k) {
                ASSERT_EQ(std::memcmp(&a[k], &e[k], sizeof(float)), 0) << "evolve " << evolve;
                ASSERT_EQ(fast.density(points[b + k]), a[k]);
                skipped += (points[b + k] - puff.center).length() >= fast.bounding_radius();
            }
        }
        EXPECT_GT(skipped, points.size() / 4) << "a good part of the format's sphere is provably empty";
    }
}

TEST(Puff, DisplacementBoundHoldsTheNoiseEverywhere) {
    // |fBm(u)| ≤ bound(u) at 10⁵ random directions, and the largest bound is far below the
    // format's Σ|A|^(ℓ−1)·B.
    Puff puff;
    const PermutationTable p = make_permutation(puff.seed);
    const FbmParams params{puff.amplitude, puff.frequency, puff.octaves};
    const FbmBatchTables tables(p, params);
    const DisplacementBound bound(
        [&](const float *x, const float *y, const float *z, size_t n, float *out) { fbm_batch(tables, x, y, z, n, out); },
        fbm_lipschitz(puff));
    std::mt19937 rng(8);
    std::normal_distribution<float> g;
    float worst_gap = 0;
    for (int i = 0; i < 100000; ++i) {
        const V3f u = V3f(g(rng), g(rng), g(rng)).normalized();
        const float noise = std::abs(fbm<float>(p, params, u.x, u.y, u.z));
        ASSERT_LE(noise, bound.bound(u)) << u;
        worst_gap = std::max(worst_gap, bound.bound(u) - noise);
    }
    EXPECT_LT(bound.max_bound(), float(fbm_bound(params))) << "tighter than the format's bound";
    std::printf("displacement bound: max %.3f (the format's %.3f), largest gap %.3f\n", bound.max_bound(),
                fbm_bound(params), worst_gap);
}

TEST(Puff, BatchStopsTheNoiseEarlyWithTheFormulasBits) {
    // density_batch sums fBm an octave at a time and stops where the octaves left cannot move f
    // into the ramp: every density must be the scalar formula's float, and every sample (a
    // blackbody's emission needs f itself) the same whether its point comes in a full batch or
    // alone, for still and evolving noise, a large gain and a small softness, on every SIMD
    // unit, at points over the whole bounding sphere.
    for (const int variant : {0, 1, 2, 3}) {
        Puff puff = default_puff();
        puff.evolve = variant == 1 ? 2.0 : 0.0;
        puff.noise_w = 1.37;
        if (variant == 2) {
            puff.blackbody = true;
            puff.temperature_edge = 800;
            puff.temperature_core = 3000;
        }
        if (variant == 3) {
            puff.amplitude = 0.8;
            puff.softness = 0.01;
        }
        const PuffDensity plain(puff, false);
        const std::vector<V3d> points = points_in_cube(puff.center, plain.bounding_radius(), 5000, 17);
        for (int64_t target : simd_targets()) {
            force_simd_target(target);
            size_t full = 0, ramp = 0;
            for (size_t b = 0; b < points.size(); b += PuffDensity::kMaxBatch) {
                const size_t n = std::min(PuffDensity::kMaxBatch, points.size() - b);
                MediumSample out[PuffDensity::kMaxBatch] = {};
                plain.add_sample_batch(&points[b], n, out);
                for (size_t k = 0; k < n; ++k) {
                    const float rho = plain.density(points[b + k]);
                    ASSERT_EQ(std::memcmp(&out[k].rho, &rho, sizeof(float)), 0)
                        << "variant " << variant << " on " << simd_target_name(target) << " at point " << b + k;
                    MediumSample one;
                    plain.add_sample_batch(&points[b + k], 1, &one);
                    ASSERT_EQ(std::memcmp(&out[k], &one, sizeof(MediumSample)), 0) << "emission, variant " << variant;
                    full += rho == float(puff.density);
                    ramp += rho > 0 && rho < float(puff.density);
                }
            }
            EXPECT_GT(full, 100u) << "points at full density";
            EXPECT_GT(ramp, variant == 3 ? 0u : 10u) << "points in the ramp (a thin one at softness 0.01)";
        }
        force_simd_target(0);
    }
}

TEST(Puff, MappedDensityIsTheDensityWithinTheMapsError) {
    PuffDensity puff(default_puff());
    puff.build_displacement_map();
    std::mt19937 rng(21);
    std::uniform_real_distribution<float> u(-1.0f, 1.0f);
    const double R = puff.bounding_radius();
    double max_error = 0;
    for (int b = 0; b < 2000; ++b) {
        V3d ws_p[PuffDensity::kMaxBatch];
        float x[PuffDensity::kMaxBatch], y[PuffDensity::kMaxBatch], z[PuffDensity::kMaxBatch];
        float exact[PuffDensity::kMaxBatch], mapped[PuffDensity::kMaxBatch] = {};
        const size_t n = 1 + size_t(b) % PuffDensity::kMaxBatch;
        for (size_t i = 0; i < n; ++i) {
            ws_p[i] = puff.center() + 1.05 * R * V3d(u(rng), u(rng), u(rng));
            x[i] = float(ws_p[i].x);
            y[i] = float(ws_p[i].y);
            z[i] = float(ws_p[i].z);
        }
        puff.density_batch(ws_p, n, exact);
        puff.add_density_mapped(x, y, z, n, mapped);
        for (size_t i = 0; i < n; ++i)
            max_error = std::max(max_error, double(std::abs(mapped[i] - exact[i])));
    }
    // |Δρ| ≤ density·|Δ|fBm||/softness: the map's 3e-3 (DisplacementMap's test) over the ramp's
    // 0.1 and the density's 8 is 0.24, plus float rounding of the positions.
    EXPECT_LT(max_error, 0.25);
    EXPECT_GT(max_error, 0.0) << "the map is not the noise";
    std::printf("mapped density: max |error| %.3f of density 8\n", max_error);
}

TEST(Puff, MappedDensityIsItsFormulaBitForBit) {
    // The kernel leaves a vector's texels unread where its blocks' largest |fBm| proves every
    // lane empty: points in the displaced shell, where that happens, must come out as the
    // formula on the scalar lookup gives them, whichever vectors skipped.
    const Puff spec = default_puff();
    PuffDensity puff(spec);
    puff.build_displacement_map();
    const DisplacementMap &map = puff.displacement_map();
    const float R = float(puff.bounding_radius());
    const float bound_r2 = float(puff.bounding_radius() * puff.bounding_radius());
    const float inv_r2 = float(1.0 / (spec.radius * spec.radius)), core2 = float(spec.thickness - spec.softness);
    const float a = float(spec.thickness), density = float(spec.density), inv_s = float(1.0 / spec.softness);
    const V3f c(float(spec.center.x), float(spec.center.y), float(spec.center.z));
    std::mt19937 rng(23);
    std::uniform_real_distribution<float> radius(0.6f * R, 1.02f * R);
    size_t zero = 0, nonzero = 0;
    for (int b = 0; b < 400; ++b) {
        // A run of points along a line through the shell, as a shadow ray takes them.
        const V3f dir = random_direction(rng), start = c + radius(rng) * random_direction(rng);
        float x[PuffDensity::kMaxBatch], y[PuffDensity::kMaxBatch], z[PuffDensity::kMaxBatch];
        float rho[PuffDensity::kMaxBatch] = {};
        const size_t n = 1 + size_t(b) % PuffDensity::kMaxBatch;
        for (size_t k = 0; k < n; ++k) {
            const V3f p = start + (0.01f * float(k)) * dir;
            x[k] = p.x;
            y[k] = p.y;
            z[k] = p.z;
        }
        puff.add_density_mapped(x, y, z, n, rho);
        for (size_t k = 0; k < n; ++k) {
            const V3f l(x[k] - c.x, y[k] - c.y, z[k] - c.z);
            const float d2 = (l.x * l.x + l.y * l.y) + l.z * l.z, q = d2 * inv_r2;
            float expected = 0;
            if (d2 < bound_r2) {
                const float noise = map.lookup(d2 > 0 ? l : V3f(0, 0, 1));
                expected = q <= core2 ? density : density * std::min(std::max((noise + a - q) * inv_s, 0.0f), 1.0f);
            }
            ASSERT_EQ(std::memcmp(&rho[k], &expected, sizeof(float)), 0) << "batch " << b << " point " << k;
            (expected > 0 ? nonzero : zero) += 1;
        }
    }
    EXPECT_GT(zero, 1000u);
    EXPECT_GT(nonzero, 1000u);
}

TEST(Puff, MappedDensityAlongARayIsTheBatchAtItsPointsOnEverySimdUnit) {
    // The points a ray's lanes find, l0 + (k·ds)·dir in float, read as the batch reads them
    // (with the centre at the origin, the batch's l = x − x_s is x itself): the same bits on
    // every SIMD unit, for runs of every length up to a batch, the tails included.
    Puff spec = default_puff();
    spec.center = {0, 0, 0};
    PuffDensity puff(spec);
    puff.build_displacement_map();
    const float R = float(puff.bounding_radius());
    std::mt19937 rng(29);
    std::uniform_real_distribution<float> radius(0.6f * R, 1.02f * R);
    const float ds = 0.01f;
    size_t nonzero = 0;
    for (int64_t target : simd_targets()) {
        force_simd_target(target);
        for (int b = 0; b < 200; ++b) {
            const V3f dir = random_direction(rng), start = radius(rng) * random_direction(rng);
            const size_t n = 1 + size_t(b) % PuffDensity::kMaxBatch;
            float x[PuffDensity::kMaxBatch], y[PuffDensity::kMaxBatch], z[PuffDensity::kMaxBatch];
            for (size_t k = 0; k < n; ++k) {
                const V3f p = start + (float(k) * ds) * dir;
                x[k] = p.x;
                y[k] = p.y;
                z[k] = p.z;
            }
            float expected[PuffDensity::kMaxBatch] = {}, along[PuffDensity::kMaxBatch] = {};
            puff.add_density_mapped(x, y, z, n, expected);
            puff.add_density_mapped_along(V3d(start.x, start.y, start.z), V3d(dir.x, dir.y, dir.z), double(ds), n,
                                          along);
            ASSERT_EQ(std::memcmp(expected, along, n * sizeof(float)), 0)
                << simd_target_name(target) << ", run " << b << " of " << n << " points";
            for (size_t k = 0; k < n; ++k)
                nonzero += expected[k] > 0;
        }
    }
    force_simd_target(0);
    EXPECT_GT(nonzero, 2000u) << "the runs must cross the shell";
}

TEST(Puff, MappedDensityIsTheSameOnEverySimdUnit) {
    PuffDensity puff(default_puff());
    puff.build_displacement_map();
    std::mt19937 rng(22);
    std::uniform_real_distribution<float> u(-1.8f, 1.8f);
    std::vector<float> x, y, z;
    for (int i = 0; i < 1001; ++i) {
        x.push_back(0.5f + u(rng));
        y.push_back(-0.25f + u(rng));
        z.push_back(2.0f + u(rng));
    }
    x.push_back(0.5f); // the centre itself
    y.push_back(-0.25f);
    z.push_back(2.0f);
    auto run = [&] {
        std::vector<float> rho(x.size(), 0.0f);
        for (size_t i = 0; i < x.size(); i += PuffDensity::kMaxBatch)
            puff.add_density_mapped(&x[i], &y[i], &z[i], std::min(PuffDensity::kMaxBatch, x.size() - i), &rho[i]);
        return rho;
    };
    const std::vector<int64_t> targets = simd_targets();
    force_simd_target(targets.back()); // the scalar fallback
    const std::vector<float> expected = run();
    for (int64_t target : targets) {
        force_simd_target(target);
        const std::vector<float> rho = run();
        EXPECT_EQ(std::memcmp(rho.data(), expected.data(), rho.size() * sizeof(float)), 0) << simd_target_name(target);
    }
    force_simd_target(0);
}

} // namespace
} // namespace pyroclast
