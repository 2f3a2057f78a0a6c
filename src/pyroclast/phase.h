// Phase functions (scene format 5, "Phase"): how much of the light arriving along ω_l a puff
// scatters towards the camera, as a function of μ = ω_l · n̂ (n̂ the camera ray's direction).
#pragma once

#include <cmath>
#include <cstddef>

namespace pyroclast {

/// Henyey–Greenstein's phase function times 4π: HG(μ; g) = (1 − g²) / (1 + g² − 2gμ)^{3/2}, so
/// that HG ≡ 1 at g = 0 and its mean over the sphere is 1 for every g in (−1, 1). μ = 1 is
/// forward scattering (the light shines through the point straight at the camera).
double henyey_greenstein(double mu, double g);

/// A puff's phase: two Henyey–Greenstein lobes, P(μ) = (1 − w)·HG(μ; g₁) + w·HG(μ; g₂), with
/// g₁ = `anisotropy`, g₂ = `anisotropy2` in (−1, 1) and w = `lobe_mix` in [0, 1]. The default
/// is isotropic: P ≡ 1, every earlier scene's single scattering.
struct Phase {
    double g1 = 0; ///< anisotropy of the first lobe
    double g2 = 0; ///< anisotropy of the second lobe
    double w = 0;  ///< weight of the second lobe

    /// P(μ), a mean of 1 over the sphere.
    double operator()(double mu) const;
    /// Whether P ≡ 1 (both lobes isotropic, or the only weighted one), so that callers may skip it.
    bool isotropic() const;
    /// The mean cosine ∫ μ·P(μ) dω/4π = (1 − w)·g₁ + w·g₂ (each lobe's is its g).
    double mean_cosine() const { return (1 - w) * g1 + w * g2; }
    /// The second Legendre moment ∫ P₂(μ)·P(μ) dω/4π, P₂ = (3μ² − 1)/2: (1 − w)·g₁² + w·g₂²
    /// (each lobe's is its g²).
    double second_moment() const { return (1 - w) * g1 * g1 + w * g2 * g2; }
};

/// A Phase for the march's inner loop: its lobes' constants found once and P(μ) inlined, the
/// same value as Phase::operator() up to the rounding of (1 + g²) and 2g (~10⁻¹⁶ relative).
class PhaseEvaluator {
  public:
    explicit PhaseEvaluator(const Phase &p)
        : lobes_{{1 - p.g1 * p.g1, 1 + p.g1 * p.g1, 2 * p.g1, 1 - p.w}, {1 - p.g2 * p.g2, 1 + p.g2 * p.g2, 2 * p.g2, p.w}} {}

    /// P(μ).
    double operator()(double mu) const { return lobe(lobes_[0], mu) + (lobes_[1].weight != 0 ? lobe(lobes_[1], mu) : 0.0); }
    /// P[i] = P(mu[i]) for i < n, the same doubles, a SIMD vector of cosines at a time.
    void batch(const double *mu, size_t n, double *P) const;

  private:
    struct Lobe {
        double k, a, b, weight; // weight·(1 − g²) / (1 + g² − 2gμ)^{3/2} = weight·k/(a − bμ)^{3/2}
    };
    static double lobe(const Lobe &l, double mu) {
        if (l.weight == 0)
            return 0;
        const double d = l.a - l.b * mu;
        return l.weight * l.k / (d * std::sqrt(d));
    }
    Lobe lobes_[2];
};

} // namespace pyroclast
