// The sky of scene format 5 as a quadrature: S(x) = ∫ K(ω)·Q(x, ω)·P(ω·n̂) dω/4π over the
// sphere becomes a mean over fixed directions, grouped into channels whose mean Q a sample
// reads (from the sky cache, or marched). docs/sky.md has the error budget.
#pragma once

#include "pyroclast/phase.h"
#include "pyroclast/scene.h"

#include <cstdint>
#include <vector>

namespace pyroclast {

/// Directions of the sky's quadrature per hemisphere: equal-area spherical Fibonacci points
/// (none on the horizon, where K jumps). Against a 40 000-direction reference, the sky-lit
/// image of a homogeneous ball (optical radius 2 to 32) was off by 1.2% of its brightest value
/// at 64, 0.48% at 128 (docs/sky.md).
inline constexpr int kSkyDirectionsPerHemisphere = 128;

/// Channels per hemisphere of the sky cache where the phase is anisotropic: each the mean Q of
/// the directions nearest its centre, weighted per camera ray by the sum of P over its
/// directions (which misses how P and Q vary together inside a channel: docs/sky.md).
inline constexpr int kSkyChannelsPerHemisphere = 32;

/// What a quadrature of the sky reads at a point: one mean Q per channel.
struct SkyChannel {
    V3d omega{0, 1, 0}; ///< the mean of its directions, unit, world space (towards the sky)
    Color K{0, 0, 0};   ///< the sky's colour there times the channel's share n_c/N of the directions
};

class SkyQuadrature {
  public:
    /// The quadrature of `sky` with `per_hemisphere` channels above the horizon and as many
    /// below (1 where the phase is isotropic; kSkyDirectionsPerHemisphere: one per direction).
    SkyQuadrature(const SkySettings &sky, int per_hemisphere);

    /// The directions ω_i, unit, world space, each weighing 1/N.
    const std::vector<V3d> &directions() const { return directions_; }
    /// The channel of each direction.
    const std::vector<uint32_t> &channel_of() const { return channel_of_; }
    /// The channels.
    const std::vector<SkyChannel> &channels() const { return channels_; }
    /// How many directions channel c holds.
    size_t members(size_t c) const { return members_[c].size(); }

    /// Per channel c, the weight W_c = K_c·(1/n_c)·Σ_{i∈c} P(ω_i·n̂) of its mean Q for a camera
    /// ray along the unit n̂ (so that S = Σ_c W_c·Q̄_c), P the phase `phase` (nullptr: P ≡ 1).
    void weights(const V3d &n_hat, const PhaseEvaluator *phase, Color *W) const;

  private:
    std::vector<V3d> directions_;
    std::vector<uint32_t> channel_of_;
    std::vector<SkyChannel> channels_;
    std::vector<std::vector<uint32_t>> members_; // per channel, its directions
};

} // namespace pyroclast
