// One pyroclastic puff: a sphere whose boundary is displaced by |fBm| (the assignment's
// DisplaceBoundary), as a density field.
#pragma once

#include "pyroclast/density_source.h"
#include "pyroclast/displacement_map.h"
#include "pyroclast/noise.h"
#include "pyroclast/scene.h"

#include <array>

namespace pyroclast {

/// Appends a PuffDensity (without its bound: set_up decides) for each of the scene's puffs.
void append_puff_sources(const Scene &scene, DensitySources &out);

/// Whether a puff whose density will be sampled about `samples` times pays for its displacement
/// bound: the bound costs DisplacementBound::build_samples() evaluations of fBm and saves at
/// most one per sample (a thumbnail's or a particle system's small puffs take far fewer).
inline bool bound_pays_off(double samples) { return samples >= DisplacementBound::build_samples(); }

/// A puff ready for sampling: its permutation table and the constants of its density.
class PuffDensity final : public DensitySource {
  public:
    /// With `bounds`, the puff tabulates an upper bound of its |fBm| over directions
    /// (DisplacementBound) and skips the noise wherever that bound proves the density zero, and
    /// shrinks its bounding radius to the bound's: the same densities, bit for bit, for less work.
    explicit PuffDensity(const Puff &puff, bool bounds = true);

    /// Tabulates the displacement bound, as the constructor does with `bounds`; nothing if it
    /// is built or the puff has no noise. Throws Cancelled when `cancel` is raised.
    void build_bound(const Cancel &cancel = {});

    /// ρ_puff at ws_p (world space): density · clamp(f / softness, 0, 1) with
    /// f = |fBm(u)| + a − d²/r², d = |ws_p − x_s|, u = (ws_p − x_s)/d (u = (0,0,1) at d = 0).
    float density(const V3d &ws_p) const;

    /// ρ_puff at ls_p = ws_p − x_s (puff-local space, world units).
    float density_local(const V3f &ls_p) const;

    /// Whether the displacement bound proves ρ = 0 at q = d²/r² in direction ns_p (unit): then
    /// f = |fBm| + a − q ≤ −10⁻⁴ and the clamp gives exactly 0.
    bool provably_empty(float q, const V3f &ns_p) const {
        return q >= thickness_ + bound_.bound(ns_p) + kEmptyMargin;
    }

    /// Margin of provably_empty over the bound, in units of the implicit function: far above
    /// float rounding of a + |fBm| − q (~10⁻⁷), so that the skipped points are exactly those the
    /// noise would have zeroed.
    static constexpr float kEmptyMargin = 1e-4f;

    /// rho[i] = density(ws_p[i]) for i < n ≤ kMaxBatch, bit for bit, with the fBm of all points
    /// that need it evaluated together on the SIMD unit (fbm_batch).
    void density_batch(const V3d *ws_p, size_t n, float *rho) const;

    /// Tabulates |fBm| over directions for density_mapped_batch, at DisplacementMap::resolution_for
    /// texels per face side or `max_resolution` where that is fewer (at least 16). Throws
    /// Cancelled when `cancel` is raised.
    void build_displacement_map(int max_resolution = std::numeric_limits<int>::max(), const Cancel &cancel = {});

    /// rho[i] += ρ_puff at world point (x, y, z)[i], i < n, with |fBm(u)| read from the
    /// displacement map (bilinear) instead of evaluated, in float throughout: for the light
    /// cache (DisplacementMap::add_mapped_density). build_displacement_map must have run.
    void add_density_mapped(const float *x, const float *y, const float *z, size_t n, float *rho) const;

    /// rho[k] += ρ_puff, read as add_density_mapped does, at ws_first + (k·ds)·dir, k < n: the
    /// point found in float from the puff-local ws_first − x_s (DisplacementMap::add_mapped_density_along).
    void add_density_mapped_along(const V3d &ws_first, const V3d &dir, double ds, size_t n, float *rho) const;

    /// Texels per face side that build_displacement_map takes by default
    /// (DisplacementMap::resolution_for).
    int displacement_map_resolution() const { return map_resolution_; }

