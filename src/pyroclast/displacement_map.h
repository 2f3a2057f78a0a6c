// A puff's displacement |fBm(u)| tabulated over directions: the noise of a pyroclastic puff
// depends on the direction from its centre alone, so one cube map holds all of it.
#pragma once

#include "pyroclast/noise.h"
#include "pyroclast/scene.h"

#include <cmath>
#include <cstdint>
#include <functional>
#include <limits>
#include <vector>

namespace pyroclast {

/// The axis (0, 1, 2) a direction u points along most: x where |x| ≥ |y| and |x| ≥ |z|, else y
/// where |y| ≥ |z|, else z.
template <class V> int major_axis(const V &u) {
    const auto ax = std::abs(u.x), ay = std::abs(u.y), az = std::abs(u.z);
    return ax >= ay && ax >= az ? 0 : (ay >= az ? 1 : 2);
}

/// The cube-map face a direction u points to: 0…5 for +x, −x, +y, −y, +z, −z.
template <class V> int cube_face(const V &u) {
    const int axis = major_axis(u);
    return 2 * axis + (u[axis] < 0 ? 1 : 0);
}

/// What a puff's density needs besides its displacement map, in float, puff-local units as in
/// PuffDensity (centre x_s world space).
struct MappedPuff {
    float cx, cy, cz;      // x_s
    float bound_r2;        // bounding radius², world units²
    float inv_r2;          // 1/r²
    float core2;           // d²/r² at or below which ρ = density
    float thickness;       // a
    float density;         // scale of ρ
    float inv_softness;    // 1/softness
    bool has_noise;        // octaves > 0
};

/// fBm(u) on a cube map of n×n texels per face (gnomonic: a face's texel centres are evenly
/// spaced in tangent coordinates; 16-bit fixed point), each face with a one-texel border so that bilinear lookups
/// never cross faces. Used where its error, about 0.2% of the noise's amplitude at the default
/// resolution (second order in the texel size), is far inside what is asked of the result: the light cache.
class DisplacementMap {
  public:
    DisplacementMap() = default;

    /// fBm of n directions (unit x, y, z): out[i].
    using BatchFbm = std::function<void(const float *x, const float *y, const float *z, size_t n, float *out)>;

    /// Tabulates fbm<float> of `perm` and `params` at n×n texels per face, in parallel.
    DisplacementMap(const PermutationTable &perm, const FbmParams &params, int n);

    /// Tabulates `fbm` (any function of the direction: the evolving noise at one time) at n×n
    /// texels per face, in parallel.
    DisplacementMap(const BatchFbm &fbm, int n);

    /// |fBm(u)| for a direction u (any length > 0): fBm bilinear between texel centres, then |·|.
    float lookup(const V3f &u) const;

    /// out[k] = lookup((x[k], y[k], z[k])) for k < count, bit for bit, on the widest SIMD unit.
    void lookup_batch(const float *x, const float *y, const float *z, size_t count, float *out) const;

    /// rho[k] += ρ of `puff` at world point (x, y, z)[k], k < count, with |fBm| from this map:
    /// l = p − x_s in float, q = |l|²/r², ρ = 0 where |l|² ≥ bound_r2, density where q ≤ core2,
    /// else density·clamp((lookup(l) + a − q)/softness, 0, 1) (l = +z at the centre). On the
    /// widest SIMD unit, the same bits on every one.
    void add_mapped_density(const MappedPuff &puff, const float *x, const float *y, const float *z, size_t count,
                            float *rho) const;

    /// rho[k] += ρ of `puff` at the puff-local point l = l0 + (k·ds)·dir, k < count, in float
    /// (k·ds, then each coordinate, without fused multiply-add): add_mapped_density at those l
    /// with the puff's centre at 0, bit for bit, for the points of one ray found in the lanes.
    void add_mapped_density_along(const MappedPuff &puff, const float l0[3], const float dir[3], float ds,
                                  size_t count, float *rho) const;

