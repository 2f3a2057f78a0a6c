#include "pyroclast/sky.h"

#include <algorithm>
#include <cmath>

namespace pyroclast {

namespace {

// n equal-area points on the upper hemisphere (ω_y > 0): heights (i + ½)/n, uniform in y as the
// area is (Archimedes), turned by the golden angle (spherical Fibonacci).
std::vector<V3d> fibonacci_hemisphere(int n) {
    const double golden = M_PI * (3 - std::sqrt(5.0));
    std::vector<V3d> out;
    for (int i = 0; i < n; ++i) {
        const double y = (i + 0.5) / n, r = std::sqrt(1 - y * y), phi = golden * (i + 0.5);
        out.emplace_back(r * std::cos(phi), y, r * std::sin(phi));
    }
    return out;
}

} // namespace

SkyQuadrature::SkyQuadrature(const SkySettings &sky, int per_hemisphere) {
    const int n = kSkyDirectionsPerHemisphere;
    const std::vector<V3d> up = fibonacci_hemisphere(n);
    // Channel centres: the same spiral, coarser; each direction goes to its nearest centre.
    const std::vector<V3d> centres =
        per_hemisphere > 1 ? fibonacci_hemisphere(std::min(per_hemisphere, n)) : std::vector<V3d>{V3d(0, 1, 0)};
    const size_t per_hemi = centres.size();
    members_.assign(2 * per_hemi, {});
    for (int hemi = 0; hemi < 2; ++hemi) {
        const double sy = hemi == 0 ? 1.0 : -1.0; // the lower hemisphere mirrors the upper
        for (const V3d &u : up) {
            const V3d w(u.x, sy * u.y, u.z);
            size_t best = 0;
            for (size_t c = 1; c < per_hemi; ++c)
                if (u.dot(centres[c]) > u.dot(centres[best]))
                    best = c;
            const uint32_t channel = uint32_t(hemi * per_hemi + best);
            members_[channel].push_back(uint32_t(directions_.size()));
            directions_.push_back(w);
            channel_of_.push_back(channel);
        }
    }
    // Drop channels that no direction is nearest to, renumbering the rest.
    std::vector<std::vector<uint32_t>> kept;
    for (auto &m : members_)
        if (!m.empty())
            kept.push_back(std::move(m));
    members_ = std::move(kept);
    const double N = double(directions_.size());
    for (size_t c = 0; c < members_.size(); ++c) {
        V3d mean(0, 0, 0);
        for (uint32_t i : members_[c]) {
            mean += directions_[i];
            channel_of_[i] = uint32_t(c);
        }
        const Rgb &K = directions_[members_[c][0]].y > 0 ? sky.color : sky.ground_color();
        channels_.push_back({mean.normalized(), to_color(K * (double(members_[c].size()) / N))});
    }
}

void SkyQuadrature::weights(const V3d &n_hat, const PhaseEvaluator *phase, Color *W) const {
    // The phase's mean over the directions is 1 over the sphere but not over 256 points of a
    // lobe a few of them wide (1.4% short at g = 0.6): it is divided out, so that a uniform
    // sky scatters exactly what an isotropic phase would, as ∫P dω/4π = 1 says.
    thread_local std::vector<double> P, mu, P_of;
    P.assign(channels_.size(), 1.0);
    double total = 1;
    if (phase) {
        // The phase at every direction first, a SIMD vector at a time (the same doubles).
        mu.resize(directions_.size());
        P_of.resize(directions_.size());
        for (size_t i = 0; i < directions_.size(); ++i)
            mu[i] = directions_[i].dot(n_hat);
        phase->batch(mu.data(), mu.size(), P_of.data());
        total = 0;
        for (size_t c = 0; c < channels_.size(); ++c) {
            P[c] = 0;
            for (uint32_t i : members_[c])
                P[c] += P_of[i];
            total += P[c];
            P[c] /= double(members_[c].size());
        }
        total /= double(directions_.size());
    }
    for (size_t c = 0; c < channels_.size(); ++c)
        W[c] = channels_[c].K * float(P[c] / total);
}

} // namespace pyroclast
