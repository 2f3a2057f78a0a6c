// Multiple scattering (scene format 5, `scattering = "multiple"`): the light that single
// scattering leaves out, every order past the first of the lights' and the sky's light and every
// order of the emission's, found by Monte-Carlo random walks through a coarse grid of the medium
// and read by camera samples as one more light that arrives from every direction.
#pragma once

#include "pyroclast/cancel.h"
#include "pyroclast/light.h"
#include "pyroclast/medium.h"
#include "pyroclast/phase.h"

#include <cstdint>
#include <functional>
#include <limits>
#include <vector>

namespace pyroclast {

/// Grid cells along the longest side of the box around the medium (docs/multiple-scattering.md:
/// the accuracy against a path tracer as it varies).
inline constexpr int kScatterCellsPerSide = 64;

/// Most points of the grid: 2²¹ take 109 MB while the walks run (σ_t, σ_s, three 64-bit tallies
/// and the result per point), 25 MB more with emission (ρe), 50 MB more with an anisotropic
/// phase (the flux's tallies) and 8 MB more where phases differ (σ_t·ḡ).
inline constexpr size_t kScatterGridPoints = size_t(1) << 21;

/// Random walks per grid point with density (docs/multiple-scattering.md: the image's noise
/// against the walks' count), at least kMinWalks and at most kMaxWalks in all.
inline constexpr double kWalksPerPoint = 64;
inline constexpr uint64_t kMinWalks = uint64_t(1) << 18;
inline constexpr uint64_t kMaxWalks = uint64_t(1) << 22;

/// The grid's cells span at least this many pixels at the medium's nearest depth: finer cells
/// would resolve what no pixel shows.
inline constexpr double kScatterPixelsPerCell = 1.0;

/// The grid's cells span at most this many mean free paths 1/(κ·ρ_max) of the densest source:
/// the collided light rises over a free path inside a lit surface, and a coarser grid's blend is
/// too dark there (a 24-pixel thumbnail's cells of 1.3 free paths left a white puff 10% dark; a
/// ball of optical radius 32 at one free path is 6% dark against Mitsuba, at 0.5 2%, but the
/// demo at 0.5 took 4.6× single scattering's time, at 1 1.9×).
inline constexpr double kScatterFreePathsPerCell = 1.0;

/// What the camera and the medium resolve, for sizing the grid (RayMarcher's
/// scattering_footprint).
struct ScatterFootprint {
    double pixel = 0; ///< a pixel's width at the medium's nearest depth, world units (0: none known)
    double free_path = std::numeric_limits<double>::infinity(); ///< 1/(κ·ρ_max), world units
};

/// Where the walks come from: a light, the sky, or (neither) the medium's emission.
struct ScatterSource {
    /// A light: F·V at ws_x (world space), what arrives before the medium's Q, and where its
    /// shadow rays end. Its walks come from the light (through a disk across a sun's direction)
    /// to their first collision in the grid's medium, which single scattering has already
    /// counted, and tally from there.
    std::function<Color(const V3d &ws_x)> light;
    LightPlace place;
    /// The sky: K(ω), the radiance arriving from the unit vector ω (world space, towards the
    /// sky), and its mean over the sphere. Its walks come in from outside the grid, uniform over
    /// the directions, and tally from their first collision.
    std::function<Color(const V3d &ws_omega)> sky;
    Color sky_mean{0, 0, 0};
};

/// What the walks took (for `--stats`).
struct ScatterStats {
    uint64_t photons = 0; ///< walks started
    uint64_t events = 0;  ///< their collisions, real and null (each one density lookup)
    uint64_t tallies = 0; ///< the grid cells their flights added to
};

/// The collided radiance's mean over directions, u(x) = (1/4π) ∫ L_c(x, ω) dω, on a grid over
/// the medium: L_c the radiance that has scattered at least once since it left a light or the
/// sky, or that was emitted. A camera sample adds c ⊙ u(x) to its light (P ≡ 1): exact, given u,
/// for an isotropic phase; with an anisotropic one the grid keeps L_c's next two moments too
/// (radiance()).
class ScatteringGrid {
  public:
    /// The walks through `medium` (extinction κ·ρ, albedo ρc/(κ·ρ) per channel, the phase
    /// `phase` about each flight's direction: the one the sources share, or nullptr where they
    /// have none or differ, for a Henyey–Greenstein lobe of the mean cosine of their
    /// density-weighted mixture at each collision; isotropic if the medium is) from each source, their
    /// collided fluence tallied along their flights (delta tracking against the grid's largest
    /// κ·ρ, a track-length estimator on the cells about the grid's points). Runs in parallel (oneTBB) and gives the same
    /// grid whatever the thread count: each walk draws from its own random stream (`seed`, its
    /// source and its number) and the tallies are sums of integers. Throws Cancelled when
    /// `cancel` is raised.
    /// `footprint`: what sizes the grid (layout()); cells finer than a pixel take fewer walks
    /// each (a pixel averages over them): kWalksPerPoint times (h/pixel)².
    ScatteringGrid(const Medium &medium, double kappa, const std::vector<ScatterSource> &sources, const Phase *phase,
                   uint32_t seed, const ScatterFootprint &footprint = {}, const Cancel &cancel = {});

