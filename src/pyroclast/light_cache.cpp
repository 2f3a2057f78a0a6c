#include "pyroclast/light_cache.h"

#include "pyroclast/displacement_map.h"
#include "pyroclast/memory.h"
#include "pyroclast/noise.h"
#include "pyroclast/raymarcher.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
#include <stdexcept>

namespace pyroclast {

namespace {

// Rays per side at most: bounds the memory of one frustum whatever the scene.
constexpr int kMaxResolution = 1024;

// The cache's step, at most, in units of the densest puff's extinction length 1/(κρ).
constexpr double kExtinctionSteps = 0.1;

// The most optical depth κ·ρ_max·h across one cache spacing: where the density is smooth (a
// ball without noise, whose feature is its whole ramp) Q still curves across the rays at the
// extinction length, and four rays around a point can agree while their blend is off (2.1% of
// the brightest value on a smooth ball lit by a sun with rays 0.96 of an extinction length
// apart). The demo's default puffs have 0.16, under it; κ = 3 had 0.62, and 1.7% where asking
// the rays to agree more (instead of placing them closer) gave 0.48%.
constexpr double kMaxOpticalSpacing = 0.25;

// Samples along a cache ray whose densities are evaluated together (SIMD over samples).
constexpr size_t kBatch = 32;

// The first axis across a window looking along `axis` (unit): any vector not parallel to the
// axis gives the window's basis (e1, axis × e1).
V3d window_axis(const V3d &axis) {
    return axis.cross(std::abs(axis.x) < 0.9 ? V3d(1, 0, 0) : V3d(0, 1, 0)).normalized();
}

// Half-width, in tangent units, of the cone from a light `dist` away tangent to a sphere of
// `radius`: sin θ = R/dist.
double window_tan_half(double dist, double radius) {
    return radius / std::sqrt(std::max(dist * dist - radius * radius, 1e-12));
}

} // namespace

ShadowFrustum::ShadowFrustum(const Medium &medium, const V3d &ws_light, const V3d &ws_center, double radius,
                             double h, double shadow_step, double kappa, const Cancel &cancel, int source)
    : light_(ws_light), origin_(ws_center) {
    const V3d to_center = ws_center - ws_light;
    const double dist = to_center.length();
    const V3d axis = to_center / dist;
    const V3d e1 = window_axis(axis);
    build(medium, axis, e1, axis.cross(e1), window_tan_half(dist, radius), dist, std::max(0.0, dist - radius),
          dist + radius, h, shadow_step, kappa, false, FrustumValue::transmittance, cancel, source);
}

ShadowFrustum ShadowFrustum::toward(const Medium &medium, const V3d &ws_omega, const V3d &ws_center, double radius,
                                    double start, double h, double shadow_step, double kappa, const Cancel &cancel,
                                    int source, FrustumValue value) {
    ShadowFrustum f;
    f.origin_ = ws_center;
    f.light_ = ws_center + start * ws_omega;
    const V3d axis = -ws_omega;
    const V3d e1 = window_axis(axis);
    f.build(medium, axis, e1, axis.cross(e1), radius, start, std::max(0.0, start - radius), start + radius, h,
            shadow_step, kappa, true, value, cancel, source);
    return f;
}

ShadowFrustum::ShadowFrustum(const Medium &medium, const V3d &ws_light, int face, double t_far, double h,
                             double shadow_step, double kappa, const Cancel &cancel, int source)
    : light_(ws_light), origin_(ws_light) {
    // Face k looks along axis k/2, positive for even k (cube_face): the six 90° windows.
    V3d axis(0, 0, 0), e1(0, 0, 0);
    axis[face / 2] = face % 2 == 0 ? 1.0 : -1.0;
    e1[(face / 2 + 1) % 3] = 1.0;
    build(medium, axis, e1, axis.cross(e1), 1.0, 0.0, 0.0, t_far, h, shadow_step, kappa, false,
          FrustumValue::transmittance, cancel, source);
}

void ShadowFrustum::build(const Medium &medium, const V3d &axis, const V3d &e1, const V3d &e2, double tan_half,
                          double dist, double t_near, double t_far, double h, double ds, double kappa, bool ortho,
                          FrustumValue value, const Cancel &cancel, int source) {
    // The window's width at the far side: in tangent units times t_far, or in world units.
    const double width = 2 * tan_half * (ortho ? 1.0 : t_far);
    const int n = std::clamp(int(std::ceil(width / h)) + 1, 2, kMaxResolution);
    // Spans count their steps from k_base = ⌊t_near/Δs'⌋, so that lookups subtract small numbers.
    const int64_t k_base = int64_t(std::floor(t_near / ds));
    const double max_depth = -std::log(kMinTransmittance) / kappa;
    // Optical depth is stored over [0, X]: a ray stops one step past κτ = −ln kMinTransmittance.
    const bool depth = value == FrustumValue::optical_depth;
    const double X = 2 * -std::log(kMinTransmittance);
    auto quantised = [&](double Q) {
        return depth ? uint16_t(std::min(-std::log(std::max(Q, 1e-300)), X) * (65535.0 / X) + 0.5) : uint16_t(Q * 65535.0 + 0.5);
    };
    const size_t rows = size_t(n);
    std::vector<std::vector<uint16_t>> row_Q(rows);
    std::vector<std::vector<Span>> row_spans(rows);
    std::vector<uint64_t> row_samples(rows, 0);

    tbb::parallel_for(tbb::blocked_range<int>(0, n), [&](const tbb::blocked_range<int> &range) {
        std::vector<Interval> intervals;
        for (int j = range.begin(); j != range.end(); ++j) {
            cancel.check();
            std::vector<uint16_t> &Qs = row_Q[size_t(j)];
            const double v = -tan_half + 2 * tan_half * j / (n - 1);
            for (int i = 0; i < n; ++i) {
                const double u = -tan_half + 2 * tan_half * i / (n - 1);
                const Ray ray = ortho ? Ray{light_ + u * e1 + v * e2, axis} : Ray{light_, (axis + u * e1 + v * e2).normalized()};
                intervals.clear();
                // Its points are found in float, from each puff's offset: hits widened by that
                // rounding. A step's midpoint may lie up to half a step past t_far, in a source
                // beyond it: hits reach a step further.
                const V3d far = ray.origin + (std::isfinite(t_far) ? t_far : 0.0) * ray.dir;
                const double rounding = 1e-6 * std::max({1.0, std::abs(ray.origin.x), std::abs(ray.origin.y), std::abs(ray.origin.z),
                                                         std::abs(far.x), std::abs(far.y), std::abs(far.z)});
                const std::vector<Medium::SourceHit> &hits =
                    source >= 0 ? medium.intersect_source(uint32_t(source), ray, 0.0, t_far, intervals, rounding)
                             : medium.intersect_with_hits(ray, 0.0, t_far, intervals, rounding, ds);
                Span span{int32_t(Qs.size()), 0, 0};
                // Midpoint samples in steps of Δs' from the light, as the format's shadow rays
                // take them but counted from the light: τ is linear within a step, so Q at the
                // steps' ends, from the first step with density past t_near on, is the march.
                // τ decides opacity; Q = exp(−κτ) is kept as the product of the steps'
                // transmittances, one exp per distinct ρ (runs of saturated samples share it).
                double tau = 0, Q = 1, step_rho = -1, step_T = 1;
                int64_t last = -1; // the last step end stored
                auto store = [&](int64_t k, double Q_k) {
                    if (last < 0) {
                        span.k0 = int32_t(k - k_base);
                        last = k - 1;
                    }
                    // Steps without density keep Q.
                    const uint16_t before = Qs.size() == size_t(span.offset) ? 0 : Qs.back();
                    for (; last + 1 < k; ++last)
                        Qs.push_back(before);
                    Qs.push_back(quantised(Q_k));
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
                        medium.density_mapped_on_ray(hits, ray, b0, ds, count, rho);
                        row_samples[size_t(j)] += count;
                        for (size_t k = 0; !opaque; ++k) {
                            // Most of a ray's samples have no density (before the puff, in its
                            // gaps and past it): a tight loop passes them.
                            while (k < count && !(rho[k] > 0))
                                ++k;
                            if (k == count)
                                break;
                            const int64_t step = b0 + int64_t(k);
                            if (double(rho[k]) != step_rho) {
                                step_rho = double(rho[k]);
                                step_T = std::exp(-kappa * step_rho * ds);
                            }
                            const double Q_start = Q;
                            tau += double(rho[k]) * ds;
                            Q *= step_T;
                            if (last == step) { // the step before had density and was stored
                                Qs.push_back(quantised(Q));
                                last = step + 1;
                            } else if (double(step + 1) * ds > t_near) {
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
                    store(k_base, Q);
                span.count = int32_t(Qs.size() - size_t(span.offset));
                row_spans[size_t(j)].push_back(span);
            }
        }
    });

    size_t entries = 1;
    for (size_t j = 0; j < rows; ++j)
        entries += row_Q[j].size();
    // The SIMD lookup reads Q at byte offsets in 32-bit lanes.
    if (entries > size_t(std::numeric_limits<int32_t>::max()) / 2)
        throw std::length_error("light cache: a shadow frustum of more than 2^30 entries");
    spans_.reserve(rows * rows);
    Q_.reserve(entries);
    for (size_t j = 0; j < rows; ++j) {
        const int32_t base = int32_t(Q_.size());
        for (Span sp : row_spans[j]) {
            sp.offset += base;
            spans_.push_back(sp);
        }
        Q_.insert(Q_.end(), row_Q[j].begin(), row_Q[j].end());
        samples_ += row_samples[j];
    }
    // A lookup reads each ray's entry after the one it blends from, multiplied by 0 at a span's
    // end: the last span's needs to exist.
    Q_.push_back(0);

    FrustumTable &f = table_;
    for (int c = 0; c < 3; ++c) {
        f.axis[c] = float(axis[c]);
        f.e1[c] = float(e1[c]);
        f.e2[c] = float(e2[c]);
    }
    const double scale = (n - 1) / (2 * tan_half); // rays per tangent unit
    f.dist = float(dist);
    f.scale = float(scale);
    f.offset = float(tan_half * scale);
    f.last = float(n - 1);
    f.inv_ds = float(1 / ds);
    // The origin sits dist from the light, (dist − k_base·Δs')/Δs' steps past k_base: a number
    // of the sphere's size, found in double.
    f.steps0 = float((dist - double(k_base) * ds) / ds);
    f.n = n;
    f.ortho = ortho ? 1 : 0;
    f.unit = depth ? float(X / 65535.0) : 1.0f / 65535.0f;
    f.outside = depth ? 0.0f : 1.0f;
    f.spans = nullptr;
    f.Q = nullptr;
}

double ShadowFrustum::transmittance(const V3d &ws_x, double &spread) const {
    const V3d os_x = ws_x - origin_;
    float s;
    const float Q = transmittance(float(os_x.x), float(os_x.y), float(os_x.z), s);
    spread = double(s);
    return double(Q);
}

float ShadowFrustum::transmittance(float px, float py, float pz, float &spread) const {
    // In float, as each SIMD lane does it (light_cache_simd.cpp): the same operations in the
    // same order, so that one point and a batch give the same bits.
    const FrustumTable &f = table_;
    auto dot = [&](const float *a) { return px * a[0] + py * a[1] + pz * a[2]; };
    const float pa = dot(f.axis), u = dot(f.e1), v = dot(f.e2);
    const float z = f.dist + pa;
    if (!(z > 0)) { // at the light itself (or before a directional light's plane): no way through the medium
        spread = 0;
        return f.outside;
    }
    float steps, zs;
    if (f.ortho) {
        steps = pa * f.inv_ds + f.steps0;
        zs = f.scale;
    } else {
        // t − dist = pa + (u² + v²)/(t + z): small numbers, free of t − dist's cancellation in float.
        const float w2 = u * u + v * v;
        const float t = std::sqrt(z * z + w2);
        steps = (pa + w2 / (t + z)) * f.inv_ds + f.steps0;
        zs = f.scale / z; // window coordinates in rays: 0 … n − 1
    }
    const float fu = std::min(std::max(u * zs + f.offset, 0.0f), f.last);
    const float fv = std::min(std::max(v * zs + f.offset, 0.0f), f.last);
    const int i = std::min(int(fu), f.n - 2), j = std::min(int(fv), f.n - 2);
    const float wu = fu - float(i), wv = fv - float(j);
    const int r = j * f.n + i;
    // Q is stored at the step ends, linear between them and constant beyond them.
    auto ray_Q = [&](int ray) {
        const Span &sp = spans_[size_t(ray)];
        const float m = std::min(std::max(steps - float(sp.k0), 0.0f), float(sp.count - 1));
        const int a = int(m);
        const uint16_t *e = Q_.data() + sp.offset + a;
        const float v0 = float(e[0]), v1 = float(e[1]);
        return (v0 + (m - float(a)) * (v1 - v0)) * f.unit;
    };
    const float q00 = ray_Q(r), q10 = ray_Q(r + 1), q01 = ray_Q(r + f.n), q11 = ray_Q(r + f.n + 1);
    spread = std::max(std::max(q00, q10), std::max(q01, q11)) - std::min(std::min(q00, q10), std::min(q01, q11));
    const float nu = 1.0f - wu;
    return (1.0f - wv) * (nu * q00 + wu * q10) + wv * (nu * q01 + wu * q11);
}

void ShadowFrustum::transmittance_batch(const float *os_x, const float *os_y, const float *os_z, size_t count,
                                        float *Q, float *spread) const {
    FrustumTable table = table_;
    table.spans = &spans_.data()->offset;
    table.Q = Q_.data();
    for (size_t k = frustum_lookup_batch(table, os_x, os_y, os_z, count, Q, spread); k < count; ++k)
        Q[k] = transmittance(os_x[k], os_y[k], os_z[k], spread[k]);
}

size_t ShadowFrustum::memory_bytes() const {
    return spans_.size() * sizeof(Span) + Q_.size() * sizeof(uint16_t);
}

double light_cache_memory_budget(const Scene &scene) {
    const double left = memory_limit(0).bytes - render_memory(scene);
    return std::min(kLightCacheMemoryBudget, 0.5 * std::max(0.0, left));
}

double light_cache_spacing(const Medium &medium) { return kRaysPerFeature * medium.finest_feature(); }

const char *to_string(CacheLayout v) {
    switch (v) {
    case CacheLayout::PerPuff:
        return "per_puff";
    case CacheLayout::Composed:
        return "composed";
    case CacheLayout::Shared:
        return "shared";
    default:
        return "exact";
    }
}

namespace {

// What an evaluation of a puff's whole fBm costs (a displacement map's texel), in cache-build
// samples (read from the maps): the fBm of the default puff takes 22 ns a sample on the SIMD
// unit, a mapped sample about 5.
constexpr double kFbmSampleCost = 4.0;

// What a sample of an exact shadow ray costs, in cache-build samples: most stop their fBm after
// the first octaves (PuffDensity::density_batch). Measured on the cloud banks at 160×90 and
// 320×180 and on the 3-puff bank, seconds per estimated unit: a cached layout's unit took 1.5–2.8
// times an exact one's at 4 (the 300-puff bank took 15.2 s cached against 9.3 s marched).
constexpr double kExactSampleCost = 2.0;

// Where a cache's rays are read along camera rays, per camera sample with density: a lookup
// and its share of the hops, in cache-build samples.
constexpr double kLookupCost = 2.0;

// Bytes a cache ray takes besides its Q: its span (offset, first step, count).
constexpr double kSpanBytes = 12;

// What finding a cache ray's intervals costs, in cache-build samples.
constexpr double kRayCost = 4.0;

// The per-puff estimate measures the length of at most this many sources' central rays through
// the medium; with more sources each measured one stands for its neighbours (plan_light_cache).
constexpr size_t kLengthSamples = 4096;

// Cache rays no farther apart than this many camera rays at a puff's nearest depth, and no more
// than kMaxCoarsening times the noise's own spacing (light_cache_spacing): what a pixel can
// show of a shadow without the cache's blend leaving the 1% contract. Measured on the cloud
// banks of bench/cloud_bank.py against "exact" (docs/light-cache.md): 1 camera ray gave 2.7%
// (3 puffs) to 6.4% (3000) at 160×90; 0.25 with no cap on the coarsening 0.87% / 0.65% / 1.5%,
// and a cap of 4 1.4% at 80×45; a cap of 2 kept every bank within 0.85%.
constexpr double kFootprintSpacing = 0.25;
constexpr double kMaxCoarsening = 2.0;

// The cache's step along its rays for ray spacing h: no finer than half the spacing (finer
// steps would cost more and resolve nothing more across the rays), no coarser than a tenth of
// the densest puff's extinction length (Q is linear between step ends, which errs by
// (κρΔs)²/8·Q, 0.125% there, and a ray turns opaque within about 92 such steps).
double cache_step_for(double h, double shadow_step, double extinction_step) {
    return std::min(std::max(shadow_step, 0.5 * h), extinction_step);
}

// Rays of a frustum over the sphere (center, radius) from the light, as ShadowFrustum lays them
// out: one window, or a cube map of six around a light near or inside the sphere.
// `fits` is cleared where a side would need more than kMaxResolution rays: the frustum's rays
// would lie farther apart than h.
double frustum_rays(const V3d &light, const V3d &center, double radius, double h, bool &fits) {
    const double dist = (center - light).length();
    auto side = [&](double tan_half, double t_far) {
        const double n = std::ceil(std::min(2 * tan_half * t_far / h, 1e6)) + 1;
        if (n > kMaxResolution)
            fits = false;
        return std::clamp(n, 2.0, double(kMaxResolution));
    };
    if (dist >= kOmniDistance * radius) {
        const double n = side(window_tan_half(dist, radius), dist + radius);
        return n * n;
    }
    const double n = side(1.0, dist + radius);
    return 6 * n * n;
}

// A directional light's rays lie this fraction of the spacing h apart: a point light's frustum
// is h wide at the far side of its sphere and finer on the lit side, where the surface's detail
// shows most (0.8 h there for the demo's key light), while parallel rays keep one spacing. At h
// a sun lighting the demo put the cache 1.09% of the brightest value from "exact".
constexpr double kParallelSpacing = 0.75;

// Rays of a directional light's window over a sphere of `radius`: parallel, kParallelSpacing·h
// apart. `fits` as for frustum_rays.
double parallel_rays(double radius, double h, bool &fits) {
    const double n = std::ceil(std::min(2 * radius / (kParallelSpacing * h), 1e6)) + 1;
    if (n > kMaxResolution)
        fits = false;
    const double side = std::clamp(n, 2.0, double(kMaxResolution));
    return side * side;
}

// How far the medium reaches towards the unit vector w: the largest w·x over its bounding
// spheres (−∞ without one). A directional light's rays start from the plane there.
double reach_toward(const Medium &medium, const V3d &w) {
    double reach = -std::numeric_limits<double>::infinity();
    for (const Sphere &s : medium.spheres())
        if (s.radius > 0)
            reach = std::max(reach, s.center.dot(w) + s.radius);
    return reach;
}

// Where a directional light's rays over the sphere (center, radius) start: this far from the
// centre towards the light, on the plane past which nothing lies.
double parallel_start(double reach, const V3d &w, const V3d &center, double radius) {
    return std::max(radius, reach - center.dot(w));
}

// The widest spacing of cache rays for extinction κ: kMaxOpticalSpacing of the densest source's
// extinction length (∞ without density).
double optical_spacing(const Medium &medium, double kappa) {
    const double rho_max = medium.max_density();
    return rho_max > 0 ? kMaxOpticalSpacing / (kappa * rho_max) : std::numeric_limits<double>::infinity();
}

// The mean chord of a sphere of radius 1 over the rays of a square window around it: its
// volume over the window's area, 4π/3 / 4.
constexpr double kMeanChord = std::numbers::pi / 3;

// What a composed read costs per source its shadow segment crosses, in cache-build samples,
// besides the one lookup every cached layout pays: the segment's test against each source near
// it and that source's lookup. The demo at 1280×720 took 14% longer composed than per puff,
// its segments crossing about 1.3 sources.
constexpr double kComposedLookupCost = 3.0;

// A central ray's length in the medium up to t_far (Medium::length_within) and how many sources'
// bounding spheres it meets within [0, t_cross ≤ t_far], the one it reaches at t_cross
// included. The length stops searching at the cap; the count tests the candidates' spheres
// alone (a ray from a light inside 100 000 overlapping particles meets thousands).
void measure_central_ray(const Medium &medium, const Ray &ray, double t_cross, double t_far, double cap,
                         double &length, double &crossings) {
    length = medium.length_within(ray, 0.0, t_far, cap);
    double count = 0;
    for (uint32_t i : medium.sources_along(ray, 0.0, t_cross)) {
        double t0, t1;
        const Sphere &s = medium.spheres()[i];
        if (s.radius > 0 && sphere_chord(s, ray, t0, t1) && t1 > 0 && t0 <= t_cross)
            count += 1;
    }
    crossings = std::max(count, 1.0);
}

} // namespace

double directional_start(const Medium &medium, const V3d &ws_omega, const V3d &ws_center, double radius) {
    return parallel_start(reach_toward(medium, ws_omega), ws_omega, ws_center, radius);
}

double cache_step(const Medium &medium, double h, double shadow_step, double kappa) {
    const double rho_max = medium.max_density();
    return cache_step_for(h, shadow_step,
                          rho_max > 0 ? kExtinctionSteps / (kappa * rho_max) : std::numeric_limits<double>::infinity());
}

double estimated_opaque_length(const Medium &medium, double kappa) {
    double volume = 0, mass = 0;
    for (const auto &s : medium.sources()) {
        volume += s->support_volume();
        mass += s->mass();
    }
    return mass > 0 ? 1.5 * -std::log(kMinTransmittance) * volume / (kappa * mass) : std::numeric_limits<double>::infinity();
}

LightCachePlan plan_light_cache(const Medium &medium, const std::vector<LightPlace> &lights, double shadow_step, double kappa,
                                const CameraFootprint &camera, const std::vector<double> &exact_samples,
                                double camera_samples, double overlap, double memory_budget) {
    LightCachePlan plan;
    const std::vector<Sphere> &spheres = medium.spheres();
    const double h_feature = light_cache_spacing(medium); // what the sources resolve by default
    const double h_optical = optical_spacing(medium, kappa);
    // The footprint's spacing, between the feature's and kMaxCoarsening times it, and within
    // the extinction's.
    auto spacing_for = [&](double footprint) {
        return std::min(h_optical, std::max(h_feature, std::min(kFootprintSpacing * footprint, kMaxCoarsening * h_feature)));
    };
    // The camera rays' spacing where a sphere comes nearest to the camera.
    auto footprint = [&](const V3d &c, double R) { return camera.pixel * std::max(0.0, (c - camera.position).length() - R); };
    const double rho_max = medium.max_density();
    const double extinction_step = rho_max > 0 ? kExtinctionSteps / (kappa * rho_max) : std::numeric_limits<double>::infinity();
    const double cap = estimated_opaque_length(medium, kappa); // the estimates' cap on a ray's length

    double map_cost = 0, map_bytes = 0;
    V3d lo(std::numeric_limits<double>::infinity()), hi(-std::numeric_limits<double>::infinity());
    for (size_t i = 0; i < spheres.size(); ++i) {
        const double R = spheres[i].radius;
        plan.source_spacing.push_back(spacing_for(footprint(spheres[i].center, R)));
        plan.source_coarsening.push_back(std::max(1.0, plan.source_spacing[i] / h_feature));
        const CacheTablesCost tables = medium.sources()[i]->cache_tables_cost(plan.source_coarsening[i]);
        map_cost += tables.fbm_samples * kFbmSampleCost;
        map_bytes += tables.bytes;
        const Box box = medium.sources()[i]->bounds();
        if (box.empty())
            continue;
        for (int a = 0; a < 3; ++a) {
            lo[a] = std::min(lo[a], box.lo[a]);
            hi[a] = std::max(hi[a], box.hi[a]);
        }
    }
    const V3d center = std::isfinite(lo.x) ? 0.5 * (lo + hi) : V3d(0, 0, 0);
    double radius = 0;
    for (const Sphere &s : spheres)
        if (s.radius > 0)
            radius = std::max(radius, (s.center - center).length() + s.radius);
    plan.shared_sphere = {center, radius};
    plan.shared_spacing = spacing_for(footprint(center, radius));

    bool maps_counted = false; // in plan.memory_bytes, with the first light that reads them
    for (size_t l = 0; l < lights.size(); ++l) {
        const V3d &x_l = lights[l].p; // a directional light's ω_l
        const bool parallel = lights[l].directional;
        const double reach = parallel ? reach_toward(medium, x_l) : 0.0;
        // Per source: each frustum's rays march from the light through whatever lies before its
        // sphere, about as far as its central ray does.
        const double common = map_cost + kLookupCost * camera_samples;
        const double exact = l < exact_samples.size() ? overlap * kExactSampleCost * exact_samples[l]
                                                      : std::numeric_limits<double>::infinity();
        double per_puff = common, per_puff_bytes = 0;
        // Composed: each frustum's rays march only their own sphere, about π/3 of its radius on
        // average over the window (its volume over the window's area); each read looks up every
        // source its shadow segment crosses, found from the central rays as their lengths are.
        double composed = common, composed_bytes = 0, crossings = 0, measured = 0;
        bool per_puff_fits = true, shared_fits = true; // every window within kMaxResolution rays a side
        // Where marching costs less than the maps and lookups that every per-source layout
        // needs, neither can win and their rays are not measured (thousands of spheres a ray in
        // a particle system): their estimates are reported as that common part, a lower bound.
        if (!(exact < common)) {
            // Every source's rays and bytes, and the length of its central ray in the medium from
            // every stride-th one, each standing for its neighbours in the sources' order. Each
            // length is a search through the medium (100 000 overlapping particles: thousands of
            // spheres a ray, 40 s of one core), so they are measured in parallel first and summed
            // in order after.
            const size_t stride = (spheres.size() + kLengthSamples - 1) / kLengthSamples;
            const size_t samples = (spheres.size() + stride - 1) / stride;
            std::vector<double> sample_length(samples, 0), sample_crossings(samples, 0);
            tbb::parallel_for(tbb::blocked_range<size_t>(0, samples), [&](const tbb::blocked_range<size_t> &r) {
                for (size_t m = r.begin(); m != r.end(); ++m) {
                    const size_t i = m * stride;
                    const double R = spheres[i].radius;
                    if (!(R > 0))
                        continue;
                    if (parallel) {
                        const double start = parallel_start(reach, x_l, spheres[i].center, R);
                        const Ray central{spheres[i].center + start * x_l, -x_l};
                        measure_central_ray(medium, central, start, start + R, cap, sample_length[m],
                                            sample_crossings[m]);
                    } else {
                        const V3d to = spheres[i].center - x_l;
                        const double dist = to.length();
                        if (dist > 0) {
                            measure_central_ray(medium, {x_l, to / dist}, dist, dist + R, cap, sample_length[m],
                                                sample_crossings[m]);
                        } else {
                            sample_length[m] = R;
                            sample_crossings[m] = 1.0;
                        }
                    }
                }
            });
            double length = 0;
            for (size_t i = 0; i < spheres.size(); ++i) {
                const double R = spheres[i].radius, h = plan.source_spacing[i];
                if (!(R > 0))
                    continue; // no density, no frustum
                if (i % stride == 0) {
                    length = sample_length[i / stride];
                    crossings += sample_crossings[i / stride];
                    measured += 1;
                }
                const double rays = parallel ? parallel_rays(R, h, per_puff_fits)
                                             : frustum_rays(x_l, spheres[i].center, R, h, per_puff_fits);
                const double step = cache_step_for(h, shadow_step, extinction_step);
                per_puff += rays * (overlap * length / step + kRayCost);
                // A ray stores Q from its first density in the sphere until it is opaque.
                per_puff_bytes += rays * (std::min(2 * R, cap) / step * sizeof(uint16_t) + kSpanBytes);
                // Its rays march the sphere, π/3 of R on average over the window, but store Q only
                // across the source's support: its volume over the window's area, 4R².
                const double own = std::min(kMeanChord * R, cap);
                const double stored = std::min(medium.sources()[i]->support_volume() / (4 * R * R), own);
                composed += rays * (own / step + kRayCost);
                composed_bytes += rays * (stored / step * sizeof(uint16_t) + kSpanBytes);
            }
            composed += kComposedLookupCost * camera_samples * (measured > 0 ? crossings / measured : 1.0);
        }
        // Shared: one frustum's rays, their lengths in the medium averaged over a grid of them.
        double shared = common, shared_bytes = 0;
        {
            const double h = plan.shared_spacing;
            const V3d to = center - x_l;
            const double dist = to.length();
            double mean = 0;
            constexpr int kGrid = 12;
            if (parallel) {
                const V3d axis = -x_l, e1 = window_axis(axis), e2 = axis.cross(e1);
                const double start = parallel_start(reach, x_l, center, radius);
                for (int j = 0; j < kGrid; ++j)
                    for (int i = 0; i < kGrid; ++i) {
                        const double u = radius * (2 * (i + 0.5) / kGrid - 1), v = radius * (2 * (j + 0.5) / kGrid - 1);
                        mean += medium.length_within({center + start * x_l + u * e1 + v * e2, axis}, 0.0, start + radius, cap);
                    }
                mean /= kGrid * kGrid;
            } else if (dist >= kOmniDistance * radius) {
                const V3d axis = to / dist, e1 = window_axis(axis), e2 = axis.cross(e1);
                const double tan_half = window_tan_half(dist, radius);
                for (int j = 0; j < kGrid; ++j)
                    for (int i = 0; i < kGrid; ++i) {
                        const double u = tan_half * (2 * (i + 0.5) / kGrid - 1), v = tan_half * (2 * (j + 0.5) / kGrid - 1);
                        mean += medium.length_within({x_l, (axis + u * e1 + v * e2).normalized()}, 0.0, dist + radius, cap);
                    }
                mean /= kGrid * kGrid;
            } else {
                mean = std::min(radius, cap); // a cube map from inside: rays cross about a radius
            }
            const double rays = parallel ? parallel_rays(radius, h, shared_fits) : frustum_rays(x_l, center, radius, h, shared_fits);
            const double step = cache_step_for(h, shadow_step, extinction_step);
            shared += rays * (overlap * mean / step + kRayCost);
            shared_bytes += rays * (mean / step * sizeof(uint16_t) + kSpanBytes);
        }
        // The maps and a lookup per read are common to the cached layouts: their frustums and
        // the composed layout's extra lookups decide. A layout replaces another only where it
        // costs less than half of it (over the common part), so that scenes near the balance
        // keep their images: the shared one the per-puff one, the composed one either.
        auto cost = [&](CacheLayout l) {
            switch (l) {
            case CacheLayout::PerPuff:
                return per_puff;
            case CacheLayout::Composed:
                return composed;
            case CacheLayout::Shared:
                return shared;
            default:
                return exact;
            }
        };
        auto bytes = [&](CacheLayout l) {
            return l == CacheLayout::Shared ? shared_bytes : l == CacheLayout::Composed ? composed_bytes : per_puff_bytes;
        };
        CacheLayout layout = shared - common < 0.5 * (per_puff - common) ? CacheLayout::Shared : CacheLayout::PerPuff;
        if (composed - common < 0.5 * (cost(layout) - common))
            layout = CacheLayout::Composed;
        if (exact < std::min({per_puff, composed, shared}))
            layout = CacheLayout::Exact;
        // A layout is taken within the memory budget (the maps counted with the first light
        // that reads them) and where its windows fit: one that would need more rays a side than
        // a frustum holds would space them wider than planned and leave the 1% contract (3.1%
        // on a bank of 30 puffs of the fine noise at 160×90). Else the cheapest other cached
        // layout that fits and costs no more than marching, or none.
        auto memory = [&](CacheLayout l) { return bytes(l) + (maps_counted ? 0.0 : map_bytes); };
        auto fits = [&](CacheLayout l) {
            return (l == CacheLayout::Shared ? shared_fits : per_puff_fits) &&
                   plan.memory_bytes + memory(l) <= memory_budget;
        };
        if (layout != CacheLayout::Exact && !fits(layout)) {
            CacheLayout other = CacheLayout::Exact;
            for (CacheLayout l : {CacheLayout::PerPuff, CacheLayout::Composed, CacheLayout::Shared})
                if (l != layout && fits(l) && cost(l) <= std::min(exact, cost(other)))
                    other = l;
            layout = other;
        }
        if (layout != CacheLayout::Exact) {
            plan.memory_bytes += memory(layout);
            maps_counted = true;
        }
        plan.layout.push_back(layout);
        plan.cost_per_puff.push_back(per_puff);
        plan.cost_composed.push_back(composed);
        plan.cost_shared.push_back(shared);
        plan.cost_exact.push_back(exact);
    }
    return plan;
}

LightCache::LightCache(const Medium &medium, const std::vector<LightPlace> &lights, double shadow_step, double kappa,
                       const LightCachePlan *plan, const Cancel &cancel)
    : medium_(medium), h_(std::min(light_cache_spacing(medium), optical_spacing(medium, kappa))) {
    std::vector<Occluder> per_puff;
    for (size_t i = 0; i < medium.spheres().size(); ++i) {
        const Sphere &s = medium.spheres()[i];
        per_puff.push_back({s.center, s.radius, plan ? plan->source_spacing[i] : h_});
    }
    const double rho_max = medium.max_density();
    if (rho_max > 0)
        extinction_step_ = kExtinctionSteps / (kappa * rho_max);
    // The finest spacing in use: what the marcher's hops and knots follow.
    double finest = std::numeric_limits<double>::infinity();
    per_light_.resize(lights.size());
    for (size_t l = 0; l < lights.size(); ++l) {
        const CacheLayout layout = plan ? plan->layout[l] : CacheLayout::PerPuff;
        PerLight &pl = per_light_[l];
        if (layout == CacheLayout::Exact)
            continue;
        // The shared frustum covers the sphere the plan estimated it over (only a plan shares).
        pl.occluders = layout == CacheLayout::Shared
                           ? std::vector<Occluder>{{plan->shared_sphere.center, plan->shared_sphere.radius,
                                                    plan->shared_spacing}}
                           : per_puff;
        std::vector<Sphere> spheres;
        for (const Occluder &o : pl.occluders) {
            spheres.push_back({o.center, o.radius});
            finest = std::min(finest, o.h);
        }
        pl.bvh = SphereBvh(spheres);
        pl.place = lights[l];
        // Per source, each frustum holds that source's own Q: the lookups compose them.
        pl.composed = layout == CacheLayout::Composed;
        const double reach = lights[l].directional ? reach_toward(medium, lights[l].p) : 0.0;
        for (const Occluder &o : pl.occluders) {
            const int source = pl.composed ? int(pl.frustums.size()) : kEverySource;
            std::vector<ShadowFrustum> &views = pl.frustums.emplace_back();
            if (o.radius <= 0)
                continue;
            const double step = cache_step_for(o.h, shadow_step, extinction_step_);
            const V3d &x_l = lights[l].p;
            const double dist = (o.center - x_l).length();
            if (lights[l].directional) {
                const double start = parallel_start(reach, x_l, o.center, o.radius);
                views.push_back(ShadowFrustum::toward(medium, x_l, o.center, o.radius, start, kParallelSpacing * o.h,
                                                      step, kappa, cancel, source));
            } else if (dist >= kOmniDistance * o.radius) {
                views.emplace_back(medium, x_l, o.center, o.radius, o.h, step, kappa, cancel, source);
            } else {
                // Too close for one window (or inside): a cube map around the light.
                for (int face = 0; face < 6; ++face)
                    views.emplace_back(medium, x_l, face, dist + o.radius, o.h, step, kappa, cancel, source);
            }
            for (const ShadowFrustum &f : views)
                samples_ += f.samples();
        }
    }
    if (std::isfinite(finest))
        h_ = finest;
}

const ShadowFrustum *LightCache::frustum(size_t light, const V3d &ws_x) const {
    const PerLight &pl = per_light_[light];
    // The first occluder (in order) whose sphere holds ws_x answers: its view, or none.
    auto holds = [&](uint32_t p) {
        const double R = pl.occluders[p].radius;
        return (ws_x - pl.occluders[p].center).length2() < R * R;
    };
    auto view = [&](uint32_t p) -> const ShadowFrustum * {
        const std::vector<ShadowFrustum> &views = pl.frustums[p];
        if (views.empty())
            return nullptr;
        return &views[views.size() == 6 ? size_t(cube_face(ws_x - views[0].light())) : 0];
    };
    const uint32_t n = uint32_t(pl.occluders.size());
    if (n <= SphereBvh::kLeafSize) { // few occluders: the loop over all of them is the search
        for (uint32_t p = 0; p < n; ++p)
            if (holds(p))
                return view(p);
        return nullptr;
    }
    thread_local std::vector<uint32_t> near;
    near.clear();
    pl.bvh.overlapping(ws_x, ws_x, near);
    for (uint32_t p : near)
        if (holds(p))
            return view(p);
    return nullptr;
}

void LightCache::compose_batch(const PerLight &pl, const V3d *ws_x, size_t count, bool *inside, double *Q,
                               double *spread) const {
    // τ adds up over the sources (ρ = Σ ρ_s), so Q = Π_s Q_s: each source's own Q along the
    // shadow segment, read from its frustum where the segment leaves its sphere towards the
    // point (or at the point, inside it). The four-ray spreads combine as the product's:
    // S = Σ_s S_s·Π_{t≠s} Q_t, kept as S ← S·q + s·Q while Q ← Q·q.
    std::fill(inside, inside + count, false);
    std::fill(Q, Q + count, 1.0);
    std::fill(spread, spread + count, 0.0);
    if (count == 0)
        return;
    const bool parallel = pl.place.directional;
    // Every point's segment towards the light lies within `pad` of the centroid's (convexity):
    // one search of the hierarchy for the batch.
    V3d centroid(0, 0, 0);
    for (size_t k = 0; k < count; ++k)
        centroid += ws_x[k];
    centroid /= double(count);
    double pad = 0;
    for (size_t k = 0; k < count; ++k)
        pad = std::max(pad, (ws_x[k] - centroid).length());
    auto toward = [&](const V3d &x, double &D) {
        if (parallel) {
            D = std::numeric_limits<double>::infinity();
            return pl.place.p;
        }
        const V3d d = pl.place.p - x;
        D = d.length();
        return D > 0 ? d / D : V3d(0, 0, 1);
    };
    double D_c;
    const V3d dir_c = toward(centroid, D_c);
    thread_local std::vector<uint32_t> near;
    near.clear();
    const uint32_t n_occluders = uint32_t(pl.occluders.size());
    if (n_occluders <= SphereBvh::kLeafSize) {
        for (uint32_t p = 0; p < n_occluders; ++p)
            near.push_back(p);
    } else {
        pl.bvh.along({centroid, dir_c}, 0.0, D_c + pad, near, pad * (1 + 1e-9) + 1e-9);
    }
    thread_local std::vector<V3d> dirs;
    thread_local std::vector<double> dists;
    dirs.resize(count);
    dists.resize(count);
    for (size_t k = 0; k < count; ++k)
        dirs[k] = toward(ws_x[k], dists[k]);
    // One more source's own Q (q, its spread s) on point k's segment.
    auto multiply = [&](size_t k, double q, double s) {
        spread[k] = spread[k] * q + s * Q[k];
        Q[k] *= q;
    };
    constexpr size_t kRun = 64;
    float x[kRun], y[kRun], z[kRun], q[kRun], s[kRun];
    size_t which[kRun];
    for (uint32_t p : near) {
        const std::vector<ShadowFrustum> &views = pl.frustums[p];
        if (views.empty())
            continue;
        const Occluder &o = pl.occluders[p];
        auto flush = [&](const ShadowFrustum &f, size_t m) {
            f.transmittance_batch(x, y, z, m, q, s);
            for (size_t j = 0; j < m; ++j)
                multiply(which[j], double(q[j]), double(s[j]));
        };
        size_t m = 0;
        for (size_t k = 0; k < count; ++k) {
            // Where the segment from ws_x[k] towards the light meets the sphere first, if it does.
            double t0, t1;
            if (!sphere_chord({o.center, o.radius}, {ws_x[k], dirs[k]}, t0, t1) || t1 <= 0 || t0 >= dists[k])
                continue;
            V3d at = ws_x[k];
            if (t0 < 0)
                inside[k] = true;
            else // just inside, where the frustum's rays have crossed the whole sphere
                at = ws_x[k] + (t0 + std::min(0.5 * (t1 - t0), 1e-4 * o.radius)) * dirs[k];
            if (views.size() == 6) { // a cube map: the face holding the point
                double sk;
                const double qk = views[size_t(cube_face(at - views[0].light()))].transmittance(at, sk);
                multiply(k, qk, sk);
                continue;
            }
            const V3d os = at - views[0].origin();
            x[m] = float(os.x);
            y[m] = float(os.y);
            z[m] = float(os.z);
            which[m] = k;
            if (++m == kRun) {
                flush(views[0], m);
                m = 0;
            }
        }
        if (m > 0)
            flush(views[0], m);
    }
}

bool LightCache::transmittance(size_t light, const V3d &ws_x, double &Q, double &spread) const {
    if (per_light_[light].composed) {
        bool inside;
        compose_batch(per_light_[light], &ws_x, 1, &inside, &Q, &spread);
        return inside;
    }
    const ShadowFrustum *f = frustum(light, ws_x);
    if (f)
        Q = f->transmittance(ws_x, spread);
    return f != nullptr;
}

void LightCache::transmittance_batch(size_t light, const V3d *ws_x, size_t count, bool *inside, double *Q,
                                     double *spread) const {
    if (per_light_[light].composed)
        return compose_batch(per_light_[light], ws_x, count, inside, Q, spread);
    constexpr size_t kRun = 64;
    float x[kRun], y[kRun], z[kRun], q[kRun], s[kRun];
    // Runs of consecutive points in the same frustum (along a camera ray, mostly all of them),
    // each point's frustum found once.
    const ShadowFrustum *f = count > 0 ? frustum(light, ws_x[0]) : nullptr;
    for (size_t k0 = 0; k0 < count;) {
        size_t k1 = k0 + 1;
        const ShadowFrustum *next = nullptr; // the frustum of ws_x[k1]
        for (; k1 < count; ++k1) {
            next = frustum(light, ws_x[k1]);
            if (next != f || k1 - k0 == kRun)
                break;
        }
        if (f) {
            for (size_t k = k0; k < k1; ++k) {
                const V3d os_x = ws_x[k] - f->origin();
                x[k - k0] = float(os_x.x);
                y[k - k0] = float(os_x.y);
                z[k - k0] = float(os_x.z);
            }
            f->transmittance_batch(x, y, z, k1 - k0, q, s);
        }
        for (size_t k = k0; k < k1; ++k) {
            inside[k] = f != nullptr;
            Q[k] = f ? double(q[k - k0]) : 0.0;
            spread[k] = f ? double(s[k - k0]) : 0.0;
        }
        k0 = k1;
        f = next;
    }
}

size_t LightCache::memory_bytes() const {
    size_t bytes = medium_.cache_tables_bytes();
    for (const PerLight &pl : per_light_)
        for (const auto &views : pl.frustums)
            for (const ShadowFrustum &f : views)
                bytes += f.memory_bytes();
    return bytes;
}

} // namespace pyroclast
