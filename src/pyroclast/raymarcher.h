// The integral each pixel is (Tessendorf's volume-rendering notes, in the scene format's step
// form): emission–absorption (the assignment's RayMarch) and single scattering towards point
// lights with self-shadowing Q (RayMarchWithLights, EvaluateQ).
#pragma once

#include "pyroclast/light.h"
#include "pyroclast/light_cache.h"
#include "pyroclast/medium.h"
#include "pyroclast/multiple_scattering.h"
#include "pyroclast/sky.h"
#include "pyroclast/sky_cache.h"

#include <cstdint>
#include <memory>
#include <vector>

namespace pyroclast {

/// A ray stops once its transmittance T falls below this: what it would still gather is at most
/// T · (brightest c ⊙ F·Q)/κ, under 0.01% of a saturated pixel, well inside the format's 1%.
/// Shadow rays stop at the same Q.
inline constexpr double kMinTransmittance = 1e-4;

/// Where the light cache's rays disagree around a point, Q is marched this many cache spacings
/// towards the light before the cache is asked again (see RayMarcher::light_transmittance).
/// With the mapped density on the SIMD unit a sample costs less than a lookup: 8 spacings took
/// the demo 12% less time than 4 (2 and 3 were slower still), for a largest difference from
/// "exact" of 0.85% instead of 0.76% of the brightest value (rays a whole feature apart; with
/// them 0.8 apart, 6 and 10 spacings took the same time as 8).
inline constexpr double kNearMarchSpacings = 8.0;

/// Along a camera ray, Q is looked up in the light cache at samples this many cache spacings
/// apart at most (knots), and blended linearly between two that agree (see in_scatter_batch):
/// 0.8 of a feature (one spacing, kRaysPerFeature) kept the demo's largest difference from
/// "exact" at 0.76% of its brightest value where 1.15 of a feature gave 1.4%.
inline constexpr double kKnotSpacings = 1.0;

/// Two knots blend where their Q differ by at most this fraction of the agreement the cache's
/// rays are asked for there: the blend then errs by about half that difference, where the
/// cache's blend errs by a small part of its spread. 0.6 (0.03 of the demo's 0.05) kept the demo
/// within 0.82% of "exact"; 1.0 gave 0.92%.
inline constexpr double kKnotAgreement = 0.6;

/// What a camera ray may spend, per light, on taking the light cache's blend where its four rays
/// spread beyond the agreement: Σ T_i·(1 − ΔT_i)·δ_i over those samples, δ_i the spread (at
/// most the blend's error where Q lies between the four rays' values). It bounds what they add
/// to the pixel's error at this fraction of a fully lit opaque pixel, F·c/κ. Mostly it pays for
/// faint samples at the puffs' soft edges, whose rays spread most and weigh least. 0.002 took
/// 2.6% less CPU time than 0.001 on the demo, within 0.80% / 0.82% / 0.70% of "exact" at
/// Δs = 0.01 / 0.02 / 0.005 (0.78% / 0.82% / 0.65%).
inline constexpr double kLightCacheBudget = 2e-3;

/// Behind this camera transmittance a sample takes the last Q found along its ray instead of
/// asking the light cache or marching (shadows "cached", whatever the plan): what all such samples add is at most this
/// fraction of a fully lit opaque pixel (Σ (1 − ΔT_i)·T_i ≤ T), so their Q can be off by up to
/// 1 and the pixel by at most 0.2%. A quarter of a dense puff's samples lie there (from
/// T = 2·10⁻³ down to kMinTransmittance is 2.9 of the 9.2 units of optical depth a ray takes).
inline constexpr double kTailTransmittance = 2e-3;

/// What the camera resolves of `scene`'s medium `medium` and its densest free path, for the
/// multiple-scattering grid: a pixel's width (over √samples) at the nearest bounding sphere's
/// depth, world units, and 1/(κ·ρ_max).
ScatterFootprint scattering_footprint(const Scene &scene, const Medium &medium);

/// Work counters, summed over rays.
struct MarchStats {
    uint64_t camera_samples = 0; ///< density samples along camera rays
    uint64_t shadow_samples = 0; ///< density samples along shadow rays

