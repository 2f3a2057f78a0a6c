// Ken Perlin's improved noise (2002) and the fBm of the scene format.
#pragma once

#include <array>
#include <cmath>
#include <cstdint>
#include <vector>

namespace pyroclast {

/// The doubled permutation table of improved noise: p[256 + i] = p[i].
using PermutationTable = std::array<uint8_t, 512>;

/// Perlin's reference table for seed 0; for seed s > 0, that table shuffled by std::mt19937(s)
/// exactly as the scene format says (a fixed Fisher–Yates with `rng() % (i + 1)`).
PermutationTable make_permutation(uint32_t seed);

namespace detail {

template <typename Real> inline Real fade(Real t) { return t * t * t * (t * (t * Real(6) - Real(15)) + Real(10)); }

template <typename Real> inline Real lerp(Real t, Real a, Real b) { return a + t * (b - a); }

// The reference gradient function: 12 edge directions of a cube, 4 of them repeated.
template <typename Real> inline Real grad(int hash, Real x, Real y, Real z) {
    const int h = hash & 15;
    const Real u = h < 8 ? x : y;
    const Real v = h < 4 ? y : (h == 12 || h == 14 ? x : z);
    return ((h & 1) == 0 ? u : -u) + ((h & 2) == 0 ? v : -v);
}

// 4D gradients: the 32 edge midpoints of a tesseract, (0, ±1, ±1, ±1) and permutations.
template <typename Real> inline Real grad4(int hash, Real x, Real y, Real z, Real w) {
    const int h = hash & 31;
    const Real a = h < 24 ? x : y, b = h < 16 ? y : z, c = h < 8 ? z : w;
    return ((h & 1) == 0 ? a : -a) + ((h & 2) == 0 ? b : -b) + ((h & 4) == 0 ? c : -c);
}

} // namespace detail

/// Improved noise in four dimensions, the fourth (w) time: the same fade, lattice hashing and
/// lerps as perlin() with a fourth hash level. With w_period > 0 the lattice wraps in w every
/// w_period cells, so the noise is periodic in w: a loop. |perlin4| < kPerlin4Bound.
template <typename Real> Real perlin4(const PermutationTable &p, Real x, Real y, Real z, Real w, int w_period) {
    using namespace detail;
    const Real fx = std::floor(x), fy = std::floor(y), fz = std::floor(z), fw = std::floor(w);
    const int X = static_cast<int>(fx) & 255, Y = static_cast<int>(fy) & 255, Z = static_cast<int>(fz) & 255;
    int W0 = static_cast<int>(fw), W1 = W0 + 1;
    if (w_period > 0) {
        W0 = ((W0 % w_period) + w_period) % w_period;
        W1 = (W0 + 1) % w_period;
    }
    W0 &= 255;
    W1 &= 255;
    x -= fx;
    y -= fy;
    z -= fz;
    w -= fw;
    const Real u = fade(x), v = fade(y), s = fade(z), t = fade(w);
    const Real one = Real(1);
    // Corner (i, j, k) of the cube, then its two w layers.
    auto corner = [&](int i, int j, int k, Real cw) {
        const int h = p[p[p[X + i] + Y + j] + Z + k];
        const Real cx = x - Real(i), cy = y - Real(j), cz = z - Real(k);
        return lerp(cw, grad4(p[h + W0], cx, cy, cz, w), grad4(p[h + W1], cx, cy, cz, w - one));
    };
    return lerp(s,
                lerp(v, lerp(u, corner(0, 0, 0, t), corner(1, 0, 0, t)), lerp(u, corner(0, 1, 0, t), corner(1, 1, 0, t))),
                lerp(v, lerp(u, corner(0, 0, 1, t), corner(1, 0, 1, t)), lerp(u, corner(0, 1, 1, t), corner(1, 1, 1, t))));
}

/// Improved noise at ns_p (noise space), with the corner order and lerps of the reference
/// implementation and no rescaling: |Perlin| < 1.04.
template <typename Real> Real perlin(const PermutationTable &p, Real x, Real y, Real z) {
    using namespace detail;
    const Real fx = std::floor(x), fy = std::floor(y), fz = std::floor(z);
    const int X = static_cast<int>(fx) & 255, Y = static_cast<int>(fy) & 255, Z = static_cast<int>(fz) & 255;
    x -= fx;
    y -= fy;
    z -= fz;
    const Real u = fade(x), v = fade(y), w = fade(z);
    const int A = p[X] + Y, AA = p[A] + Z, AB = p[A + 1] + Z;
    const int B = p[X + 1] + Y, BA = p[B] + Z, BB = p[B + 1] + Z;
    const Real one = Real(1);
    return lerp(w,
                lerp(v, lerp(u, grad(p[AA], x, y, z), grad(p[BA], x - one, y, z)),
                     lerp(u, grad(p[AB], x, y - one, z), grad(p[BB], x - one, y - one, z))),
                lerp(v, lerp(u, grad(p[AA + 1], x, y, z - one), grad(p[BA + 1], x - one, y, z - one)),
                     lerp(u, grad(p[AB + 1], x, y - one, z - one), grad(p[BB + 1], x - one, y - one, z - one))));
}

/// Parameters of fBm(u) = Σ_{ℓ=1..L} A^(ℓ−1) · Perlin(u · f^ℓ).
struct FbmParams {
    double amplitude = 0.55; ///< A, the gain between octaves
    double frequency = 1.7;  ///< f, the lacunarity; the first octave already has frequency f
    int octaves = 6;         ///< L; 0 gives fBm = 0
};

/// fBm at ns_p, summing octaves from ℓ = 1 in order. The per-octave weights A^(ℓ−1) and
/// frequencies f^ℓ are computed by repeated multiplication in Real, so every caller agrees.
template <typename Real> Real fbm(const PermutationTable &p, const FbmParams &params, Real x, Real y, Real z) {
    const Real A = static_cast<Real>(params.amplitude), f = static_cast<Real>(params.frequency);
    Real sum = 0, weight = 1, freq = f;
    for (int l = 1; l <= params.octaves; ++l) {
        sum += weight * perlin(p, x * freq, y * freq, z * freq);
        weight *= A;
        freq *= f;
    }
    return sum;
}

/// What fbm_batch needs of a puff's noise: its permutation widened for SIMD gathers, and the
/// octaves' weights A^(ℓ−1) and frequencies f^ℓ, as fbm<float> computes them.
struct FbmBatchTables {
    FbmBatchTables(const PermutationTable &p, const FbmParams &params);

