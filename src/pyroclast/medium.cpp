#include "pyroclast/medium.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <array>
#include <cmath>

namespace pyroclast {

namespace {

// The box around a batch of points (a stretch of one ray, usually).
struct Box {
    V3d lo, hi;
};

Box box_around(const V3d *ws_p, size_t n) {
    Box b{ws_p[0], ws_p[0]};
    for (size_t i = 1; i < n; ++i)
        for (int a = 0; a < 3; ++a) {
            b.lo[a] = std::min(b.lo[a], ws_p[i][a]);
            b.hi[a] = std::max(b.hi[a], ws_p[i][a]);
        }
    return b;
}

// The puffs a query may meet, reused so that sampling allocates nothing per batch.
std::vector<uint32_t> &candidates() {
    thread_local std::vector<uint32_t> scratch;
    scratch.clear();
    return scratch;
}

// The puff's bounding sphere widened past the float rounding of the puff's own test (relative
// 10⁻⁵ ≫ 2⁻²³): where a point lies outside it the density is exactly 0.
constexpr double kRadiusMargin = 1e-5, kRadiusSlack = 1e-9; // relative, world units
double safe_radius(const PuffDensity &puff) { return puff.bounding_radius() * (1 + kRadiusMargin) + kRadiusSlack; }

// Whether the puff's bounding sphere misses the box (safe_radius): then its density is exactly
// 0 at every point of the batch and the puff can be left out without changing a bit.
bool misses(const PuffDensity &puff, const Box &b) {
    double d2 = 0;
    for (int a = 0; a < 3; ++a) {
        const double c = puff.center()[a];
        const double gap = c < b.lo[a] ? b.lo[a] - c : (c > b.hi[a] ? c - b.hi[a] : 0.0);
        d2 += gap * gap;
    }
    const double R = safe_radius(puff);
    return d2 > R * R;
}

// ρ at ws_p[i], 0 < n ≤ PuffDensity::kMaxBatch, from the puffs' displacement maps (the puffs
// `near` the box, less those whose spheres miss it, which holds every point) and the volumes.
void mapped_density(const std::vector<PuffDensity> &puffs, const std::vector<uint32_t> &near,
                    const std::vector<std::shared_ptr<const VolumeGrid>> &volumes, const V3d *ws_p, size_t n,
                    const Box &box, float *rho) {
    std::fill(rho, rho + n, 0.0f);
    float x[PuffDensity::kMaxBatch], y[PuffDensity::kMaxBatch], z[PuffDensity::kMaxBatch];
    for (size_t i = 0; i < n; ++i) {
        x[i] = float(ws_p[i].x);
        y[i] = float(ws_p[i].y);
        z[i] = float(ws_p[i].z);
    }
    for (uint32_t p : near)
        if (!misses(puffs[p], box))
            puffs[p].add_density_mapped(x, y, z, n, rho);
    for (const auto &volume : volumes)
        volume->add_density_batch(ws_p, n, rho);
}

// ρ and ρc at ws_p[i], 0 < n ≤ PuffDensity::kMaxBatch, from the puffs `near` the box (which
// holds every point), less those whose spheres miss it: puff by puff, in the order of sample(),
// so that the sums are the same floats.
void sample_in_box(const std::vector<PuffDensity> &puffs, const std::vector<uint32_t> &near,
                   const std::vector<std::shared_ptr<const VolumeGrid>> &volumes, const V3d *ws_p, size_t n,
                   const Box &box, MediumSample *out) {
    for (size_t i = 0; i < n; ++i)
        out[i] = MediumSample{};
    float rho[PuffDensity::kMaxBatch];
    for (uint32_t p : near) {
        const PuffDensity &puff = puffs[p];
        if (misses(puff, box))
            continue;
        puff.density_batch(ws_p, n, rho);
        for (size_t i = 0; i < n; ++i)
            if (rho[i] > 0) {
                out[i].rho += rho[i];
                out[i].rho_c += rho[i] * puff.color();
            }
    }
    for (const auto &volume : volumes)
        volume->sample_batch(ws_p, n, out);
}

} // namespace

const std::vector<uint32_t> &Medium::puffs_near(const V3d &lo, const V3d &hi) const {
    if (puffs_.size() <= SphereBvh::kLeafSize)
        return all_; // one leaf: every puff, with no search
    std::vector<uint32_t> &out = candidates();
    // Points found in float from puff-local offsets lie within about 10⁻⁷ world units of their
    // double positions: a margin far above that, so that no puff they are inside is left out.
    double scale = 1;
    for (int a = 0; a < 3; ++a)
        scale = std::max({scale, std::abs(lo[a]), std::abs(hi[a])});
    const V3d margin(1e-6 * scale, 1e-6 * scale, 1e-6 * scale);
    bvh_.overlapping(lo - margin, hi + margin, out);
    return out;
}

Medium::Medium(const std::vector<Puff> &puffs, const std::vector<Volume> &volumes, const std::vector<bool> &bounded) {
    // The puffs in place (a few microseconds each), then their bounds (most of the set-up) in
    // parallel: each depends on its own Puff alone, so they are the same whatever the threads.
    puffs_.reserve(puffs.size());
    for (const Puff &p : puffs)
        puffs_.emplace_back(p, false);
    tbb::parallel_for(size_t(0), puffs.size(), [&](size_t i) {
        if (bounded.empty() || bounded[i])
            puffs_[i].build_bound(puffs[i]);
    });
    std::vector<Sphere> spheres;
    spheres.reserve(puffs_.size());
    for (const PuffDensity &p : puffs_)
        spheres.push_back({p.center(), p.bounding_radius()});
    bvh_ = SphereBvh(spheres, kRadiusMargin, kRadiusSlack); // its boxes hold every safe_radius
    for (uint32_t i = 0; i < uint32_t(puffs_.size()); ++i)
        all_.push_back(i);
    for (const Volume &v : volumes)
        volumes_.push_back(std::make_shared<const VolumeGrid>(v));
}

MediumSample Medium::sample(const V3d &ws_p) const {
    MediumSample s;
    const std::vector<uint32_t> &near = puffs_near(ws_p, ws_p);
    for (uint32_t p : near) {
        const float rho = puffs_[p].density(ws_p);
        if (rho > 0) {
            s.rho += rho;
            s.rho_c += rho * puffs_[p].color();
        }
    }
    for (const auto &volume : volumes_)
        volume->sample_batch(&ws_p, 1, &s);
    return s;
}

void Medium::sample_batch(const V3d *ws_p, size_t n, MediumSample *out) const {
    if (n == 0)
        return;
    const Box box = box_around(ws_p, n);
    const std::vector<uint32_t> &near = puffs_near(box.lo, box.hi);
    sample_in_box(puffs_, near, volumes_, ws_p, n, box, out);
}

void Medium::sample_along(const V3d *ws_p, size_t n, MediumSample *out) const {
    if (n == 0)
        return;
    const Box box = box_around(std::array<V3d, 2>{ws_p[0], ws_p[n - 1]}.data(), 2);
    const std::vector<uint32_t> &near = puffs_near(box.lo, box.hi);
    sample_in_box(puffs_, near, volumes_, ws_p, n, box, out);
}

void Medium::density_batch(const V3d *ws_p, size_t n, float *rho) const {
    std::fill(rho, rho + n, 0.0f);
    if (n == 0)
        return;
    float one[PuffDensity::kMaxBatch];
    const Box box = box_around(ws_p, n);
    const std::vector<uint32_t> &near = puffs_near(box.lo, box.hi);
    for (uint32_t p : near) {
        const PuffDensity &puff = puffs_[p];
        if (misses(puff, box))
            continue;
        puff.density_batch(ws_p, n, one);
        for (size_t i = 0; i < n; ++i)
            if (one[i] > 0)
                rho[i] += one[i];
    }
    for (const auto &volume : volumes_)
        volume->add_density_batch(ws_p, n, rho);
}

void Medium::build_displacement_maps(const std::vector<double> &coarsening) {
    tbb::parallel_for(size_t(0), puffs_.size(), [&](size_t i) {
        const int n = puffs_[i].displacement_map_resolution();
        puffs_[i].build_displacement_map(coarsening.empty() ? n : int(std::ceil(n / coarsening[i])));
    });
}

void Medium::density_mapped_batch(const V3d *ws_p, size_t n, float *rho) const {
    if (n == 0)
        return;
    const Box box = box_around(ws_p, n);
    const std::vector<uint32_t> &near = puffs_near(box.lo, box.hi);
    mapped_density(puffs_, near, volumes_, ws_p, n, box, rho);
}

void Medium::density_mapped_along(const Ray &ray, int64_t k0, double ds, size_t n, float *rho) const {
    std::fill(rho, rho + n, 0.0f);
    if (n == 0)
        return;
    const V3d first = ray.origin + ((double(k0) + 0.5) * ds) * ray.dir;
    // Every point lies within half the segment's length of its middle: a puff whose bounding
    // sphere (with misses' margin for the float rounding of the points) is farther from the
    // middle than that has density 0 at all of them.
    const double half = 0.5 * double(n - 1) * ds;
    const V3d mid = first + half * ray.dir;
    const Box box = box_around(std::array<V3d, 2>{first, first + (2 * half) * ray.dir}.data(), 2);
    const std::vector<uint32_t> &near = puffs_near(box.lo, box.hi);
    const double rounding = 1e-6 * std::max({1.0, std::abs(first.x), std::abs(first.y), std::abs(first.z)});
    for (uint32_t p : near) {
        const PuffDensity &puff = puffs_[p];
        const double R = safe_radius(puff);
        const double reach = R + half;
        if ((mid - puff.center()).length2() > reach * reach)
            continue;
        if (4 * R >= half) {
            puff.add_density_mapped_along(first, ray.dir, ds, n, rho);
            continue;
        }
        // A puff far smaller than the segment (a particle's) reads only the steps its sphere
        // holds (widened by the points' float rounding): the others would add 0.
        const V3d oc = first - puff.center();
        const double Rr = R + rounding, b = oc.dot(ray.dir), disc = b * b - (oc.length2() - Rr * Rr);
        if (disc <= 0)
            continue;
        const double root = std::sqrt(disc);
        const int64_t lo = std::max<int64_t>(0, int64_t(std::floor((-b - root) / ds)));
        const int64_t hi = std::min<int64_t>(int64_t(n) - 1, int64_t(std::ceil((-b + root) / ds)));
        if (lo <= hi)
            puff.add_density_mapped_along(first + (double(lo) * ds) * ray.dir, ray.dir, ds, size_t(hi - lo + 1), rho + lo);
    }
    if (volumes_.empty())
        return;
    V3d ws_p[PuffDensity::kMaxBatch];
    for (size_t i = 0; i < n; ++i)
        ws_p[i] = ray.origin + ((double(k0 + int64_t(i)) + 0.5) * ds) * ray.dir;
    for (const auto &volume : volumes_)
        volume->add_density_batch(ws_p, n, rho);
}

size_t Medium::displacement_map_bytes() const {
    size_t bytes = 0;
    for (const PuffDensity &puff : puffs_)
        bytes += puff.displacement_map().memory_bytes();
    return bytes;
}

const std::vector<uint32_t> &Medium::puffs_along(const Ray &ray, double t_min, double t_max) const {
    if (puffs_.size() <= SphereBvh::kLeafSize)
        return all_;
    std::vector<uint32_t> &out = candidates();
    bvh_.along(ray, t_min, t_max, out);
    return out;
}

double Medium::puff_chords(const Ray &ray, double t_min, double t_max) const {
    const std::vector<uint32_t> &near = puffs_along(ray, t_min, t_max);
    double sum = 0;
    for (uint32_t p : near) {
        const V3d oc = ray.origin - puffs_[p].center();
        const double R = puffs_[p].bounding_radius(), b = oc.dot(ray.dir), disc = b * b - (oc.length2() - R * R);
        if (disc > 0)
            sum += std::max(0.0, std::min(t_max, -b + std::sqrt(disc)) - std::max(t_min, -b - std::sqrt(disc)));
    }
    return sum;
}

void Medium::intersect(const Ray &ray, double t_min, double t_max, std::vector<Interval> &out) const {
    const size_t first = out.size();
    const std::vector<uint32_t> &near = puffs_along(ray, t_min, t_max);
    for (uint32_t p : near) {
        const PuffDensity &puff = puffs_[p];
        // |o + t·dir − c|² = R² with |dir| = 1: t² + 2bt + cc = 0.
        const V3d oc = ray.origin - puff.center();
        const double R = puff.bounding_radius();
        const double b = oc.dot(ray.dir);
        const double cc = oc.length2() - R * R;
        const double disc = b * b - cc;
        if (disc <= 0)
            continue;
        const double root = std::sqrt(disc);
        const double t0 = std::max(t_min, -b - root), t1 = std::min(t_max, -b + root);
        if (t0 < t1)
            out.push_back({t0, t1});
    }
    for (const auto &volume : volumes_)
        volume->intersect(ray, t_min, t_max, out);
    std::sort(out.begin() + first, out.end(), [](const Interval &a, const Interval &b) { return a.t0 < b.t0; });
    size_t last = first;
    for (size_t i = first + 1; i < out.size(); ++i) {
        if (out[i].t0 <= out[last].t1)
            out[last].t1 = std::max(out[last].t1, out[i].t1);
        else
            out[++last] = out[i];
    }
    if (out.size() > first)
        out.resize(last + 1);
}

} // namespace pyroclast
