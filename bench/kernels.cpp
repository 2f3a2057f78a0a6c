// Kernel benchmarks: the cost of one noise, fBm and density sample, on one core.
// Run: build/pyroclast_bench (see bench/RESULTS.md for recorded figures).
#include "pyroclast/light_cache.h"
#include "pyroclast/medium.h"
#include "pyroclast/noise.h"
#include "pyroclast/puff.h"
#include "pyroclast/raymarcher.h"

#include <benchmark/benchmark.h>

#include <memory>
#include <random>
#include <string>
#include <vector>

namespace {

using namespace pyroclast;

// Unit directions, as the puff's fBm sees them (ns_p = u).
std::vector<V3f> directions(size_t n) {
    std::mt19937 rng(1);
    std::normal_distribution<float> g;
    std::vector<V3f> out(n);
    for (V3f &v : out)
        v = V3f(g(rng), g(rng), g(rng)).normalized();
    return out;
}

void BM_PerlinFloat(benchmark::State &state) {
    const PermutationTable p = make_permutation(1);
    const auto dirs = directions(4096);
    size_t i = 0;
    for (auto _ : state) {
        const V3f &u = dirs[i++ & 4095];
        benchmark::DoNotOptimize(perlin<float>(p, u.x * 1.7f, u.y * 1.7f, u.z * 1.7f));
    }
    state.SetItemsProcessed(state.iterations());
}
BENCHMARK(BM_PerlinFloat);

void BM_FbmDefaultPuff(benchmark::State &state) {
    const PermutationTable p = make_permutation(1);
    const FbmParams params; // 6 octaves, A = 0.55, f = 1.7
    const auto dirs = directions(4096);
    size_t i = 0;
    for (auto _ : state) {
        const V3f &u = dirs[i++ & 4095];
        benchmark::DoNotOptimize(fbm<float>(p, params, u.x, u.y, u.z));
    }
    state.SetItemsProcessed(state.iterations());
}
BENCHMARK(BM_FbmDefaultPuff);

// The same fBm over batches of 64 points on the widest SIMD unit: still (Range 0) and evolving
// (Range 1: the 4D noise of an animated puff at one frame).
void BM_FbmBatchDefaultPuff(benchmark::State &state) {
    const bool evolving = state.range(0) != 0;
    const PermutationTable p = make_permutation(1);
    const FbmBatchTables tables(p, FbmParams{});
    const auto dirs = directions(4096);
    std::vector<float> x(4096), y(4096), z(4096), out(64);
    for (size_t i = 0; i < 4096; ++i) {
        x[i] = dirs[i].x;
        y[i] = dirs[i].y;
        z[i] = dirs[i].z;
    }
    size_t i = 0;
    for (auto _ : state) {
        if (evolving)
            fbm4_batch(tables, 2.37f, 0, &x[i], &y[i], &z[i], 64, out.data());
        else
            fbm_batch(tables, &x[i], &y[i], &z[i], 64, out.data());
        benchmark::DoNotOptimize(out.data());
        i = (i + 64) & 4095;
    }
    state.SetItemsProcessed(state.iterations() * 64);
    state.SetLabel(std::string(simd_target()) + (evolving ? " 4D" : ""));
}
BENCHMARK(BM_FbmBatchDefaultPuff)->Arg(0)->Arg(1);

// Density samples spread through the default puff's bounding sphere: some outside (cheap),
// some in the saturated core (cheap), most in the displaced shell (one fBm each).
void BM_DensityDefaultPuff(benchmark::State &state) {
    Puff puff;
    puff.center = {0, 0, 0};
    const PuffDensity density(puff);
    std::mt19937 rng(2);
    std::uniform_real_distribution<double> c(-density.bounding_radius(), density.bounding_radius());
    std::vector<V3d> points(4096);
    for (V3d &p : points)
        p = V3d(c(rng), c(rng), c(rng));
    size_t i = 0;
    for (auto _ : state)
        benchmark::DoNotOptimize(density.density(points[i++ & 4095]));
    state.SetItemsProcessed(state.iterations());
}
BENCHMARK(BM_DensityDefaultPuff);

// The light cache's density samples: a shadow ray's hop of Range(0) samples 0.0125 apart
// from random points of the default puff's shell towards a far light, |fBm| read from the
// puff's displacement map (shadows "cached"), the whole medium call as a hop makes it.
void BM_MappedDensityHop(benchmark::State &state) {
    const size_t n = size_t(state.range(0));
    Scene scene;
    scene.puffs.resize(1);
    scene.puffs[0].center = {0, 0, 0};
    Medium medium(scene);
    medium.build_cache_tables();
    const double R = medium.spheres()[0].radius;
    std::mt19937 rng(3);
    std::uniform_real_distribution<double> c(-R, R);
    const V3d to_light = V3d(6, 7, 5).normalized();
    std::vector<V3d> starts;
    while (starts.size() < 1024)
        if (const V3d p(c(rng), c(rng), c(rng)); p.length() > 0.7 * R && p.length() < R)
            starts.push_back(p);
    std::vector<V3d> ws_p(n);
    std::vector<float> rho(n);
    size_t i = 0;
    for (auto _ : state) {
        const V3d &o = starts[i++ & 1023];
        for (size_t k = 0; k < n; ++k)
            ws_p[k] = o + ((double(k) + 0.5) * 0.0125) * to_light;
        medium.density_mapped_batch(ws_p.data(), n, rho.data());
        benchmark::DoNotOptimize(rho.data());
    }
    state.SetItemsProcessed(int64_t(state.iterations() * n));
    state.SetLabel(simd_target());
}
BENCHMARK(BM_MappedDensityHop)->Arg(16)->Arg(17)->Arg(32);

// The default puff at the origin lit from (6, 7, 5), its light cache built (Δs′ 0.01, κ = 1),
// and 4096 points in its middle: runs of `per_run` points `spacing` apart along +z (camera
// rays through it) from random starts, or random points for a run of one.
std::vector<Puff> puff_at_origin() {
    Puff puff;
    puff.center = {0, 0, 0};
    return {puff};
}

Medium mapped_medium(const std::vector<Puff> &puffs) {
    Scene scene;
    scene.puffs = puffs;
    Medium medium(scene);
    medium.build_cache_tables();
    return medium;
}

struct LitDefaultPuff {
    explicit LitDefaultPuff(size_t per_run, double spacing)
        : puffs(puff_at_origin()), medium(mapped_medium(puffs)), cache(medium, {V3d(6, 7, 5)}, 0.01, 1.0) {
        const double R = medium.spheres()[0].radius;
        std::mt19937 rng(4);
        std::uniform_real_distribution<double> c(-0.7 * R, 0.7 * R);
        const double z0 = per_run > 1 ? 0.7 * R : 0.0;
        while (points.size() < 4096) {
            const V3d p(c(rng), c(rng), c(rng) - z0);
            for (size_t k = 0; k < per_run && points.size() < 4096; ++k)
                points.push_back(p + V3d(0, 0, spacing * double(k)));
        }
    }
    std::vector<Puff> puffs;
    Medium medium;
    LightCache cache;
    std::vector<V3d> points;
};

// One light cache lookup (Q and the spread of its four rays): Range(0) = 0 at random points of
// the puff's sphere, 1 along camera rays through it (0.01 apart, as a render asks), where
// consecutive lookups share their memory.
void BM_LightCacheLookup(benchmark::State &state) {
    const LitDefaultPuff lit(state.range(0) != 0 ? 64 : 1, 0.01);
    size_t i = 0;
    double Q, spread;
    for (auto _ : state) {
        benchmark::DoNotOptimize(lit.cache.transmittance(0, lit.points[i++ & 4095], Q, spread));
        benchmark::DoNotOptimize(Q);
    }
    state.SetItemsProcessed(state.iterations());
    state.counters["cache MB"] = double(lit.cache.memory_bytes()) / 1e6;
}
BENCHMARK(BM_LightCacheLookup)->Arg(0)->Arg(1);

// The light cache's lookups as a camera batch asks for them: Range(0) points 0.02 apart along
// a camera ray (a batch's knots), in one call.
void BM_LightCacheLookupBatch(benchmark::State &state) {
    const size_t n = size_t(state.range(0));
    const LitDefaultPuff lit(n, 0.02);
    std::vector<double> Q(n), spread(n);
    std::unique_ptr<bool[]> inside(new bool[n]);
    size_t i = 0;
    for (auto _ : state) {
        lit.cache.transmittance_batch(0, &lit.points[i], n, inside.get(), Q.data(), spread.data());
        benchmark::DoNotOptimize(Q.data());
        i = i + 2 * n > lit.points.size() ? 0 : i + n;
    }
    state.SetItemsProcessed(int64_t(state.iterations() * n));
    state.SetLabel(simd_target());
}
BENCHMARK(BM_LightCacheLookupBatch)->Arg(1)->Arg(8)->Arg(16)->Arg(17);

// One camera ray through the default puff's centre, lit by one light (exact shadows).
void BM_LitRayThroughPuff(benchmark::State &state) {
    Scene scene;
    scene.march.lighting = Lighting::Lit;
    scene.march.step = scene.march.shadow_step = 0.02;
    scene.lights.push_back(point_light(V3d(3, 4, 3)));
    Puff puff;
    puff.center = {0, 0, -4};
    scene.puffs.push_back(puff);
    const RayMarcher marcher(scene);
    MarchStats stats;
    for (auto _ : state)
        benchmark::DoNotOptimize(marcher.march({{0, 0.1, 0}, V3d(0.01, 0, -1).normalized()}, 0.5, stats));
    state.counters["samples/ray"] =
        benchmark::Counter(double(stats.camera_samples + stats.shadow_samples) / double(state.iterations()));
    state.SetItemsProcessed(int64_t(stats.camera_samples + stats.shadow_samples));
}
BENCHMARK(BM_LitRayThroughPuff);

} // namespace
