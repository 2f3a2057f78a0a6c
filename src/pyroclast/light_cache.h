// The light transmittance cache: per light and per puff, a deep shadow map of the optical depth
// from the light (Lokovic & Veach 2000; the occluders of PVR and Tessendorf's notes), so that
// Q costs a lookup instead of a shadow march and a lit render grows linearly with its samples.
#pragma once

#include "pyroclast/light.h"
#include "pyroclast/medium.h"

#include <cstdint>
#include <limits>
#include <vector>

namespace pyroclast {

/// What the SIMD lookup (light_cache_simd.cpp) reads of a ShadowFrustum, in float: points come
/// as offsets from the frustum's origin (ShadowFrustum::origin), so that their distance from
/// the light is found from small numbers whatever the light's distance.
struct FrustumTable {
    float axis[3], e1[3], e2[3]; // the window's axis and the two across it, world space
    float dist;                  // the origin's distance from the light along the axis, world units
    float scale, offset, last;   // rays per tangent unit (world unit if ortho), the window's edge in rays, n − 1
    float inv_ds;                // 1/Δs', per world unit
    float steps0;                // the origin's distance from step k_base, in steps of Δs'
    int n;                       // rays per side
    int ortho;                   // 1: parallel rays from a plane (a directional light), not from a point
    float unit;                  // what one step of an entry of Q is worth: 1/65535, or X/65535 for optical depth
    float outside;               // the value at or behind the light: Q = 1, optical depth 0
    const int32_t *spans;        // per ray: its offset into Q, its first step − k_base, its count
    const uint16_t *Q;           // the value at the step ends in units of `unit`, one entry past the last readable
};

/// Q and the spread of the four rays around the first of `count` points (offsets os_x, os_y,
/// os_z from the frustum's origin, world units) on the widest SIMD unit, a vector of them at a
/// time and the same bits on every one (see ShadowFrustum::transmittance). Returns how many it
/// looked up: all but the last few where they would fill less than a quarter of a vector.
size_t frustum_lookup_batch(const FrustumTable &table, const float *os_x, const float *os_y, const float *os_z,
                            size_t count, float *Q, float *spread);

/// ShadowFrustum's `source` for rays that march the whole medium's density.
inline constexpr int kEverySource = -1;

/// What a ShadowFrustum stores at its rays' step ends and blends between them: Q, or the
/// optical depth κτ = −ln Q, whose blend across a shadow's depth is linear where Q's, convex,
/// is too bright (Q = exp(−κτ) of the blend is the geometric mean of the rays' Q).
enum class FrustumValue { transmittance, optical_depth };

/// One light's view of one puff's bounding sphere (a deep shadow map, Lokovic & Veach 2000):
/// n×n rays from the light through a square window that covers the sphere, each holding its
/// transmittance Q(t) from the light at the ends of its march's steps, from its first step with
/// density in the sphere until it is opaque or has no density left (16-bit fixed point, linear
/// in between; constant before and after). Memory grows with the puff's area as seen from the
/// light and the depth its rays see into it over the cache's step, not with the camera's step.
class ShadowFrustum {
  public:
    /// Builds the frustum of the light at ws_light over the sphere (ws_center, radius), marching
    /// each ray through `medium`'s mapped density (its displacement maps must be built) with
    /// midpoint samples of `shadow_step` from the light (the
    /// scene format's shadow-ray samples, counted from the light). `h` is the spacing of rays at
    /// the sphere's far side, world units. Runs in parallel (oneTBB) and gives the same table
    /// whatever the thread count. Throws Cancelled when `cancel` is raised (polled every row).
    /// `source`: march only that source's density (an index into Medium::sources), its own Q
    /// for LightCache to compose, or every source's (kEverySource).
    ShadowFrustum(const Medium &medium, const V3d &ws_light, const V3d &ws_center, double radius, double h,
                  double shadow_step, double kappa, const Cancel &cancel = {}, int source = kEverySource);

    /// A directional light's view of the sphere (ws_center, radius): n×n parallel rays along
    /// −ws_omega (ω_l, unit, toward the light) through a square window of side 2·radius,
    /// marched from the plane `start` world units from the centre towards the light (where the
    /// medium begins: nothing lies beyond it), steps counted from that plane. Otherwise as above;
    /// with `value` optical_depth its lookups return κτ instead of Q.
    static ShadowFrustum toward(const Medium &medium, const V3d &ws_omega, const V3d &ws_center, double radius,
                                double start, double h, double shadow_step, double kappa, const Cancel &cancel = {},
                                int source = kEverySource, FrustumValue value = FrustumValue::transmittance);

