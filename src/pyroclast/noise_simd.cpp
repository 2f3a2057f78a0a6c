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

#include <vector>

HWY_BEFORE_NAMESPACE();
namespace pyroclast {
namespace HWY_NAMESPACE {
namespace hn = hwy::HWY_NAMESPACE;

template <class DF, class VF, class VI>
HWY_INLINE VF Grad(DF df, VI hash, VF x, VF y, VF z) {
    const hn::RebindToSigned<DF> di;
    const VI h = hn::And(hash, hn::Set(di, 15));
    const auto h_lt8 = hn::RebindMask(df, hn::Lt(h, hn::Set(di, 8)));
    const auto h_lt4 = hn::RebindMask(df, hn::Lt(h, hn::Set(di, 4)));
    const auto h_12_14 = hn::RebindMask(df, hn::Or(hn::Eq(h, hn::Set(di, 12)), hn::Eq(h, hn::Set(di, 14))));
    const VF u = hn::IfThenElse(h_lt8, x, y);
    const VF v = hn::IfThenElse(h_lt4, y, hn::IfThenElse(h_12_14, x, z));
    const auto bit1 = hn::RebindMask(df, hn::Eq(hn::And(h, hn::Set(di, 1)), hn::Zero(di)));
    const auto bit2 = hn::RebindMask(df, hn::Eq(hn::And(h, hn::Set(di, 2)), hn::Zero(di)));
    return hn::Add(hn::IfThenElse(bit1, u, hn::Neg(u)), hn::IfThenElse(bit2, v, hn::Neg(v)));
}

template <class DF, class VF> HWY_INLINE VF Fade(DF df, VF t) {
    // t·t·t·(t·(t·6 − 15) + 10), evaluated left to right as in the scalar code.
    const VF t3 = hn::Mul(hn::Mul(t, t), t);
    const VF inner = hn::Add(hn::Mul(t, hn::Sub(hn::Mul(t, hn::Set(df, 6.0f)), hn::Set(df, 15.0f))), hn::Set(df, 10.0f));
    return hn::Mul(t3, inner);
}

template <class VF> HWY_INLINE VF Lerp(VF t, VF a, VF b) { return hn::Add(a, hn::Mul(t, hn::Sub(b, a))); }

template <class DF, class VF> HWY_INLINE VF Perlin(DF df, const int32_t *HWY_RESTRICT p, VF x, VF y, VF z) {
    const hn::RebindToSigned<DF> di;
    const auto m255 = hn::Set(di, 255);
    const VF fx = hn::Floor(x), fy = hn::Floor(y), fz = hn::Floor(z);
    const auto X = hn::And(hn::ConvertTo(di, fx), m255);
    const auto Y = hn::And(hn::ConvertTo(di, fy), m255);
    const auto Z = hn::And(hn::ConvertTo(di, fz), m255);
    x = hn::Sub(x, fx);
    y = hn::Sub(y, fy);
    z = hn::Sub(z, fz);
    const VF u = Fade(df, x), v = Fade(df, y), w = Fade(df, z);
    const auto one_i = hn::Set(di, 1);
    const auto A = hn::Add(hn::GatherIndex(di, p, X), Y);
    const auto AA = hn::Add(hn::GatherIndex(di, p, A), Z);
    const auto AB = hn::Add(hn::GatherIndex(di, p, hn::Add(A, one_i)), Z);
    const auto B = hn::Add(hn::GatherIndex(di, p, hn::Add(X, one_i)), Y);
    const auto BA = hn::Add(hn::GatherIndex(di, p, B), Z);
    const auto BB = hn::Add(hn::GatherIndex(di, p, hn::Add(B, one_i)), Z);
    const VF one = hn::Set(df, 1.0f);
    const VF x1 = hn::Sub(x, one), y1 = hn::Sub(y, one), z1 = hn::Sub(z, one);
    auto g = [&](decltype(A) idx, VF gx, VF gy, VF gz) { return Grad(df, hn::GatherIndex(di, p, idx), gx, gy, gz); };
    return Lerp(w,
                Lerp(v, Lerp(u, g(AA, x, y, z), g(BA, x1, y, z)), Lerp(u, g(AB, x, y1, z), g(BB, x1, y1, z))),
                Lerp(v, Lerp(u, g(hn::Add(AA, one_i), x, y, z1), g(hn::Add(BA, one_i), x1, y, z1)),
                     Lerp(u, g(hn::Add(AB, one_i), x, y1, z1), g(hn::Add(BB, one_i), x1, y1, z1))));
}

void FbmBatch(const int32_t *HWY_RESTRICT perm, const float *HWY_RESTRICT weights, const float *HWY_RESTRICT freqs,
              int octaves, const float *HWY_RESTRICT xs, const float *HWY_RESTRICT ys, const float *HWY_RESTRICT zs,
              size_t n, float *HWY_RESTRICT out) {
    const hn::ScalableTag<float> df;
    const size_t N = hn::Lanes(df);
    auto fbm = [&](auto x, auto y, auto z) {
        auto sum = hn::Zero(df);
        for (int l = 0; l < octaves; ++l) {
            const auto freq = hn::Set(df, freqs[l]);
            sum = hn::Add(sum, hn::Mul(hn::Set(df, weights[l]), Perlin(df, perm, hn::Mul(x, freq), hn::Mul(y, freq),
                                                                        hn::Mul(z, freq))));
        }
        return sum;
    };
    size_t i = 0;
    for (; i + N <= n; i += N)
        hn::StoreU(fbm(hn::LoadU(df, xs + i), hn::LoadU(df, ys + i), hn::LoadU(df, zs + i)), df, out + i);
    if (i < n) {
        // The tail through a full vector of copies of the last point: same arithmetic per lane.
        constexpr size_t kMax = HWY_MAX_BYTES / sizeof(float);
        HWY_ALIGN float tx[kMax], ty[kMax], tz[kMax], to[kMax];
        for (size_t k = 0; k < N; ++k) {
            const size_t src = std::min(i + k, n - 1);
            tx[k] = xs[src];
            ty[k] = ys[src];
            tz[k] = zs[src];
        }
        hn::Store(fbm(hn::Load(df, tx), hn::Load(df, ty), hn::Load(df, tz)), df, to);
        for (size_t k = 0; i + k < n; ++k)
            out[i + k] = to[k];
    }
}

} // namespace HWY_NAMESPACE
} // namespace pyroclast
HWY_AFTER_NAMESPACE();

#if HWY_ONCE
namespace pyroclast {

HWY_EXPORT(FbmBatch);

FbmBatchTables::FbmBatchTables(const PermutationTable &p, const FbmParams &params) : octaves(params.octaves) {
    for (size_t i = 0; i < p.size(); ++i)
        perm[i] = p[i];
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
    HWY_DYNAMIC_DISPATCH(FbmBatch)(t.perm.data(), t.weights.data(), t.freqs.data(), t.octaves, x, y, z, n, out);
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
