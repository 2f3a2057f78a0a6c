#include "pyroclast/light_cache.h"

#include "pyroclast/displacement_map.h"
#include "pyroclast/noise.h"
#include "pyroclast/raymarcher.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <limits>

namespace pyroclast {

namespace {

// Rays per side at most: bounds the memory of one frustum whatever the scene.
constexpr int kMaxResolution = 1024;

// The cache's step, at most, in units of the densest puff's extinction length 1/(κρ).
constexpr double kExtinctionSteps = 0.1;

// The optical depth κ·ρ_max·h across one cache spacing up to which the full agreement holds:
// the demo's default puffs have 0.16; κ = 3 with 0.03 as the agreement and rays a whole feature
// apart (κ·ρ·h = 0.62) put a pixel 1.7% of the brightest value from "exact", with a third of it
// 0.48%.
constexpr double kAgreementOpticalSpacing = 0.25;

// Samples along a cache ray whose densities are evaluated together (SIMD over samples).
constexpr size_t kBatch = 32;

} // namespace

ShadowFrustum::ShadowFrustum(const Medium &medium, const V3d &ws_light, const V3d &ws_center, double radius,
                             double h, double shadow_step, double kappa)
    : light_(ws_light), ds_(shadow_step) {
    const V3d to_center = ws_center - ws_light;
    const double dist = to_center.length();
    const V3d axis = to_center / dist;
    // Any vector not parallel to the axis gives the window's basis.
    const V3d helper = std::abs(axis.x) < 0.9 ? V3d(1, 0, 0) : V3d(0, 1, 0);
    const V3d e1 = axis.cross(helper).normalized();
    // The cone from the light tangent to the sphere: sin θ = R/dist.
    const double tan_half = radius / std::sqrt(std::max(dist * dist - radius * radius, 1e-12));
    build(medium, axis, e1, axis.cross(e1), tan_half, std::max(0.0, dist - radius), dist + radius, h, kappa);
}

ShadowFrustum::ShadowFrustum(const Medium &medium, const V3d &ws_light, int face, double t_far, double h,
                             double shadow_step, double kappa)
    : light_(ws_light), ds_(shadow_step) {
    // Face k looks along axis k/2, positive for even k (cube_face): the six 90° windows.
    V3d axis(0, 0, 0), e1(0, 0, 0);
    axis[face / 2] = face % 2 == 0 ? 1.0 : -1.0;
    e1[(face / 2 + 1) % 3] = 1.0;
    build(medium, axis, e1, axis.cross(e1), 1.0, 0.0, t_far, h, kappa);
}

void ShadowFrustum::build(const Medium &medium, const V3d &axis, const V3d &e1, const V3d &e2, double tan_half,
                          double t_near, double t_far, double h, double kappa) {
    axis_ = axis;
    e1_ = e1;
    e2_ = e2;
    tan_half_ = tan_half;
    n_ = std::clamp(int(std::ceil(2 * tan_half_ * t_far / h)) + 1, 2, kMaxResolution);
    scale_ = (n_ - 1) / (2 * tan_half_);
    offset_ = tan_half_ * scale_;
    inv_ds_ = 1 / ds_;

    const double ds = ds_;
    const double max_depth = -std::log(kMinTransmittance) / kappa;
    const size_t rows = size_t(n_);
    std::vector<std::vector<uint16_t>> row_Q(rows);
    std::vector<std::vector<Span>> row_spans(rows);
    std::vector<uint64_t> row_samples(rows, 0);

    tbb::parallel_for(tbb::blocked_range<int>(0, n_), [&](const tbb::blocked_range<int> &range) {
        std::vector<Interval> intervals;
        for (int j = range.begin(); j != range.end(); ++j) {
            std::vector<uint16_t> &Qs = row_Q[size_t(j)];
            const double v = -tan_half_ + 2 * tan_half_ * j / (n_ - 1);
            for (int i = 0; i < n_; ++i) {
                const double u = -tan_half_ + 2 * tan_half_ * i / (n_ - 1);
                const Ray ray{light_, (axis_ + u * e1_ + v * e2_).normalized()};
                intervals.clear();
                medium.intersect(ray, 0.0, t_far, intervals);
                Span span{uint32_t(Qs.size()), 0, 0};
                // Midpoint samples in steps of Δs' from the light, as the format's shadow rays
                // take them but counted from the light: τ is linear within a step, so Q at the
                // steps' ends, from the first step with density past t_near on, is the march.
                // τ decides opacity; Q = exp(−κτ) is kept as the product of the steps'
                // transmittances, one exp per distinct ρ (runs of saturated samples share it).
                double tau = 0, Q = 1, step_rho = -1, step_T = 1;
                int64_t last = -1; // the last step end stored
                auto store = [&](int64_t k, double Q_k) {
                    if (last < 0) {
                        span.k0 = int32_t(k);
                        last = k - 1;
                    }
                    // Steps without density keep Q.
                    const uint16_t before = Qs.empty() || Qs.size() == span.offset ? 0 : Qs.back();
                    for (; last + 1 < k; ++last)
                        Qs.push_back(before);
                    Qs.push_back(uint16_t(Q_k * 65535.0 + 0.5));
                    last = k;
                };
                bool opaque = false;
                int64_t next = 0; // first step not yet taken: merged intervals may share a step
                for (const Interval &iv : intervals) {
                    const int64_t m0 = std::max(next, int64_t(std::floor(iv.t0 / ds)));
                    const int64_t m1 = int64_t(std::ceil(iv.t1 / ds));
                    for (int64_t b0 = m0; b0 < m1 && !opaque; b0 += int64_t(kBatch)) {
                        const size_t count = size_t(std::min<int64_t>(int64_t(kBatch), m1 - b0));
                        float rho[kBatch];
                        medium.density_mapped_along(ray, b0, ds, count, rho);
                        row_samples[size_t(j)] += count;
                        for (size_t k = 0; k < count && !opaque; ++k) {
                            if (rho[k] <= 0)
                                continue;
                            const int64_t step = b0 + int64_t(k);
                            if (double(rho[k]) != step_rho) {
                                step_rho = double(rho[k]);
                                step_T = std::exp(-kappa * step_rho * ds);
                            }
                            const double Q_start = Q;
                            tau += double(rho[k]) * ds;
                            Q *= step_T;
                            if (double(step + 1) * ds > t_near) {
                                if (last < step)
                                    store(step, Q_start);
                                store(step + 1, Q);
                            }
                            opaque = tau > max_depth;
                        }
                    }
                    next = std::max(next, m1);
                    if (opaque)
                        break;
                }
                if (last < 0) // no density past t_near: Q is what the way there left
                    store(int64_t(std::floor(t_near / ds)), Q);
                span.count = uint32_t(Qs.size() - span.offset);
                row_spans[size_t(j)].push_back(span);
            }
        }
    });

    spans_.reserve(rows * rows);
    for (size_t j = 0; j < rows; ++j) {
        const uint32_t base = uint32_t(Q_.size());
        for (Span sp : row_spans[j]) {
            sp.offset += base;
            spans_.push_back(sp);
        }
        Q_.insert(Q_.end(), row_Q[j].begin(), row_Q[j].end());
        samples_ += row_samples[j];
    }
}

double ShadowFrustum::transmittance(const V3d &ws_x, double &spread) const {
    const V3d d = ws_x - light_;
    const double z = d.dot(axis_);
    if (!(z > 0)) { // at the light itself: no way through the medium
        spread = 0;
        return 1;
    }
    const double t = d.length();
    // Window coordinates in rays: 0 … n − 1 (one division per lookup: the rest are products).
    const double zs = scale_ / z;
    const double fu = std::clamp(d.dot(e1_) * zs + offset_, 0.0, double(n_ - 1));
    const double fv = std::clamp(d.dot(e2_) * zs + offset_, 0.0, double(n_ - 1));
    const int i = std::min(int(fu), n_ - 2), j = std::min(int(fv), n_ - 2);
    const double wu = fu - i, wv = fv - j;
    const size_t r = size_t(j) * size_t(n_) + size_t(i);
    const double steps = t * inv_ds_;
    // Q is stored at the step ends k·Δs', k = k0 … k0 + count − 1, and constant beyond them.
    // The four rays' spans first, then their values: the loads of one ray do not wait for
    // another's.
    const Span *sp[4] = {&spans_[r], &spans_[r + 1], &spans_[r + size_t(n_)], &spans_[r + size_t(n_) + 1]};
    double q[4];
    for (int k = 0; k < 4; ++k) {
        const double m = std::clamp(steps - double(sp[k]->k0), 0.0, double(sp[k]->count - 1));
        const uint32_t a = uint32_t(m), b = std::min(a + 1, sp[k]->count - 1);
        const uint16_t *v = Q_.data() + sp[k]->offset;
        q[k] = (double(v[a]) + (m - double(a)) * (double(v[b]) - double(v[a]))) * (1.0 / 65535.0);
    }
    const double q00 = q[0], q10 = q[1], q01 = q[2], q11 = q[3];
    spread = std::max({q00, q10, q01, q11}) - std::min({q00, q10, q01, q11});
    return (1 - wv) * ((1 - wu) * q00 + wu * q10) + wv * ((1 - wu) * q01 + wu * q11);
}

size_t ShadowFrustum::memory_bytes() const {
    return spans_.size() * sizeof(Span) + Q_.size() * sizeof(uint16_t);
}

double light_cache_spacing(const std::vector<Puff> &puffs) {
    double h = std::numeric_limits<double>::infinity();
    for (const Puff &p : puffs) {
        // Where the boundary sits: d²/r² ≈ a (the noise pushes it out from there).
        const double d = p.radius * std::sqrt(std::max(p.thickness, 0.1));
        // f = |fBm| + a − d²/r² crosses the ramp of width `softness` over Δd = softness·r²/(2d).
        double feature = p.softness * p.radius * p.radius / (2 * d);
        // The finest octave that matters has frequency F on the unit sphere: a period of d/F
        // world units.
        if (const double F = finest_noise_frequency(p); F > 0)
            feature = std::min(feature, d / F);
        h = std::min(h, feature);
    }
    return kRaysPerFeature * h;
}

LightCache::LightCache(const Medium &medium, const std::vector<Puff> &puffs, const std::vector<V3d> &lights,
                       double shadow_step, double kappa)
    : medium_(medium), h_(light_cache_spacing(puffs)) {
    for (const PuffDensity &puff : medium.puffs())
        occluders_.push_back({puff.center(), puff.bounding_radius(), h_});
    // A grid has no detail finer than its voxels.
    for (const auto &volume : medium.volumes())
        if (volume->active_voxels() > 0) {
            const V3d lo = volume->ws_min(), hi = volume->ws_max();
            occluders_.push_back({0.5 * (lo + hi), 0.5 * (hi - lo).length(), volume->voxel_size()});
            h_ = std::min(h_, volume->voxel_size());
        }
    // Along its rays the cache needs no finer steps than across them: with Δs′ below half a
    // spacing, the build would cost more as the step shrinks and resolve nothing more. Nor
    // coarser ones than a tenth of the densest puff's extinction length: Q is linear between
    // step ends, which errs by (κρΔs)²/8·Q, 0.125% there (and a ray turns opaque within about
    // 92 such steps, so memory stays bounded).
    double rho_max = 0;
    for (const Puff &p : puffs)
        rho_max = std::max(rho_max, p.density);
    double cache_step = std::max(shadow_step, 0.5 * h_);
    if (rho_max > 0) {
        extinction_step_ = kExtinctionSteps / (kappa * rho_max);
        cache_step = std::min(cache_step, extinction_step_);
        // Rays farther apart than a quarter of the densest puff's extinction length see Q
        // change across them faster than the four-ray spread shows: ask them to agree more.
        agreement_ = kLightCacheAgreement * std::min(1.0, kAgreementOpticalSpacing / (h_ * kappa * rho_max));
    }
    frustums_.resize(lights.size());
    for (size_t l = 0; l < lights.size(); ++l) {
        for (const Occluder &o : occluders_) {
            std::vector<ShadowFrustum> &views = frustums_[l].emplace_back();
            if (o.radius <= 0)
                continue;
            const double dist = (o.center - lights[l]).length();
            if (dist >= kOmniDistance * o.radius) {
                views.emplace_back(medium, lights[l], o.center, o.radius, o.h, cache_step, kappa);
            } else {
                // Too close for one window (or inside): a cube map around the light.
                for (int face = 0; face < 6; ++face)
                    views.emplace_back(medium, lights[l], face, dist + o.radius, o.h, cache_step, kappa);
            }
            for (const ShadowFrustum &f : views)
                samples_ += f.samples();
        }
    }
}

bool LightCache::transmittance(size_t light, const V3d &ws_x, double &Q, double &spread) const {
    for (size_t p = 0; p < occluders_.size(); ++p) {
        const double R = occluders_[p].radius;
        if ((ws_x - occluders_[p].center).length2() < R * R) {
            const std::vector<ShadowFrustum> &views = frustums_[light][p];
            if (views.empty())
                return false;
            const size_t face = views.size() == 6 ? size_t(cube_face(ws_x - views[0].light())) : 0;
            Q = views[face].transmittance(ws_x, spread);
            return true;
        }
    }
    return false;
}

size_t LightCache::memory_bytes() const {
    size_t bytes = medium_.displacement_map_bytes();
    for (const auto &per_light : frustums_)
        for (const auto &views : per_light)
            for (const ShadowFrustum &f : views)
                bytes += f.memory_bytes();
    return bytes;
}

} // namespace pyroclast
