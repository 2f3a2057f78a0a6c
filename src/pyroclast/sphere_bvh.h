// A bounding volume hierarchy over spheres (the puffs' bounding spheres), so that the spheres a
// ray crosses or a stretch of a ray reaches are found in O(log N) instead of by testing all N.
#pragma once

#include "pyroclast/camera.h"

#include <cmath>
#include <cstdint>
#include <vector>

namespace pyroclast {

/// A sphere in world space.
struct Sphere {
    V3d center; ///< world space
    double radius; ///< world units
};

/// Where `ray` (a unit direction) crosses the sphere: its entry t0 and exit t1 along the ray,
/// world units, negative behind the origin (the assignment's SphereIntersect). False where it
/// misses or only grazes it.
inline bool sphere_chord(const Sphere &sphere, const Ray &ray, double &t0, double &t1) {
    // |o + t·dir − c|² = R² with |dir| = 1: t² + 2bt + cc = 0.
    const V3d oc = ray.origin - sphere.center;
    const double b = oc.dot(ray.dir), disc = b * b - (oc.length2() - sphere.radius * sphere.radius);
    if (disc <= 0)
        return false;
    const double root = std::sqrt(disc);
    t0 = -b - root;
    t1 = -b + root;
    return true;
}

/// A sphere around every sphere of radius > 0 (centred on their bounding box); radius 0 if none.
Sphere enclosing_sphere(const std::vector<Sphere> &spheres);

/// Axis-aligned boxes around the spheres, split at the median of the longest axis of their
/// centres until a node holds at most kLeafSize (Wald's "binned" builds gain little for spheres of
/// similar size, the cloud banks and particle systems this is for). Queries return candidates:
/// every sphere that could meet the query and perhaps a few more, which the caller tests
/// exactly; their indices come in increasing order, so that sums over them keep the order of
/// the spheres and the same bits as a loop over all of them.
class SphereBvh {
  public:
    /// Most spheres in a leaf; a scene with this many or fewer has one leaf and its queries cost
    /// what the loop over every sphere cost.
    static constexpr uint32_t kLeafSize = 4;

    SphereBvh() = default;
    /// The hierarchy over `spheres`, each enlarged by `margin` (relative to its radius) and
    /// `abs_margin` (world units), so that a caller's own rounding-safe test stays inside it.
    explicit SphereBvh(const std::vector<Sphere> &spheres, double margin = 1e-5, double abs_margin = 1e-9);

    /// Appends to `out`, in increasing order, every sphere whose box meets the box [lo, hi].
    void overlapping(const V3d &lo, const V3d &hi, std::vector<uint32_t> &out) const;

    /// Appends to `out`, in increasing order, every sphere whose box, `pad` world units larger
    /// on every side, the ray meets within [t_min, t_max] (t_max may be ∞).
    void along(const Ray &ray, double t_min, double t_max, std::vector<uint32_t> &out, double pad = 0) const;

    /// The number of spheres.
    size_t size() const { return count_; }

  private:
    struct Node {
        double lo[3], hi[3];
        uint32_t first; // a leaf's first entry in order_, or an inner node's second child
        uint32_t count; // spheres in a leaf; 0 for an inner node, whose first child follows it
    };
    uint32_t build(std::vector<uint32_t> &ids, const std::vector<Sphere> &spheres, uint32_t begin, uint32_t end);
    // Appends, in increasing order, the spheres whose boxes `meets(lo, hi)` accepts, visiting
    // only the nodes whose boxes it accepts.
    template <class Meets> void collect(const Meets &meets, std::vector<uint32_t> &out) const;

    double margin_ = 0, abs_margin_ = 0;
    std::vector<Node> nodes_;
    std::vector<uint32_t> order_; // sphere indices, leaf by leaf
    std::vector<double> box_lo_, box_hi_; // per sphere (xyz), margins included
    size_t count_ = 0;
};

} // namespace pyroclast
