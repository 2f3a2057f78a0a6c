#include "pyroclast/noise.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <random>
#include <fstream>
#include <set>
#include <sstream>
#include <string>
#include <vector>

namespace pyroclast {
namespace {

struct Vector {
    std::string kind;
    uint32_t seed;
    std::vector<double> args;
    std::string value;
};

// The scene format's test vectors (spec/noise-vectors.tsv, float64 values).
std::vector<Vector> load_vectors() {
    std::ifstream in(PYROCLAST_SPEC_DIR "/noise-vectors.tsv");
    std::vector<Vector> out;
    std::string line;
    bool header = true;
    while (std::getline(in, line)) {
        if (line.empty() || line[0] == '#')
            continue;
        if (header) {
            header = false;
            continue;
        }
        std::istringstream fields(line);
        std::string kind, seed, args, value;
        std::getline(fields, kind, '\t');
        std::getline(fields, seed, '\t');
        std::getline(fields, args, '\t');
        std::getline(fields, value, '\t');
        Vector v{kind, uint32_t(std::stoul(seed)), {}, value};
        std::istringstream a(args);
        double x;
        while (a >> x)
            v.args.push_back(x);
        out.push_back(v);
    }
    return out;
}

TEST(Noise, ReferenceValuePerlinsOwn) {
    // Perlin's reference Java implementation gives this for noise(3.14, 42, 7).
    const PermutationTable p = make_permutation(0);
    EXPECT_DOUBLE_EQ(perlin<double>(p, 3.14, 42.0, 7.0), 0.13691995878400012);
    // The float path rounds each operation to 24 bits: agreement to ~1e-6 is all it can give.
    EXPECT_NEAR(perlin<float>(p, 3.14f, 42.0f, 7.0f), 0.13691995878400012, 2e-6);
}

TEST(Noise, PermutationIsAPermutationForEverySeed) {
    for (uint32_t seed : {0u, 1u, 2u, 7u, 12345u, 0xffffffffu}) {
        const PermutationTable p = make_permutation(seed);
        std::set<int> values(p.begin(), p.begin() + 256);
        EXPECT_EQ(values.size(), 256u) << "seed " << seed;
        for (int i = 0; i < 256; ++i)
            ASSERT_EQ(p[i], p[256 + i]) << "the table is doubled, seed " << seed;
    }
}

TEST(Noise, MatchesSpecVectors) {
    const std::vector<Vector> vectors = load_vectors();
    ASSERT_GT(vectors.size(), 20u);
    int perms = 0, noises = 0, fbms = 0;
    for (const Vector &v : vectors) {
        const PermutationTable p = make_permutation(v.seed);
        if (v.kind == "perm[0:8]") {
            std::istringstream expected(v.value);
            for (int i = 0; i < 8; ++i) {
                int e;
                expected >> e;
                EXPECT_EQ(p[i], e) << "seed " << v.seed << " entry " << i;
            }
            ++perms;
        } else if (v.kind == "noise") {
            const double expected = std::stod(v.value);
            // Same operations in the same order in double: equal up to the last bits.
            EXPECT_NEAR(perlin<double>(p, v.args[0], v.args[1], v.args[2]), expected, 1e-15)
                << "seed " << v.seed;
            ++noises;
        } else if (v.kind == "fbm") {
            const double expected = std::stod(v.value);
            const FbmParams params; // the default puff: A = 0.55, f = 1.7, 6 octaves
            // f^ℓ by repeated multiplication instead of pow: a few ulps per octave.
            EXPECT_NEAR(fbm<double>(p, params, v.args[0], v.args[1], v.args[2]), expected, 1e-12)
                << "seed " << v.seed;
            // Float: 6 octaves of ~1e-6 each, the larger ones first.
            EXPECT_NEAR(fbm<float>(p, params, float(v.args[0]), float(v.args[1]), float(v.args[2])), expected, 1e-5)
                << "seed " << v.seed;
            ++fbms;
        }
    }
    EXPECT_GT(perms, 2);
    EXPECT_GT(noises, 10);
    EXPECT_GT(fbms, 5);
}

TEST(Noise, ZeroAtLatticePoints) {
    // Improved noise is zero at every integer lattice point (all gradient dot products vanish).
    const PermutationTable p = make_permutation(3);
    for (int x = -3; x <= 3; ++x)
        for (int z = -3; z <= 3; ++z)
            EXPECT_EQ(perlin<double>(p, x, 2 * x - z, z), 0.0);
}

TEST(Noise, BoundedByTheFormatsB) {
    // B = 1.04 must bound |Perlin| (the true maximum is about 1.036) for the bounding sphere to be
    // conservative; probe a dense pseudo-random set of points.
    const PermutationTable p = make_permutation(0);
    double max_abs = 0;
    uint32_t state = 1;
    auto next = [&] {
        state = state * 1664525u + 1013904223u;
        return double(state) / 4294967296.0 * 16.0 - 8.0;
    };
    for (int i = 0; i < 200000; ++i)
        max_abs = std::max(max_abs, std::abs(perlin<double>(p, next(), next(), next())));
    EXPECT_LT(max_abs, kPerlinBound);
    EXPECT_GT(max_abs, 0.8) << "a sample set this dense gets near the maximum";
}

TEST(Fbm, ZeroOctavesIsZeroAndBoundIsGeometricSum) {
    const PermutationTable p = make_permutation(0);
    EXPECT_EQ(fbm<double>(p, {0.55, 1.7, 0}, 0.3, 0.4, 0.5), 0.0);
    EXPECT_DOUBLE_EQ(fbm_bound({0.55, 1.7, 0}), 0.0);
    EXPECT_DOUBLE_EQ(fbm_bound({0.5, 2.0, 3}), 1.04 * 1.75);
    EXPECT_DOUBLE_EQ(fbm_bound({-0.5, 2.0, 3}), 1.04 * 1.75) << "the bound uses |A|";
}

TEST(Fbm, FirstOctaveHasFrequencyF) {
    // fBm with one octave is Perlin(u·f), not Perlin(u).
    const PermutationTable p = make_permutation(0);
    EXPECT_DOUBLE_EQ(fbm<double>(p, {0.55, 1.7, 1}, 0.6, 0.0, 0.8), perlin<double>(p, 0.6 * 1.7, 0.0, 0.8 * 1.7));
}

} // namespace
} // namespace pyroclast

