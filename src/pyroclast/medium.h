// The participating medium of a scene: the sum of its puffs, and where rays meet it.
#pragma once

#include "pyroclast/camera.h"
#include "pyroclast/puff.h"

#include <vector>

namespace pyroclast {

/// A segment [t0, t1] of a ray's parameter, in world units along the ray.
struct Interval {
    double t0, t1;
};

/// Density and colour at a point: ρ = Σ ρ_puff and ρc = Σ ρ_puff · c_puff.
struct MediumSample {
    float rho = 0;
    Color rho_c{0, 0, 0};

    /// c(x), the density-weighted mean colour (0 where ρ = 0).
    Color color() const { return rho > 0 ? rho_c / rho : Color(0, 0, 0); }
};

class Medium {
  public:
    explicit Medium(const std::vector<Puff> &puffs);

    /// ρ and ρc at ws_p (world space).
    MediumSample sample(const V3d &ws_p) const;

    /// Appends to `out`, sorted and with overlaps merged, the parts of [t_min, t_max] where the
    /// ray is inside some puff's bounding sphere (the assignment's SphereIntersect): ρ = 0
    /// everywhere else on the ray.
    void intersect(const Ray &ray, double t_min, double t_max, std::vector<Interval> &out) const;

    const std::vector<PuffDensity> &puffs() const { return puffs_; }

  private:
    std::vector<PuffDensity> puffs_;
};

} // namespace pyroclast