    /// Texels per face side.
    int resolution() const { return n_; }
    /// Bytes held.
    size_t memory_bytes() const { return texels_.size() * sizeof(uint16_t) + block_max_.size() * sizeof(float); }

    /// The resolution that puts 8 texels across one period of the finest octave that moves the
    /// boundary by a tenth of the edge ramp, between 16 and 1024.
    static int resolution_for(const Puff &puff);

    /// Texels per side of a block of the map whose largest |fBm| is kept (block_max).
    static constexpr int kBlock = 8;

  private:
    int n_ = 0;
    std::vector<uint16_t> texels_; // 6 faces of (n + 2)² texels: fBm = lo_ + texel·scale_
    float lo_ = 0, scale_ = 0;
    // Per face, blocks of kBlock² texels (block (bi, bj) starts at texel (bi, bj)·kBlock): the
    // largest |decoded texel| over the block and the next texel on each side, so over every
    // texel a bilinear lookup whose lower corner lies in the block reads.
    std::vector<float> block_max_;
    int blocks_ = 0; // blocks per face side
};

/// An upper bound of |fBm(u)| over directions: a cube map of cells, each holding the largest
/// |fBm| sampled on a grid over the cell plus the most the noise can rise between samples
/// (its Lipschitz constant times the farthest a direction of the cell lies from a sample). Where
/// d²/r² ≥ a + bound(u), a puff's density is exactly zero and the noise need not be evaluated;
/// the largest bound gives a radius, usually far inside the format's bounding sphere, outside
/// which the puff is empty.
class DisplacementBound {
  public:
    DisplacementBound() = default;

    /// Samples `fbm` on a (cells·4 + 1)² grid per face; `lipschitz` bounds |fBm(u) − fBm(v)|/|u − v|.
    DisplacementBound(const DisplacementMap::BatchFbm &fbm, double lipschitz, int cells = kCells);

    /// Cells per face side by default: with fewer the Lipschitz margin outgrows the noise
    /// (at 8 cells it is larger than the default puff's whole |fBm|) and the bound proves nothing.
    static constexpr int kCells = 64;

    /// fBm evaluations that building a bound of `cells` per face side takes: 6·(4·cells + 1)².
    static constexpr double build_samples(int cells = kCells) { return 6.0 * (4.0 * cells + 1) * (4.0 * cells + 1); }

    /// An upper bound of |fBm(u)| for a direction u (any length > 0); +∞ when not built.
    float bound(const V3f &u) const;
    /// out[k] = bound((x[k], y[k], z[k])) for k < count, bit for bit, on the widest SIMD unit.
    void bound_batch(const float *x, const float *y, const float *z, size_t count, float *out) const;
    /// The largest bound over all directions; +∞ when not built.
    float max_bound() const { return max_; }
    /// Whether it was built.
    bool built() const { return n_ > 0; }

  private:
    int n_ = 0; // cells per face side
    float max_ = std::numeric_limits<float>::infinity();
    std::vector<float> cells_; // 6 faces of n² cells
};

/// Largest |∇Perlin| (3D improved noise), and of perlin4 in x, y, z, with a margin: hill-climbing
/// from 6·10⁶ random points over three permutations found 3.54 and 4.08.
inline constexpr double kPerlinGradientBound = 4.5;
inline constexpr double kPerlin4GradientBound = 5.0;

/// The Lipschitz constant of a puff's fBm over unit directions: Σ_ℓ |A|^(ℓ−1)·f^ℓ·G.
double fbm_lipschitz(const Puff &puff);

/// The frequency f^ℓ of the finest octave of a puff's fBm whose amplitude |A|^(ℓ−1)·B moves
/// the boundary by at least a tenth of the edge ramp (`softness`); 0 when no octave does.
double finest_noise_frequency(const Puff &puff);

} // namespace pyroclast