    /// Face `face` (0…5: +x, −x, +y, −y, +z, −z) of a cube map around the light at ws_light: a
    /// 90° window along that axis, its rays from the light out to t_far (world units), for a
    /// sphere the light is near or inside. Otherwise as above.
    ShadowFrustum(const Medium &medium, const V3d &ws_light, int face, double t_far, double h, double shadow_step,
                  double kappa, const Cancel &cancel = {}, int source = kEverySource);

    /// Q from the light to ws_x (κτ where the frustum stores optical depth): bilinear across the
    /// four nearest rays, each linear between its step ends (an O(1) lookup, in float from
    /// ws_x − origin(), as transmittance_batch does).
    /// `spread`: the largest difference between those four, large where a shadow edge passes
    /// between them and the blend could be far off. ws_x must lie in the sphere (elsewhere the
    /// window coordinates are clamped to its edge).
    double transmittance(const V3d &ws_x, double &spread) const;

    /// The same at a point given as its offset (px, py, pz) from origin(), world units, in float.
    float transmittance(float px, float py, float pz, float &spread) const;

    /// The same at `count` points given as offsets (os_x, os_y, os_z) from origin(), world
    /// units, a SIMD vector of them at a time (the same bits as one by one).
    void transmittance_batch(const float *os_x, const float *os_y, const float *os_z, size_t count, float *Q,
                             float *spread) const;

    /// Where lookups measure their points from, world space: the sphere's centre, or the light
    /// for a cube map's face.
    const V3d &origin() const { return origin_; }

    /// Where its rays start, world space: the light's position, or for a directional light the
    /// centre of the plane they start from.
    const V3d &light() const { return light_; }
    /// Bytes held by the table.
    size_t memory_bytes() const;
    /// Rays per side of the window.
    int resolution() const { return table_.n; }
    /// Density samples its construction took.
    uint64_t samples() const { return samples_; }

  private:
    ShadowFrustum() = default;

    // Marches the n×n rays through the window of half-width tan_half around `axis` (e1, e2 its
    // other axes), from t_near to t_far in steps of ds; the origin lies `dist` from the light
    // along the axis. `ortho`: the rays are parallel to the axis, from light_ + u·e1 + v·e2 with
    // |u|, |v| ≤ tan_half in world units. light_ and origin_ are set.
    void build(const Medium &medium, const V3d &axis, const V3d &e1, const V3d &e2, double tan_half, double dist,
               double t_near, double t_far, double h, double ds, double kappa, bool ortho, FrustumValue value,
               const Cancel &cancel, int source);

    // Ray r's Q (or κτ) at distance (k_base + k0 + m)·Δs' from the light is Q_[offset + m]·unit,
    // m < count, k_base = ⌊t_near/Δs'⌋. Three int32 in a row, as the SIMD lookup gathers them.
    struct Span {
        int32_t offset;
        int32_t k0;
        int32_t count; // ≥ 1
    };
    static_assert(sizeof(Span) == 3 * sizeof(int32_t));

