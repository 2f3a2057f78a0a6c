// The participating medium of a scene: the sum of its density sources, and where rays meet it.
#pragma once

#include "pyroclast/camera.h"
#include "pyroclast/density_source.h"
#include "pyroclast/sphere_bvh.h"

#include <functional>
#include <vector>

namespace pyroclast {

/// Where along a ray `length` of its (sorted, disjoint) intervals lies behind, the ray's
/// parameter: the point `length` into the medium, counting only the intervals (past the last
/// one's end by what is left over). For probes spread through a ray's medium.
double t_at_length(const std::vector<Interval> &intervals, double length);

/// The intervals' total length, world units: a ray's length in the medium.
double intervals_length(const std::vector<Interval> &intervals);

class Medium {
  public:
    /// Most points a batch call takes.
    static constexpr size_t kMaxBatch = DensitySource::kMaxBatch;

    /// The density samples a source with this bounding sphere will take (for its set_up).
    using SampleEstimate = std::function<double(const Sphere &)>;
    /// A SampleEstimate of none: no source builds what only pays off over many samples (for
    /// estimates and tests).
    static double no_samples(const Sphere &) { return 0; }

    /// The medium of `sources`, each set up (in parallel, oneTBB) for samples(its sphere)
    /// samples; with no estimate, for very many. Throws Cancelled when `cancel` is raised.
    explicit Medium(DensitySources sources, const SampleEstimate &samples = {}, const Cancel &cancel = {});
    /// The medium of the scene's sources (make_density_sources; throws SceneError for a bad
    /// volume file).
    explicit Medium(const Scene &scene, const SampleEstimate &samples = {}, const Cancel &cancel = {});

    /// ρ and ρc at ws_p (world space).
    MediumSample sample(const V3d &ws_p) const;

    /// out[i] = sample(ws_p[i]) for i < n ≤ kMaxBatch, bit for bit, each source sampled for all
    /// points at once (a puff's noise on the SIMD unit).
    void sample_batch(const V3d *ws_p, size_t n, MediumSample *out) const;

    /// A source whose bounding sphere, widened to safe_radius, a ray crosses: its index and the
    /// stretch [t0, t1] of the ray inside that sphere, world units along the ray.
    struct SourceHit {
        uint32_t source;
        double t0, t1;
    };

    /// sample_batch at points of one ray, ws_p[i] = ray.origin + s[i]·ray.dir with s
    /// increasing, i < n ≤ kMaxBatch, and the same floats: each source of `hits` (the ray's
    /// intersect_with_hits over every s[i]) is asked for the points of its stretch alone, so that a batch that passes
    /// many small spheres costs what they hold rather than what its box would meet.
    void sample_on_ray(const std::vector<SourceHit> &hits, const V3d *ws_p, const double *s, size_t n,
                       MediumSample *out) const;

    /// Whether some source emits light of its own (MediumSample::rho_e).
    bool emits() const { return emits_; }
    /// Whether some source scatters anisotropically (its phase is not P ≡ 1).
    bool anisotropic() const { return anisotropic_; }
    /// Whether every source has the same phase (uniform_phase()): then a sample's scattered
    /// colour is P(μ)·ρc, with no mixture to find.
    bool uniform_phase() const { return uniform_; }
    /// The phase every source has, where uniform_phase() (else the first source's).
    const Phase &phase() const { return phase_; }

    /// What sample_on_ray_phased finds towards direction j at the a-th point of a batch with
    /// density (in order): rows of `stride` entries, one a direction, [j·stride + a].
    struct PhaseTerms {
        double *P;      ///< where one source s has density: P_s(μ_aj)
        Color *scatter; ///< where several do: Σ_s ρ_s·c_s·P_s(μ_aj), their density-weighted mixture times ρc
        bool *mixed;    ///< [a]: whether several sources have density there
        size_t stride;  ///< entries per direction (at least the batch's count)
    };

    /// Fills mu[j·stride + a] for the `count` points idx[a] of a batch: the cosines between the
    /// direction towards light j and the ray's.
    using CosinesAt = std::function<void(const size_t *idx, size_t count, double *mu, size_t stride)>;

    /// sample_on_ray, and the sources' phases (scene format 5) towards each of `m` directions at
    /// the points with density, their cosines asked of `cosines` once a batch. ρ and ρc keep
    /// sample_on_ray's bits; the mixture is formed only where sources overlap.
    void sample_on_ray_phased(const std::vector<SourceHit> &hits, const V3d *ws_p, const double *s, size_t n,
                              MediumSample *out, size_t m, const CosinesAt &cosines, const PhaseTerms &terms) const;

    /// ρ alone at ws_p[i], as sample_batch computes it.
    void density_batch(const V3d *ws_p, size_t n, float *rho) const;

    /// rho_g[i] = Σ_s ρ_s·g_s at ws_p[i], i < n ≤ kMaxBatch, g_s the mean cosine of source s's
    /// phase: over ρ, the mean cosine of the density-weighted mixture of the phases there.
    void mean_cosine_batch(const V3d *ws_p, size_t n, float *rho_g) const;

    /// density_batch at points of one ray, as sample_on_ray takes them: the same floats.
    void density_on_ray(const std::vector<SourceHit> &hits, const V3d *ws_p, const double *s, size_t n, float *rho) const;

