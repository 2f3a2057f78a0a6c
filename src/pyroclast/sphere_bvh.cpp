#include "pyroclast/sphere_bvh.h"

#include <algorithm>
#include <bit>
#include <cmath>
#include <limits>
#include <utility>

namespace pyroclast {

namespace {

// Nodes deep enough for any tree of median splits over 2³² spheres.
constexpr int kMaxDepth = 64;

// Below this many candidates a comparison sort is quicker than the radix sort's passes.
constexpr size_t kRadixSortMin = 256;

// Sorts the distinct indices [begin, end), each below `limit`: a ray through a particle cloud
// collects thousands, whose comparison sort took 16% of a render of 100 000 overlapping
// particles (bench/RESULTS.md, 2026-12-25). An LSD radix sort in passes of at most 11 bits
// (2048 counters) costs O(n) a pass.
void sort_indices(uint32_t *begin, uint32_t *end, size_t limit) {
    const size_t n = size_t(end - begin);
    if (n < kRadixSortMin) {
        std::sort(begin, end);
        return;
    }
    const int bits = std::max(1, int(std::bit_width(limit - 1)));
    const int passes = (bits + 10) / 11, width = (bits + passes - 1) / passes;
    const uint32_t mask = (1u << width) - 1;
    thread_local std::vector<uint32_t> scratch;
    scratch.resize(n);
    uint32_t *from = begin, *to = scratch.data();
    uint32_t count[1u << 11];
    for (int pass = 0; pass < passes; ++pass) {
        const int shift = pass * width;
        std::fill_n(count, mask + 1, 0u);
        for (size_t k = 0; k < n; ++k)
            ++count[(from[k] >> shift) & mask];
        uint32_t sum = 0;
        for (uint32_t d = 0; d <= mask; ++d)
            sum += std::exchange(count[d], sum);
        for (size_t k = 0; k < n; ++k)
            to[count[(from[k] >> shift) & mask]++] = from[k];
        std::swap(from, to);
    }
    if (from != begin)
        std::copy(from, from + n, begin);
}

} // namespace

Sphere enclosing_sphere(const std::vector<Sphere> &spheres) {
    V3d lo(std::numeric_limits<double>::infinity()), hi(-std::numeric_limits<double>::infinity());
    for (const Sphere &s : spheres)
        if (s.radius > 0)
            for (int a = 0; a < 3; ++a) {
                lo[a] = std::min(lo[a], s.center[a] - s.radius);
                hi[a] = std::max(hi[a], s.center[a] + s.radius);
            }
    if (!(lo.x <= hi.x))
        return {V3d(0, 0, 0), 0};
    const V3d c = 0.5 * (lo + hi);
    double R = 0;
    for (const Sphere &s : spheres)
        if (s.radius > 0)
            R = std::max(R, (s.center - c).length() + s.radius);
    return {c, R};
}

SphereBvh::SphereBvh(const std::vector<Sphere> &spheres, double margin, double abs_margin)
    : margin_(margin), abs_margin_(abs_margin), count_(spheres.size()) {
    box_lo_.resize(3 * count_);
    box_hi_.resize(3 * count_);
    for (size_t i = 0; i < count_; ++i) {
        const double R = spheres[i].radius * (1 + margin_) + abs_margin_;
        for (int a = 0; a < 3; ++a) {
            box_lo_[3 * i + size_t(a)] = spheres[i].center[a] - R;
            box_hi_[3 * i + size_t(a)] = spheres[i].center[a] + R;
        }
    }
    if (count_ == 0)
        return;
    order_.resize(count_);
    for (uint32_t i = 0; i < uint32_t(count_); ++i)
        order_[i] = i;
    nodes_.reserve(2 * count_ / kLeafSize + 1);
    build(order_, spheres, 0, uint32_t(count_));
    // Within a leaf, keep the spheres' own order: queries sort less.
    for (const Node &n : nodes_)
        if (n.count > 0)
            std::sort(order_.begin() + n.first, order_.begin() + n.first + n.count);
}

uint32_t SphereBvh::build(std::vector<uint32_t> &ids, const std::vector<Sphere> &spheres, uint32_t begin,
                          uint32_t end) {
    const uint32_t index = uint32_t(nodes_.size());
    nodes_.push_back({});
    Node node{};
    double c_lo[3], c_hi[3];
    for (int a = 0; a < 3; ++a) {
        node.lo[a] = c_lo[a] = std::numeric_limits<double>::infinity();
        node.hi[a] = c_hi[a] = -std::numeric_limits<double>::infinity();
    }
    for (uint32_t k = begin; k < end; ++k)
        for (int a = 0; a < 3; ++a) {
            const size_t i = 3 * size_t(ids[k]) + size_t(a);
            node.lo[a] = std::min(node.lo[a], box_lo_[i]);
            node.hi[a] = std::max(node.hi[a], box_hi_[i]);
            c_lo[a] = std::min(c_lo[a], spheres[ids[k]].center[a]);
            c_hi[a] = std::max(c_hi[a], spheres[ids[k]].center[a]);
        }
    if (end - begin <= kLeafSize) {
        node.first = begin;
        node.count = end - begin;
        nodes_[index] = node;
        return index;
    }
    int axis = 0;
    for (int a = 1; a < 3; ++a)
        if (c_hi[a] - c_lo[a] > c_hi[axis] - c_lo[axis])
            axis = a;
    const uint32_t mid = begin + (end - begin) / 2;
    // Ties broken by index: the same tree whatever the standard library's nth_element does.
    std::nth_element(ids.begin() + begin, ids.begin() + mid, ids.begin() + end, [&](uint32_t a, uint32_t b) {
        const double ca = spheres[a].center[axis], cb = spheres[b].center[axis];
        return ca < cb || (ca == cb && a < b);
    });
    build(ids, spheres, begin, mid);
    node.first = build(ids, spheres, mid, end);
    node.count = 0;
    nodes_[index] = node;
    return index;
}

template <class Meets> void SphereBvh::collect(const Meets &meets, std::vector<uint32_t> &out) const {
    if (count_ <= kLeafSize) {
        // One leaf: every sphere, as the loop over all of them had it (its caller tests each).
        out.insert(out.end(), order_.begin(), order_.end());
        return;
    }
    const size_t first = out.size();
    uint32_t stack[kMaxDepth];
    int top = 0;
    stack[top++] = 0;
    while (top > 0) {
        const Node &n = nodes_[stack[--top]];
        if (!meets(n.lo, n.hi))
            continue;
        if (n.count == 0) {
            stack[top++] = n.first;
            stack[top++] = uint32_t(&n - nodes_.data()) + 1;
            continue;
        }
        for (uint32_t k = n.first; k < n.first + n.count; ++k) {
            const uint32_t i = order_[k];
            if (meets(&box_lo_[3 * size_t(i)], &box_hi_[3 * size_t(i)]))
                out.push_back(i);
        }
    }
    sort_indices(out.data() + first, out.data() + out.size(), count_);
}

void SphereBvh::overlapping(const V3d &lo, const V3d &hi, std::vector<uint32_t> &out) const {
    collect(
        [&](const double *nlo, const double *nhi) {
            return nlo[0] <= hi.x && nhi[0] >= lo.x && nlo[1] <= hi.y && nhi[1] >= lo.y && nlo[2] <= hi.z &&
                   nhi[2] >= lo.z;
        },
        out);
}

void SphereBvh::along(const Ray &ray, double t_min, double t_max, std::vector<uint32_t> &out, double pad) const {
    double inv[3];
    for (int a = 0; a < 3; ++a)
        inv[a] = 1.0 / ray.dir[a]; // ±∞ for an axis-parallel ray: the slab test still holds
    // The slab test (Kay & Kajiya 1986), with NaN from 0·∞ (a ray in a box's face) counted as a hit.
    collect(
        [&](const double *lo, const double *hi) {
            double t0 = t_min, t1 = t_max;
            for (int a = 0; a < 3; ++a) {
                double ta = (lo[a] - pad - ray.origin[a]) * inv[a], tb = (hi[a] + pad - ray.origin[a]) * inv[a];
                if (ta > tb)
                    std::swap(ta, tb);
                if (ta > t0)
                    t0 = ta;
                if (tb < t1)
                    t1 = tb;
            }
            return t0 <= t1;
        },
        out);
}

} // namespace pyroclast
