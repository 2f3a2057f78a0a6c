#include "pyroclast/multiple_scattering.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <limits>

namespace pyroclast {

namespace {

// A walk's weight below this fraction of its start plays Russian roulette (survives half the
// time at twice the weight): unbiased, and a walk in a white cloud ends.
constexpr double kRouletteWeight = 0.05;

// Most collisions of one walk, null ones included: a guard against a walk that never leaves a
// vast white medium (the light it would still carry is lost; no scene of the tests comes near).
constexpr uint64_t kMaxEvents = uint64_t(1) << 20;

// Passes of the binomial filter over the tallies (see the end of ScatteringGrid's build).
constexpr int kSmoothingPasses = 1;

// Spheres that walks from outside aim at, at most (past it, the sphere around the grid): a walk
// counts the spheres its line meets.
constexpr size_t kMaxAimed = 64;

// Walks a task takes: the grain of the parallel loop and of the cancellation poll.
constexpr uint64_t kWalksPerTask = 64;

// Tallies are integers in units of 2⁻²⁴ of a walk's mean weight times h: a tally is at most
// 24·√3 of them (a channel of a corner's source against its cell's mean, the longest chord of a
// cell), so a point's sum fits 64 bits for 10¹⁰ flights, and integers add up to the same bits in
// any order.
constexpr double kTallyUnits = 16777216.0;

// SplitMix64 (Steele, Lea & Flood 2014): each walk its own stream, keyed by its number, so that
// a walk draws the same numbers on whichever thread runs it.
class Rng {
  public:
    explicit Rng(uint64_t key) : s_(mix(key)) {}
    /// Uniform in [0, 1).
    double uniform() { return double(next() >> 11) * 0x1.0p-53; }

