// The light cache's lookup on the widest SIMD unit (Google Highway, run-time dispatch): a
// vector of points at a time, each lane doing the same float operations in the same order and
// no fused multiply-add, so that every target gives the same bits.
#undef HWY_TARGET_INCLUDE
#define HWY_TARGET_INCLUDE "pyroclast/light_cache_simd.cpp"
#ifndef HWY_COMPILE_ALL_ATTAINABLE
#define HWY_COMPILE_ALL_ATTAINABLE
#endif
#include <hwy/foreach_target.h> // IWYU pragma: keep
#include <hwy/highway.h>

#include "pyroclast/light_cache.h"

#include <algorithm>

HWY_BEFORE_NAMESPACE();
namespace pyroclast {
namespace HWY_NAMESPACE {
namespace hn = hwy::HWY_NAMESPACE;

// Q from one cached ray, `ray` its index, at `steps` (past k_base, in steps of Δs'): linear
// between the ray's step ends, constant before its first and after its last.
template <class DF, class VF, class VI>
HWY_INLINE VF RayQ(DF df, const FrustumTable &f, VI ray, VF steps) {
    const hn::RebindToSigned<DF> di;
    const hn::RebindToUnsigned<DF> du;
    const VI at = hn::Add(hn::Add(ray, ray), ray); // three int32 per span
    const VI offset = hn::GatherIndex(di, f.spans, at);
    const VI k0 = hn::GatherIndex(di, f.spans, hn::Add(at, hn::Set(di, 1)));
    const VI count = hn::GatherIndex(di, f.spans, hn::Add(at, hn::Set(di, 2)));
    const VF last = hn::ConvertTo(df, hn::Sub(count, hn::Set(di, 1)));
    const VF m = hn::Min(hn::Max(hn::Sub(steps, hn::ConvertTo(df, k0)), hn::Zero(df)), last);
    const VI a = hn::ConvertTo(di, m); // m ≥ 0: truncation is the floor
    // Entries a and a + 1 in one 32-bit word (little-endian: a in the low half); at a span's
    // end the weight of a + 1 is 0.
    const VI byte = hn::Add(hn::Add(offset, a), hn::Add(offset, a));
    const auto word = hn::BitCast(du, hn::GatherOffset(di, reinterpret_cast<const int32_t *>(f.Q), byte));
    const VF v0 = hn::ConvertTo(df, hn::BitCast(di, hn::And(word, hn::Set(du, 0xFFFFu))));
    const VF v1 = hn::ConvertTo(df, hn::BitCast(di, hn::ShiftRight<16>(word)));
    const VF w = hn::Sub(m, hn::ConvertTo(df, a));
    return hn::Mul(hn::Add(v0, hn::Mul(w, hn::Sub(v1, v0))), hn::Set(df, f.unit));
}

// Q and the spread of the four rays around points (px, py, pz), offsets from the frustum's
// origin: ShadowFrustum::transmittance in float.
template <class DF, class VF>
HWY_INLINE void Lookup(DF df, const FrustumTable &f, VF px, VF py, VF pz, VF &Q, VF &spread) {
    const hn::RebindToSigned<DF> di;
    auto dot = [&](const float *a) {
        return hn::Add(hn::Add(hn::Mul(px, hn::Set(df, a[0])), hn::Mul(py, hn::Set(df, a[1]))),
                       hn::Mul(pz, hn::Set(df, a[2])));
    };
    const VF pa = dot(f.axis), u = dot(f.e1), v = dot(f.e2);
    const VF z = hn::Add(hn::Set(df, f.dist), pa);
    // At the light itself or behind it there is no way through the medium: Q = 1 (κτ = 0).
    const auto ahead = hn::Gt(z, hn::Zero(df));
    const VF zz = hn::IfThenElse(ahead, z, hn::Set(df, 1.0f));
    // Steps from k_base at the point's distance from the light (or its plane), as lambdas: a
    // sizeless SIMD vector cannot be declared before it is assigned.
    const VF steps = [&] {
        if (f.ortho) // parallel rays: the distance past the origin's is pa
            return hn::Add(hn::Mul(pa, hn::Set(df, f.inv_ds)), hn::Set(df, f.steps0));
        // The distance from the light past the origin's, t − dist = pa + (u² + v²)/(t + z): small
        // numbers, free of the cancellation of t − dist in float whatever dist.
        const VF w2 = hn::Add(hn::Mul(u, u), hn::Mul(v, v));
        const VF t = hn::Sqrt(hn::Add(hn::Mul(zz, zz), w2));
        const VF t_rel = hn::Add(pa, hn::Div(w2, hn::Add(t, zz)));
        return hn::Add(hn::Mul(t_rel, hn::Set(df, f.inv_ds)), hn::Set(df, f.steps0));
    }();
    // Window coordinates in rays, 0 … n − 1 (a fixed scale for parallel rays), and the cell's corner ray.
    const VF zs = f.ortho ? hn::Set(df, f.scale) : hn::Div(hn::Set(df, f.scale), zz);
    const VF lo = hn::Zero(df), hi = hn::Set(df, f.last), edge = hn::Set(df, f.offset);
    const VF fu = hn::Min(hn::Max(hn::Add(hn::Mul(u, zs), edge), lo), hi);
    const VF fv = hn::Min(hn::Max(hn::Add(hn::Mul(v, zs), edge), lo), hi);
    const auto cell_max = hn::Set(di, f.n - 2);
    const auto i = hn::Min(hn::ConvertTo(di, fu), cell_max), j = hn::Min(hn::ConvertTo(di, fv), cell_max);
    const VF wu = hn::Sub(fu, hn::ConvertTo(df, i)), wv = hn::Sub(fv, hn::ConvertTo(df, j));
    const auto vn = hn::Set(di, f.n);
    const auto r = hn::Add(hn::Mul(j, vn), i);
    const VF q00 = RayQ(df, f, r, steps);
    const VF q10 = RayQ(df, f, hn::Add(r, hn::Set(di, 1)), steps);
    const VF q01 = RayQ(df, f, hn::Add(r, vn), steps);
    const VF q11 = RayQ(df, f, hn::Add(hn::Add(r, vn), hn::Set(di, 1)), steps);
    const VF top = hn::Max(hn::Max(q00, q10), hn::Max(q01, q11));
    const VF bottom = hn::Min(hn::Min(q00, q10), hn::Min(q01, q11));
    spread = hn::IfThenElseZero(ahead, hn::Sub(top, bottom));
    const VF one = hn::Set(df, 1.0f);
    const VF nu = hn::Sub(one, wu);
    const VF blend = hn::Add(hn::Mul(hn::Sub(one, wv), hn::Add(hn::Mul(nu, q00), hn::Mul(wu, q10))),
                             hn::Mul(wv, hn::Add(hn::Mul(nu, q01), hn::Mul(wu, q11))));
    Q = hn::IfThenElse(ahead, blend, hn::Set(df, f.outside));
}

size_t FrustumLookupBatch(const FrustumTable &f, const float *HWY_RESTRICT xs, const float *HWY_RESTRICT ys,
                          const float *HWY_RESTRICT zs, size_t count, float *HWY_RESTRICT Q,
                          float *HWY_RESTRICT spread) {
    const hn::ScalableTag<float> df;
    const size_t N = hn::Lanes(df);
    // A vector costs about as much as a quarter of its lanes looked up one by one: fewer are
    // left to the caller.
    if (4 * count < N)
        return 0;
    size_t i = 0;
    for (; i + N <= count; i += N) {
        hn::Vec<decltype(df)> q, s;
        Lookup(df, f, hn::LoadU(df, xs + i), hn::LoadU(df, ys + i), hn::LoadU(df, zs + i), q, s);
        hn::StoreU(q, df, Q + i);
        hn::StoreU(s, df, spread + i);
    }
    if (4 * (count - i) >= N) {
        // The tail through a full vector of copies of the last point (every lane valid).
        constexpr size_t kMax = HWY_MAX_BYTES / sizeof(float);
        HWY_ALIGN float tx[kMax], ty[kMax], tz[kMax], tq[kMax], ts[kMax];
        for (size_t k = 0; k < N; ++k) {
            const size_t src = std::min(i + k, count - 1);
            tx[k] = xs[src];
            ty[k] = ys[src];
            tz[k] = zs[src];
        }
        hn::Vec<decltype(df)> q, s;
        Lookup(df, f, hn::Load(df, tx), hn::Load(df, ty), hn::Load(df, tz), q, s);
        hn::Store(q, df, tq);
        hn::Store(s, df, ts);
        for (size_t k = 0; i + k < count; ++k) {
            Q[i + k] = tq[k];
            spread[i + k] = ts[k];
        }
        i = count;
    }
    return i;
}

} // namespace HWY_NAMESPACE
} // namespace pyroclast
HWY_AFTER_NAMESPACE();

#if HWY_ONCE
namespace pyroclast {

HWY_EXPORT(FrustumLookupBatch);

size_t frustum_lookup_batch(const FrustumTable &table, const float *os_x, const float *os_y, const float *os_z,
                            size_t count, float *Q, float *spread) {
    return HWY_DYNAMIC_DISPATCH(FrustumLookupBatch)(table, os_x, os_y, os_z, count, Q, spread);
}

} // namespace pyroclast
#endif
