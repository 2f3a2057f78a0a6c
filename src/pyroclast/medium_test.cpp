#include "pyroclast/medium.h"

#include <gtest/gtest.h>

#include <cstring>
#include <random>
#include <vector>

namespace pyroclast {
namespace {

// Three overlapping default puffs in the demo's layout, each with its own seed.
std::vector<Puff> demo_puffs() {
    std::vector<Puff> puffs(3);
    puffs[0].center = {-1.7, -0.2, 0};
    puffs[1].center = {1.5, 0.1, -0.6};
    puffs[1].radius = 1.2;
    puffs[2].center = {0.0, 1.5, -1.4};
    puffs[2].radius = 0.8;
    for (size_t i = 0; i < puffs.size(); ++i)
        puffs[i].seed = uint32_t(i + 1);
    return puffs;
}

TEST(Medium, MappedDensityAlongARayIsTheBatchNearItsPoints) {
    // The segment's two ends must bound every point for the puffs it leaves out, whatever the
    // direction's signs.
    Medium medium(demo_puffs());
    medium.build_displacement_maps();
    // The along-ray points are found in float from the first, puff-local: they lie within
    // δ ≈ 3·10⁻⁷ world units of the double ones the batch takes (float rounding of coordinates
    // below 4). ρ changes at most density/softness·(|∇q| + |∇|fBm||)·δ there: 80·(4 + 49)·δ ≈
    // 1.3·10⁻³ at the ramp's steepest (|∇q| = 2|l|/r² ≤ 4, the maps' slope ≤ the fBm's Lipschitz
    // constant 39 over |l| ≥ 0.8). A point a whole step off moves ρ by up to 8.
    constexpr float kTolerance = 1.5e-3f;
    std::mt19937 rng(31);
    std::normal_distribution<double> g;
    std::uniform_real_distribution<double> u(-2.5, 2.5);
    size_t nonzero = 0;
    for (int r = 0; r < 500; ++r) {
        const Ray ray{{u(rng), u(rng), u(rng)}, V3d(g(rng), g(rng), g(rng)).normalized()};
        const double ds = 0.013;
        const int64_t k0 = int64_t(r % 40) - 20;
        const size_t n = 1 + size_t(r) % PuffDensity::kMaxBatch;
        V3d ws_p[PuffDensity::kMaxBatch];
        for (size_t k = 0; k < n; ++k)
            ws_p[k] = ray.origin + ((double(k0 + int64_t(k)) + 0.5) * ds) * ray.dir;
        float expected[PuffDensity::kMaxBatch], along[PuffDensity::kMaxBatch];
        medium.density_mapped_batch(ws_p, n, expected);
        medium.density_mapped_along(ray, k0, ds, n, along);
        for (size_t k = 0; k < n; ++k) {
            EXPECT_NEAR(along[k], expected[k], kTolerance) << "ray " << r << " point " << k;
            nonzero += expected[k] > 0;
        }
    }
    EXPECT_GT(nonzero, 1000u) << "the rays must meet the puffs";
}

TEST(Medium, SampleAlongARayIsTheBatch) {
    // Camera-ray samples with the box from their ends: the same floats as the batch's search,
    // rays in every direction through the demo's three overlapping puffs.
    const Medium medium(demo_puffs());
    std::mt19937 rng(37);
    std::normal_distribution<double> g;
    std::uniform_real_distribution<double> u(-2.5, 2.5);
    size_t nonzero = 0;
    for (int r = 0; r < 1000; ++r) {
        const Ray ray{{u(rng), u(rng), u(rng)}, V3d(g(rng), g(rng), g(rng)).normalized()};
        const size_t n = 1 + size_t(r) % PuffDensity::kMaxBatch;
        V3d ws_p[PuffDensity::kMaxBatch];
        for (size_t k = 0; k < n; ++k)
            ws_p[k] = ray.origin + ((double(k) + 0.37) * 0.02) * ray.dir;
        MediumSample batch[PuffDensity::kMaxBatch], along[PuffDensity::kMaxBatch];
        medium.sample_batch(ws_p, n, batch);
        medium.sample_along(ws_p, n, along);
        for (size_t k = 0; k < n; ++k) {
            ASSERT_EQ(std::memcmp(&batch[k], &along[k], sizeof(MediumSample)), 0) << "ray " << r << " point " << k;
            nonzero += batch[k].rho > 0;
        }
    }
    EXPECT_GT(nonzero, 1000u) << "the rays must meet the puffs";
}

} // namespace
} // namespace pyroclast
