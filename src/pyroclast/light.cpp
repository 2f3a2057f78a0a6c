#include "pyroclast/light.h"

#include "pyroclast/smoothstep.h"

#include <algorithm>
#include <cmath>

namespace pyroclast {

namespace {

// Inverse-square falloff: V = 1/D². At the light itself (D = 0, a set of no volume) V is that
// of a point 10⁻⁶ away rather than infinite.
double falloff_of(Falloff falloff, double D) {
    if (falloff == Falloff::None)
        return 1.0;
    return 1.0 / std::max(D * D, 1e-12);
}

// ω_l and D from ws_x to a light at ws_light, V = 1.
LightArrival toward(const V3d &ws_light, const V3d &ws_x) {
    LightArrival a;
    const V3d to = ws_light - ws_x;
    a.D = to.length();
    if (a.D > 0)
        a.omega = to * (1.0 / a.D); // one reciprocal, as the shadow march has always found it
    return a;
}

class PointLight final : public LightSource {
  public:
    PointLight(const Light &l) : LightSource(to_color(l.color)), position_(l.position), falloff_(l.falloff) {}

    LightArrival at(const V3d &ws_x) const override {
        LightArrival a = toward(position_, ws_x);
        a.V = falloff_of(falloff_, a.D);
        return a;
    }
    LightPlace place() const override { return LightPlace(position_); }
    bool unit_V() const override { return falloff_ == Falloff::None; }
    void cosines_along(const V3d &ws_o, const V3d &ws_dir, const double *s, size_t n, double *mu) const override {
        cosines_along_toward(position_, ws_o, ws_dir, s, n, mu);
    }

  private:
    V3d position_;
    Falloff falloff_;
};

class SpotLight final : public LightSource {
  public:
    SpotLight(const Light &l)
        : LightSource(to_color(l.color)), position_(l.position), axis_((l.look_at - l.position).normalized()),
          falloff_(l.falloff) {
        // The cone's edge widens inwards over the softness: smoothstep(cos θ_o, cos(θ_o − softness), cos θ).
        const double theta_o = l.cone * M_PI / 180;
        const double softness = std::clamp(l.cone_softness, 0.0, l.cone) * M_PI / 180;
        cos_outer_ = std::cos(theta_o);
        cos_inner_ = std::cos(theta_o - softness);
    }

    LightArrival at(const V3d &ws_x) const override {
        LightArrival a = toward(position_, ws_x);
        // θ is the angle between the axis and the way from the light to x, −ω_l.
        const double cos_theta = a.D > 0 ? -axis_.dot(a.omega) : 1.0;
        a.V = falloff_of(falloff_, a.D) * smoothstep(cos_outer_, cos_inner_, cos_theta);
        return a;
    }
    LightPlace place() const override { return LightPlace(position_); }
    void cosines_along(const V3d &ws_o, const V3d &ws_dir, const double *s, size_t n, double *mu) const override {
        cosines_along_toward(position_, ws_o, ws_dir, s, n, mu);
    }

  private:
    V3d position_, axis_;
    Falloff falloff_;
    double cos_outer_ = 0, cos_inner_ = 0;
};

class DirectionalLight final : public LightSource {
  public:
    DirectionalLight(const Light &l) : LightSource(to_color(l.color)), omega_(l.direction.normalized()) {}

    LightArrival at(const V3d &) const override {
        return {omega_, std::numeric_limits<double>::infinity(), 1.0};
    }
    LightPlace place() const override { return LightPlace::toward(omega_); }
    bool unit_V() const override { return true; }
    void cosines_along(const V3d &, const V3d &ws_dir, const double *, size_t n, double *mu) const override {
        std::fill_n(mu, n, omega_.dot(ws_dir));
    }

  private:
    V3d omega_;
};

} // namespace

void LightSource::cosines_along(const V3d &ws_o, const V3d &ws_dir, const double *s, size_t n, double *mu) const {
    for (size_t i = 0; i < n; ++i)
        mu[i] = at(ws_o + s[i] * ws_dir).omega.dot(ws_dir);
}

std::unique_ptr<LightSource> make_light(const Light &light) {
    if (light.color == Rgb(0, 0, 0))
        return nullptr;
    switch (light.type) {
    case LightType::Directional:
        if (!(light.direction.length() > 0))
            return nullptr;
        return std::make_unique<DirectionalLight>(light);
    case LightType::Spot:
        if (!((light.look_at - light.position).length() > 0))
            return nullptr;
        return std::make_unique<SpotLight>(light);
    default:
        return std::make_unique<PointLight>(light);
    }
}

} // namespace pyroclast
