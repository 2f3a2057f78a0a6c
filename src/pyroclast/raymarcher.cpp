#include "pyroclast/raymarcher.h"

#include <algorithm>
#include <cmath>
#include <limits>

namespace pyroclast {

namespace {

// Scratch space for a ray's intervals, reused so that marching allocates nothing per ray.
std::vector<Interval> &interval_scratch(int which) {
    thread_local std::vector<Interval> scratch[2];
    scratch[which].clear();
    return scratch[which];
}

const double kMaxOpticalDepth = -std::log(kMinTransmittance);

} // namespace

RayMarcher::RayMarcher(const Scene &scene)
    : medium_(scene.puffs), step_(scene.march.step), shadow_step_(scene.march.shadow_step),
      kappa_(scene.march.kappa), lit_(scene.march.lighting == Lighting::Lit) {
    for (const Light &light : scene.lights)
        lights_.push_back({light.position, to_color(light.color)});
    if (lit_ && scene.march.shadows == Shadows::Cached)
        cache_ = std::make_unique<LightCache>(scene, medium_);
}

double RayMarcher::light_transmittance(size_t light, const V3d &ws_x, MarchStats &stats) const {
    double Q;
    if (cache_ && cache_->transmittance(light, ws_x, Q))
        return Q;
    return light_transmittance(ws_x, lights_[light].position, stats);
}

RaySample RayMarcher::march(const Ray &ray, double zeta, MarchStats &stats) const {
    std::vector<Interval> &intervals = interval_scratch(0);
    medium_.intersect(ray, 0.0, std::numeric_limits<double>::infinity(), intervals);

    RaySample out;
    double T = 1;
    int64_t next = 0; // first sample index not yet taken
    for (const Interval &iv : intervals) {
        const int64_t i0 = std::max(next, static_cast<int64_t>(std::ceil(iv.t0 / step_ - zeta)));
        const int64_t i1 = static_cast<int64_t>(std::floor(iv.t1 / step_ - zeta));
        for (int64_t i = i0; i <= i1; ++i) {
            const V3d ws_x = ray.origin + ((double(i) + zeta) * step_) * ray.dir;
            const MediumSample m = medium_.sample(ws_x);
            ++stats.camera_samples;
            if (m.rho <= 0)
                continue;
            // Step form: ΔT = exp(−κ Δs ρ); C += (1 − ΔT)/κ · c [⊙ Σ F·Q] · T, with T before
            // the step; T *= ΔT.
            const double dT = std::exp(-kappa_ * step_ * double(m.rho));
            const double w = (1.0 - dT) / kappa_ * T;
            Color c = m.color();
            if (lit_) {
                Color in_scatter(0, 0, 0);
                for (size_t l = 0; l < lights_.size(); ++l)
                    in_scatter += lights_[l].color * float(light_transmittance(l, ws_x, stats));
                c *= in_scatter;
            }
            out.L += float(w) * c;
            T *= dT;
            if (T < kMinTransmittance) {
                out.T = T;
                return out;
            }
        }
        next = std::max(next, i1 + 1);
    }
    out.T = T;
    return out;
}

double RayMarcher::light_transmittance(const V3d &ws_x, const V3d &ws_light, MarchStats &stats) const {
    const V3d to_light = ws_light - ws_x;
    const double D = to_light.length();
    if (D <= 0)
        return 1.0;
    const Ray shadow{ws_x, to_light / D};
    std::vector<Interval> &intervals = interval_scratch(1);
    medium_.intersect(shadow, 0.0, D, intervals);
    if (intervals.empty())
        return 1.0;

    const double ds = shadow_step_;
    const int64_t k_last = std::max<int64_t>(0, static_cast<int64_t>(std::ceil(D / ds)) - 1);
    double tau = 0; // ∫ρ ds' so far
    int64_t next = 0;
    for (const Interval &iv : intervals) {
        const int64_t k0 = std::max(next, static_cast<int64_t>(std::ceil(iv.t0 / ds - 0.5)));
        // One past the last full-step sample in the interval: the clipped last step's sample lies
        // before (k + ½)Δs', so it may fall inside even where the full-step one would not.
        const int64_t k1 = std::min(k_last, static_cast<int64_t>(std::floor(iv.t1 / ds - 0.5)) + 1);
        for (int64_t k = k0; k <= k1; ++k) {
            double s = (double(k) + 0.5) * ds, w = ds;
            if (k == k_last) {
                s = 0.5 * (double(k) * ds + D);
                w = D - double(k) * ds;
            }
            const float rho = medium_.sample(ws_x + s * shadow.dir).rho;
            ++stats.shadow_samples;
            tau += double(rho) * w;
            if (kappa_ * tau > kMaxOpticalDepth)
                return std::exp(-kappa_ * tau);
        }
        next = std::max(next, k1 + 1);
    }
    return std::exp(-kappa_ * tau);
}

} // namespace pyroclast
