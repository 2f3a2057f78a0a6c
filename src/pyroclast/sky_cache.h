// The sky's occlusion cache: over each density source's bounding sphere (or one sphere around
// them all), a regular grid of the mean Q of each sky channel, found from an orthographic
// shadow map per quadrature direction, so that a camera sample reads its sky in one trilinear
// lookup instead of marching a shadow ray per direction.
#pragma once

#include "pyroclast/light_cache.h"
#include "pyroclast/medium.h"
#include "pyroclast/sky.h"

#include <cstdint>
#include <vector>

namespace pyroclast {

/// Most grid points of the sky cache, over all its grids (each costs a lookup per direction to
/// build): 2 channels take 16 MB.
inline constexpr double kSkyCachePoints = 4e6;

/// Most memory of the sky cache, bytes (16 bits per point and channel): 64 channels, where
/// phases differ, fit 1 million points.
inline constexpr double kSkyCacheBytes = 128e6;

/// The sky cache's grid spacing, in light-cache ray spacings (light_cache_spacing). Against
/// every direction marched, on the demo's puffs under a sky alone at 64×36 (one ray a pixel):
/// 1.3 (capped at the grid budget) 5.5%, 2 6.9%, 4 15% of the brightest value while the shadow
/// maps blended Q; 2 gives 5.2% with optical depth (docs/sky.md).
inline constexpr double kSkySpacing = 2.0;

/// The sky cache's grid spacing at most, in extinction lengths 1/(κ·ρ_max): where the density
/// is smooth (a ball without noise, whose feature is its whole ramp) the sky's Q still falls
/// over an extinction length.
inline constexpr double kSkyOpticalSpacing = 0.5;

/// Grid points per bounding radius at least: the sky's Q over a smooth ball curves at its size.
inline constexpr double kSkyPointsPerRadius = 16;

/// The sky cache's grid spacing for `medium` and extinction κ, world units: kSkySpacing
/// light-cache spacings, at most kSkyOpticalSpacing extinction lengths and 1/kSkyPointsPerRadius
/// of the smallest source's bounding radius.
double sky_cache_spacing(const Medium &medium, double kappa);

/// The sky cache's step along its rays, at most, in extinction lengths 1/(κ·ρ_max).
inline constexpr double kSkyExtinctionSteps = 0.4;

/// A phase to bake into the sky cache: every camera ray starts at the eye, so a grid point's
/// rays all leave along n̂ = (point − eye)/|point − eye| and its phase-weighted Q is known.
struct SkyView {
    V3d ws_eye;  ///< the camera's position, world space
    Phase phase; ///< the phase every source shares
};

/// Where the sky cache lays its grids: over each source's bounding sphere, or one over them all.
struct SkyLayout {
    std::vector<Sphere> spheres; ///< a grid over each, world space
    double spacing = 0;          ///< of their points, world units
    double points = 0;           ///< in all of them
};

class SkyCache {
  public:
    /// The grids a cache of `medium` with `channels` channels at `spacing` (widened to fit
    /// kSkyCachePoints and kSkyCacheBytes) would have.
    static SkyLayout layout(const Medium &medium, double spacing, size_t channels);

    /// Per source of `medium`, the coarsening of its cache tables (DensitySource::
    /// build_cache_tables) that grids of `layout.spacing` resolve: their spacing over
    /// light_cache_spacing, at least 1, as the light cache's plan coarsens them.
    static std::vector<double> table_coarsening(const Medium &medium, const SkyLayout &layout);

    /// The grids over `medium`'s sources (their cache tables built), points about `spacing`
    /// world units apart (wider where the budgets would be passed: layout()), each direction of
    /// `sky` marched with `shadow_step` and extinction `kappa` from where the medium begins.
    /// Runs in parallel and gives the same grids whatever the thread count. Throws Cancelled
    /// when `cancel` is raised. With a `view`, each channel holds instead the mean of
    /// P(ω_i·n̂)·Q_i over its directions, normalised by P's mean over all of them (as
    /// SkyQuadrature::weights normalises), n̂ from the eye to the point.
    SkyCache(const Medium &medium, const SkyQuadrature &sky, double spacing, double shadow_step, double kappa,
             const Cancel &cancel = {}, const SkyView *view = nullptr);

    /// The mean Q of each channel at ws_x (Q[c], c < channels), trilinear between grid points;
    /// false outside every grid's sphere (nothing there has density).
    bool channels(const V3d &ws_x, float *Q) const;

    /// Bytes held by the grids.
    size_t memory_bytes() const;
    /// Density samples its construction took.
    uint64_t samples() const { return samples_; }
    /// The finest spacing of its grid points, world units.
    double spacing() const { return h_; }

  private:
    struct Grid {
        V3d lo;       // the first point, world space
        double h;     // spacing, world units
        int n;        // points per side
        Sphere sphere; // the sphere it covers
        std::vector<uint16_t> Q; // Q·65535 per point (x fastest) and channel (innermost)
    };
    const Grid *grid(const V3d &ws_x) const;

    size_t C_ = 0;
    float scale_ = 1; // the most a channel can hold: 1, or with a view the phase's peak
    double h_ = 0;
    std::vector<Grid> grids_;
    SphereBvh bvh_;
    uint64_t samples_ = 0;
};

} // namespace pyroclast
