#include "pyroclast/medium.h"

#include <tbb/parallel_for.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>

namespace pyroclast {

namespace {

Box box_around(const V3d *ws_p, size_t n) {
    Box b{ws_p[0], ws_p[0]};
    for (size_t i = 1; i < n; ++i)
        for (int a = 0; a < 3; ++a) {
            b.lo[a] = std::min(b.lo[a], ws_p[i][a]);
            b.hi[a] = std::max(b.hi[a], ws_p[i][a]);
        }
    return b;
}

// The sources a query may meet, reused so that sampling allocates nothing per batch.
std::vector<uint32_t> &candidates() {
    thread_local std::vector<uint32_t> scratch;
    scratch.clear();
    return scratch;
}

// Whether the sphere of radius R (safe_radius) around c misses the box: then the source's
// density is exactly 0 at every point of the batch and it can be left out without changing a bit.
bool misses(const V3d &c, double R, const Box &b) {
    double d2 = 0;
    for (int a = 0; a < 3; ++a) {
        const double gap = c[a] < b.lo[a] ? b.lo[a] - c[a] : (c[a] > b.hi[a] ? c[a] - b.hi[a] : 0.0);
        d2 += gap * gap;
    }
    return d2 > R * R;
}

// The stretch of `ray` inside the sphere (center, R), R a safe radius, into `hits` if it has
// one: every point whose float distance could put it inside the source's own sphere lies on
// it; the slack covers the roots' rounding at a grazing ray.
void add_hit(std::vector<Medium::SourceHit> &hits, uint32_t i, const Ray &ray, const V3d &center, double R) {
    double t0, t1;
    if (!sphere_chord({center, R}, ray, t0, t1))
        return;
    // The roots' rounding, relative to the distance |b| = |t0 + t1|/2 of the sphere's centre.
    const double slack = 1e-9 * std::max(1.0, 0.5 * std::abs(t0 + t1) + R);
    hits.push_back({i, t0 - slack, t1 + slack});
}

// Calls add(source, lo, hi) for each hit, in order, whose stretch holds some of the points
// s[0] < … < s[n − 1] (n ≥ 1): they are s[lo] … s[hi − 1]; the source adds nothing at the others.
template <class Add> void for_each_stretch(const std::vector<Medium::SourceHit> &hits, const double *s, size_t n, const Add &add) {
    for (const Medium::SourceHit &h : hits) {
        if (h.t1 < s[0] || h.t0 > s[n - 1])
            continue;
        const size_t lo = size_t(std::lower_bound(s, s + n, h.t0) - s);
        const size_t hi = size_t(std::upper_bound(s, s + n, h.t1) - s);
        if (lo < hi)
            add(h.source, lo, hi);
    }
}

std::vector<Medium::SourceHit> &hit_scratch() {
    thread_local std::vector<Medium::SourceHit> hits;
    hits.clear();
    return hits;
}

} // namespace

Medium::Medium(const Scene &scene, const SampleEstimate &samples, const Cancel &cancel)
    : Medium(make_density_sources(scene), samples, cancel) {}

Medium::Medium(DensitySources sources, const SampleEstimate &samples, const Cancel &cancel)
    : sources_(std::move(sources)) {
    // The sources' set-up (most of it a puff's bound) in parallel: each depends on its own
    // source alone, so they are the same whatever the threads.
    tbb::parallel_for(size_t(0), sources_.size(), [&](size_t i) {
        DensitySource &s = *sources_[i];
        cancel.check();
        s.set_up(samples ? samples(s.bounding_sphere()) : std::numeric_limits<double>::infinity(), cancel);
    });
    spheres_.reserve(sources_.size());
    for (const auto &s : sources_) {
        spheres_.push_back(s->bounding_sphere());
        safe_radius_.push_back(safe_radius(spheres_.back()));
    }
    bvh_ = SphereBvh(spheres_, kRadiusMargin, kRadiusSlack); // its boxes hold every safe_radius
    bound_ = enclosing_sphere(spheres_);
    for (uint32_t i = 0; i < uint32_t(sources_.size()); ++i)
        all_.push_back(i);
    for (const auto &s : sources_) {
        phases_.push_back(s->phase());
        evaluators_.emplace_back(phases_.back());
        anisotropic_ = anisotropic_ || !phases_.back().isotropic();
        emits_ = emits_ || s->emits();
    }
    if (!phases_.empty())
        phase_ = phases_.front();
    for (const Phase &p : phases_)
        uniform_ = uniform_ && p.g1 == phase_.g1 && p.g2 == phase_.g2 && p.w == phase_.w;
}

const std::vector<uint32_t> &Medium::sources_near(const V3d &lo, const V3d &hi) const {
    if (sources_.size() <= SphereBvh::kLeafSize)
        return all_; // one leaf: every source, with no search
    std::vector<uint32_t> &out = candidates();
    // Points found in float from puff-local offsets lie within about 10⁻⁷ world units of their
    // double positions: a margin far above that, so that no source they are inside is left out.
    double scale = 1;
    for (int a = 0; a < 3; ++a)
        scale = std::max({scale, std::abs(lo[a]), std::abs(hi[a])});
    const V3d margin(1e-6 * scale, 1e-6 * scale, 1e-6 * scale);
    bvh_.overlapping(lo - margin, hi + margin, out);
    return out;
}

const std::vector<uint32_t> &Medium::sources_along(const Ray &ray, double t_min, double t_max, double pad) const {
    if (sources_.size() <= SphereBvh::kLeafSize)
        return all_;
    std::vector<uint32_t> &out = candidates();
    bvh_.along(ray, t_min, t_max, out, pad);
    return out;
}

MediumSample Medium::sample(const V3d &ws_p) const {
    MediumSample s;
    sample_batch(&ws_p, 1, &s);
    return s;
}

void Medium::sample_batch(const V3d *ws_p, size_t n, MediumSample *out) const {
    if (n == 0)
        return;
    for (size_t i = 0; i < n; ++i)
        out[i] = MediumSample{};
    const Box box = box_around(ws_p, n);
    // Source by source, in order, so that the sums are the same floats for any batch.
    for (uint32_t s : sources_near(box.lo, box.hi))
        if (!misses(spheres_[s].center, safe_radius_[s], box))
            sources_[s]->add_sample_batch(ws_p, n, out);
}

void Medium::sample_on_ray(const std::vector<SourceHit> &hits, const V3d *ws_p, const double *s, size_t n,
                           MediumSample *out) const {
    for (size_t i = 0; i < n; ++i)
        out[i] = MediumSample{};
    if (n == 0)
        return;
    // Source by source, in order, so that the sums are sample_batch's floats.
    for_each_stretch(hits, s, n, [&](uint32_t i, size_t lo, size_t hi) {
        sources_[i]->add_sample_batch(ws_p + lo, hi - lo, out + lo);
    });
}

void Medium::sample_on_ray_phased(const std::vector<SourceHit> &hits, const V3d *ws_p, const double *s, size_t n,
                                  MediumSample *out, size_t m, const CosinesAt &cosines, const PhaseTerms &terms) const {
    if (n == 0)
        return;
    // The sums first, each source for its stretch in order. A stretch that no earlier one
    // touched (most: one puff alone) adds in place, as sample_on_ray does. Any other samples
    // its source alone and then adds where it has density: adding a term to zero and then to
    // the sums gives the same floats as adding it in place, so ρ and ρc keep sample_on_ray's
    // bits. Where a second source finds density, the first one's ρc (the sum so far) and the
    // stretch it came from are kept for the mixture. Sets of points are bit masks.
    static_assert(kMaxBatch <= 64);
    constexpr size_t kInPlace = ~size_t(0);
    struct Stretch {
        uint32_t source;
        size_t lo, hi, slot; // points lo … hi − 1; their own samples from own[slot], or in place
    };
    thread_local std::vector<Stretch> stretches;
    thread_local std::vector<MediumSample> own;
    stretches.clear();
    own.clear();
    auto range = [](size_t lo, size_t hi) { return (hi - lo == 64 ? ~uint64_t(0) : (uint64_t(1) << (hi - lo)) - 1) << lo; };
    uint64_t touched = 0, several = 0;
    uint32_t first_of[kMaxBatch]; // where `several`: the stretch that gave the point density first
    Color first_rho_c[kMaxBatch]; // … and its ρc there
    for (size_t i = 0; i < n; ++i)
        out[i] = MediumSample{};
    for_each_stretch(hits, s, n, [&](uint32_t src, size_t lo, size_t hi) {
        const uint64_t points = range(lo, hi);
        if (!(touched & points)) {
            touched |= points;
            sources_[src]->add_sample_batch(ws_p + lo, hi - lo, out + lo);
            stretches.push_back({src, lo, hi, kInPlace});
            return;
        }
        touched |= points;
        const size_t slot = own.size();
        own.resize(slot + (hi - lo));
        sources_[src]->add_sample_batch(ws_p + lo, hi - lo, own.data() + slot);
        for (size_t i = lo; i < hi; ++i) {
            const MediumSample &o = own[slot + i - lo];
            if (!(o.rho > 0))
                continue;
            if (out[i].rho > 0 && !(several >> i & 1)) {
                // The first source with density here, the only one so far: a stretch that
                // sampled alone and has it, else the stretch in place over i (there is one).
                auto covers = [&](const Stretch &t) { return t.lo <= i && i < t.hi; };
                uint32_t q = 0, in_place = 0;
                for (; q < stretches.size(); ++q) {
                    const Stretch &t = stretches[q];
                    if (covers(t) && t.slot == kInPlace)
                        in_place = q;
                    if (covers(t) && t.slot != kInPlace && own[t.slot + i - t.lo].rho > 0)
                        break;
                }
                first_of[i] = q < stretches.size() ? q : in_place;
                first_rho_c[i] = out[i].rho_c;
                several |= uint64_t(1) << i;
            }
            out[i].rho += o.rho;
            out[i].rho_c += o.rho_c;
            out[i].rho_e += o.rho_e;
        }
        stretches.push_back({src, lo, hi, slot});
    });
    // The points with density, their cosines, and each stretch's phases over its run of them
    // (the points of lo … hi − 1 with density are consecutive), a SIMD vector at a time.
    size_t idx[kMaxBatch], count = 0;
    for (size_t i = 0; i < n; ++i)
        if (out[i].rho > 0) {
            terms.mixed[count] = several >> i & 1;
            idx[count++] = i;
        }
    if (count == 0)
        return;
    const size_t stride = terms.stride;
    thread_local std::vector<double> mu, P_own;
    mu.resize(m * stride);
    P_own.resize(m * stride);
    cosines(idx, count, mu.data(), stride);
    for (uint32_t q = 0; q < stretches.size(); ++q) {
        const Stretch &st = stretches[q];
        const size_t a_lo = size_t(std::lower_bound(idx, idx + count, st.lo) - idx);
        const size_t a_hi = size_t(std::lower_bound(idx + a_lo, idx + count, st.hi) - idx);
        if (a_lo == a_hi)
            continue;
        // In place, a stretch's points are its alone until later ones come: its P is theirs
        // (a later single source overwrites it); sampled alone, its P goes aside first.
        const bool in_place = st.slot == kInPlace;
        double *P = in_place ? terms.P : P_own.data();
        for (size_t j = 0; j < m; ++j) {
            double *row = P + j * stride;
            if (phases_[st.source].isotropic())
                std::fill(row + a_lo, row + a_hi, 1.0);
            else
                evaluators_[st.source].batch(mu.data() + j * stride + a_lo, a_hi - a_lo, row + a_lo);
        }
        if (in_place && !(several & range(st.lo, st.hi)))
            continue;
        for (size_t a = a_lo; a < a_hi; ++a) {
            const size_t i = idx[a];
            const bool mixed = several >> i & 1;
            if (!in_place && !(own[st.slot + i - st.lo].rho > 0))
                continue; // no density of its own here
            if (!mixed) {
                if (!in_place)
                    for (size_t j = 0; j < m; ++j)
                        terms.P[j * stride + a] = P_own[j * stride + a];
                continue;
            }
            // The mixture, in the sources' order: the first with density here sets it.
            if (in_place && first_of[i] != q)
                continue; // no density of its own here
            const Color rho_c = first_of[i] == q ? first_rho_c[i] : own[st.slot + i - st.lo].rho_c;
            Color *scatter = terms.scatter + a;
            for (size_t j = 0; j < m; ++j) {
                const Color term = rho_c * float(P[j * stride + a]);
                scatter[j * stride] = first_of[i] == q ? term : scatter[j * stride] + term;
            }
        }
    }
}

void Medium::density_batch(const V3d *ws_p, size_t n, float *rho) const {
    std::fill(rho, rho + n, 0.0f);
    if (n == 0)
        return;
    const Box box = box_around(ws_p, n);
    for (uint32_t s : sources_near(box.lo, box.hi))
        if (!misses(spheres_[s].center, safe_radius_[s], box))
            sources_[s]->add_density_batch(ws_p, n, rho);
}

void Medium::mean_cosine_batch(const V3d *ws_p, size_t n, float *rho_g) const {
    std::fill(rho_g, rho_g + n, 0.0f);
    if (n == 0)
        return;
    const Box box = box_around(ws_p, n);
    float rho[kMaxBatch];
    for (uint32_t s : sources_near(box.lo, box.hi)) {
        const double g = phases_[s].mean_cosine();
        if (g == 0 || misses(spheres_[s].center, safe_radius_[s], box))
            continue;
        std::fill(rho, rho + n, 0.0f);
        sources_[s]->add_density_batch(ws_p, n, rho);
        for (size_t i = 0; i < n; ++i)
            rho_g[i] += float(g) * rho[i];
    }
}

void Medium::density_on_ray(const std::vector<SourceHit> &hits, const V3d *ws_p, const double *s, size_t n,
                            float *rho) const {
    std::fill(rho, rho + n, 0.0f);
    if (n == 0)
        return;
    // Source by source in order, as density_batch.
    for_each_stretch(hits, s, n, [&](uint32_t i, size_t lo, size_t hi) {
        sources_[i]->add_density_batch(ws_p + lo, hi - lo, rho + lo);
    });
}

void Medium::build_cache_tables(const std::vector<double> &coarsening, const Cancel &cancel) {
    tbb::parallel_for(size_t(0), sources_.size(), [&](size_t i) {
        cancel.check();
        sources_[i]->build_cache_tables(coarsening.empty() ? 1.0 : coarsening[i], cancel);
    });
}

void Medium::density_mapped_batch(const V3d *ws_p, size_t n, float *rho) const {
    std::fill(rho, rho + n, 0.0f);
    if (n == 0)
        return;
    float x[kMaxBatch], y[kMaxBatch], z[kMaxBatch];
    for (size_t i = 0; i < n; ++i) {
        x[i] = float(ws_p[i].x);
        y[i] = float(ws_p[i].y);
        z[i] = float(ws_p[i].z);
    }
    const PointBatch batch{ws_p, x, y, z, n};
    const Box box = box_around(ws_p, n);
    for (uint32_t s : sources_near(box.lo, box.hi))
        if (!misses(spheres_[s].center, safe_radius_[s], box))
            sources_[s]->add_cache_density(batch, rho);
}

void Medium::density_mapped_along(const Ray &ray, int64_t k0, double ds, size_t n, float *rho) const {
    std::fill(rho, rho + n, 0.0f);
    if (n == 0)
        return;
    const V3d first = ray.origin + ((double(k0) + 0.5) * ds) * ray.dir;
    // Every point lies within half the segment's length of its middle: a source whose bounding
    // sphere (with its margin for the float rounding of the points) is farther from the middle
    // than that has density 0 at all of them.
    const double half = 0.5 * double(n - 1) * ds;
    const V3d mid = first + half * ray.dir;
    const Box box = box_around(std::array<V3d, 2>{first, first + (2 * half) * ray.dir}.data(), 2);
    for (uint32_t s : sources_near(box.lo, box.hi)) {
        const double reach = safe_radius_[s] + half;
        if ((mid - spheres_[s].center).length2() <= reach * reach)
            sources_[s]->add_cache_density_along(ray, k0, ds, n, rho);
    }
}

void Medium::density_mapped_on_ray(const std::vector<SourceHit> &hits, const Ray &ray, int64_t k0, double ds, size_t n,
                                   float *rho) const {
    std::fill(rho, rho + n, 0.0f);
    if (n == 0)
        return;
    // The sources whose (widened) stretch meets the segment: each finds its own steps in it, as
    // for density_mapped_along.
    const double s0 = (double(k0) + 0.5) * ds, s1 = (double(k0 + int64_t(n)) - 0.5) * ds;
    for (const SourceHit &h : hits)
        if (h.t1 >= s0 && h.t0 <= s1)
            sources_[h.source]->add_cache_density_along(ray, k0, ds, n, rho);
}

size_t Medium::cache_tables_bytes() const {
    size_t bytes = 0;
    for (const auto &s : sources_)
        bytes += s->cache_tables_bytes();
    return bytes;
}

double Medium::max_density() const {
    double rho = 0;
    for (const auto &s : sources_)
        rho = std::max(rho, s->max_density());
    return rho;
}

double Medium::finest_feature() const {
    double h = std::numeric_limits<double>::infinity();
    for (const auto &s : sources_)
        h = std::min(h, s->finest_feature());
    return h;
}

double Medium::source_chords(const Ray &ray, double t_min, double t_max) const {
    thread_local std::vector<Interval> scratch;
    double sum = 0;
    for (uint32_t s : sources_along(ray, t_min, t_max)) {
        scratch.clear();
        sources_[s]->intersect(ray, t_min, t_max, scratch);
        for (const Interval &iv : scratch)
            sum += iv.t1 - iv.t0;
    }
    return sum;
}

double Medium::length_within(const Ray &ray, double t_min, double t_max, double cap) const {
    // Past where the ray leaves the sphere around every source (its safe radius holds theirs)
    // no stretch finds an interval.
    double t_in, t_out;
    if (!(bound_.radius > 0) || !sphere_chord({bound_.center, safe_radius(bound_)}, ray, t_in, t_out))
        return 0.0;
    t_max = std::min(t_max, t_out);
    thread_local std::vector<Interval> scratch;
    double length = 0, stretch = std::max(cap, 1e-9 * std::max(1.0, std::abs(t_max - t_min)));
    for (double t_a = t_min; t_a < t_max && length < cap; t_a += stretch, stretch *= 2) {
        // The last stretch ends at t_max itself (t_max may be ∞).
        const double t_b = t_max - t_a <= stretch ? t_max : t_a + stretch;
        scratch.clear();
        intersect(ray, t_a, t_b, scratch);
        length += intervals_length(scratch);
        if (t_b == t_max)
            break;
    }
    return std::min(length, cap);
}

double intervals_length(const std::vector<Interval> &intervals) {
    double length = 0;
    for (const Interval &iv : intervals)
        length += iv.t1 - iv.t0;
    return length;
}

double t_at_length(const std::vector<Interval> &intervals, double length) {
    double left = length, t = intervals.empty() ? 0.0 : intervals.front().t0;
    for (const Interval &iv : intervals) {
        t = iv.t0 + left;
        if (left <= iv.t1 - iv.t0)
            break;
        left -= iv.t1 - iv.t0;
    }
    return t;
}

void Medium::intersect(const Ray &ray, double t_min, double t_max, std::vector<Interval> &out) const {
    const size_t first = out.size();
    for (uint32_t s : sources_along(ray, t_min, t_max))
        sources_[s]->intersect(ray, t_min, t_max, out);
    merge_intervals(out, first);
}

const std::vector<Medium::SourceHit> &Medium::intersect_with_hits(const Ray &ray, double t_min, double t_max,
                                                                  std::vector<Interval> &out, double widen,
                                                                  double beyond) const {
    std::vector<SourceHit> &hits = hit_scratch();
    const size_t first = out.size();
    // A source past t_max adds no interval (intersect clips to [t_min, t_max]), only its hit.
    for (uint32_t s : sources_along(ray, t_min, t_max + beyond, widen)) {
        sources_[s]->intersect(ray, t_min, t_max, out);
        add_hit(hits, s, ray, spheres_[s].center, safe_radius_[s] + widen);
    }
    merge_intervals(out, first);
    return hits;
}

const std::vector<Medium::SourceHit> &Medium::intersect_source(uint32_t source, const Ray &ray, double t_min,
                                                               double t_max, std::vector<Interval> &out,
                                                               double widen) const {
    std::vector<SourceHit> &hits = hit_scratch();
    const size_t first = out.size();
    sources_[source]->intersect(ray, t_min, t_max, out);
    add_hit(hits, source, ray, spheres_[source].center, safe_radius_[source] + widen);
    merge_intervals(out, first);
    return hits;
}

void Medium::merge_intervals(std::vector<Interval> &out, size_t first) {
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
