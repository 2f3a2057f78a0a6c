// The lights of the integral (scene format 5): at a point x, each kind gives the unit direction
// ω_l toward it, the distance D to it and V(x), the part of its colour F that reaches x before
// the medium's shadowing Q (inverse-square falloff, a spot's cone). A new kind is a new class
// here and one case in make_light.
#pragma once

#include "pyroclast/scene.h"

#include <limits>
#include <memory>
#include <vector>

namespace pyroclast {

/// Where a light's shadow rays end: at a point (point and spot lights), or at infinity in a
/// direction (a directional light). The light cache lays out its frustums from it.
struct LightPlace {
    V3d p{0, 0, 0};           ///< the position, world space; for a directional light the unit vector toward it
    bool directional = false; ///< p is a direction

    LightPlace() = default;
    /// A light at the point ws_position.
    LightPlace(const V3d &ws_position) : p(ws_position) {}
    /// A light infinitely far towards the unit vector ws_omega.
    static LightPlace toward(const V3d &ws_omega) {
        LightPlace place(ws_omega);
        place.directional = true;
        return place;
    }
};

/// What arrives at a point from a light, before the medium's Q.
struct LightArrival {
    V3d omega{0, 0, 1}; ///< ω_l: unit vector from the point toward the light, world space
    double D = 0;       ///< distance to the light, world units (∞ for a directional light)
    double V = 1;       ///< falloff times cone: the light arriving is F·V·Q
};

class LightSource {
  public:
    virtual ~LightSource() = default;

    /// ω_l, D and V at ws_x (world space).
    virtual LightArrival at(const V3d &ws_x) const = 0;
    /// Where its shadow rays end.
    virtual LightPlace place() const = 0;
    /// Whether V ≡ 1 everywhere (no falloff, no cone): then a march need not ask at() for it.
    virtual bool unit_V() const { return false; }
    /// mu[i] = ω_l·ws_dir at the points ws_o + s[i]·ws_dir of a ray (ws_dir a unit vector),
    /// i < n: the cosines a phase is asked at, those of at() within rounding.
    virtual void cosines_along(const V3d &ws_o, const V3d &ws_dir, const double *s, size_t n, double *mu) const;
    /// F, linear RGB.
    const Color &color() const { return color_; }

  protected:
    explicit LightSource(const Color &color) : color_(color) {}

  private:
    Color color_;
};

/// LightSource::cosines_along for a light at the point ws_light, a SIMD vector of points at a time.
void cosines_along_toward(const V3d &ws_light, const V3d &ws_o, const V3d &ws_dir, const double *s, size_t n,
                          double *mu);

/// The light a scene's [[light]] entry describes (its values already checked by the reader),
/// or nullptr for one that adds nothing: black, or pointing nowhere (a keyframed direction
/// through zero, a spot's keyframed look_at through its position).
std::unique_ptr<LightSource> make_light(const Light &light);

} // namespace pyroclast
