// The participating medium of a scene: the sum of its puffs and volumes, and where rays meet it.
#pragma once

#include "pyroclast/camera.h"
#include "pyroclast/puff.h"
#include "pyroclast/sphere_bvh.h"
#include "pyroclast/volume_grid.h"

#include <memory>

#include <vector>

namespace pyroclast {

/// A segment [t0, t1] of a ray's parameter, in world units along the ray.
struct Interval {
    double t0, t1;
};

/// Density and colour at a point: ρ = Σ ρ_i and ρc = Σ ρ_i · c_i over puffs and volumes.
struct MediumSample {
    float rho = 0;
    Color rho_c{0, 0, 0};

    /// c(x), the density-weighted mean colour (0 where ρ = 0).
    Color color() const { return rho > 0 ? rho_c / rho : Color(0, 0, 0); }
};

class Medium {
  public:
    /// The puffs, and the volumes' grids read from their files (throws SceneError for a bad
    /// file, see VolumeGrid). `bounded[i]` says whether puff i tabulates its displacement bound
    /// (PuffDensity; the same densities, bit for bit, for a set-up cost that pays off only for
    /// a puff with many samples); empty: every puff does. Puffs are set up in parallel (oneTBB).
    explicit Medium(const std::vector<Puff> &puffs, const std::vector<Volume> &volumes = {},
                    const std::vector<bool> &bounded = {});

    /// ρ and ρc at ws_p (world space).
    MediumSample sample(const V3d &ws_p) const;

    /// out[i] = sample(ws_p[i]) for i < n ≤ PuffDensity::kMaxBatch, bit for bit, each puff's
    /// noise evaluated for all points at once on the SIMD unit.
    void sample_batch(const V3d *ws_p, size_t n, MediumSample *out) const;

    /// sample_batch at points that lie in order along one ray (each coordinate monotone, as the
    /// samples (i + ζ)·Δs of a camera ray are): the same samples, the puffs near them found
    /// from the first and the last point alone.
    void sample_along(const V3d *ws_p, size_t n, MediumSample *out) const;

    /// ρ alone at ws_p[i], as sample_batch computes it.
    void density_batch(const V3d *ws_p, size_t n, float *rho) const;

    /// Tabulates every puff's displacement over directions, for density_mapped_batch, in
    /// parallel; with `coarsening` (per puff, ≥ 1), that many times coarser than its noise
    /// needs: what a light cache whose rays lie that many times farther apart can resolve.
    void build_displacement_maps(const std::vector<double> &coarsening = {});

    /// ρ at ws_p[i], i < n ≤ PuffDensity::kMaxBatch, from the puffs' displacement maps: within
    /// their tabulation error of sample(), for the light cache (volumes are sampled as ever).
    void density_mapped_batch(const V3d *ws_p, size_t n, float *rho) const;

    /// density_mapped_batch at the n ≤ PuffDensity::kMaxBatch points ray.origin + s_k·ray.dir,
    /// s_k = (k0 + k + ½)·ds (the midpoints of steps k0 … k0 + n − 1 of a march along the ray),
    /// each point found in float from the first, puff-local (within float rounding of those
    /// points: about 10⁻⁷ world units), on the SIMD unit's lanes; the points of one segment need
    /// no search for the puffs they are near.
    void density_mapped_along(const Ray &ray, int64_t k0, double ds, size_t n, float *rho) const;

    /// Bytes held by the displacement maps.
    size_t displacement_map_bytes() const;

    /// Appends to `out`, sorted and with overlaps merged, the parts of [t_min, t_max] where the
    /// ray is inside some puff's bounding sphere (the assignment's SphereIntersect) or crosses a
    /// volume's active leaves: ρ = 0 everywhere else on the ray.
    void intersect(const Ray &ray, double t_min, double t_max, std::vector<Interval> &out) const;

    /// Σ over puffs of the length of [t_min, t_max] inside each one's bounding sphere, world
    /// units: divided by the length of intersect()'s intervals, how many puffs a sample on the
    /// ray lies in, on average (what a sample costs).
    double puff_chords(const Ray &ray, double t_min, double t_max) const;

    const std::vector<PuffDensity> &puffs() const { return puffs_; }
    const std::vector<std::shared_ptr<const VolumeGrid>> &volumes() const { return volumes_; }

  private:
    // The puffs whose bounding spheres may meet the box [lo, hi], in order (this thread's
    // scratch list, valid until its next query).
    const std::vector<uint32_t> &puffs_near(const V3d &lo, const V3d &hi) const;
    // The puffs whose bounding spheres the ray may meet within [t_min, t_max], likewise.
    const std::vector<uint32_t> &puffs_along(const Ray &ray, double t_min, double t_max) const;

    std::vector<PuffDensity> puffs_;
    SphereBvh bvh_; // over the puffs' bounding spheres
    std::vector<uint32_t> all_; // 0, 1, … n − 1: the answer for a scene of one leaf
    std::vector<std::shared_ptr<const VolumeGrid>> volumes_; // shared: read-only once loaded
};

} // namespace pyroclast