    /// What a camera sample at ws_x (world space) on a ray along the unit vector ws_dir gains
    /// per unit c: u, trilinear between grid points, and with an anisotropic phase
    /// u·(1 + 3g·J·ω_o/ū + (15/2)·m₂·(ω_o·K·ω_o/ū − 1/3)) (the P2 radiance's in-scattering
    /// towards ω_o = −ws_dir, g and m₂ the phase's first two Legendre moments, or the mixture's
    /// ḡ and ḡ² at each grid point); 0 outside the grid.
    Color radiance(const V3d &ws_x, const V3d &ws_dir) const;

    /// The spacing of the grid's points, world units.
    double spacing() const { return h_; }
    /// Points per side.
    int nx() const { return n_[0]; }
    int ny() const { return n_[1]; }
    int nz() const { return n_[2]; }
    /// Bytes held after the build (the result grid).
    size_t memory_bytes() const {
        return u_.size() * sizeof(Color) + (flux_.size() + moment_diagonal_.size() + moment_off_.size()) * sizeof(V3f);
    }
    /// What the walks took.
    const ScatterStats &stats() const { return stats_; }

    /// Bytes a grid point takes while the walks run: σ_t, σ_s, u's three 64-bit tallies and its
    /// result, and for an anisotropic phase the moments' nine tallies and three results (ρe
    /// besides, where there is emission).
    static constexpr size_t bytes_per_point(bool anisotropic) {
        return sizeof(float) + 2 * sizeof(Color) + 3 * sizeof(int64_t) +
               (anisotropic ? 9 * sizeof(int64_t) + 3 * sizeof(V3f) : 0);
    }

    /// The grid's spacing and points per side over `medium`: kScatterCellsPerSide cells along
    /// the longest side of the box around its bounding spheres, or kScatterPixelsPerCell
    /// pixels where that is wider (a thumbnail's pixels span many cells), but at most
    /// kScatterFreePathsPerCell free paths, and wider where that would pass kScatterGridPoints.
    /// Returns false for a medium without sources.
    static bool layout(const Medium &medium, const ScatterFootprint &footprint, V3d &lo, double &h, int n[3]);

  private:
    // kSmoothingPasses of the binomial filter over `field`.
    void smooth(std::vector<V3f> &field) const;

    size_t index(int i, int j, int k) const { return (size_t(k) * size_t(n_[1]) + size_t(j)) * size_t(n_[0]) + size_t(i); }

    V3d lo_{0, 0, 0};
    double h_ = 1, inv_h_ = 1;
    int n_[3] = {0, 0, 0};
    std::vector<Color> u_;
    std::vector<V3f> flux_; // with an anisotropic phase: 3g·J/ū per point (g the mixture's ḡ where phases differ)
    // and the P2 term's B = (15/2)·m₂·(K/ū − I/3): its diagonal, and its xy, xz, yz
    std::vector<V3f> moment_diagonal_, moment_off_;
    ScatterStats stats_;
};

} // namespace pyroclast
