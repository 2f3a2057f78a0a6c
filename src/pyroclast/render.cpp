#include "pyroclast/render.h"

#include "pyroclast/camera.h"
#include "pyroclast/light.h"
#include "pyroclast/memory.h"
#include "pyroclast/scene_warnings.h"
#include "pyroclast/sky_cache.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include <algorithm>
#include <chrono>
#include <limits>
#include <memory>
#include <cmath>
#include <mutex>

namespace pyroclast {

namespace {

// The finaliser of SplitMix64 (Steele et al. 2014), a bijective 64-bit mix: counter-based
// random numbers, so a sample's jitter depends on its key alone and not on thread order.
uint64_t mix_bits(uint64_t v) {
    v ^= v >> 30;
    v *= 0xbf58476d1ce4e5b9ULL;
    v ^= v >> 27;
    v *= 0x94d049bb133111ebULL;
    v ^= v >> 31;
    return v;
}

} // namespace

double jitter_sample(uint32_t seed, int x, int y, int ray, int dimension) {
    uint64_t h = mix_bits(uint64_t(seed) + 0x9e3779b97f4a7c15ULL);
    h = mix_bits(h ^ (uint64_t(uint32_t(x)) | uint64_t(uint32_t(y)) << 32));
    h = mix_bits(h ^ (uint64_t(uint32_t(ray)) | uint64_t(uint32_t(dimension)) << 32));
    return double(h >> 11) * 0x1.0p-53; // 53 random bits: uniform in [0, 1)
}

Image render(const Scene &scene, const RenderOptions &options, RenderStats *stats_out) {
    const auto start = std::chrono::steady_clock::now();
    const int width = scene.image.width, height = scene.image.height;
    const int k = static_cast<int>(std::lround(std::sqrt(double(scene.image.samples))));
    const bool jitter = scene.march.jitter;
    const uint32_t seed = scene.march.seed;

    require_memory(render_memory(scene), "a render of " + std::to_string(width) + "x" + std::to_string(height),
                   options.threads);
    const Camera camera(scene.camera, width, height);
    tbb::task_arena arena(options.threads > 0 ? options.threads : tbb::task_arena::automatic);
    // Every loop of the set-up and the march polls the flag and throws Cancelled out of its
    // oneTBB loop when it is raised: the render stops within a batch of samples.
    const Cancel cancel(options.cancel);
    auto stopped = [&] {
        if (stats_out) {
            *stats_out = RenderStats{};
            stats_out->cancelled = true;
            stats_out->seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
        }
        return Image(); // nothing rendered: no image to hand back
    };
    std::unique_ptr<RayMarcher> marcher_ptr;
    try {
        arena.execute([&] { marcher_ptr = std::make_unique<RayMarcher>(scene, cancel); });
    } catch (const Cancelled &) {
        return stopped();
    }
    const RayMarcher &marcher = *marcher_ptr;
    if (options.warning)
        for (const std::string &w : scene_warnings(scene, marcher.medium()))
            options.warning(w);
    const double cache_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    Image image(width, height);
    image.depth().assign(size_t(width) * size_t(height), 0.0f);

    const int tiles_x = (width + kTileSize - 1) / kTileSize, tiles_y = (height + kTileSize - 1) / kTileSize;
    std::mutex progress_mutex;
    RenderProgress progress;
    progress.pixels_total = uint64_t(width) * uint64_t(height);
    if (const LightCache *cache = marcher.light_cache())
        progress.light_cache_samples = cache->samples();
    if (const SkyCache *sky = marcher.sky_cache())
        progress.light_cache_samples += sky->samples();
    // Each tile's work, estimated from its central ray (what the progress's fraction counts).
    std::vector<double> tile_work(size_t(tiles_x) * size_t(tiles_y));
    {
        std::vector<Interval> intervals;
        for (size_t t = 0; t < tile_work.size(); ++t) {
            const int x0 = int(t % size_t(tiles_x)) * kTileSize, y0 = int(t / size_t(tiles_x)) * kTileSize;
            const int x1 = std::min(width, x0 + kTileSize), y1 = std::min(height, y0 + kTileSize);
            intervals.clear();
            marcher.medium().intersect(camera.ray(0.5 * (x0 + x1), 0.5 * (y0 + y1)), 0.0,
                                       std::numeric_limits<double>::infinity(), intervals);
            double steps = 0;
            for (const Interval &iv : intervals)
                steps += (iv.t1 - iv.t0) / scene.march.step;
            tile_work[t] = double(x1 - x0) * double(y1 - y0) * (1 + std::min(steps, 1e12) * k * k);
            progress.work_total += tile_work[t];
        }
    }
    std::atomic<bool> cancelled{false};

    auto render_tile = [&](int tile) {
        const int x0 = (tile % tiles_x) * kTileSize, y0 = (tile / tiles_x) * kTileSize;
        const int x1 = std::min(width, x0 + kTileSize), y1 = std::min(height, y0 + kTileSize);
        MarchStats tile_stats;
        for (int y = y0; y < y1; ++y) {
            for (int x = x0; x < x1; ++x) {
                Color L(0, 0, 0);
                double T = 0, z_alpha = 0;
                int ray_index = 0;
                for (int b = 0; b < k; ++b) {
                    for (int a = 0; a < k; ++a, ++ray_index) {
                        const double xi = jitter ? jitter_sample(seed, x, y, ray_index, 0) : 0.5;
                        const double eta = jitter ? jitter_sample(seed, x, y, ray_index, 1) : 0.5;
                        const double zeta = jitter ? jitter_sample(seed, x, y, ray_index, 2) : 0.5;
                        const Ray ray = camera.ray(x + (a + xi) / k, y + (b + eta) / k);
                        const RaySample s = marcher.march(ray, zeta, tile_stats);
                        L += s.L;
                        T += s.T;
                        // Distance along the ray to depth along the camera's axis.
                        z_alpha += s.s_alpha * ray.dir.dot(camera.forward());
                    }
                }
                const float inv = 1.0f / float(k * k);
                float *px = image.pixel(x, y);
                px[0] = L.x * inv;
                px[1] = L.y * inv;
                px[2] = L.z * inv;
                px[3] = float(1.0 - T / double(k * k));
                const double alpha_sum = double(k * k) - T;
                image.depth()[size_t(y) * size_t(width) + size_t(x)] =
                    alpha_sum > 0 ? float(z_alpha / alpha_sum) : 0.0f;
            }
        }
        std::lock_guard lock(progress_mutex);
        progress.pixels_done += uint64_t(x1 - x0) * uint64_t(y1 - y0);
        progress.work_done += tile_work[size_t(tile)];
        progress.stats += tile_stats;
        if (options.progress)
            options.progress(progress);
    };

    try {
        arena.execute([&] {
            tbb::parallel_for(
                tbb::blocked_range<int>(0, tiles_x * tiles_y, 1),
                [&](const tbb::blocked_range<int> &range) {
                    for (int tile = range.begin(); tile != range.end(); ++tile)
                        render_tile(tile);
                },
                tbb::simple_partitioner());
        });
    } catch (const Cancelled &) {
        cancelled = true;
    }

    if (stats_out) {
        stats_out->samples = progress.stats;
        stats_out->camera_rays = uint64_t(width) * uint64_t(height) * uint64_t(k * k);
        stats_out->seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
        stats_out->cancelled = cancelled;
        const LightCachePlan &plan = marcher.light_cache_plan();
        for (CacheLayout layout : plan.layout)
            stats_out->light_cache_layout.push_back(to_string(layout));
        stats_out->light_cache_cost_per_puff = plan.cost_per_puff;
        stats_out->light_cache_cost_composed = plan.cost_composed;
        stats_out->light_cache_cost_shared = plan.cost_shared;
        stats_out->light_cache_cost_exact = plan.cost_exact;
        if (const LightCache *cache = marcher.light_cache()) {
            stats_out->light_cache_samples = cache->samples();
            stats_out->light_cache_bytes = cache->memory_bytes();
            stats_out->light_cache_seconds = cache_seconds;
        }
        if (const SkyCache *sky = marcher.sky_cache()) {
            stats_out->sky_cache_samples = sky->samples();
            stats_out->sky_cache_bytes = sky->memory_bytes();
            stats_out->light_cache_seconds = cache_seconds;
        }
        if (const ScatteringGrid *grid = marcher.scattering_grid()) {
            stats_out->scattering_walks = grid->stats().photons;
            stats_out->scattering_events = grid->stats().events;
            stats_out->scattering_bytes = grid->memory_bytes();
            stats_out->scattering_grid[0] = grid->nx();
            stats_out->scattering_grid[1] = grid->ny();
            stats_out->scattering_grid[2] = grid->nz();
            stats_out->light_cache_seconds = cache_seconds;
        }
    }
    return image;
}

} // namespace pyroclast