    MarchStats &operator+=(const MarchStats &o) {
        camera_samples += o.camera_samples;
        shadow_samples += o.shadow_samples;
        return *this;
    }
};

/// What a camera ray gathers: L, and T_total, the transmittance at its end.
struct RaySample {
    Color L{0, 0, 0};
    double T = 1;
    /// Σ s_i·T_i·(1 − ΔT_i): each sample's distance along the ray, weighted by the opacity it
    /// adds; divided by 1 − T it is the ray's opacity-weighted mean distance.
    double s_alpha = 0;
};

class RayMarcher {
  public:
    /// The marcher of a valid scene. With lighting "lit" and shadows "cached" this builds the
    /// light cache, in parallel on the calling oneTBB arena. The set-up and every march after
    /// it throw Cancelled when `cancel` is raised (polled every batch of samples).
    explicit RayMarcher(const Scene &scene, const Cancel &cancel = {});
    RayMarcher(const RayMarcher &) = delete;
    RayMarcher &operator=(const RayMarcher &) = delete;

    /// Marches a camera ray from its origin with samples at s_i = (i + ζ)·Δs, i = 0, 1, …,
    /// skipping those outside every bounding sphere. zeta in [0, 1).
    RaySample march(const Ray &ray, double zeta, MarchStats &stats) const;

    /// Q(ws_x, ws_light) = exp(−κ ∫_0^D ρ(ws_x + N̂ s') ds') by the midpoint rule with samples at
    /// s' = (k + ½)·Δs', the last step clipped to end at D (the light). `mapped`: read the
    /// displacement from the puffs' maps (shadows "cached" only) instead of evaluating fBm.
    double light_transmittance(const V3d &ws_x, const V3d &ws_light, MarchStats &stats,
                               bool mapped = false) const;

    const Medium &medium() const { return medium_; }
    /// The light cache, or nullptr (emissive, shadows "exact", or every light cheaper marched).
    const LightCache *light_cache() const { return cache_.get(); }
    /// The sky's occlusion cache, or nullptr (no sky, emissive, or shadows "exact").
    const SkyCache *sky_cache() const { return sky_cache_.get(); }
    /// The grid of multiply scattered light, or nullptr (scattering "single", or emissive).
    const ScatteringGrid *scattering_grid() const { return scattering_.get(); }
    /// How the light cache was laid out per light, and its cost estimates (empty without one).
    const LightCachePlan &light_cache_plan() const { return plan_; }

  private:
    // Q towards lights_[light] at ws_x, a camera sample behind transmittance T_cam that adds
    // w = T_cam·(1 − ΔT) of its Q to its ray: from the light cache where it answers (paying
    // from the ray's `budget` towards that light where the cache's rays disagree), else marched.
    double light_transmittance(size_t light, const V3d &ws_x, double T_cam, double w, double &budget,
                               MarchStats &stats) const;

    // The same, given the light cache's answer at ws_x: `inside` whether it has one there, Q its
    // blend and `spread` the spread of its four rays (LightCache::transmittance).
    double from_cache(size_t light, const V3d &ws_x, bool inside, double Q, double spread, double T_cam, double w,
                      double &budget, MarchStats &stats) const;

    // Σ_l F_l·V_l·Q_l at each of the n samples with density, T_cam the camera transmittance
    // before each, dT its step's transmittance. Q_last[l]: the last Q found towards light l
    // along the ray (NaN: none), budget[l]: what is left of the ray's budget towards it; both
    // updated. With `phased` (anisotropic media: the terms of Medium::sample_on_ray_phased, or
    // P of the shared phase at every sample; phase_dirs_ directions, the lights' and then the sky
    // channels') a sample where sources overlap takes instead F_l·V_l·Q_l ⊙ scatter/ρ, its whole
    // scattered colour, and one with a single source F_l·V_l·Q_l·P_l.
    void in_scatter_batch(const V3d *ws_x, const MediumSample *m, const double *T_cam, const double *dT, size_t n,
                          double *Q_last, double *budget, Color *in_scatter, MarchStats &stats,
                          const Medium::PhaseTerms *phased = nullptr, const Color *sky_W = nullptr) const;

