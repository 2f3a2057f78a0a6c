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

// Samples along a cache ray whose densities are evaluated together (SIMD over samples).
constexpr size_t kBatch = 32;

// Greedy piecewise-linear fit of Q(t) (Lokovic & Veach's compression): from the last vertex,
// keep the window of slopes whose line passes within ±tolerance of every sample since; when it
// closes, put a vertex at the previous sample, on the window's middle slope. Appends one ray's
// vertices to vectors that may already hold other rays'.
class Compressor {
  public:
    Compressor(std::vector<float> &out_t, std::vector<float> &out_Q, double tolerance)
        : t_(out_t), Q_(out_Q), eps_(tolerance) {}

    void add(double t, double Q) {
        if (!started_) {
            started_ = true;
            push(t, Q);
            return;
        }
        const double dt = t - t0_;
        if (dt <= 0)
            return;
        const double lo = (Q - eps_ - Q0_) / dt, hi = (Q + eps_ - Q0_) / dt;
        const double new_lo = std::max(lo_, lo), new_hi = std::min(hi_, hi);
        if (have_prev_ && new_lo > new_hi) {
            const double slope = 0.5 * (lo_ + hi_);
            push(prev_t_, Q0_ + slope * (prev_t_ - t0_));
            add(t, Q);
            return;
        }
        lo_ = new_lo;
        hi_ = new_hi;
        prev_t_ = t;
        prev_Q_ = Q;
        have_prev_ = true;
    }

    void finish() {
        if (have_prev_)
            push(prev_t_, Q0_ + 0.5 * (lo_ + hi_) * (prev_t_ - t0_));
    }

  private:
    void push(double t, double Q) {
        t_.push_back(float(t));
        Q_.push_back(float(Q));
        t0_ = t;
        Q0_ = Q;
        lo_ = -std::numeric_limits<double>::infinity();
        hi_ = std::numeric_limits<double>::infinity();
        have_prev_ = false;
    }

    std::vector<float> &t_, &Q_;
    double eps_;
    double t0_ = 0, Q0_ = 1, lo_ = 0, hi_ = 0, prev_t_ = 0, prev_Q_ = 1;
    bool have_prev_ = false, started_ = false;
};

} // namespace

ShadowFrustum::ShadowFrustum(const Medium &medium, const V3d &ws_light, const V3d &ws_center, double radius,
                             double h, double shadow_step, double kappa, double tolerance)
    : light_(ws_light) {
    const V3d to_center = ws_center - ws_light;
    const double dist = to_center.length();
    axis_ = to_center / dist;
    // Any vector not parallel to the axis gives the window's basis.
    const V3d helper = std::abs(axis_.x) < 0.9 ? V3d(1, 0, 0) : V3d(0, 1, 0);
    e1_ = axis_.cross(helper).normalized();
    e2_ = axis_.cross(e1_);
    // The cone from the light tangent to the sphere: sin θ = R/dist.
    tan_half_ = radius / std::sqrt(std::max(dist * dist - radius * radius, 1e-12));
    const double t_near = std::max(0.0, dist - radius), t_far = dist + radius;
    n_ = std::clamp(int(std::ceil(2 * tan_half_ * t_far / h)) + 1, 2, kMaxResolution);

    const double ds = shadow_step;
    const double max_depth = -std::log(kMinTransmittance) / kappa;
    const size_t rays = size_t(n_) * size_t(n_);
    const size_t rows = size_t(n_);
    auto row_t = std::vector<std::vector<float>>(rows), row_Q = std::vector<std::vector<float>>(rows);
    auto row_counts = std::vector<std::vector<uint32_t>>(rows);
    std::vector<uint64_t> row_samples(size_t(n_), 0);

    tbb::parallel_for(tbb::blocked_range<int>(0, n_), [&](const tbb::blocked_range<int> &range) {
        std::vector<Interval> intervals;
        for (int j = range.begin(); j != range.end(); ++j) {
            std::vector<float> &ts = row_t[size_t(j)], &Qs = row_Q[size_t(j)];
            const double v = -tan_half_ + 2 * tan_half_ * j / (n_ - 1);
            for (int i = 0; i < n_; ++i) {
                const double u = -tan_half_ + 2 * tan_half_ * i / (n_ - 1);
                const Ray ray{light_, (axis_ + u * e1_ + v * e2_).normalized()};
                intervals.clear();
                medium.intersect(ray, 0.0, t_far, intervals);
                const size_t before = ts.size();
                Compressor fit(ts, Qs, tolerance);
                // Midpoint samples in steps of Δs', as the format's shadow rays take them but
                // counted from the light; τ is linear within a step, so the steps' ends, clipped
                // to [t_near, t_far], are the points to fit.
                double tau = 0;
                bool started = false, opaque = false;
                auto record = [&](double t, double tau_t) {
                    if (!started) {
                        fit.add(t_near, std::exp(-kappa * tau_t));
                        started = true;
                    }
                    fit.add(t, std::exp(-kappa * tau_t));
                };
                int64_t next = 0; // first step not yet taken: merged intervals may share a step
                for (const Interval &iv : intervals) {
                    const int64_t m0 = std::max(next, int64_t(std::floor(iv.t0 / ds)));
                    const int64_t m1 = int64_t(std::ceil(iv.t1 / ds));
                    for (int64_t b0 = m0; b0 < m1 && !opaque; b0 += int64_t(kBatch)) {
                        const size_t count = size_t(std::min<int64_t>(int64_t(kBatch), m1 - b0));
                        V3d ws_p[kBatch];
                        float rho[kBatch];
                        for (size_t k = 0; k < count; ++k)
                            ws_p[k] = ray.origin + ((double(b0 + int64_t(k)) + 0.5) * ds) * ray.dir;
                        medium.density_mapped_batch(ws_p, count, rho);
                        row_samples[size_t(j)] += count;
                        for (size_t k = 0; k < count && !opaque; ++k) {
                            if (rho[k] <= 0)
                                continue;
                            const double t_start = double(b0 + int64_t(k)) * ds, t_end = t_start + ds;
                            const double tau_start = tau, r = double(rho[k]);
                            tau += r * ds;
                            if (t_end > t_near) {
                                const double a = std::max(t_start, t_near), b = std::min(t_end, t_far);
                                record(a, tau_start + r * (a - t_start));
                                record(b, tau_start + r * (b - t_start));
                            }
                            opaque = tau > max_depth;
                        }
                    }
                    next = std::max(next, m1);
                    if (opaque)
                        break;
                }
                record(t_far, tau);
                fit.finish();
                row_counts[size_t(j)].push_back(uint32_t(ts.size() - before));
            }
        }
    });

    offsets_.reserve(rays + 1);
    offsets_.push_back(0);
    for (int j = 0; j < n_; ++j) {
        for (uint32_t c : row_counts[size_t(j)])
            offsets_.push_back(offsets_.back() + c);
        for (size_t k = 0; k < row_t[size_t(j)].size(); ++k)
            vertices_.push_back({row_t[size_t(j)][k], row_Q[size_t(j)][k]});
        samples_ += row_samples[size_t(j)];
    }
}

