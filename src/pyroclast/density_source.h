// A density source: one bounded part of the participating medium (a puff, a volume grid), the
// one interface through which the medium, the light cache, bake and preview see every kind.
// A new kind is a new class in its own file and one line in make_density_sources.
#pragma once

#include "pyroclast/camera.h"
#include "pyroclast/cancel.h"
#include "pyroclast/phase.h"
#include "pyroclast/sphere_bvh.h"

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

namespace pyroclast {

struct Scene;

/// A segment [t0, t1] of a ray's parameter, in world units along the ray.
struct Interval {
    double t0, t1;
};

/// Density, colour and emission at a point: ρ = Σ ρ_i, ρc = Σ ρ_i · c_i and ρe = Σ ρ_i · e_i
/// over the sources, e_i a puff's emission plus its blackbody's I·B(T(x)) (scene format 5).
struct MediumSample {
    float rho = 0;
    Color rho_c{0, 0, 0};
    Color rho_e{0, 0, 0};

    /// c(x), the density-weighted mean colour (0 where ρ = 0).
    Color color() const { return rho > 0 ? rho_c / rho : Color(0, 0, 0); }
};

/// An axis-aligned box in world space; empty where lo exceeds hi on some axis.
struct Box {
    V3d lo, hi;

    /// Whether the box holds no point.
    bool empty() const { return !(lo.x <= hi.x && lo.y <= hi.y && lo.z <= hi.z); }
};

/// A batch of points, world space, in double and as the floats the light cache reads.
struct PointBatch {
    const V3d *ws_p;
    const float *x, *y, *z;
    size_t n;
};

/// What a source's light-cache tables would take: fBm evaluations to build and bytes to hold.
struct CacheTablesCost {
    double fbm_samples = 0;
    double bytes = 0;
};

/// A sphere widened past the float rounding of a source's own tests (relative 10⁻⁵ ≫ 2⁻²³, and
/// 10⁻⁹ world units): where a point lies outside it, the density is exactly 0.
inline constexpr double kRadiusMargin = 1e-5, kRadiusSlack = 1e-9;

/// The radius of `s` widened by kRadiusMargin and kRadiusSlack, world units.
inline double safe_radius(const Sphere &s) { return s.radius * (1 + kRadiusMargin) + kRadiusSlack; }

class DensitySource {
  public:
    /// Most points one batch call takes.
    static constexpr size_t kMaxBatch = 64;

    virtual ~DensitySource() = default;

    /// The kind, as the scene file names its table: "puff", "volume".
    virtual const char *kind() const = 0;
    /// One line about the source for `pyroclast check` (what it reads, how large it is), without
    /// its kind.
    virtual std::string summary() const = 0;

    /// Sphere outside which ρ = 0, world space (set_up may shrink it, never grow it).
    virtual Sphere bounding_sphere() const = 0;
    /// Box outside which ρ = 0, world space; empty where ρ = 0 everywhere.
    virtual Box bounds() const = 0;
    /// The largest ρ anywhere (density units).
    virtual double max_density() const = 0;
    /// Volume of the region where ρ may be > 0, world units³ (an estimate).
    virtual double support_volume() const = 0;
    /// ∫ρ dV, world units³ times density units (an estimate, for the light cache's plan).
    virtual double mass() const = 0;
    /// Whether the source emits light of its own (adds to MediumSample::rho_e).
    virtual bool emits() const { return false; }
    /// How the source scatters (scene format 5, "Phase"): isotropic unless it says otherwise.
    virtual Phase phase() const { return {}; }
    /// The finest length over which ρ changes, world units: what a light cache must resolve
    /// (a puff: its ramp or its finest noise octave at the boundary; a grid: a voxel).
    virtual double finest_feature() const = 0;

    /// Builds what pays off for about `samples` density samples (a puff's displacement bound);
    /// the densities are the same bits with or without it. Thread-safe across sources. Throws
    /// Cancelled when `cancel` is raised.
    virtual void set_up(double samples, const Cancel &cancel) { (void)samples, (void)cancel; }

    /// out[i].rho += ρ and out[i].rho_c += ρ·c at ws_p[i] wherever ρ > 0, i < n ≤ kMaxBatch.
    virtual void add_sample_batch(const V3d *ws_p, size_t n, MediumSample *out) const = 0;
    /// rho[i] += ρ at ws_p[i] wherever ρ > 0, i < n ≤ kMaxBatch.
    virtual void add_density_batch(const V3d *ws_p, size_t n, float *rho) const = 0;
    /// Appends to `out` (unsorted, unmerged) parts of [t_min, t_max] of the ray (unit direction)
    /// outside which ρ = 0 on it.
    virtual void intersect(const Ray &ray, double t_min, double t_max, std::vector<Interval> &out) const = 0;

    /// Tabulates the light cache's density for rays `coarsening` (≥ 1) times farther apart than
    /// light_cache_spacing: nothing for a source whose cache density is its density. Throws
    /// Cancelled when `cancel` is raised.
    virtual void build_cache_tables(double coarsening, const Cancel &cancel) { (void)coarsening, (void)cancel; }
    /// What build_cache_tables(coarsening) would take.
    virtual CacheTablesCost cache_tables_cost(double coarsening) const {
        (void)coarsening;
        return {};
    }
    /// Bytes held by the cache tables.
    virtual size_t cache_tables_bytes() const { return 0; }
    /// rho[i] += the light cache's ρ at the batch's points (within the tables' error of ρ).
    virtual void add_cache_density(const PointBatch &p, float *rho) const { add_density_batch(p.ws_p, p.n, rho); }
    /// rho[k] += the light cache's ρ at ray.origin + ((k0 + k + ½)·ds)·ray.dir, k < n ≤ kMaxBatch:
    /// the midpoints of steps k0 … k0 + n − 1 of a march along the ray.
    virtual void add_cache_density_along(const Ray &ray, int64_t k0, double ds, size_t n, float *rho) const;

    /// For the layout preview: a solid sphere that stands for the source (radius 0 for none)
    /// and the colour to draw it and its bounding sphere in.
    virtual Sphere layout_sphere() const { return {bounding_sphere().center, 0.0}; }
    /// The colour of the source's layout drawing.
    virtual Color layout_color() const { return Color(0.6f, 0.6f, 0.6f); }
};

using DensitySources = std::vector<std::unique_ptr<DensitySource>>;

/// The sources of a scene, in the order their densities add up (and so their bits): its puffs
/// (those of `[[points]]` entries included, once read), then its volumes. Throws SceneError for
/// a volume's bad file.
DensitySources make_density_sources(const Scene &scene);

} // namespace pyroclast
