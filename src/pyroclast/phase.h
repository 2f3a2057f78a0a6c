// Phase functions (scene format 5, "Phase"): how much of the light arriving along ω_l a puff
// scatters towards the camera, as a function of μ = ω_l · n̂ (n̂ the camera ray's direction).
#pragma once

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
};

} // namespace pyroclast
