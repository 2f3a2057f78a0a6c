// fBm over many points at once on the widest SIMD unit of the machine (Google Highway, run-time
// dispatch). Every lane does exactly the operations of the scalar fbm<float> in noise.h, in the
// same order, with no fused multiply-add, so every target gives the same bits.
#undef HWY_TARGET_INCLUDE
#define HWY_TARGET_INCLUDE "pyroclast/noise_simd.cpp"
// Every target the compiler can make, the scalar one included: the tests check each of them.
#ifndef HWY_COMPILE_ALL_ATTAINABLE
#define HWY_COMPILE_ALL_ATTAINABLE
#endif
#include <hwy/foreach_target.h> // IWYU pragma: keep
#include <hwy/highway.h>

#include "pyroclast/noise.h"
#include "pyroclast/simd-inl.h"

#include <cmath>
#include <vector>

HWY_BEFORE_NAMESPACE();
namespace pyroclast {
namespace HWY_NAMESPACE {
namespace hn = hwy::HWY_NAMESPACE;

// grad of noise.h for the hash h = (pr >> kShift) & 15: with bit tests instead of comparisons
// of h, and its sign flips as xors of h's bits 0 and 1 moved to the sign bit (what negation
// does), the same bits in fewer operations.
template <int kShift, class DF, class VF, class VI>
HWY_INLINE VF Grad(DF df, VI pr, VF x, VF y, VF z) {
    const hn::RebindToSigned<DF> di;
    const auto sign = hn::Set(di, hwy::LimitsMin<int32_t>());
    // u = h < 8 ? x : y; v = h < 4 ? y : (h is 12 or 14 ? x : z).
    const VF u = hn::IfThenElse(hn::RebindMask(df, hn::TestBit(pr, hn::Set(di, 8 << kShift))), y, x);
    const auto h_12_14 = hn::RebindMask(df, hn::Eq(hn::And(pr, hn::Set(di, 13 << kShift)), hn::Set(di, 12 << kShift)));
    const auto h_ge4 = hn::RebindMask(df, hn::Ne(hn::And(pr, hn::Set(di, 12 << kShift)), hn::Zero(di)));
    const VF v = hn::IfThenElse(h_ge4,
                                hn::IfThenElse(h_12_14, x, z), y);
    // (h & 1 ? −u : u) + (h & 2 ? −v : v); below the hash's byte lie other bits.
    auto su_bits = hn::ShiftLeft<31 - kShift>(pr);
    if constexpr (kShift > 0)
        su_bits = hn::And(su_bits, sign);
    const auto su = hn::BitCast(df, su_bits);
    const auto sv = hn::BitCast(df, hn::And(hn::ShiftLeft<30 - kShift>(pr), sign));
    return hn::Add(hn::Xor(u, su), hn::Xor(v, sv));
}

// The two entries of a pair of FbmBatchTables::pair: p[i] in its low byte, p[i + 1] above.
template <class VI> HWY_INLINE VI PairLow(VI pr) { return hn::And(pr, hn::Set(hn::DFromV<VI>(), 255)); }
template <class VI> HWY_INLINE VI PairHigh(VI pr) { return hn::ShiftRight<8>(pr); }

template <class DF, class VF> HWY_INLINE VF Fade(DF df, VF t) {
    // t·t·t·(t·(t·6 − 15) + 10), evaluated left to right as in the scalar code.
    const VF t3 = hn::Mul(hn::Mul(t, t), t);
    const VF inner = hn::Add(hn::Mul(t, hn::Sub(hn::Mul(t, hn::Set(df, 6.0f)), hn::Set(df, 15.0f))), hn::Set(df, 10.0f));
    return hn::Mul(t3, inner);
}

template <class VF> HWY_INLINE VF Lerp(VF t, VF a, VF b) { return hn::Add(a, hn::Mul(t, hn::Sub(b, a))); }

// The lattice cell of improved noise: integer corner (X, Y, Z) & 255, and (x, y, z) made the
// offsets from it, as the scalar code does.
template <class DF, class VF, class VI> HWY_INLINE void Cell(DF, VF &x, VF &y, VF &z, VI &X, VI &Y, VI &Z) {
    const hn::RebindToSigned<DF> di;
    const auto m255 = hn::Set(di, 255);
    const VF fx = hn::Floor(x), fy = hn::Floor(y), fz = hn::Floor(z);
    X = hn::And(hn::ConvertTo(di, fx), m255);
    Y = hn::And(hn::ConvertTo(di, fy), m255);
    Z = hn::And(hn::ConvertTo(di, fz), m255);
    x = hn::Sub(x, fx);
    y = hn::Sub(y, fy);
    z = hn::Sub(z, fz);
}

// Improved noise with p read in pairs: pair[i] holds p[i] in its low byte and p[i + 1] in the
// next, so the 14 lookups of a lattice cell take 7 gathers; Grad reads either byte's hash bits
// where they lie.
template <class DF, class VF> HWY_INLINE VF Perlin(DF df, const int32_t *HWY_RESTRICT pair, VF x, VF y, VF z) {
    const hn::RebindToSigned<DF> di;
    hn::Vec<decltype(di)> X, Y, Z;
    Cell(df, x, y, z, X, Y, Z);
    const VF u = Fade(df, x), v = Fade(df, y), w = Fade(df, z);
    const auto pX = hn::GatherIndex(di, pair, X);        // p[X], p[X + 1]
    const auto A = hn::Add(PairLow(pX), Y), B = hn::Add(PairHigh(pX), Y);
    const auto pA = hn::GatherIndex(di, pair, A);        // p[A], p[A + 1]
    const auto pB = hn::GatherIndex(di, pair, B);        // p[B], p[B + 1]
    const auto AA = hn::Add(PairLow(pA), Z), AB = hn::Add(PairHigh(pA), Z);
    const auto BA = hn::Add(PairLow(pB), Z), BB = hn::Add(PairHigh(pB), Z);
    const auto hAA = hn::GatherIndex(di, pair, AA), hBA = hn::GatherIndex(di, pair, BA);
    const auto hAB = hn::GatherIndex(di, pair, AB), hBB = hn::GatherIndex(di, pair, BB);
    const VF one = hn::Set(df, 1.0f);
    const VF x1 = hn::Sub(x, one), y1 = hn::Sub(y, one), z1 = hn::Sub(z, one);
    return Lerp(w,
                Lerp(v, Lerp(u, Grad<0>(df, hAA, x, y, z), Grad<0>(df, hBA, x1, y, z)),
                     Lerp(u, Grad<0>(df, hAB, x, y1, z), Grad<0>(df, hBB, x1, y1, z))),
                Lerp(v, Lerp(u, Grad<8>(df, hAA, x, y, z1), Grad<8>(df, hBA, x1, y, z1)),
                     Lerp(u, Grad<8>(df, hAB, x, y1, z1), Grad<8>(df, hBB, x1, y1, z1))));
}

template <class DF, class VF, class VI>
HWY_INLINE VF Grad4(DF df, VI hash, VF x, VF y, VF z, VF w) {
    const hn::RebindToSigned<DF> di;
    const VI h = hn::And(hash, hn::Set(di, 31));
    const VF a = hn::IfThenElse(hn::RebindMask(df, hn::Lt(h, hn::Set(di, 24))), x, y);
    const VF b = hn::IfThenElse(hn::RebindMask(df, hn::Lt(h, hn::Set(di, 16))), y, z);
    const VF c = hn::IfThenElse(hn::RebindMask(df, hn::Lt(h, hn::Set(di, 8))), z, w);
    const auto bit1 = hn::RebindMask(df, hn::Eq(hn::And(h, hn::Set(di, 1)), hn::Zero(di)));
    const auto bit2 = hn::RebindMask(df, hn::Eq(hn::And(h, hn::Set(di, 2)), hn::Zero(di)));
    const auto bit4 = hn::RebindMask(df, hn::Eq(hn::And(h, hn::Set(di, 4)), hn::Zero(di)));
    return hn::Add(hn::Add(hn::IfThenElse(bit1, a, hn::Neg(a)), hn::IfThenElse(bit2, b, hn::Neg(b))),
                   hn::IfThenElse(bit4, c, hn::Neg(c)));
}

// perlin4<float> of noise.h for lanes that share one w: its lattice cells W0, W1 (already
// wrapped), its fraction wf and fade(wf) come in as vectors of one value. p is read in pairs
// (see Perlin): the hash chain of the 8 corners takes 7 gathers, and their w layers 8 more
// where W1 = W0 + 1 (`w_adjacent`), 16 where the period wraps W1 to 0.
template <class DF, class VF, class VI>
HWY_INLINE VF Perlin4(DF df, const int32_t *HWY_RESTRICT perm, const int32_t *HWY_RESTRICT pair, VF x, VF y, VF z,
                      VI W0, VI W1, bool w_adjacent, VF wf, VF t) {
    const hn::RebindToSigned<DF> di;
    hn::Vec<decltype(di)> X, Y, Z;
    Cell(df, x, y, z, X, Y, Z);
    const VF u = Fade(df, x), v = Fade(df, y), s = Fade(df, z);
    const VF one = hn::Set(df, 1.0f);
    const VF wf1 = hn::Sub(wf, one);
    // h(i, j, k) = p[p[p[X + i] + Y + j] + Z + k]: pairs over i, then j, then k.
    const VI pX = hn::GatherIndex(di, pair, X);
    const VI pA[2] = {hn::GatherIndex(di, pair, hn::Add(PairLow(pX), Y)),
                      hn::GatherIndex(di, pair, hn::Add(PairHigh(pX), Y))};
    VI pB[2][2];
    for (int i = 0; i < 2; ++i) {
        pB[i][0] = hn::GatherIndex(di, pair, hn::Add(PairLow(pA[i]), Z));
        pB[i][1] = hn::GatherIndex(di, pair, hn::Add(PairHigh(pA[i]), Z));
    }
    auto corner = [&](int i, int j, int k) {
        const VI h = k ? PairHigh(pB[i][j]) : PairLow(pB[i][j]);
        VI g0, g1;
        if (w_adjacent) {
            const VI pw = hn::GatherIndex(di, pair, hn::Add(h, W0));
            g0 = pw;
            g1 = PairHigh(pw);
        } else {
            g0 = hn::GatherIndex(di, perm, hn::Add(h, W0));
            g1 = hn::GatherIndex(di, perm, hn::Add(h, W1));
        }
        const VF cx = i ? hn::Sub(x, one) : x, cy = j ? hn::Sub(y, one) : y, cz = k ? hn::Sub(z, one) : z;
        // Grad4 keeps the low 5 bits: the low byte of a pair needs no mask.
        return Lerp(t, Grad4(df, g0, cx, cy, cz, wf), Grad4(df, g1, cx, cy, cz, wf1));
    };
    return Lerp(s,
                Lerp(v, Lerp(u, corner(0, 0, 0), corner(1, 0, 0)), Lerp(u, corner(0, 1, 0), corner(1, 1, 0))),
                Lerp(v, Lerp(u, corner(0, 0, 1), corner(1, 0, 1)), Lerp(u, corner(0, 1, 1), corner(1, 1, 1))));
}

// The lattice of an evolving noise's w, as perlin4 finds it: one for every lane and octave.
template <class DF> struct WLattice {
    hn::Vec<hn::RebindToSigned<DF>> W0, W1;
    bool adjacent; // W1 = W0 + 1 in the table: one gather reads both layers
    hn::Vec<DF> wf, t; // w's fraction and its fade

    WLattice(DF df, float w, int w_period) {
        const hn::RebindToSigned<DF> di;
        const float fw = std::floor(w);
        int w0 = static_cast<int>(fw), w1 = w0 + 1;
        if (w_period > 0) {
            w0 = ((w0 % w_period) + w_period) % w_period;
            w1 = (w0 + 1) % w_period;
        }
        W0 = hn::Set(di, w0 & 255);
        W1 = hn::Set(di, w1 & 255);
        adjacent = (w1 & 255) == (w0 & 255) + 1;
        wf = hn::Sub(hn::Set(df, w), hn::Set(df, fw));
        t = Fade(df, wf);
    }
};

// Octave ℓ's term of fbm4<float>: weight·perlin4(u·freq, w).
template <class DF, class VF>
HWY_INLINE VF Octave4(DF df, const int32_t *HWY_RESTRICT perm, const int32_t *HWY_RESTRICT pair, const WLattice<DF> &w,
                      float weight, float freq, VF x, VF y, VF z) {
    const VF f = hn::Set(df, freq);
    return hn::Mul(hn::Set(df, weight),
                   Perlin4(df, perm, pair, hn::Mul(x, f), hn::Mul(y, f), hn::Mul(z, f), w.W0, w.W1, w.adjacent, w.wf, w.t));
}

// Octave ℓ's term of fbm<float>: weight·perlin(u·freq).
template <class DF, class VF>
HWY_INLINE VF Octave(DF df, const int32_t *HWY_RESTRICT pair, float weight, float freq, VF x, VF y, VF z) {
    const VF f = hn::Set(df, freq);
    return hn::Mul(hn::Set(df, weight), Perlin(df, pair, hn::Mul(x, f), hn::Mul(y, f), hn::Mul(z, f)));
}

void Fbm4Batch(const int32_t *HWY_RESTRICT perm, const int32_t *HWY_RESTRICT pair, const float *HWY_RESTRICT weights,
               const float *HWY_RESTRICT freqs, int octaves, float w, int w_period, const float *HWY_RESTRICT xs, const float *HWY_RESTRICT ys,
               const float *HWY_RESTRICT zs, size_t n, float *HWY_RESTRICT out) {
    const hn::ScalableTag<float> df;
    const WLattice<hn::ScalableTag<float>> lattice(df, w, w_period);
    auto fbm = [&](auto x, auto y, auto z) {
        auto sum = hn::Zero(df);
        for (int l = 0; l < octaves; ++l)
            sum = hn::Add(sum, Octave4(df, perm, pair, lattice, weights[l], freqs[l], x, y, z));
        return sum;
    };
    ForEachVector(df, xs, ys, zs, n, out, fbm);
}

void Fbm4OctaveBatch(const int32_t *HWY_RESTRICT perm, const int32_t *HWY_RESTRICT pair, float weight, float freq, float w,
                     int w_period, const float *HWY_RESTRICT xs, const float *HWY_RESTRICT ys, const float *HWY_RESTRICT zs,
                     size_t n, float *HWY_RESTRICT sum) {
    const hn::ScalableTag<float> df;
    const WLattice<hn::ScalableTag<float>> lattice(df, w, w_period);
    ForEachVector<true>(df, xs, ys, zs, n, sum,
                        [&](auto x, auto y, auto z) { return Octave4(df, perm, pair, lattice, weight, freq, x, y, z); });
}

void FbmBatch(const int32_t *HWY_RESTRICT pair, const float *HWY_RESTRICT weights, const float *HWY_RESTRICT freqs,
              int octaves, const float *HWY_RESTRICT xs, const float *HWY_RESTRICT ys, const float *HWY_RESTRICT zs,
              size_t n, float *HWY_RESTRICT out) {
    const hn::ScalableTag<float> df;
    auto fbm = [&](auto x, auto y, auto z) {
        auto sum = hn::Zero(df);
        for (int l = 0; l < octaves; ++l)
            sum = hn::Add(sum, Octave(df, pair, weights[l], freqs[l], x, y, z));
        return sum;
    };
    ForEachVector(df, xs, ys, zs, n, out, fbm);
}

void FbmOctaveBatch(const int32_t *HWY_RESTRICT pair, float weight, float freq, const float *HWY_RESTRICT xs,
                    const float *HWY_RESTRICT ys, const float *HWY_RESTRICT zs, size_t n, float *HWY_RESTRICT sum) {
    const hn::ScalableTag<float> df;
    ForEachVector<true>(df, xs, ys, zs, n, sum, [&](auto x, auto y, auto z) { return Octave(df, pair, weight, freq, x, y, z); });
}

} // namespace HWY_NAMESPACE
} // namespace pyroclast
HWY_AFTER_NAMESPACE();

