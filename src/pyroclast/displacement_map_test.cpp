#include "pyroclast/displacement_map.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <cstring>
#include <random>
#include <vector>

namespace pyroclast {
namespace {

// Expects `batch` over the points (x, y, z) to give the bits of `scalar` at each, on every
// SIMD target (forced one after the other).
template <class Scalar, class Batch>
void expect_scalar_bits_on_every_target(const std::vector<float> &x, const std::vector<float> &y,
                                        const std::vector<float> &z, const Scalar &scalar, const Batch &batch) {
    std::vector<float> expected(x.size());
    for (size_t i = 0; i < x.size(); ++i)
        expected[i] = scalar(V3f(x[i], y[i], z[i]));
    for (int64_t target : simd_targets()) {
        force_simd_target(target);
        std::vector<float> out(x.size());
        batch(x.data(), y.data(), z.data(), x.size(), out.data());
        EXPECT_EQ(std::memcmp(out.data(), expected.data(), out.size() * sizeof(float)), 0)
            << simd_target_name(target) << " differs from the scalar code";
    }
    force_simd_target(0);
}

TEST(DisplacementMap, CloseToTheNoiseItTabulates) {
    Puff p; // the default puff
    const PermutationTable perm = make_permutation(3);
    const FbmParams params{p.amplitude, p.frequency, p.octaves};
    const DisplacementMap map(perm, params, DisplacementMap::resolution_for(p));
    std::mt19937 rng(5);
    std::normal_distribution<float> g;
    double max_error = 0;
    for (int i = 0; i < 100000; ++i) {
        const V3f u = V3f(g(rng), g(rng), g(rng)).normalized();
        const double exact = std::abs(fbm<double>(perm, params, u.x, u.y, u.z));
        max_error = std::max(max_error, std::abs(map.lookup(u) - exact));
    }
    // 8 texels per period of the finest octave. Bilinear interpolation errs by h²/8·|f''|,
    // second order in the texel size h (measured: 4× smaller per halving), about 2e-3 here on
    // a noise of amplitude ~1; 3e-3 leaves room for other seeds.
    EXPECT_LT(max_error, 3e-3);
    std::printf("displacement map: %d texels per face, max error %.2e\n", map.resolution(), max_error);
}

TEST(DisplacementMap, BatchLookupIsTheScalarLookupOnEverySimdUnit) {
    Puff p;
    const DisplacementMap map(make_permutation(4), FbmParams{p.amplitude, p.frequency, p.octaves}, 64);
    // Directions of every length and on every face, the axes and the faces' edges and corners
    // (where the choice of face and the clamps decide), as the density hands them over.
    std::mt19937 rng(9);
    std::normal_distribution<float> g;
    std::vector<float> x, y, z;
    for (int i = 0; i < 997; ++i) {
        const float scale = std::exp2(float(i % 9) - 4.0f);
        x.push_back(scale * g(rng));
        y.push_back(scale * g(rng));
        z.push_back(scale * g(rng));
    }
    for (float a : {-1.0f, 0.0f, 1.0f})
        for (float b : {-1.0f, 0.0f, 1.0f})
            for (float c : {-1.0f, 0.5f, 1.0f}) {
                x.push_back(a);
                y.push_back(b);
                z.push_back(c);
            }
    expect_scalar_bits_on_every_target(
        x, y, z, [&](const V3f &u) { return map.lookup(u); },
        [&](const float *x, const float *y, const float *z, size_t n, float *out) { map.lookup_batch(x, y, z, n, out); });
}

TEST(DisplacementBound, BatchBoundIsTheScalarBoundOnEverySimdUnit) {
    Puff p;
    const FbmBatchTables tables(make_permutation(6), FbmParams{p.amplitude, p.frequency, p.octaves});
    const DisplacementBound bound(
        [&](const float *x, const float *y, const float *z, size_t n, float *out) { fbm_batch(tables, x, y, z, n, out); },
        fbm_lipschitz(p), 16);
    std::mt19937 rng(10);
    std::normal_distribution<float> g;
    std::vector<float> x, y, z;
    for (int i = 0; i < 997; ++i) {
        const V3f u = V3f(g(rng), g(rng), g(rng)).normalized();
        x.push_back(u.x);
        y.push_back(u.y);
        z.push_back(u.z);
    }
    // Cell borders, face edges and corners, where truncation and the clamps decide.
    for (float a : {-1.0f, -0.5f, 0.0f, 0.5f, 1.0f})
        for (float b : {-1.0f, 0.0f, 0.125f, 1.0f}) {
            const V3f u = V3f(a, b, 1.0f).normalized();
            x.push_back(u.x);
            y.push_back(u.y);
            z.push_back(u.z);
        }
    expect_scalar_bits_on_every_target(
        x, y, z, [&](const V3f &u) { return bound.bound(u); },
        [&](const float *x, const float *y, const float *z, size_t n, float *out) { bound.bound_batch(x, y, z, n, out); });
}

} // namespace
} // namespace pyroclast
