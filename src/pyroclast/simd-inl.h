// What the SIMD kernels share (noise_simd.cpp, displacement_map_simd.cpp), compiled once per
// Highway target: include it after <hwy/highway.h> in a file that foreach_target.h re-includes.
// The toggling guard is Highway's convention for per-target headers.
#if defined(PYROCLAST_SIMD_INL_H_) == defined(HWY_TARGET_TOGGLE)
#ifdef PYROCLAST_SIMD_INL_H_
#undef PYROCLAST_SIMD_INL_H_
#else
#define PYROCLAST_SIMD_INL_H_
#endif

#include <hwy/highway.h>

#include <algorithm>
#include <cstddef>

HWY_BEFORE_NAMESPACE();
namespace pyroclast {
namespace HWY_NAMESPACE {
namespace hn = hwy::HWY_NAMESPACE;

/// out[i] = kernel(x[i], y[i], z[i]) for i < n (out[i] += … with kAdd), a vector at a time; the
/// tail through a full vector of copies of the last point, so that every lane does the same
/// arithmetic (and the same bits come out whatever the batch's length).
template <bool kAdd = false, class DF, class Kernel>
HWY_INLINE void ForEachVector(DF df, const float *HWY_RESTRICT xs, const float *HWY_RESTRICT ys,
                              const float *HWY_RESTRICT zs, size_t n, float *HWY_RESTRICT out, const Kernel &kernel) {
    const size_t N = hn::Lanes(df);
    size_t i = 0;
    for (; i + N <= n; i += N) {
        auto v = kernel(hn::LoadU(df, xs + i), hn::LoadU(df, ys + i), hn::LoadU(df, zs + i));
        if constexpr (kAdd)
            v = hn::Add(hn::LoadU(df, out + i), v);
        hn::StoreU(v, df, out + i);
    }
    if (i < n) {
        constexpr size_t kMax = HWY_MAX_BYTES / sizeof(float);
        HWY_ALIGN float tx[kMax], ty[kMax], tz[kMax], to[kMax];
        for (size_t k = 0; k < N; ++k) {
            const size_t src = std::min(i + k, n - 1);
            tx[k] = xs[src];
            ty[k] = ys[src];
            tz[k] = zs[src];
        }
        hn::Store(kernel(hn::Load(df, tx), hn::Load(df, ty), hn::Load(df, tz)), df, to);
        for (size_t k = 0; i + k < n; ++k)
            out[i + k] = kAdd ? out[i + k] + to[k] : to[k];
    }
}

} // namespace HWY_NAMESPACE
} // namespace pyroclast
HWY_AFTER_NAMESPACE();

#endif // per-target guard