    std::array<int32_t, 512> perm{};
    /// pair[i] = p[i] | p[i + 1] << 8 (p[512] read as 0): improved noise reads p at i and i + 1
    /// together (the two corners of a lattice edge), so one gather of pair serves both.
    std::array<int32_t, 512> pair{};
    std::array<float, 16> weights{};
    std::array<float, 16> freqs{};
    int octaves = 0;
};

/// out[i] = fbm<float>(x[i], y[i], z[i]) for i < n, bit for bit, on the widest SIMD unit of this
/// machine (chosen at run time). Every unit gives the same bits: each lane does the scalar
/// code's operations in the scalar code's order, without fused multiply-add.
void fbm_batch(const FbmBatchTables &tables, const float *x, const float *y, const float *z, size_t n, float *out);

/// out[i] = fbm4<float>(x[i], y[i], z[i], w, w_period) for i < n, bit for bit, every point at the
/// same w (one frame of one puff), on the widest SIMD unit, as fbm_batch.
void fbm4_batch(const FbmBatchTables &tables, float w, int w_period, const float *x, const float *y, const float *z,
                size_t n, float *out);

/// sum[i] += octave `octave`'s term of fbm_batch at (x, y, z)[i] (weight·perlin(u·freq), octave 0
/// the first), i < n: the terms added octave by octave from sum = 0 give fbm_batch's bits, so
/// that points whose remaining octaves cannot matter may stop early.
void fbm_octave_batch(const FbmBatchTables &tables, int octave, const float *x, const float *y, const float *z, size_t n,
                      float *sum);

/// The same for fbm4_batch at (w, w_period).
void fbm4_octave_batch(const FbmBatchTables &tables, int octave, float w, int w_period, const float *x, const float *y,
                       const float *z, size_t n, float *sum);

/// The SIMD unit fbm_batch runs on ("AVX3", "AVX2", "SSE4", "EMU128", …).
const char *simd_target();

/// The SIMD units this build has code for and this machine runs, best first (Highway targets).
std::vector<int64_t> simd_targets();

/// Restricts fbm_batch to `target`, one of simd_targets(); 0 restores the best. For tests, and
/// for checking that machines of a farm agree.
void force_simd_target(int64_t target);

/// The name of one of simd_targets().
const char *simd_target_name(int64_t target);

/// Upper bound of |Perlin|, B in the scene format (the true maximum is about 1.036).
inline constexpr double kPerlinBound = 1.04;

/// Upper bound of |perlin4|, the evolving noise: the largest value found by hill-climbing from
/// 3·10⁷ random points over three permutations is 1.4004; 1.5 keeps a margin. (The gradients'
/// three unit components bound it by 3, far too loose for bounding spheres.)
inline constexpr double kPerlin4Bound = 1.5;

/// fBm of the evolving noise at (ns_p, w): Σ_ℓ A^(ℓ−1)·perlin4(u·f^ℓ, w), every octave at the
/// same w (so a loop of w_period cells loops every octave), weights and frequencies as fbm().
template <typename Real>
Real fbm4(const PermutationTable &p, const FbmParams &params, Real x, Real y, Real z, Real w, int w_period) {
    const Real A = static_cast<Real>(params.amplitude), f = static_cast<Real>(params.frequency);
    Real sum = 0, weight = 1, freq = f;
    for (int l = 1; l <= params.octaves; ++l) {
        sum += weight * perlin4(p, x * freq, y * freq, z * freq, w, w_period);
        weight *= A;
        freq *= f;
    }
    return sum;
}

/// Σ_ℓ |A|^(ℓ−1) · B: an upper bound of |fBm| for any point.
double fbm_bound(const FbmParams &params, double noise_bound = kPerlinBound);

} // namespace pyroclast