namespace pyroclast {
namespace {

TEST(FbmBatch, SameBitsAsScalarOnEverySimdUnit) {
    // Points in noise space as puffs use them (unit directions) and beyond (negative, large,
    // lattice-aligned), in a count that is no multiple of any vector width.
    std::vector<float> x, y, z;
    uint32_t state = 7;
    auto next = [&] {
        state = state * 1664525u + 1013904223u;
        return float(double(state) / 4294967296.0 * 40.0 - 20.0);
    };
    for (int i = 0; i < 1001; ++i) {
        x.push_back(next());
        y.push_back(i % 7 == 0 ? float(i % 13) : next());
        z.push_back(next() * 0.05f);
    }
    const PermutationTable p = make_permutation(11);
    const FbmParams params{0.55, 1.7, 6};
    const FbmBatchTables tables(p, params);
    std::vector<float> expected(x.size());
    for (size_t i = 0; i < x.size(); ++i)
        expected[i] = fbm<float>(p, params, x[i], y[i], z[i]);

    const std::vector<int64_t> targets = simd_targets();
    ASSERT_GE(targets.size(), 2u) << "the build has the scalar fallback and at least one SIMD unit";
    for (int64_t target : targets) {
        std::printf("checking SIMD unit %s\n", simd_target_name(target));
        force_simd_target(target);
        std::vector<float> out(x.size());
        fbm_batch(tables, x.data(), y.data(), z.data(), x.size(), out.data());
        EXPECT_EQ(std::memcmp(out.data(), expected.data(), out.size() * sizeof(float)), 0)
            << simd_target_name(target) << " differs from the scalar fbm<float>";
        // A short batch (the tail path alone).
        float one = 0;
        fbm_batch(tables, &x[5], &y[5], &z[5], 1, &one);
        EXPECT_EQ(std::memcmp(&one, &expected[5], sizeof(float)), 0) << simd_target_name(target);
        // The same sum an octave at a time, as a puff takes it to stop early.
        std::vector<float> sum(x.size(), 0.0f);
        for (int l = 0; l < params.octaves; ++l)
            fbm_octave_batch(tables, l, x.data(), y.data(), z.data(), x.size(), sum.data());
        EXPECT_EQ(std::memcmp(sum.data(), expected.data(), sum.size() * sizeof(float)), 0)
            << simd_target_name(target) << ": the octaves one by one differ from fbm<float>";
    }
    force_simd_target(0);
}

TEST(Noise, EvolvingFbmBatchIsTheScalarCodeOnEverySimdUnit) {
    // fbm4_batch against fbm4<float>, bit for bit, on every SIMD unit, with and without a
    // period in w (the looping evolution), at w values on and off the lattice, and where the
    // two w layers are not neighbours in the table (a period wraps, or 255 wraps to 0).
    std::mt19937 rng(9);
    std::uniform_real_distribution<float> u(-1, 1);
    std::vector<float> x, y, z;
    for (int i = 0; i < 203; ++i) {
        const float a = u(rng), b = u(rng), c = u(rng);
        const float len = std::sqrt(a * a + b * b + c * c);
        x.push_back(len > 0 ? a / len : 0.0f);
        y.push_back(len > 0 ? b / len : 0.0f);
        z.push_back(len > 0 ? c / len : 1.0f);
    }
    const PermutationTable p = make_permutation(3);
    const FbmParams params{0.55, 1.7, 6};
    const FbmBatchTables tables(p, params);
    for (const auto &[w, period] : {std::pair{0.0f, 0}, std::pair{2.37f, 0}, std::pair{5.0f, 0}, std::pair{-1.25f, 0},
                                   std::pair{2.75f, 3}, std::pair{0.5f, 1}, std::pair{255.5f, 0}}) {
        std::vector<float> expected(x.size());
        for (size_t i = 0; i < x.size(); ++i)
            expected[i] = fbm4<float>(p, params, x[i], y[i], z[i], w, period);
        for (int64_t target : simd_targets()) {
            force_simd_target(target);
            std::vector<float> out(x.size());
            fbm4_batch(tables, w, period, x.data(), y.data(), z.data(), x.size(), out.data());
            EXPECT_EQ(std::memcmp(out.data(), expected.data(), out.size() * sizeof(float)), 0)
                << simd_target_name(target) << " at w = " << w << ", period " << period;
            std::vector<float> sum(x.size(), 0.0f);
            for (int l = 0; l < params.octaves; ++l)
                fbm4_octave_batch(tables, l, w, period, x.data(), y.data(), z.data(), x.size(), sum.data());
            EXPECT_EQ(std::memcmp(sum.data(), expected.data(), sum.size() * sizeof(float)), 0)
                << simd_target_name(target) << " octave by octave at w = " << w << ", period " << period;
        }
        force_simd_target(0);
    }
}

} // namespace
} // namespace pyroclast