    // Adds the sky's S to in_scatter at the n samples lit[a] of ws_x: Σ_c W_c·Q̄_c with the
    // camera ray's channel weights sky_W (SkyQuadrature::weights), or with `phased` the
    // mixture Σ_c K_c·Q̄_c ⊙ scatter/ρ where sources overlap and Σ_c K_c·P_c·Q̄_c elsewhere.
    // Q̄_c from the sky cache, or marched.
    void sky_batch(const V3d *ws_x, const MediumSample *m, const size_t *lit, size_t n, Color *in_scatter,
                   MarchStats &stats, const Color *sky_W, const Medium::PhaseTerms *phased) const;

    // Builds scattering_ from the lights, the sky and the emission (scattering "multiple").
    void build_scattering(const Scene &scene);

    // The mean Q of each sky channel at ws_x, every direction's shadow ray marched.
    void marched_sky(const V3d &ws_x, float *Q, MarchStats &stats) const;

    // ∫ρ ds' over a hop: hop_steps_ midpoint steps of near_step_ along `shadow` from its origin,
    // with ρ read from the displacement maps (the light lies beyond the hop).
    double hop_depth(const Ray &shadow, MarchStats &stats) const;

    // Q towards lights_[light] at ws_x, every shadow step marched (the format's Δs').
    double marched_transmittance(size_t light, const V3d &ws_x, MarchStats &stats) const;

    // ∫ρ ds' from ws_x along the unit vector omega towards a light D away (∞: at infinity, the
    // march ending past the last bounding sphere) over at most max_steps midpoint steps of ds,
    // the last one clipped at a finite D.
    double optical_depth(const V3d &ws_x, const V3d &omega, double D, double ds, int64_t max_steps, bool mapped,
                         MarchStats &stats) const;
    // optical_depth's steps up to k_end through one stretch's `intervals` (and the sources `hits`
    // of an exact march), adding to tau from step `next` on; true once the way is opaque (then
    // `next` is one past the step that made it so).
    bool march_stretch(const Ray &shadow, double D, double ds, double inv_ds, int64_t k_last, int64_t k_end,
                       bool mapped, const std::vector<Medium::SourceHit> *hits, const std::vector<Interval> &intervals,
                       double &tau, int64_t &next, MarchStats &stats) const;

    Cancel cancel_;
    Medium medium_;
    Sphere bound_;                      // around every source's bounding sphere, world space
    std::vector<std::unique_ptr<LightSource>> lights_; // those that add light, in scene order
    LightCachePlan plan_;               // the cache's layout per light (empty without a cache)
    std::unique_ptr<LightCache> cache_; // after medium_, which it refers to
    std::unique_ptr<SkyQuadrature> sky_;    // lit with a sky that is not black
    std::unique_ptr<SkyCache> sky_cache_;   // its occlusion, with shadows "cached"
    std::vector<Color> sky_W_;              // its channels' weights for an isotropic phase
    std::unique_ptr<ScatteringGrid> scattering_; // scattering "multiple": what orders past the first add
    size_t phase_dirs_ = 0;                 // entries per sample of the phased arrays
    bool baked_phase_ = false;              // the sky cache holds the shared phase already
    double near_step_ = 0;              // the step of a march where the cache disagrees
    int64_t hop_steps_ = 1;             // its steps before the cache is asked again (kNearMarchSpacings)
    std::vector<double> agreement_;     // per light: the cache's agreement at a ray's front
    std::vector<double> budget_;        // per light: a camera ray's budget (kLightCacheBudget / F)
    size_t knot_stride_ = 1;            // camera samples with density per cached Q found
    bool tail_ = false;                 // shadows "cached": past kTailTransmittance a sample keeps its ray's last Q
    bool mixed_phases_ = false;         // lit, and the sources' phases differ: their mixture per sample
    bool uniform_phase_ = false;        // lit, and every source has the same anisotropic phase
    bool emits_ = false;                // some source emits (MediumSample::rho_e)
    PhaseEvaluator phase_{Phase{}};     // that phase
    double step_, shadow_step_, kappa_, inv_kappa_;
    bool lit_;
};

} // namespace pyroclast
