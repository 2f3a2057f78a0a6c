// PhaseEvaluator::batch on the widest SIMD unit (Google Highway, run-time dispatch): a vector of
// cosines at a time, each lane doing the scalar operator()'s double operations in its order, with
// no fused multiply-add and IEEE square roots and divisions, so that every target gives its bits.
#undef HWY_TARGET_INCLUDE
#define HWY_TARGET_INCLUDE "pyroclast/phase_simd.cpp"
#ifndef HWY_COMPILE_ALL_ATTAINABLE
#define HWY_COMPILE_ALL_ATTAINABLE
#endif
#include <hwy/foreach_target.h> // IWYU pragma: keep
#include <hwy/highway.h>

#include "pyroclast/phase.h"

#include <algorithm>

HWY_BEFORE_NAMESPACE();
namespace pyroclast {
namespace HWY_NAMESPACE {
namespace hn = hwy::HWY_NAMESPACE;

// One lobe, weight·k / (d·√d) with d = a − b·μ: Henyey–Greenstein times its weight.
template <class D, class V> HWY_INLINE V Lobe(D d, const double *l, V mu) {
    const V x = hn::Sub(hn::Set(d, l[1]), hn::Mul(hn::Set(d, l[2]), mu));
    return hn::Div(hn::Set(d, l[3] * l[0]), hn::Mul(x, hn::Sqrt(x)));
}

// The two lobes' sum where each has weight (`lobes`: k, a, b, weight twice).
template <class D, class V> HWY_INLINE V Phase(D d, const double *lobes, V mu) {
    V p = lobes[3] != 0 ? Lobe(d, lobes, mu) : hn::Zero(d);
    if (lobes[7] != 0)
        p = hn::Add(p, Lobe(d, lobes + 4, mu));
    return p;
}

void PhaseBatch(const double *HWY_RESTRICT lobes, const double *HWY_RESTRICT mu, size_t n, double *HWY_RESTRICT P) {
    const hn::ScalableTag<double> d;
    const size_t N = hn::Lanes(d);
    size_t i = 0;
    for (; i + N <= n; i += N)
        hn::StoreU(Phase(d, lobes, hn::LoadU(d, mu + i)), d, P + i);
    if (i < n) {
        // The tail through a full vector padded with its last cosine (every lane valid).
        constexpr size_t kMax = HWY_MAX_BYTES / sizeof(double);
        HWY_ALIGN double t[kMax];
        for (size_t k = 0; k < N; ++k)
            t[k] = mu[std::min(i + k, n - 1)];
        hn::Store(Phase(d, lobes, hn::Load(d, t)), d, t);
        std::copy(t, t + (n - i), P + i);
    }
}

} // namespace HWY_NAMESPACE
} // namespace pyroclast
HWY_AFTER_NAMESPACE();

#if HWY_ONCE
namespace pyroclast {

HWY_EXPORT(PhaseBatch);

void PhaseEvaluator::batch(const double *mu, size_t n, double *P) const {
    const double lobes[8] = {lobes_[0].k, lobes_[0].a, lobes_[0].b, lobes_[0].weight,
                             lobes_[1].k, lobes_[1].a, lobes_[1].b, lobes_[1].weight};
    HWY_DYNAMIC_DISPATCH(PhaseBatch)(lobes, mu, n, P);
}

} // namespace pyroclast
#endif
