#include "pyroclast/sphere_bvh.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <functional>
#include <limits>
#include <random>

namespace pyroclast {
namespace {

std::vector<Sphere> random_spheres(size_t n, uint32_t seed) {
    std::mt19937 rng(seed);
    std::uniform_real_distribution<double> pos(-5, 5), rad(0.01, 0.5);
    std::vector<Sphere> out;
    for (size_t i = 0; i < n; ++i)
        out.push_back({V3d(pos(rng), pos(rng), pos(rng)), rad(rng)});
    // Coincident centres, as a particle file may have: ties must not lose spheres.
    for (size_t i = 0; i + 1 < n; i += 97)
        out[i + 1].center = out[i].center;
    return out;
}

// Whether the sphere meets the box, exactly.
bool meets(const Sphere &s, const V3d &lo, const V3d &hi) {
    double d2 = 0;
    for (int a = 0; a < 3; ++a) {
        const double g = std::max({lo[a] - s.center[a], 0.0, s.center[a] - hi[a]});
        d2 += g * g;
    }
    return d2 <= s.radius * s.radius;
}

// Whether the ray meets the sphere within [t0, t1], exactly.
bool meets(const Sphere &s, const Ray &ray, double t0, double t1) {
    const V3d oc = ray.origin - s.center;
    const double b = oc.dot(ray.dir), c = oc.length2() - s.radius * s.radius, disc = b * b - c;
    if (disc < 0)
        return false;
    const double r = std::sqrt(disc);
    return std::max(t0, -b - r) <= std::min(t1, -b + r);
}

TEST(SphereBvh, BoxQueriesFindEverySphereTheBoxMeetsInOrder) {
    for (size_t n : {0u, 1u, 3u, 4u, 5u, 1000u}) {
        const std::vector<Sphere> spheres = random_spheres(n, 7);
        const SphereBvh bvh(spheres);
        std::mt19937 rng(11);
        std::uniform_real_distribution<double> pos(-6, 6), size(0, 1.5);
        size_t found = 0;
        for (int q = 0; q < 300; ++q) {
            const V3d lo(pos(rng), pos(rng), pos(rng));
            const V3d hi = lo + V3d(size(rng), size(rng), size(rng));
            std::vector<uint32_t> got;
            bvh.overlapping(lo, hi, got);
            EXPECT_TRUE(std::is_sorted(got.begin(), got.end()));
            EXPECT_EQ(std::adjacent_find(got.begin(), got.end()), got.end()) << "a sphere twice";
            for (size_t i = 0; i < n; ++i)
                if (meets(spheres[i], lo, hi)) {
                    ++found;
                    EXPECT_TRUE(std::binary_search(got.begin(), got.end(), uint32_t(i))) << "n " << n << " sphere " << i;
                }
            // Candidates are boxes around the spheres: never more than those boxes meet.
            EXPECT_LE(got.size(), n);
        }
        if (n == 1000) {
            EXPECT_GT(found, 300u); // the queries do meet spheres
        }
    }
}

TEST(SphereBvh, RayQueriesFindEverySphereTheRayCrosses) {
    const std::vector<Sphere> spheres = random_spheres(2000, 3);
    const SphereBvh bvh(spheres);
    std::mt19937 rng(5);
    std::uniform_real_distribution<double> pos(-6, 6), dir(-1, 1);
    size_t found = 0, candidates = 0;
    for (int q = 0; q < 300; ++q) {
        V3d d(dir(rng), dir(rng), dir(rng));
        if (q % 10 == 0)
            d = V3d(0, 0, q % 20 == 0 ? 1 : -1); // axis-parallel: infinite reciprocals
        const Ray ray{V3d(pos(rng), pos(rng), pos(rng)), d.normalized()};
        const double t1 = q % 3 == 0 ? std::numeric_limits<double>::infinity() : 4.0;
        std::vector<uint32_t> got;
        bvh.along(ray, 0.0, t1, got);
        EXPECT_TRUE(std::is_sorted(got.begin(), got.end()));
        candidates += got.size();
        for (size_t i = 0; i < spheres.size(); ++i)
            if (meets(spheres[i], ray, 0.0, t1)) {
                ++found;
                EXPECT_TRUE(std::binary_search(got.begin(), got.end(), uint32_t(i))) << "query " << q;
            }
    }
    EXPECT_GT(found, 100u);
    // A ray's candidates are a small part of all spheres (this is what the hierarchy is for):
    // boxes hold a sphere's volume 6/π times over, so fewer than twice the spheres crossed.
    EXPECT_LT(candidates, 2 * found + 300);
}

TEST(SphereBvh, ThousandsOfCandidatesComeSortedAndComplete) {
    // A particle cloud hundreds deep (the burst of 100 000 particles): rays and boxes collect
    // thousands of candidates, sorted by passes of a radix sort, with one pass (300 spheres,
    // 9 bits) and two (30 000, 15 bits).
    for (size_t n : {300u, 30000u}) {
        std::mt19937 rng{uint32_t(n)};
        std::normal_distribution<double> g(0, 0.5);
        std::vector<Sphere> spheres;
        for (size_t i = 0; i < n; ++i)
            spheres.push_back({V3d(g(rng), g(rng), g(rng)), n < 1000 ? 1.5 : 0.25});
        const SphereBvh bvh(spheres);
        size_t most = 0;
        for (int q = 0; q < 20; ++q) {
            const Ray ray{V3d(g(rng), g(rng), 4), V3d(0.1 * g(rng), 0.1 * g(rng), -1).normalized()};
            std::vector<uint32_t> got = {7}; // appended after what the caller holds
            bvh.along(ray, 0.0, std::numeric_limits<double>::infinity(), got);
            ASSERT_EQ(got[0], 7u);
            got.erase(got.begin());
            EXPECT_TRUE(std::adjacent_find(got.begin(), got.end(), std::greater_equal<>()) == got.end())
                << "increasing, each once";
            most = std::max(most, got.size());
            for (size_t i = 0; i < n; ++i)
                if (meets(spheres[i], ray, 0.0, std::numeric_limits<double>::infinity())) {
                    EXPECT_TRUE(std::binary_search(got.begin(), got.end(), uint32_t(i))) << "query " << q;
                }
            const V3d lo(g(rng), g(rng), g(rng));
            std::vector<uint32_t> boxed;
            bvh.overlapping(lo, lo + V3d(0.3), boxed);
            EXPECT_TRUE(std::adjacent_find(boxed.begin(), boxed.end(), std::greater_equal<>()) == boxed.end());
            for (size_t i = 0; i < n; ++i)
                if (meets(spheres[i], lo, lo + V3d(0.3))) {
                    EXPECT_TRUE(std::binary_search(boxed.begin(), boxed.end(), uint32_t(i))) << "box " << q;
                }
        }
        EXPECT_GT(most, 256u) << "the radix sort's path is taken";
    }
}

} // namespace
} // namespace pyroclast
