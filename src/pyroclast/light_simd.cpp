// The cosines a phase is asked at along a camera ray towards a light at a point, on the widest
// SIMD unit (Google Highway, run-time dispatch), each lane with the same double operations and
// no fused multiply-add, so that every target gives the same bits.
#undef HWY_TARGET_INCLUDE
#define HWY_TARGET_INCLUDE "pyroclast/light_simd.cpp"
#ifndef HWY_COMPILE_ALL_ATTAINABLE
#define HWY_COMPILE_ALL_ATTAINABLE
#endif
#include <hwy/foreach_target.h> // IWYU pragma: keep
#include <hwy/highway.h>

#include "pyroclast/light.h"

#include <algorithm>

HWY_BEFORE_NAMESPACE();
namespace pyroclast {
namespace HWY_NAMESPACE {
namespace hn = hwy::HWY_NAMESPACE;

// With w = L − o split along the unit n̂ into b = w·n̂ and the rest, |w − b·n̂|² = p², the way
// from x = o + s·n̂ to the light is (b − s)·n̂ plus that rest, so μ = ω_l·n̂ = (b − s)/√((b − s)² + p²):
// no cancellation however far the light. At the light itself ω_l is (0, 0, 1), as at() has it.
void CosinesAlong(const V3d &ws_light, const V3d &ws_o, const V3d &ws_dir, const double *HWY_RESTRICT s, size_t n,
                  double *HWY_RESTRICT mu) {
    const V3d w = ws_light - ws_o;
    const double b = w.dot(ws_dir);
    const V3d rest = w - b * ws_dir;
    const double p2 = rest.dot(rest);
    auto scalar = [&](double si) {
        const double t = b - si, d2 = t * t + p2;
        return d2 > 0 ? t / std::sqrt(d2) : ws_dir.z;
    };
    const hn::ScalableTag<double> d;
    const size_t N = hn::Lanes(d);
    const auto vb = hn::Set(d, b), vp2 = hn::Set(d, p2);
    size_t i = 0;
    for (; i + N <= n; i += N) {
        const auto t = hn::Sub(vb, hn::LoadU(d, s + i));
        const auto d2 = hn::Add(hn::Mul(t, t), vp2);
        hn::StoreU(hn::Div(t, hn::Sqrt(d2)), d, mu + i);
        if (!hn::AllFalse(d, hn::Le(d2, hn::Zero(d))))
            for (size_t k = 0; k < N; ++k)
                mu[i + k] = scalar(s[i + k]);
    }
    for (; i < n; ++i)
        mu[i] = scalar(s[i]);
}

} // namespace HWY_NAMESPACE
} // namespace pyroclast
HWY_AFTER_NAMESPACE();

#if HWY_ONCE
namespace pyroclast {

HWY_EXPORT(CosinesAlong);

void cosines_along_toward(const V3d &ws_light, const V3d &ws_o, const V3d &ws_dir, const double *s, size_t n,
                          double *mu) {
    HWY_DYNAMIC_DISPATCH(CosinesAlong)(ws_light, ws_o, ws_dir, s, n, mu);
}

} // namespace pyroclast
#endif
