// Renders a scene to an image: camera rays over a tile grid, in parallel with oneTBB.
#pragma once

#include "pyroclast/image.h"
#include "pyroclast/raymarcher.h"

#include <atomic>
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

namespace pyroclast {

/// How far a render has got, as reported to RenderOptions::progress.
struct RenderProgress {
    uint64_t pixels_done = 0;
    uint64_t pixels_total = 0;
    /// The work of the finished tiles and of all of them, in estimated samples (each tile's
    /// central ray's steps through the medium, times its pixels, plus one a pixel): the
    /// fraction of the render done, as time goes, where tiles differ a thousandfold in cost.
    double work_done = 0, work_total = 0;
    MarchStats stats; ///< samples taken so far
    uint64_t light_cache_samples = 0; ///< density samples the light cache took (before the march)
};

struct RenderOptions {
    int threads = 0; ///< worker threads; 0 = all cores
    /// Called after each finished tile, never concurrently (the renderer serialises calls).
    std::function<void(const RenderProgress &)> progress;
    /// Set from anywhere (a signal handler, another thread) to stop the render soon.
    const std::atomic<bool> *cancel = nullptr;
    /// Called with each of scene_warnings once the medium is set up, before the march.
    std::function<void(const std::string &)> warning;
};

/// What a render did.
struct RenderStats {
    MarchStats samples;
    uint64_t camera_rays = 0;
    uint64_t light_cache_samples = 0; ///< density samples taken to build the light cache
    size_t light_cache_bytes = 0;     ///< memory of the light cache
    double light_cache_seconds = 0;   ///< time to build it and the sky cache (part of seconds)
    uint64_t sky_cache_samples = 0;   ///< density samples taken to build the sky cache
    size_t sky_cache_bytes = 0;       ///< memory of the sky cache
    uint64_t scattering_walks = 0;    ///< scattering "multiple": the random walks taken
    uint64_t scattering_events = 0;   ///< their collisions, real and null
    size_t scattering_bytes = 0;      ///< the grid of multiply scattered light
    int scattering_grid[3] = {0, 0, 0}; ///< its points per side
    /// Per light, how its Q was found: "per_puff", "composed", "shared" or "exact" (LightCachePlan); empty
    /// without lights or with shadows "exact".
    std::vector<std::string> light_cache_layout;
    /// Per light, what each layout was estimated to cost, in density samples (LightCachePlan).
    std::vector<double> light_cache_cost_per_puff, light_cache_cost_composed, light_cache_cost_shared,
        light_cache_cost_exact;
    double seconds = 0;
    bool cancelled = false; ///< stopped by RenderOptions::cancel: the image is incomplete
};

/// Side length of the square tiles that threads take, in pixels.
inline constexpr int kTileSize = 16;

/// Renders `scene` (valid, as from load_scene) to premultiplied linear RGBA without the
/// background: RGB = L averaged over the pixel's k×k camera rays, A = 1 − T_total averaged.
/// Each pixel depends on the scene alone, so the image is the same whatever the thread count.
/// When RenderOptions::cancel is raised the render stops within a batch of samples (in the
/// set-up, the light cache or the march) with RenderStats::cancelled set and an incomplete
/// image (an empty one if it stopped before the march). Throws MemoryLimitError, before any
/// work, when render_memory(scene) exceeds what this process may allocate.
Image render(const Scene &scene, const RenderOptions &options = {}, RenderStats *stats = nullptr);

/// The jitter offsets of the format: uniform in [0, 1), drawn deterministically from the
/// scene's seed, the pixel (x, y), the camera ray's index in the pixel and a dimension
/// (0: ξ, 1: η, 2: ζ).
double jitter_sample(uint32_t seed, int x, int y, int ray, int dimension);

} // namespace pyroclast

namespace pyroclast {

/// Samples a render of the scene would take at most, counted from the bounding spheres alone:
/// no density is evaluated and no ray is assumed to stop early. Estimated on a grid of about
/// 10⁴ camera rays and scaled to the image.
struct WorkEstimate {
    double camera_samples = 0;
    double shadow_samples = 0;
    double sky_cache_points = 0; ///< points of the sky cache's grids (lit with a sky, shadows cached)
    double sky_cache_bytes = 0;  ///< their memory
    int scattering_grid[3] = {0, 0, 0}; ///< scattering "multiple": points per side of its grid
    double scattering_bytes = 0;        ///< the grid's memory while its walks run
};

/// See WorkEstimate. Throws Cancelled when `cancel` is raised.
WorkEstimate estimate_work(const Scene &scene, const Cancel &cancel = {});
/// See WorkEstimate; `medium` is the scene's, already read (Medium(scene)).
WorkEstimate estimate_work(const Scene &scene, const Medium &medium, const Cancel &cancel = {});

} // namespace pyroclast