    /// Builds every source's light-cache tables (DensitySource::build_cache_tables), in
    /// parallel; `coarsening` per source (≥ 1), empty for 1 each. Throws Cancelled when
    /// `cancel` is raised.
    void build_cache_tables(const std::vector<double> &coarsening = {}, const Cancel &cancel = {});

    /// ρ at ws_p[i], i < n ≤ kMaxBatch, as the light cache reads it (a puff from its
    /// displacement map): within the tables' error of sample().
    void density_mapped_batch(const V3d *ws_p, size_t n, float *rho) const;

    /// density_mapped_batch at the n ≤ kMaxBatch points ray.origin + s_k·ray.dir,
    /// s_k = (k0 + k + ½)·ds (the midpoints of steps k0 … k0 + n − 1 of a march along the ray),
    /// as each source finds them (a puff in float from the first, puff-local: within float
    /// rounding of those points, about 10⁻⁷ world units); the sources near the segment are
    /// found once for all of its points.
    void density_mapped_along(const Ray &ray, int64_t k0, double ds, size_t n, float *rho) const;

    /// Bytes held by the sources' light-cache tables.
    size_t cache_tables_bytes() const;

    /// Appends to `out`, sorted and with overlaps merged, the parts of [t_min, t_max] where
    /// some source's intersect() says ρ may be > 0 (a puff's bounding sphere, the assignment's
    /// SphereIntersect; a volume's active leaves): ρ = 0 everywhere else on the ray.
    void intersect(const Ray &ray, double t_min, double t_max, std::vector<Interval> &out) const;

    /// intersect, and in order the sources whose widened bounding spheres the ray crosses, with
    /// their stretches (this thread's scratch list, valid until its next query of this kind),
    /// from one search of the hierarchy: those within [t_min, t_max + beyond], where a march's last
    /// sample may lie past the intervals' end. `widen` (world units) enlarges the spheres of
    /// the stretches further, for points found in float (density_mapped_on_ray).
    const std::vector<SourceHit> &intersect_with_hits(const Ray &ray, double t_min, double t_max,
                                                      std::vector<Interval> &out, double widen = 0,
                                                      double beyond = 0) const;

    /// intersect_with_hits for the one source `source`: its intervals and its hit alone, with no
    /// search of the hierarchy (a cache of that source's own density).
    const std::vector<SourceHit> &intersect_source(uint32_t source, const Ray &ray, double t_min, double t_max,
                                                   std::vector<Interval> &out, double widen = 0) const;

    /// density_mapped_along with the sources taken from `hits` (the ray's intersect_with_hits,
    /// widened by at least the points' float rounding, 10⁻⁶·max(1, |x|) for the farthest
    /// coordinate x on the ray): the same floats, from no search of its own.
    void density_mapped_on_ray(const std::vector<SourceHit> &hits, const Ray &ray, int64_t k0, double ds, size_t n,
                               float *rho) const;

    /// Σ over sources of the length of their intersect() intervals in [t_min, t_max], world
    /// units: divided by the length of intersect()'s merged intervals, how many sources a sample
    /// on the ray lies in, on average (what a sample costs).
    double source_chords(const Ray &ray, double t_min, double t_max) const;

    /// The length of intersect()'s intervals in [t_min, t_max], world units, at most `cap`:
    /// found a stretch of the ray at a time, from `cap` long and doubling, so that a ray into
    /// thousands of overlapping spheres stops searching once it has `cap` (within the rounding
    /// of the stretches' ends, about 10⁻¹⁶ of the length, of the whole ray's intervals summed).
    double length_within(const Ray &ray, double t_min, double t_max, double cap) const;

    /// The sources, in the order their densities add up.
    const DensitySources &sources() const { return sources_; }
    /// Their bounding spheres, world space, in the same order.
    const std::vector<Sphere> &spheres() const { return spheres_; }

    /// The sources whose bounding spheres, `pad` world units larger, the ray may meet within
    /// [t_min, t_max], in order (a superset; this thread's scratch list, valid until its next
    /// query of this kind).
    const std::vector<uint32_t> &sources_along(const Ray &ray, double t_min, double t_max, double pad = 0) const;

    /// The largest max_density() of the sources (0 for none).
    double max_density() const;
    /// The smallest finest_feature() of the sources, world units (∞ for none).
    double finest_feature() const;

  private:
    // Sorts out[first…] by start and merges the overlapping intervals.
    static void merge_intervals(std::vector<Interval> &out, size_t first);

    // The sources whose bounding spheres may meet the box [lo, hi], in order (this thread's
    // scratch list, valid until its next query).
    const std::vector<uint32_t> &sources_near(const V3d &lo, const V3d &hi) const;

    DensitySources sources_;
    std::vector<Sphere> spheres_; // bounding spheres, after set-up
    std::vector<double> safe_radius_; // safe_radius of each sphere
    SphereBvh bvh_; // over the bounding spheres
    Sphere bound_;  // around every bounding sphere (radius 0: none)
    std::vector<uint32_t> all_; // 0, 1, … n − 1: the answer for a scene of one leaf
    std::vector<Phase> phases_; // per source
    std::vector<PhaseEvaluator> evaluators_; // per source, for sample_on_ray_phased
    bool anisotropic_ = false;  // some phase is not isotropic
    bool emits_ = false;        // some source emits
    bool uniform_ = true;       // every phase is phase_
    Phase phase_;
};

} // namespace pyroclast