    /// The displacement map (empty until build_displacement_map).
    const DisplacementMap &displacement_map() const { return map_; }

    /// Centre x_s, world space.
    const V3d &center() const { return center_; }
    /// Radius outside which ρ_puff = 0, world units: the scene format's bounding sphere, or the
    /// tighter one of the displacement bound.
    double bounding_radius() const { return bound_radius_; }
    /// c, the puff's colour.
    const Color &color() const { return color_; }

    const char *kind() const override { return "puff"; }
    std::string summary() const override;
    Sphere bounding_sphere() const override { return {center_, bound_radius_}; }
    Box bounds() const override;
    double max_density() const override { return max_density_; }
    /// (4π/3)·r³: the sphere of the puff's radius, about where its density lies.
    double support_volume() const override;
    double mass() const override { return max_density_ * support_volume(); }
    double finest_feature() const override { return finest_feature_; }
    /// Builds the displacement bound where it pays off for `samples` (bound_pays_off).
    void set_up(double samples, const Cancel &cancel) override;
    void add_sample_batch(const V3d *ws_p, size_t n, MediumSample *out) const override;
    void add_density_batch(const V3d *ws_p, size_t n, float *rho) const override;
    /// The bounding sphere's chord (the assignment's SphereIntersect).
    void intersect(const Ray &ray, double t_min, double t_max, std::vector<Interval> &out) const override;
    /// The displacement map at 1/coarsening of its resolution (at least 16 texels a side).
    void build_cache_tables(double coarsening, const Cancel &cancel) override;
    CacheTablesCost cache_tables_cost(double coarsening) const override;
    size_t cache_tables_bytes() const override { return map_.memory_bytes(); }
    /// add_density_mapped at the batch's floats.
    void add_cache_density(const PointBatch &p, float *rho) const override;
    /// add_density_mapped_along over the steps the bounding sphere holds.
    void add_cache_density_along(const Ray &ray, int64_t k0, double ds, size_t n, float *rho) const override;
    Sphere layout_sphere() const override { return {center_, radius_}; }
    Color layout_color() const override { return color_; }
    Phase phase() const override { return {puff_.anisotropy, puff_.anisotropy2, puff_.lobe_mix}; }
    bool emits() const override { return emits_; }

  private:
    // density_batch, and with f_out the implicit function f = |fBm| + a − d²/r² at each point
    // with density (for the blackbody's temperature).
    void density_batch(const V3d *ws_p, size_t n, float *rho, float *f_out) const;

    // fBm of n unit directions on the SIMD unit: fbm for still noise, fbm4 at this frame's w
    // for evolving noise (the same bits as the scalar code on every unit).
    void fbm_of_directions(const float *x, const float *y, const float *z, size_t n, float *out) const;

    PermutationTable perm_;
    FbmParams fbm_;
    Puff puff_;         // the description, for the bound (built later), emission and messages
    bool emits_;        // emission or a blackbody
    bool evolving_;     // evolve ≠ 0: fbm4 at (u, w_)
    float w_;           // the evolving noise's fourth coordinate at this frame
    int w_period_;      // its period in lattice cells, 0 for none
    FbmBatchTables batch_tables_;
    DisplacementMap map_;
    DisplacementBound bound_; // |fBm| ≤ bound_.bound(u); not built without noise
    int map_resolution_;
    V3d center_;
    Color color_;
    double bound_radius_;
    double radius_;         // r, world units
    double max_density_;    // the scene's density, in double as the plans read it
    double finest_feature_; // world units (light_cache_spacing's feature of this puff)
    float bound_radius2_; // bounding radius², world units²
    float inv_r2_;        // 1/r²
    float thickness_;     // a
    float density_;       // scale of ρ
    float inv_softness_;  // 1/softness
    float core2_;         // (d/r)² below which f ≥ softness for any fBm: ρ = density exactly
    float full_margin_;   // softness + kEmptyMargin: f above it saturates the ramp, ρ = density exactly
    std::array<float, 16> rest_{}; // per octave ℓ: a bound of |Σ_{j>ℓ} A^j·noise_j|, the octaves still to add
};

} // namespace pyroclast