    V3d light_, origin_;
    std::vector<Span> spans_; // per ray, row by row
    std::vector<uint16_t> Q_; // and one entry past the last, which lookups may read
    FrustumTable table_; // its pointers set at each lookup: a copied frustum has its own tables
    uint64_t samples_ = 0;
};

/// Largest spread of the four cached rays around a point for which their blend is taken, at the
/// front of a camera ray (the raymarcher tightens it for bright lights and shares it out
/// between lights, and widens it as 1/√T deeper in); beyond it a shadow edge lies between them
/// and Q is marched (unless the ray's error budget, kLightCacheBudget, covers it). Measured on
/// the demo at 640×360, Δs 0.01, against "exact" (docs/light-cache.md): 0.055 kept the two
/// lights together within 0.80%, but each light alone is one light's whole error on a pixel:
/// its key light as a sun 1.28%, its fill at F = 1.1 1.53%. 0.025 gives 0.57% and 0.90%, a
/// point light 1000 units off 0.71%, the demo at 1280×720 0.60%, for 4% more time there.
inline constexpr double kLightCacheAgreement = 0.025;

/// The cache's rays lie this fraction of the puffs' finest feature apart (light_cache_spacing):
/// finer rays cost more to build (with the area seen from the light and, below Δs′, the steps
/// along each ray) and agree more often. With 1.0 and an agreement of 0.03 the demo took 11%
/// more CPU time than with 0.8 and 0.05, and came within 0.85% of "exact" against 0.77%.
inline constexpr double kRaysPerFeature = 0.8;

/// Within this many bounding radii of a sphere's centre a light sees it too wide for one window:
/// the cache holds a cube map of six around the light instead (a fire inside its smoke).
inline constexpr double kOmniDistance = 1.25;

/// How a light's Q is found (LightCachePlan).
enum class CacheLayout {
    PerPuff, ///< a frustum per density source (puff, volume): few of them, each large
    Composed, ///< a frustum per source of its own density alone, composed along each shadow ray
    Shared,  ///< one frustum over the sphere around every source: many puffs, each small
    Exact,   ///< none: every shadow ray is marched, where that costs less than any cache
};

/// Name of a layout, as `--stats` writes it.
const char *to_string(CacheLayout v);

/// What the camera can show, for sizing a light cache by it: cache rays finer than the camera's
/// own rays at a puff's depth would resolve what no pixel shows.
struct CameraFootprint {
    V3d position;     ///< the camera, world space
    double pixel = 0; ///< spacing of camera rays at unit distance, world units (tan-space pixel / k)
};

/// The light cache's layout per light and its ray spacing per density source, chosen before
/// anything is built from estimates of what each layout costs, in density samples.
struct LightCachePlan {
    std::vector<CacheLayout> layout;   ///< per light
    std::vector<double> source_spacing;  ///< per source (Medium::sources): its rays' spacing, world units
    std::vector<double> source_coarsening; ///< per source: source_spacing over light_cache_spacing, ≥ 1 (for its tables)
    Sphere shared_sphere{V3d(0, 0, 0), 0}; ///< around every source: the shared frustum's, world space
    double shared_spacing = 0;         ///< the shared frustum's spacing, world units
    std::vector<double> cost_per_puff, cost_composed, cost_shared, cost_exact; ///< per light, the estimates
    double memory_bytes = 0; ///< the chosen layouts' estimated memory, maps included
};

/// Most memory the light cache may take, bytes (its maps and frustums, estimated before they are
/// built): a cloud bank of 3000 puffs at 1280×720 had taken 5.8 GB.
inline constexpr double kLightCacheMemoryBudget = 1e9;

/// The memory a render of `scene` may give its light cache, bytes: kLightCacheMemoryBudget, or
/// half of what this process may still allocate besides the rest of the render (memory_limit
/// less render_memory) where that is less: a starved machine marches more, rather than dying
/// in the build.
double light_cache_memory_budget(const Scene &scene);

/// How far a ray goes through bounding spheres before it turns opaque, as the cost estimates
/// take it: optical depth −ln(kMinTransmittance) in spheres two thirds full of the sources'
/// density (their mean weighted by volume: a few dense puffs do not stop rays through many thin
/// ones); ∞ without density. World units.
double estimated_opaque_length(const Medium &medium, double kappa);

/// Chooses each light's layout: the footprint of camera rays at each source's nearest depth (or
/// the scene's, for the shared frustum) sets the spacing, no finer than light_cache_spacing;
/// `exact_samples[l]` is what marching every shadow ray towards light l would take (see
/// RayMarcher), `camera_samples` the camera samples with density that read the cache; the cache's
/// costs are its build's samples, its sources' tables' and those reads. `overlap`: how many
/// sources a sample lies in on average, what a sample costs in both (not the maps). A cached
/// layout whose estimated memory, with the others', would pass `memory_budget` bytes gives way
/// to the other, or to marching. A layout must
/// cost less than half of the cheaper other to replace the per-puff one, so that scenes near the
/// balance keep their images.
LightCachePlan plan_light_cache(const Medium &medium, const std::vector<LightPlace> &lights, double shadow_step, double kappa,
                                const CameraFootprint &camera, const std::vector<double> &exact_samples,
                                double camera_samples, double overlap = 1,
                                double memory_budget = kLightCacheMemoryBudget);

/// Q for every light at any point with density: the shadow frustums of every (light, source)
/// pair, one window towards the source's bounding sphere, or a cube map of six around a light
/// that is near or inside it; by the plan, those frustums may hold each source's own Q alone,
/// multiplied along the shadow segment at each lookup (CacheLayout::Composed), or one frustum
/// per light covers every source, or none.
class LightCache {
  public:
    /// The frustums of the lights at `lights` (world space) over `medium`'s sources (each one's
    /// bounding sphere), marched with `shadow_step` and extinction `kappa`; laid out by `plan`
    /// (the medium's cache tables built for its coarsening), or per source at
    /// light_cache_spacing without one. Throws Cancelled when `cancel` is raised.
    LightCache(const Medium &medium, const std::vector<LightPlace> &lights, double shadow_step, double kappa,
               const LightCachePlan *plan = nullptr, const Cancel &cancel = {});