namespace pyroclast {

WorkEstimate estimate_work(const Scene &scene, const Cancel &cancel) {
    // Bounding spheres alone: no puff needs its displacement bound.
    return estimate_work(scene, Medium(scene, Medium::no_samples, cancel), cancel);
}

WorkEstimate estimate_work(const Scene &scene, const Medium &medium, const Cancel &cancel) {
    const int width = scene.image.width, height = scene.image.height;
    const Camera camera(scene.camera, width, height);
    const bool lit = scene.march.lighting == Lighting::Lit;
    const double step = scene.march.step, shadow_step = scene.march.shadow_step;
    // A grid of at most ~100×100 rays, each standing for its share of the image's rays.
    const int nx = std::min(width, 100), ny = std::min(height, 100);
    const double rays_per_probe = double(width) * height * scene.image.samples / (double(nx) * ny);

    std::vector<std::unique_ptr<LightSource>> lights;
    for (const Light &light : scene.lights)
        if (auto source = make_light(light))
            lights.push_back(std::move(source));
    // The sky's shadow rays as "exact" marches them: each of its directions per sample (an
    // eighth of them probed, standing for the rest).
    std::vector<V3d> sky_probes;
    if (lit && scene.sky.lights()) {
        const SkyQuadrature sky(scene.sky, 1);
        for (size_t i = 0; i < sky.directions().size(); i += 8)
            sky_probes.push_back(sky.directions()[i]);
    }
    const double sky_weight = sky_probes.empty() ? 0.0 : 2.0 * kSkyDirectionsPerHemisphere / double(sky_probes.size());
    WorkEstimate est;
    // Rows in parallel (a probe through 100 000 overlapping particles crosses thousands of
    // spheres: `check` took 56 s of one core), their sums added in row order: the same
    // estimate whatever the thread count.
    std::vector<double> row_camera(size_t(ny), 0), row_shadow(size_t(ny), 0);
    tbb::parallel_for(0, ny, [&](int j) {
        std::vector<Interval> intervals, shadow_intervals;
        double &camera_samples = row_camera[size_t(j)], &shadow_samples = row_shadow[size_t(j)];
        for (int i = 0; i < nx; ++i) {
            cancel.check();
            const Ray ray = camera.ray((i + 0.5) * width / nx, (j + 0.5) * height / ny);
            intervals.clear();
            medium.intersect(ray, 0.0, std::numeric_limits<double>::infinity(), intervals);
            double n = 0, length = 0; // the ray's samples, and its length in the medium
            for (const Interval &iv : intervals) {
                n += std::floor((iv.t1 - iv.t0) / step) + 1;
                length += iv.t1 - iv.t0;
            }
            camera_samples += n * rays_per_probe;
            if (!lit || n == 0)
                continue;
            // The shadow rays of at most kShadowProbes points of the ray, evenly spaced along its
            // length in the medium, each standing for its share of the ray's samples: a fine
            // step, a long ray or one through thousands of small puffs does not make the
            // estimate dear.
            constexpr double kShadowProbes = 8;
            const double m = std::min(n, kShadowProbes), weight = n / m;
            for (double q = 0; q < m; ++q) {
                const V3d ws_x = ray.origin + t_at_length(intervals, (q + 0.5) * length / m) * ray.dir;
                for (const auto &light : lights) {
                    const LightArrival a = light->at(ws_x);
                    if (a.D <= 0 || a.V <= 0)
                        continue;
                    shadow_intervals.clear();
                    medium.intersect({ws_x, a.omega}, 0.0, a.D, shadow_intervals);
                    for (const Interval &sv : shadow_intervals)
                        shadow_samples += ((sv.t1 - sv.t0) / shadow_step + 1) * weight * rays_per_probe;
                }
                // The sky's probe directions dealt out over the points: each taken at one of
                // the m, standing for all of them.
                for (size_t d = size_t(q); d < sky_probes.size(); d += size_t(m)) {
                    shadow_intervals.clear();
                    medium.intersect({ws_x, sky_probes[d]}, 0.0, std::numeric_limits<double>::infinity(), shadow_intervals);
                    for (const Interval &sv : shadow_intervals)
                        shadow_samples +=
                            ((sv.t1 - sv.t0) / shadow_step + 1) * m * weight * rays_per_probe * sky_weight;
                }
            }
        }
    });
    for (int j = 0; j < ny; ++j) {
        est.camera_samples += row_camera[size_t(j)];
        est.shadow_samples += row_shadow[size_t(j)];
    }
    if (lit && scene.sky.lights() && scene.march.shadows == Shadows::Cached && !medium.spheres().empty()) {
        // Channels as RayMarcher lays them: of directions where the phases differ.
        const size_t channels = medium.anisotropic() && !medium.uniform_phase() ? 2 * kSkyChannelsPerHemisphere : 2;
        est.sky_cache_points = SkyCache::layout(medium, sky_cache_spacing(medium, scene.march.kappa), channels).points;
        est.sky_cache_bytes = est.sky_cache_points * double(channels * sizeof(uint16_t));
    }
    V3d lo;
    double h;
    if (lit && scene.march.scattering == Scattering::Multiple && ScatteringGrid::layout(medium, scattering_footprint(scene, medium), lo, h,
                                                                                     est.scattering_grid))
        est.scattering_bytes = double(est.scattering_grid[0]) * est.scattering_grid[1] * est.scattering_grid[2] *
                               double(ScatteringGrid::bytes_per_point(medium.anisotropic()));
    return est;
}

} // namespace pyroclast
