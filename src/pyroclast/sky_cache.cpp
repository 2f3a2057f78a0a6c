#include "pyroclast/sky_cache.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>

namespace pyroclast {

namespace {

// Above this many sources the grids give way to one over the sphere around them all: a grid
// and a shadow map per source and direction cost their set-up each, and a cloud bank's puffs
// overlap.
constexpr size_t kMaxGrids = 64;

// How many grid points around one with density are found: a sample with density lies in a cell
// whose corners all lie within this of a point with density, unless its density is a wisp finer
// than the grid in empty surroundings.
constexpr int kSkyMargin = 2;

// Points per side of a grid of spacing h over a sphere of radius R.
int points_per_side(double R, double h) { return std::max(2, int(std::ceil(2 * R / h)) + 1); }

} // namespace

double sky_cache_spacing(const Medium &medium, double kappa) {
    const double rho_max = medium.max_density();
    const double optical = rho_max > 0 ? kSkyOpticalSpacing / (kappa * rho_max) : std::numeric_limits<double>::infinity();
    double geometric = std::numeric_limits<double>::infinity();
    for (const Sphere &s : medium.spheres())
        if (s.radius > 0)
            geometric = std::min(geometric, s.radius / kSkyPointsPerRadius);
    return std::min({kSkySpacing * light_cache_spacing(medium), optical, geometric});
}

SkyLayout SkyCache::layout(const Medium &medium, double spacing, size_t channels) {
    std::vector<Sphere> spheres;
    for (const Sphere &s : medium.spheres())
        if (s.radius > 0)
            spheres.push_back(s);
    // One grid over the sphere around them all where its shadow maps' rays (its area) are fewer
    // than the per-sphere grids' together, which each march through their neighbours (puffs
    // that overlap: a cumulus of 60 took 8·10⁸ samples per sphere, 6·10⁷ shared), or past
    // kMaxGrids spheres.
    double area = 0;
    for (const Sphere &s : spheres)
        area += s.radius * s.radius;
    const Sphere all = enclosing_sphere(spheres);
    if (spheres.size() > 1 && (spheres.size() > kMaxGrids || all.radius * all.radius < area))
        spheres = {all};
    // Widen the spacing until every grid's points fit the budgets.
    const double budget = std::min(kSkyCachePoints, kSkyCacheBytes / (double(channels) * sizeof(uint16_t)));
    double h = spacing;
    for (;;) {
        double points = 0;
        for (const Sphere &s : spheres)
            points += std::pow(double(points_per_side(s.radius, h)), 3);
        if (points <= budget)
            break;
        h *= 1.05 * std::cbrt(points / budget);
    }
    SkyLayout out{spheres, h, 0};
    for (const Sphere &s : spheres)
        out.points += std::pow(double(points_per_side(s.radius, h)), 3);
    return out;
}

std::vector<double> SkyCache::table_coarsening(const Medium &medium, const SkyLayout &layout) {
    // The grid's rays and steps lie layout.spacing apart: tables finer than that only alias.
    return std::vector<double>(medium.sources().size(), std::max(1.0, layout.spacing / light_cache_spacing(medium)));
}

SkyCache::SkyCache(const Medium &medium, const SkyQuadrature &sky, double spacing, double shadow_step, double kappa,
                   const Cancel &cancel, const SkyView *view)
    : C_(sky.channels().size()),
      scale_(view ? float(henyey_greenstein(1, std::max(std::abs(view->phase.g1), std::abs(view->phase.g2)))) : 1.0f) {
    const SkyLayout plan = layout(medium, spacing, C_);
    const std::vector<Sphere> &spheres = plan.spheres;
    const double h = plan.spacing;
    h_ = h;
    const std::vector<V3d> &omega = sky.directions();
    const std::vector<uint32_t> &channel_of = sky.channel_of();
    // Steps of a spacing along the rays (a point's mean over 256 directions averages their
    // midpoint rule's errors), no longer than kSkyExtinctionSteps extinction lengths.
    const double rho_max = medium.max_density();
    const double step = std::max(shadow_step, std::min(h, rho_max > 0 ? kSkyExtinctionSteps / (kappa * rho_max) : h));
    for (const Sphere &s : spheres) {
        Grid &g = grids_.emplace_back();
        g.n = points_per_side(s.radius, h);
        g.h = 2 * s.radius / (g.n - 1);
        g.lo = s.center - V3d(s.radius);
        g.sphere = s;
        const size_t n = size_t(g.n), points = n * n * n;
        auto ws_point = [&](size_t q) { // point q, x fastest
            return g.lo + g.h * V3d(double(q % n), double((q / n) % n), double(q / (n * n)));
        };
        // The points that a sample with density can read: those within kSkyMargin points of
        // one with density (ρ from the maps). The others see the sky unshadowed: Q = 1 (an
        // isolated wisp finer than the grid, between points that all miss it, is lit so).
        std::vector<uint8_t> needed(points, 0);
        tbb::parallel_for(tbb::blocked_range<size_t>(0, n * n), [&](const tbb::blocked_range<size_t> &rows) {
            std::vector<V3d> p(n);
            std::vector<float> rho(n);
            for (size_t row = rows.begin(); row != rows.end(); ++row) {
                for (size_t m = 0; m < n; ++m)
                    p[m] = ws_point(row * n + m);
                for (size_t m0 = 0; m0 < n; m0 += Medium::kMaxBatch)
                    medium.density_mapped_batch(p.data() + m0, std::min(n - m0, Medium::kMaxBatch), rho.data() + m0);
                for (size_t m = 0; m < n; ++m)
                    needed[row * n + m] = rho[m] > 0;
            }
        });
        for (size_t axis_stride : {size_t(1), n, n * n}) // dilate along x, y, z in turn
            for (int pass = 0; pass < kSkyMargin; ++pass) {
                std::vector<uint8_t> grown = needed;
                for (size_t q = 0; q < points; ++q) {
                    const size_t a = (q / axis_stride) % n;
                    if ((a > 0 && needed[q - axis_stride]) || (a + 1 < n && needed[q + axis_stride]))
                        grown[q] = 1;
                }
                needed = std::move(grown);
            }
        // Per row of points along x, its needed ones: their indices and their offsets from the
        // centre (a point outside the sphere reads Q at the sphere's surface).
        std::vector<uint32_t> row_start(n * n + 1, 0), index;
        std::vector<float> ox, oy, oz;
        for (size_t q = 0; q < points; ++q) {
            if (q % n == 0)
                row_start[q / n] = uint32_t(index.size());
            if (!needed[q])
                continue;
            V3d os_p = ws_point(q) - s.center;
            const double r = os_p.length(), R_in = s.radius * (1 - 1e-6);
            if (r > R_in)
                os_p *= R_in / r;
            index.push_back(uint32_t(q));
            ox.push_back(float(os_p.x));
            oy.push_back(float(os_p.y));
            oz.push_back(float(os_p.z));
        }
        row_start[n * n] = uint32_t(index.size());
        // With a view, each needed point's P(ω_i·n̂) per direction is weighed in, normalised by
        // its mean over the directions (the others hold 1, as without a phase).
        const PhaseEvaluator P(view ? view->phase : Phase{});
        std::vector<V3d> n_hat;
        std::vector<float> inv_mean_P;
        if (view) {
            n_hat.resize(index.size());
            inv_mean_P.resize(index.size());
            tbb::parallel_for(tbb::blocked_range<size_t>(0, index.size()), [&](const tbb::blocked_range<size_t> &r) {
                cancel.check();
                std::vector<double> mu(omega.size()), P_of(omega.size());
                for (size_t k = r.begin(); k != r.end(); ++k) {
                    n_hat[k] = (ws_point(index[k]) - view->ws_eye).normalized();
                    for (size_t i = 0; i < omega.size(); ++i)
                        mu[i] = omega[i].dot(n_hat[k]);
                    P.batch(mu.data(), mu.size(), P_of.data()); // a SIMD vector at a time, the same doubles
                    double sum = 0;
                    for (double p : P_of)
                        sum += p;
                    inv_mean_P[k] = float(double(omega.size()) / sum);
                }
            });
        }
        // The sums per channel over the needed points, channel by channel ([c·E + e], e the
        // entry in index): a direction's lookups add to consecutive floats, where the grid's
        // layout (channels of a point together) would put each of them on a cache line of its own.
        const size_t E = index.size();
        std::vector<float> acc(E * C_, 0.0f);
        for (size_t i = 0; i < omega.size(); ++i) {
            // Optical depth, blended across rays and along them: Q's own blend, convex across a
            // shadow's depth, made the grid bright on every noisy puff (docs/sky.md).
            const ShadowFrustum f = ShadowFrustum::toward(medium, omega[i], s.center, s.radius,
                                                          directional_start(medium, omega[i], s.center, s.radius),
                                                          g.h, step, kappa, cancel, kEverySource,
                                                          FrustumValue::optical_depth);
            samples_ += f.samples();
            const size_t c = channel_of[i];
            const float w = 1.0f / float(sky.members(c)); // the channel's mean: Σ Q / n_c
            // Each row's needed points looked up at once.
            tbb::parallel_for(tbb::blocked_range<size_t>(0, n * n), [&](const tbb::blocked_range<size_t> &rows) {
                std::vector<float> Q(n), spread(n);
                std::vector<double> mu(view ? n : 0), P_of(view ? n : 0);
                for (size_t row = rows.begin(); row != rows.end(); ++row) {
                    const size_t b = row_start[row], count = row_start[row + 1] - b;
                    if (count == 0)
                        continue;
                    f.transmittance_batch(ox.data() + b, oy.data() + b, oz.data() + b, count, Q.data(), spread.data());
                    for (size_t k = 0; k < count; ++k)
                        Q[k] = std::exp(-Q[k]); // the map holds κτ
                    if (view) {
                        for (size_t k = 0; k < count; ++k)
                            mu[k] = omega[i].dot(n_hat[b + k]);
                        P.batch(mu.data(), count, P_of.data());
                    }
                    float *sum = acc.data() + c * E + b;
                    for (size_t k = 0; k < count; ++k)
                        sum[k] += view ? w * Q[k] * float(P_of[k]) * inv_mean_P[b + k] : w * Q[k];
                }
            });
        }
        // At 16 bits, of the most a channel holds; the points not looked up see the sky
        // unshadowed in every channel.
        auto quantised = [&](float v) { return uint16_t(std::lround(std::clamp(v * (1.0f / scale_), 0.0f, 1.0f) * 65535.0f)); };
        g.Q.assign(points * C_, quantised(1.0f));
        tbb::parallel_for(tbb::blocked_range<size_t>(0, E), [&](const tbb::blocked_range<size_t> &r) {
            for (size_t e = r.begin(); e != r.end(); ++e)
                for (size_t c = 0; c < C_; ++c)
                    g.Q[index[e] * C_ + c] = quantised(acc[c * E + e]);
        });
    }
    std::vector<Sphere> covered;
    for (const Grid &g : grids_)
        covered.push_back(g.sphere);
    bvh_ = SphereBvh(covered);
}

const SkyCache::Grid *SkyCache::grid(const V3d &ws_x) const {
    auto holds = [&](uint32_t p) {
        const Sphere &s = grids_[p].sphere;
        return (ws_x - s.center).length2() < s.radius * s.radius;
    };
    if (grids_.size() <= SphereBvh::kLeafSize) {
        for (uint32_t p = 0; p < grids_.size(); ++p)
            if (holds(p))
                return &grids_[p];
        return nullptr;
    }
    thread_local std::vector<uint32_t> near;
    near.clear();
    bvh_.overlapping(ws_x, ws_x, near);
    for (uint32_t p : near)
        if (holds(p))
            return &grids_[p];
    return nullptr;
}

bool SkyCache::channels(const V3d &ws_x, float *Q) const {
    const Grid *g = grid(ws_x);
    if (!g)
        return false;
    // Trilinear between the eight points around ws_x.
    const V3d gs_x = (ws_x - g->lo) / g->h;
    size_t i[3];
    float t[3];
    for (int a = 0; a < 3; ++a) {
        const double c = std::clamp(gs_x[a], 0.0, double(g->n - 1));
        i[a] = std::min(size_t(c), size_t(g->n - 2));
        t[a] = float(c - double(i[a]));
    }
    const size_t n = size_t(g->n);
    std::fill(Q, Q + C_, 0.0f);
    for (int corner = 0; corner < 8; ++corner) {
        const int dx = corner & 1, dy = (corner >> 1) & 1, dz = corner >> 2;
        const float w = (dx ? t[0] : 1 - t[0]) * (dy ? t[1] : 1 - t[1]) * (dz ? t[2] : 1 - t[2]) * (1.0f / 65535.0f);
        const uint16_t *q = g->Q.data() + (((i[2] + dz) * n + i[1] + dy) * n + i[0] + dx) * C_;
        for (size_t c = 0; c < C_; ++c)
            Q[c] += w * float(q[c]);
    }
    for (size_t c = 0; c < C_; ++c)
        Q[c] *= scale_;
    return true;
}

size_t SkyCache::memory_bytes() const {
    size_t bytes = 0;
    for (const Grid &g : grids_)
        bytes += g.Q.size() * sizeof(uint16_t);
    return bytes;
}

} // namespace pyroclast