  private:
    static uint64_t mix(uint64_t z) {
        z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
        z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
        return z ^ (z >> 31);
    }
    uint64_t next() { return mix(s_ += 0x9e3779b97f4a7c15ULL); }
    uint64_t s_;
};

// The unit vector at cos θ = mu from the unit vector d, at azimuth phi about it (the orthonormal
// basis of Duff et al. 2017, "Building an Orthonormal Basis, Revisited").
V3d about(const V3d &d, double mu, double phi) {
    const double sign = std::copysign(1.0, d.z);
    const double a = -1.0 / (sign + d.z), b = d.x * d.y * a;
    const V3d t(1 + sign * d.x * d.x * a, sign * b, -sign * d.x), s(b, sign + d.y * d.y * a, -d.y);
    const double sin_theta = std::sqrt(std::max(0.0, 1 - mu * mu));
    return (sin_theta * std::cos(phi)) * t + (sin_theta * std::sin(phi)) * s + mu * d;
}

// A travel direction after scattering from travel direction d: cos θ drawn from the phase, one
// lobe chosen by its weight, each by inverting Henyey–Greenstein's distribution,
// cos θ = (1 + g² − ((1 − g²)/(1 − g + 2gξ))²)/(2g) (g > 0 forward, as the format's μ).
V3d scatter(const V3d &d, const Phase *phase, Rng &rng) {
    const double xi = rng.uniform();
    double mu = 1 - 2 * xi;
    if (phase) {
        const double g = rng.uniform() < phase->w ? phase->g2 : phase->g1;
        if (std::abs(g) > 1e-4) {
            const double s = (1 - g * g) / (1 - g + 2 * g * xi);
            mu = std::clamp((1 + g * g - s * s) / (2 * g), -1.0, 1.0);
        }
    }
    return about(d, mu, 2 * M_PI * rng.uniform()).normalized();
}

// A uniform direction.
V3d uniform_direction(Rng &rng) { return about(V3d(0, 0, 1), 1 - 2 * rng.uniform(), 2 * M_PI * rng.uniform()); }

} // namespace

bool ScatteringGrid::layout(const Medium &medium, const ScatterFootprint &footprint, V3d &lo, double &h, int n[3]) {
    V3d hi(-std::numeric_limits<double>::infinity());
    lo = V3d(std::numeric_limits<double>::infinity());
    for (const Sphere &s : medium.spheres())
        if (s.radius > 0)
            for (int a = 0; a < 3; ++a) {
                lo[a] = std::min(lo[a], s.center[a] - s.radius);
                hi[a] = std::max(hi[a], s.center[a] + s.radius);
            }
    if (!(lo.x <= hi.x))
        return false;
    const V3d extent = hi - lo;
    h = std::min(kScatterFreePathsPerCell * footprint.free_path,
                 std::max(kScatterPixelsPerCell * footprint.pixel, std::max({extent.x, extent.y, extent.z}) / kScatterCellsPerSide));
    for (;;) {
        double points = 1;
        for (int a = 0; a < 3; ++a) {
            n[a] = std::max(2, int(std::ceil(extent[a] / h)) + 1);
            points *= n[a];
        }
        if (points <= double(kScatterGridPoints))
            return true;
        h *= 1.01 * std::cbrt(points / double(kScatterGridPoints));
    }
}

ScatteringGrid::ScatteringGrid(const Medium &medium, double kappa, const std::vector<ScatterSource> &sources,
                               const Phase *phase, uint32_t seed, const ScatterFootprint &footprint,
                               const Cancel &cancel) {
    if (!layout(medium, footprint, lo_, h_, n_))
        return;
    inv_h_ = 1 / h_;
    const int nx = n_[0], ny = n_[1], nz = n_[2];
    const size_t points = size_t(nx) * size_t(ny) * size_t(nz);
    u_.assign(points, Color(0, 0, 0));

    // The medium at the grid's points: σ_t = κ·ρ, σ_s = ρc (the format's step form gains
    // ρ·c·F·Q per unit length: c is the scattering coefficient per unit density), and ρe.
    std::vector<float> sigma_t(points, 0.0f);
    std::vector<Color> sigma_s(points, Color(0, 0, 0)), rho_e;
    // Where the sources' phases differ, each point's σ_t·ḡ, ḡ the mean cosine of their
    // density-weighted mixture there: a collision scatters by a Henyey–Greenstein lobe of the
    // ḡ there, the mixture's first moment, and its flux is weighed by it.
    const bool mixed = medium.anisotropic() && !phase;
    std::vector<float> sigma_t_g(mixed ? points : 0, 0.0f);
    const bool emission = std::any_of(sources.begin(), sources.end(), [](const ScatterSource &s) { return !s.light && !s.sky; });
    if (emission)
        rho_e.assign(points, Color(0, 0, 0));
    auto point = [&](int i, int j, int k) { return lo_ + h_ * V3d(i, j, k); };
    tbb::parallel_for(tbb::blocked_range<int>(0, ny * nz), [&](const tbb::blocked_range<int> &rows) {
        V3d ws_p[Medium::kMaxBatch];
        MediumSample m[Medium::kMaxBatch];
        float rho_g[Medium::kMaxBatch];
        for (int row = rows.begin(); row != rows.end(); ++row) {
            cancel.check();
            const int j = row % ny, k = row / ny;
            for (int i0 = 0; i0 < nx; i0 += int(Medium::kMaxBatch)) {
                const int count = std::min(nx - i0, int(Medium::kMaxBatch));
                for (int a = 0; a < count; ++a)
                    ws_p[a] = point(i0 + a, j, k);
                medium.sample_batch(ws_p, size_t(count), m);
                if (mixed)
                    medium.mean_cosine_batch(ws_p, size_t(count), rho_g);
                for (int a = 0; a < count; ++a) {
                    const size_t v = index(i0 + a, j, k);
                    sigma_t[v] = float(kappa) * m[a].rho;
                    sigma_s[v] = m[a].rho_c;
                    if (emission)
                        rho_e[v] = m[a].rho_e;
                    if (mixed)
                        sigma_t_g[v] = float(kappa) * rho_g[a];
                }
            }
        }
    });
    // Delta tracking (Woodcock) against the largest extinction: collisions at rate σ̄, real with
    // probability σ_t(x)/σ̄ (trilinear between the points), the rest null.
    const float sigma_bar = *std::max_element(sigma_t.begin(), sigma_t.end());
    if (!(sigma_bar > 0))
        return;

    const int cx = nx - 1, cy = ny - 1, cz = nz - 1;
    const size_t cells = size_t(cx) * size_t(cy) * size_t(cz);
    auto cell_corner = [&](size_t c) { return index(int(c % size_t(cx)), int(c / size_t(cx) % size_t(cy)), int(c / (size_t(cx) * size_t(cy)))); };
    const size_t dx = 1, dy = size_t(nx), dz = size_t(nx) * size_t(ny);
    const size_t corner_offset[8] = {0, dx, dy, dx + dy, dz, dz + dx, dz + dy, dz + dx + dy};

    size_t dense = 0;
    for (float st : sigma_t)
        dense += st > 0;
    // Each source's power (what it adds to the image, to share the walks by) and, for the
    // emission, where its walks start: the cells with emission and their cumulative power, a
    // cell's the mean of its corners' ρe (a trilinear ρe's integral over the cell, over h³), of
    // the channels' mean.
    struct Start {
        std::vector<size_t> cells;
        std::vector<double> cdf;
        double total = 0;
        uint64_t walks = 0;
    };
    auto cell_power = [&](size_t c) {
        const size_t v0 = cell_corner(c);
        double sum = 0;
        for (size_t o : corner_offset)
            sum += double(rho_e[v0 + o].x) + double(rho_e[v0 + o].y) + double(rho_e[v0 + o].z);
        return sum / 24;
    };
    const V3d box_hi = lo_ + h_ * V3d(cx, cy, cz), centre = 0.5 * (lo_ + box_hi);
    const double R = 0.5 * (box_hi - lo_).length(), h3 = h_ * h_ * h_;
    // Walks that come from outside aim at the sources' bounding spheres (at most kMaxAimed of
    // them; else at the grid's): through a disk across their direction that covers a sphere
    // chosen by its area, or within the cone that holds a sphere chosen by its solid angle. At
    // a point that `count` spheres' disks or cones hold, the walks' density is count/Σ, so a
    // walk carries Σ/(count·N): no walk is spent on the empty space between puffs.
    std::vector<Sphere> aimed;
    for (const Sphere &sp : medium.spheres())
        if (sp.radius > 0)
            aimed.push_back(sp);
    if (aimed.size() > kMaxAimed)
        aimed = {Sphere{centre, R}};
    std::vector<double> area_cdf;
    double area_sum = 0;
    for (const Sphere &sp : aimed)
        area_cdf.push_back(area_sum += M_PI * sp.radius * sp.radius);
    auto pick = [](const std::vector<double> &cdf, double u) {
        return size_t(std::min<ptrdiff_t>(std::upper_bound(cdf.begin(), cdf.end(), u * cdf.back()) - cdf.begin(),
                                          ptrdiff_t(cdf.size()) - 1));
    };
    // How many spheres the line through p along d meets (`from_point`: the ray from p, or p
    // inside).
    auto meets = [&](const V3d &p, const V3d &d, bool from_point) {
        int count = 0;
        for (const Sphere &sp : aimed) {
            const V3d to = sp.center - p;
            const double t = to.dot(d), r2 = sp.radius * sp.radius;
            const double miss2 = (to - t * d).length2();
            if (from_point && to.length2() <= r2)
                ++count;
            else if (miss2 <= r2 && (!from_point || t > 0))
                ++count;
        }
        return std::max(count, 1);
    };
    // A point light's cones: solid angle per sphere (4π for one it lies in), and their CDF.
    auto cones = [&](const V3d &P, std::vector<double> &cdf) {
        cdf.clear();
        double sum = 0;
        for (const Sphere &sp : aimed) {
            const double d = (sp.center - P).length();
            cdf.push_back(sum += d > sp.radius ? 2 * M_PI * (1 - std::sqrt(1 - (sp.radius / d) * (sp.radius / d))) : 4 * M_PI);
        }
        return sum;
    };
    const double sky_area = area_sum / h3;
    std::vector<Start> starts(sources.size());
    double all = 0;
    for (size_t s = 0; s < sources.size(); ++s) {
        Start &start = starts[s];
        if (sources[s].sky) {
            const Color &K = sources[s].sky_mean;
            start.total = (double(K.x) + double(K.y) + double(K.z)) / 3 * sky_area;
            all += start.total;
            continue;
        }
        if (sources[s].light) {
            // F·V at the grid's centre over the area the walks come through, or the cone's
            // solid angle times the distance squared (their sum's order, to share the walks).
            const Color FV = sources[s].light(centre);
            const double mean = (double(FV.x) + double(FV.y) + double(FV.z)) / 3;
            const double d = (centre - sources[s].place.p).length();
            std::vector<double> cdf;
            start.total = sources[s].place.directional ? mean * sky_area
                                                       : mean * cones(sources[s].place.p, cdf) * std::max(d, R) * std::max(d, R) / h3;
            all += start.total;
            continue;
        }
        for (size_t c = 0; c < cells; ++c)
            if (const double p = cell_power(c); p > 0) {
                start.cells.push_back(c);
                start.cdf.push_back(start.total += p);
            }
        all += start.total;
    }
    if (!(all > 0))
        return;
    // kWalksPerPoint walks per grid point with density (fewer in cells finer than a pixel),
    // shared between the sources by their power, so that every walk starts with the same mean
    // weight Σm/N and one tally unit serves them all.
    const double per_point = footprint.pixel > h_ ? kWalksPerPoint * (h_ / footprint.pixel) * (h_ / footprint.pixel)
                                                  : kWalksPerPoint;
    const uint64_t walks = std::clamp<uint64_t>(uint64_t(per_point * double(dense)), kMinWalks, kMaxWalks);
    for (Start &start : starts)
        start.walks = start.total > 0 ? std::max<uint64_t>(1, uint64_t(std::llround(double(walks) * start.total / all))) : 0;
    const double mean_weight = all / double(walks);
    // A tally of 1 is `unit` (a weight times a length); W·ℓ adds W·ℓ·per_length.
    const double unit = mean_weight * h_ / kTallyUnits, per_length = 1 / unit;
    // With a phase that is not isotropic, the flux too: J = (1/4π)∫ω·L dω of the channels' mean
    // (its direction; each channel scaled by its u), tallied as W̄·ℓ·ω, and the second moment
    // K = (1/4π)∫ω ω·L dω (xx, yy, zz, xy, xz, yz) as W̄·ℓ·ω ω: a forward-peaked collided
    // radiance has more towards its peak than the P1 radiance. A point's tallies lie together
    // (u's three channels, then J's, then K's), one or two cache lines a crossing.
    const double g = phase ? phase->mean_cosine() : 0.0;
    const bool anisotropic = g != 0 || mixed;
    const size_t stride = anisotropic ? 12 : 3;
    std::vector<int64_t> tally(stride * points, 0);
    // The collided fluence's track-length estimator: a flight of weight W adds W·ℓ to each grid
    // point whose cell (the cube of side h about it) it crosses, ℓ its length in there
    // (Amanatides & Woo's traversal); the flight is cut where it leaves the grid. Returns the
    // cells it added to.
    auto tally_segment = [&](const V3d &p, const V3d &dir, double len, const double *W) {
        const V3d g = (p - lo_) * inv_h_ + V3d(0.5);
        int c[3], step[3];
        double t_max[3], t_delta[3];
        for (int a = 0; a < 3; ++a) {
            c[a] = int(std::floor(g[a]));
            if (dir[a] > 0) {
                step[a] = 1;
                t_delta[a] = h_ / dir[a];
                t_max[a] = (c[a] + 1 - g[a]) * t_delta[a];
            } else if (dir[a] < 0) {
                step[a] = -1;
                t_delta[a] = -h_ / dir[a];
                t_max[a] = (g[a] - c[a]) * t_delta[a];
            } else {
                step[a] = 0;
                t_delta[a] = t_max[a] = std::numeric_limits<double>::infinity();
            }
        }
        uint64_t added = 0;
        for (double t = 0; t < len;) {
            if (c[0] < 0 || c[1] < 0 || c[2] < 0 || c[0] >= nx || c[1] >= ny || c[2] >= nz)
                break;
            const int a = t_max[0] < t_max[1] ? (t_max[0] < t_max[2] ? 0 : 2) : (t_max[1] < t_max[2] ? 1 : 2);
            const double t_next = std::min(t_max[a], len), l = (t_next - t) * per_length;
            const size_t v = stride * index(c[0], c[1], c[2]);
            for (int ch = 0; ch < 3; ++ch)
                std::atomic_ref<int64_t>(tally[v + size_t(ch)]).fetch_add(int64_t(W[ch] * l + 0.5), std::memory_order_relaxed);
            if (anisotropic) {
                const double mean = (W[0] + W[1] + W[2]) / 3 * l;
                const double moments[9] = {dir.x, dir.y, dir.z, dir.x * dir.x, dir.y * dir.y, dir.z * dir.z,
                                           dir.x * dir.y, dir.x * dir.z, dir.y * dir.z};
                for (int a = 0; a < 9; ++a)
                    std::atomic_ref<int64_t>(tally[v + 3 + size_t(a)])
                        .fetch_add(std::llround(mean * moments[a]), std::memory_order_relaxed);
            }
            ++added;
            t = t_next;
            c[a] += step[a];
            t_max[a] += t_delta[a];
        }
        return added;
    };
    for (size_t s = 0; s < sources.size(); ++s) {
        const Start &start = starts[s];
        if (start.walks == 0)
            continue;
        const ScatterSource &source = sources[s];
        const uint64_t N = start.walks;
        std::atomic<uint64_t> events{0}, tallies{0};
        tbb::parallel_for(tbb::blocked_range<uint64_t>(0, (N + kWalksPerTask - 1) / kWalksPerTask),
                          [&](const tbb::blocked_range<uint64_t> &tasks) {
            uint64_t task_events = 0, task_tallies = 0;
            for (uint64_t task = tasks.begin(); task != tasks.end(); ++task) {
                cancel.check();
                for (uint64_t w = task * kWalksPerTask; w < std::min(N, (task + 1) * kWalksPerTask); ++w) {
                    Rng rng(uint64_t(seed) * 0x9e3779b97f4a7c15ULL + uint64_t(s + 1) * 0xc2b2ae3d27d4eb4fULL + w);
                    V3d p, dir;
                    double W[3];
                    // Whether the walk has scattered (and tallies its flights).
                    bool collided = true;
                    // A light's walk finds its weight at its first collision: F·V there times
                    // light_scale (times D² from a point light).
                    double light_scale = 0;
                    if (source.sky || source.light) {
                        const bool from_disk = source.sky || source.place.directional;
                        if (from_disk) {
                            // Through the disk across ω of a sphere chosen by its area, from
                            // upstream of the whole grid.
                            const V3d omega = source.sky ? uniform_direction(rng) : source.place.p;
                            const Sphere &sp = aimed[pick(area_cdf, rng.uniform())];
                            const double r = sp.radius * std::sqrt(rng.uniform());
                            p = sp.center + r * about(omega, 0.0, 2 * M_PI * rng.uniform());
                            const double share = 1.0 / meets(p, omega, false);
                            p += (2 * R + (sp.center - centre).length()) * omega;
                            dir = -omega;
                            if (source.sky) {
                                const Color K = source.sky(omega);
                                const double scale = share * sky_area / double(N);
                                W[0] = K.x * scale, W[1] = K.y * scale, W[2] = K.z * scale;
                            } else {
                                light_scale = share * sky_area / double(N);
                            }
                        } else {
                            // From a point light, within the cone of a sphere chosen by its solid
                            // angle: the light's F·V arrives at distance D where the walks'
                            // density is count·N/(Ω_sum·D²), so a walk carries F·V·Ω_sum·D²/(count·N).
                            thread_local std::vector<double> cone_cdf;
                            p = source.place.p;
                            const double omega_sum = cones(p, cone_cdf);
                            const size_t i = pick(cone_cdf, rng.uniform());
                            const V3d to = aimed[i].center - p;
                            const double d = to.length();
                            if (d > aimed[i].radius) {
                                const double cos_a = std::sqrt(std::max(0.0, 1 - (aimed[i].radius / d) * (aimed[i].radius / d)));
                                dir = about(to / d, 1 - rng.uniform() * (1 - cos_a), 2 * M_PI * rng.uniform()).normalized();
                            } else {
                                dir = uniform_direction(rng);
                            }
                            light_scale = omega_sum / (meets(p, dir, true) * h3 * double(N));
                        }
                        // On to where it enters the grid's box (slabs), if it does.
                        double t0 = 0, t1 = std::numeric_limits<double>::infinity();
                        for (int a = 0; a < 3; ++a) {
                            const double inv = 1 / dir[a];
                            double ta = (lo_[a] - p[a]) * inv, tb = (box_hi[a] - p[a]) * inv;
                            if (ta > tb)
                                std::swap(ta, tb);
                            t0 = std::max(t0, ta);
                            t1 = std::min(t1, tb);
                        }
                        if (!(t0 < t1))
                            continue;
                        p += (t0 + 1e-9 * h_) * dir;
                        collided = false;
                    } else {
                        // A walk starts in a cell with probability ∝ its power (stratified),
                        // uniformly within it: density m_c/(Σm·h³) at x, so
                        // its weight is q(x)·Σm/(m_c·N) (times h³, which the tally's division
                        // by a point's volume h³ cancels).
                        const double target = (double(w) + rng.uniform()) / double(N) * start.total;
                        const size_t at = std::min(size_t(std::upper_bound(start.cdf.begin(), start.cdf.end(), target) -
                                                          start.cdf.begin()),
                                                   start.cells.size() - 1);
                        const size_t c = start.cells[at];
                        const size_t v0 = cell_corner(c);
                        const double f[3] = {rng.uniform(), rng.uniform(), rng.uniform()};
                        const V3d cell_lo = point(int(c % size_t(cx)), int(c / size_t(cx) % size_t(cy)),
                                                  int(c / (size_t(cx) * size_t(cy))));
                        p = cell_lo + h_ * V3d(f[0], f[1], f[2]);
                        Color qx(0, 0, 0);
                        for (int o = 0; o < 8; ++o) {
                            const double wt = ((o & 1) ? f[0] : 1 - f[0]) * ((o & 2) ? f[1] : 1 - f[1]) *
                                              ((o & 4) ? f[2] : 1 - f[2]);
                            qx += float(wt) * rho_e[v0 + corner_offset[o]];
                        }
                        const double scale = start.total / (cell_power(c) * double(N));
                        W[0] = qx.x * scale, W[1] = qx.y * scale, W[2] = qx.z * scale;
                        dir = uniform_direction(rng);
                    }
                    double W0 = light_scale > 0 ? 1.0 : std::max({W[0], W[1], W[2]});
                    if (!(W0 > 0))
                        continue;
                    for (uint64_t e = 0; e < kMaxEvents; ++e) {
                        const double t = -std::log1p(-rng.uniform()) / double(sigma_bar);
                        if (collided)
                            task_tallies += tally_segment(p, dir, t, W);
                        p += t * dir;
                        const V3d g = (p - lo_) * inv_h_;
                        if (!(g.x >= 0 && g.y >= 0 && g.z >= 0 && g.x <= cx && g.y <= cy && g.z <= cz))
                            break;
                        ++task_events;
                        const int i = std::min(int(g.x), cx - 1), j = std::min(int(g.y), cy - 1),
                                  k = std::min(int(g.z), cz - 1);
                        const double fx = g.x - i, fy = g.y - j, fz = g.z - k;
                        const size_t c0 = index(i, j, k);
                        double st = 0, wt[8];
                        for (int o = 0; o < 8; ++o) {
                            wt[o] = ((o & 1) ? fx : 1 - fx) * ((o & 2) ? fy : 1 - fy) * ((o & 4) ? fz : 1 - fz);
                            st += wt[o] * double(sigma_t[c0 + corner_offset[o]]);
                        }
                        if (rng.uniform() * double(sigma_bar) >= st)
                            continue; // a null collision
                        if (light_scale > 0) {
                            // A light's first collision: its weight, and the phase about its
                            // direction (the first scattering, which single scattering has).
                            const Color FV = source.light(p);
                            const double scale = light_scale * (source.place.directional ? 1.0 : (p - source.place.p).length2());
                            W[0] = FV.x * scale, W[1] = FV.y * scale, W[2] = FV.z * scale;
                            W0 = std::max({W[0], W[1], W[2]});
                            light_scale = 0;
                            if (!(W0 > 0))
                                break;
                        }
                        // A real one: the walk goes on with the albedo σ_s/σ_t of each channel.
                        double ss[3] = {0, 0, 0};
                        for (int o = 0; o < 8; ++o) {
                            const Color &a = sigma_s[c0 + corner_offset[o]];
                            ss[0] += wt[o] * a.x;
                            ss[1] += wt[o] * a.y;
                            ss[2] += wt[o] * a.z;
                        }
                        for (int ch = 0; ch < 3; ++ch)
                            W[ch] *= std::min(1.0, ss[ch] / st);
                        const double W_max = std::max({W[0], W[1], W[2]});
                        if (!(W_max > 0))
                            break; // absorbed
                        if (W_max < kRouletteWeight * W0) {
                            if (rng.uniform() < 0.5)
                                break;
                            for (double &x : W)
                                x *= 2;
                        }
                        if (mixed) {
                            double stg = 0;
                            for (int o = 0; o < 8; ++o)
                                stg += wt[o] * double(sigma_t_g[c0 + corner_offset[o]]);
                            // A convex blend of the sources' g, inside (−1, 1) but for the
                            // floats' rounding.
                            const Phase local{std::clamp(stg / st, -1 + 1e-6, 1 - 1e-6), 0, 0};
                            dir = scatter(dir, &local, rng);
                        } else {
                            dir = scatter(dir, phase, rng);
                        }
                        collided = true;
                    }
                }
            }
            events.fetch_add(task_events, std::memory_order_relaxed);
            tallies.fetch_add(task_tallies, std::memory_order_relaxed);
        });
        stats_.photons += N;
        stats_.events += events.load();
        stats_.tallies += tallies.load();
    }
    // u = Σ W·ℓ / h³ (h³ already left out of the weights).
    tbb::parallel_for(tbb::blocked_range<size_t>(0, points), [&](const tbb::blocked_range<size_t> &r) {
        for (size_t v = r.begin(); v != r.end(); ++v)
            u_[v] = Color(float(double(tally[stride * v]) * unit), float(double(tally[stride * v + 1]) * unit),
                          float(double(tally[stride * v + 2]) * unit));
    });
    if (anisotropic) {
        // The in-scattered light of the P1 radiance L ≈ u + 3·J·ω is u + 3g·J·ω_o (HG's first
        // moment is g): stored as the factor 3g·J·ω_o/ū's vector 3g·J/ū, ū the channels' mean u.
        // Where phases differ, g is the point's ḡ.
        // The P2 radiance adds (15/2)·(K − u·I/3):(ω ω − I/3), which the phase's second
        // Legendre moment m₂ (HG's is g²) scatters towards ω_o: the factor's ω_o·B·ω_o with
        // B = (15/2)·m₂·(K/ū − I/3), stored as its diagonal and its xy, xz, yz. Where phases
        // differ, m₂ is ḡ², one lobe's.
        const double m2 = phase ? phase->second_moment() : 0.0;
        flux_.resize(points);
        moment_diagonal_.resize(points);
        moment_off_.resize(points);
        for (size_t v = 0; v < points; ++v) {
            const int64_t *t = &tally[stride * v];
            const double mean = (double(t[0]) + double(t[1]) + double(t[2])) / 3;
            const double g_v = !mixed ? g : sigma_t[v] > 0 ? double(sigma_t_g[v]) / double(sigma_t[v]) : 0.0;
            const double m2_v = !mixed ? m2 : g_v * g_v;
            if (!(mean > 0)) {
                flux_[v] = moment_diagonal_[v] = moment_off_[v] = V3f(0, 0, 0);
                continue;
            }
            const double f = 3 * g_v / mean, b = 7.5 * m2_v / mean;
            const int64_t *J = t + 3, *K = t + 6;
            flux_[v] = V3f(float(f * double(J[0])), float(f * double(J[1])), float(f * double(J[2])));
            moment_diagonal_[v] = V3f(float(b * double(K[0]) - 2.5 * m2_v), float(b * double(K[1]) - 2.5 * m2_v),
                                      float(b * double(K[2]) - 2.5 * m2_v));
            moment_off_[v] = V3f(float(b * double(K[3])), float(b * double(K[4])), float(b * double(K[5])));
        }
    }
    // The tallies' noise is independent from point to point while u is smooth over a mean free
    // path: kSmoothingPasses of the binomial filter [1 2 1]/4 along each axis (the weights of
    // the points that the grid's edge leaves out given back to the rest) take the noise's
    // variance to (3/8)³ ≈ 5% a pass, for a blur of h/√2 each.
    smooth(u_);
    if (!flux_.empty()) {
        smooth(flux_);
        smooth(moment_diagonal_);
        smooth(moment_off_);
    }
}

void ScatteringGrid::smooth(std::vector<V3f> &field) const {
    for (int pass = 0; pass < kSmoothingPasses; ++pass)
        for (int axis = 0; axis < 3; ++axis) {
            const size_t stride = axis == 0 ? 1 : axis == 1 ? size_t(n_[0]) : size_t(n_[0]) * size_t(n_[1]);
            const int len = n_[axis], other1 = n_[(axis + 1) % 3], other2 = n_[(axis + 2) % 3];
            tbb::parallel_for(tbb::blocked_range<int>(0, other1 * other2), [&](const tbb::blocked_range<int> &r) {
                std::vector<V3f> row(static_cast<size_t>(len));
                for (int o = r.begin(); o != r.end(); ++o) {
                    int c[3];
                    c[axis] = 0;
                    c[(axis + 1) % 3] = o % other1;
                    c[(axis + 2) % 3] = o / other1;
                    const size_t v0 = index(c[0], c[1], c[2]);
                    for (int t = 0; t < len; ++t)
                        row[size_t(t)] = field[v0 + size_t(t) * stride];
                    for (int t = 0; t < len; ++t) {
                        V3f sum = 2.0f * row[size_t(t)];
                        float weight = 2;
                        if (t > 0)
                            sum += row[size_t(t - 1)], weight += 1;
                        if (t + 1 < len)
                            sum += row[size_t(t + 1)], weight += 1;
                        field[v0 + size_t(t) * stride] = sum / weight;
                    }
                }
            });
        }
}

Color ScatteringGrid::radiance(const V3d &ws_x, const V3d &ws_dir) const {
    if (u_.empty())
        return Color(0, 0, 0);
    const V3d g = (ws_x - lo_) * inv_h_;
    if (!(g.x >= 0 && g.y >= 0 && g.z >= 0 && g.x <= n_[0] - 1 && g.y <= n_[1] - 1 && g.z <= n_[2] - 1))
        return Color(0, 0, 0);
    const int i = std::min(int(g.x), n_[0] - 2), j = std::min(int(g.y), n_[1] - 2), k = std::min(int(g.z), n_[2] - 2);
    const float fx = float(g.x - i), fy = float(g.y - j), fz = float(g.z - k);
    const size_t dx = 1, dy = size_t(n_[0]), dz = size_t(n_[0]) * size_t(n_[1]);
    const size_t v = index(i, j, k);
    auto trilinear = [&](const std::vector<V3f> &f) {
        auto lerp = [](const V3f &a, const V3f &b, float t) { return a + t * (b - a); };
        const V3f x00 = lerp(f[v], f[v + dx], fx), x10 = lerp(f[v + dy], f[v + dy + dx], fx);
        const V3f x01 = lerp(f[v + dz], f[v + dz + dx], fx), x11 = lerp(f[v + dz + dy], f[v + dz + dy + dx], fx);
        return lerp(lerp(x00, x10, fy), lerp(x01, x11, fy), fz);
    };
    const Color u = trilinear(u_);
    if (flux_.empty())
        return u;
    // Towards the camera the light travels along ω_o = −n̂.
    const V3f f = trilinear(flux_), d = trilinear(moment_diagonal_), o = trilinear(moment_off_);
    const float x = float(ws_dir.x), y = float(ws_dir.y), z = float(ws_dir.z);
    const float factor = 1.0f - (f.x * x + f.y * y + f.z * z) + d.x * x * x + d.y * y * y + d.z * z * z +
                         2 * (o.x * x * y + o.y * x * z + o.z * y * z);
    return std::max(0.0f, factor) * u;
}

} // namespace pyroclast