#if HWY_ONCE
namespace pyroclast {

HWY_EXPORT(FbmBatch);
HWY_EXPORT(Fbm4Batch);
HWY_EXPORT(FbmOctaveBatch);
HWY_EXPORT(Fbm4OctaveBatch);

FbmBatchTables::FbmBatchTables(const PermutationTable &p, const FbmParams &params) : octaves(params.octaves) {
    for (size_t i = 0; i < p.size(); ++i) {
        perm[i] = p[i];
        pair[i] = p[i] | (i + 1 < p.size() ? p[i + 1] << 8 : 0);
    }
    // The same repeated products in float as fbm<float>, so that both see the same weights.
    const float A = static_cast<float>(params.amplitude), f = static_cast<float>(params.frequency);
    float weight = 1, freq = f;
    for (int l = 0; l < params.octaves; ++l) {
        weights[size_t(l)] = weight;
        freqs[size_t(l)] = freq;
        weight *= A;
        freq *= f;
    }
}

void fbm_batch(const FbmBatchTables &t, const float *x, const float *y, const float *z, size_t n, float *out) {
    HWY_DYNAMIC_DISPATCH(FbmBatch)(t.pair.data(), t.weights.data(), t.freqs.data(), t.octaves, x, y, z, n, out);
}

void fbm4_batch(const FbmBatchTables &t, float w, int w_period, const float *x, const float *y, const float *z, size_t n,
                float *out) {
    HWY_DYNAMIC_DISPATCH(Fbm4Batch)(t.perm.data(), t.pair.data(), t.weights.data(), t.freqs.data(), t.octaves, w, w_period, x, y, z, n,
                                    out);
}

void fbm_octave_batch(const FbmBatchTables &t, int octave, const float *x, const float *y, const float *z, size_t n,
                      float *sum) {
    HWY_DYNAMIC_DISPATCH(FbmOctaveBatch)(t.pair.data(), t.weights[size_t(octave)], t.freqs[size_t(octave)], x, y, z, n, sum);
}

void fbm4_octave_batch(const FbmBatchTables &t, int octave, float w, int w_period, const float *x, const float *y,
                       const float *z, size_t n, float *sum) {
    HWY_DYNAMIC_DISPATCH(Fbm4OctaveBatch)(t.perm.data(), t.pair.data(), t.weights[size_t(octave)], t.freqs[size_t(octave)], w,
                                          w_period, x, y, z, n, sum);
}

std::vector<int64_t> simd_targets() { return hwy::SupportedAndGeneratedTargets(); }

void force_simd_target(int64_t target) { hwy::SetSupportedTargetsForTest(target); }

const char *simd_target_name(int64_t target) { return hwy::TargetName(target); }

const char *simd_target() {
    // Targets come best first: the one dynamic dispatch takes.
    const std::vector<int64_t> targets = simd_targets();
    return targets.empty() ? "none" : hwy::TargetName(targets.front());
}

} // namespace pyroclast
#endif