double ShadowFrustum::ray_transmittance(size_t ray, double t) const {
    const Vertex *begin = vertices_.data() + offsets_[ray], *end = vertices_.data() + offsets_[ray + 1];
    if (begin == end)
        return 1.0;
    const Vertex *it = std::upper_bound(begin, end, float(t), [](float v, const Vertex &x) { return v < x.t; });
    if (it == begin)
        return begin->Q;
    if (it == end)
        return (end - 1)->Q;
    const Vertex &a = *(it - 1), &b = *it;
    const double w = (t - a.t) / double(b.t - a.t);
    return a.Q + w * (b.Q - a.Q);
}

bool ShadowFrustum::transmittance(const V3d &ws_x, double agreement, double &Q) const {
    const V3d d = ws_x - light_;
    const double z = d.dot(axis_);
    const double t = d.length();
    // Window coordinates in rays: 0 … n − 1.
    const double scale = (n_ - 1) / (2 * tan_half_);
    const double fu = std::clamp((d.dot(e1_) / z + tan_half_) * scale, 0.0, double(n_ - 1));
    const double fv = std::clamp((d.dot(e2_) / z + tan_half_) * scale, 0.0, double(n_ - 1));
    const int i = std::min(int(fu), n_ - 2), j = std::min(int(fv), n_ - 2);
    const double wu = fu - i, wv = fv - j;
    const size_t r = size_t(j) * size_t(n_) + size_t(i);
    const double q00 = ray_transmittance(r, t), q10 = ray_transmittance(r + 1, t);
    const double q01 = ray_transmittance(r + size_t(n_), t), q11 = ray_transmittance(r + size_t(n_) + 1, t);
    if (std::max({q00, q10, q01, q11}) - std::min({q00, q10, q01, q11}) > agreement)
        return false;
    Q = (1 - wv) * ((1 - wu) * q00 + wu * q10) + wv * ((1 - wu) * q01 + wu * q11);
    return true;
}

size_t ShadowFrustum::memory_bytes() const {
    return offsets_.size() * sizeof(uint32_t) + vertices_.size() * sizeof(Vertex);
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
    return h;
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
    // spacing, the build would cost more as the step shrinks and resolve nothing more.
    const double cache_step = std::max(shadow_step, 0.5 * h_);
    frustums_.resize(lights.size());
    for (size_t l = 0; l < lights.size(); ++l) {
        for (const Occluder &o : occluders_) {
            const double dist = (o.center - lights[l]).length();
            if (o.radius <= 0 || dist < 1.25 * o.radius) {
                frustums_[l].emplace_back(std::nullopt);
                continue;
            }
            frustums_[l].emplace_back(std::in_place, medium, lights[l], o.center, o.radius, o.h, cache_step, kappa,
                                      kLightCacheTolerance);
            samples_ += frustums_[l].back()->samples();
        }
    }
}

LightCache::Lookup LightCache::transmittance(size_t light, const V3d &ws_x, double &Q, double agreement) const {
    for (size_t p = 0; p < occluders_.size(); ++p) {
        const double R = occluders_[p].radius;
        if ((ws_x - occluders_[p].center).length2() < R * R) {
            if (!frustums_[light][p])
                return Lookup::Outside;
            return frustums_[light][p]->transmittance(ws_x, agreement, Q) ? Lookup::Answered
                                                                                       : Lookup::Disagree;
        }
    }
    return Lookup::Outside;
}

size_t LightCache::memory_bytes() const {
    size_t bytes = medium_.displacement_map_bytes();
    for (const auto &per_light : frustums_)
        for (const auto &f : per_light)
            if (f)
                bytes += f->memory_bytes();
    return bytes;
}

} // namespace pyroclast