    /// Whether light `light` is cached (else its Q is to be marched, by the plan).
    bool cached(size_t light) const { return !per_light_[light].frustums.empty(); }

    /// Q(ws_x, light) and the spread of the four cached rays around ws_x (see
    /// ShadowFrustum::transmittance), at a point inside some source's bounding sphere; false
    /// outside every one (or in one of radius 0), where nothing is cached (a composed light's Q
    /// is still that of the sources its segment crosses).
    bool transmittance(size_t light, const V3d &ws_x, double &Q, double &spread) const;

    /// The same at `count` points: inside[k] says whether ws_x[k] has an answer, Q[k] and
    /// spread[k] are it. Points in the same frustum are looked up a SIMD vector at a time.
    void transmittance_batch(size_t light, const V3d *ws_x, size_t count, bool *inside, double *Q,
                             double *spread) const;

    /// Bytes held by every frustum and the sources' cache tables.
    size_t memory_bytes() const;
    /// Density samples its construction took.
    uint64_t samples() const { return samples_; }
    /// The finest spacing of the frustums' rays at the far side of their spheres, world units.
    double spacing() const { return h_; }
    /// The spread of the four rays around a point up to which their blend is taken, at the
    /// front of a camera ray: kLightCacheAgreement (the rays lie within a quarter of the
    /// densest source's extinction length of each other, where that spread tells).
    double agreement() const { return agreement_; }
    /// A tenth of the densest puff's extinction length 1/(κ·ρ_max), world units (∞ without
    /// puffs): the cache's step at most, and the most a march may step for its optical depth
    /// to stay within κ·δτ ≪ 1 of the format's Δs′ march.
    double extinction_step() const { return extinction_step_; }

  private:
    // The frustum of `light` that holds ws_x, or nullptr.
    const ShadowFrustum *frustum(size_t light, const V3d &ws_x) const;

    // A sphere that one frustum per light covers: a puff's bounding sphere, a volume's, or the
    // sphere around them all.
    struct Occluder {
        V3d center;
        double radius;
        double h; // ray spacing at the far side
    };
    // One light's occluders (none for a light marched exactly), their hierarchy, and per
    // occluder its frustums: 1, or 6 for a cube map (none for r = 0).
    struct PerLight {
        std::vector<Occluder> occluders;
        SphereBvh bvh;
        std::vector<std::vector<ShadowFrustum>> frustums;
        bool composed = false; // per-source frustums of each one's own Q (CacheLayout::Composed)
        LightPlace place;
    };
    // Q and the spread at `count` points from per-source frustums (`pl.composed`): the product
    // of the sources' own Q along each point's shadow segment.
    void compose_batch(const PerLight &pl, const V3d *ws_x, size_t count, bool *inside, double *Q,
                       double *spread) const;
    const Medium &medium_;
    double h_;
    static constexpr double agreement_ = kLightCacheAgreement;
    double extinction_step_ = std::numeric_limits<double>::infinity();
    std::vector<PerLight> per_light_;
    uint64_t samples_ = 0;
};

/// Where a directional light's rays over the sphere (ws_center, radius) start: this far from
/// the centre towards the unit vector ws_omega, on the plane past which no source lies.
double directional_start(const Medium &medium, const V3d &ws_omega, const V3d &ws_center, double radius);

/// The step along a cache's rays whose spacing is h, world units: the shadow step, or half a
/// spacing where that is coarser (the rays resolve nothing finer), but never more than a tenth
/// of the densest source's extinction length 1/(κ·ρ_max).
double cache_step(const Medium &medium, double h, double shadow_step, double kappa);

/// The light cache's ray spacing for the medium, world units: kRaysPerFeature of its sources'
/// finest feature (a puff: the smaller of the edge ramp's width and the period of the finest
/// noise octave that still moves the boundary by a tenth of the ramp, finest_noise_frequency;
/// a grid: a voxel). It does not depend on the step.
double light_cache_spacing(const Medium &medium);

} // namespace pyroclast
