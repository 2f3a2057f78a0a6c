#include "pyroclast/light.h"

#include "pyroclast/camera.h"
#include "pyroclast/render.h"
#include "pyroclast/test_images.h"

#include <gtest/gtest.h>

#include <cmath>

namespace pyroclast {
namespace {

Light spot(double cone, double softness) {
    Light l;
    l.type = LightType::Spot;
    l.position = {0, 0, 0};
    l.look_at = {0, 0, -1};
    l.cone = cone;
    l.cone_softness = softness;
    return l;
}

// The point at angle θ (degrees) from the spot's axis, 2 units from it.
V3d at_angle(double theta) {
    const double t = theta * M_PI / 180;
    return {2 * std::sin(t), 0, -2 * std::cos(t)};
}

TEST(Light, PointLightPointsAtItselfWithoutFalloff) {
    const auto l = make_light(point_light({1, 2, 3}, {0.5, 0.5, 0.5}));
    const LightArrival a = l->at({1, 2, -1});
    EXPECT_DOUBLE_EQ(a.D, 4);
    EXPECT_NEAR((a.omega - V3d(0, 0, 1)).length(), 0, 1e-15);
    EXPECT_EQ(a.V, 1.0) << "exactly 1: earlier scenes keep their bits";
    EXPECT_FALSE(l->place().directional);
}

TEST(Light, InverseSquareFalloffIsOneOverDSquared) {
    Light p = point_light({0, 0, 0});
    p.falloff = Falloff::InverseSquare;
    const auto l = make_light(p);
    EXPECT_DOUBLE_EQ(l->at({0, 3, 0}).V, 1.0 / 9);
    EXPECT_DOUBLE_EQ(l->at({0.5, 0, 0}).V, 4.0);
    EXPECT_TRUE(std::isfinite(l->at({0, 0, 0}).V)) << "at the light itself";
}

TEST(Light, DirectionalLightIsTheSameEverywhereAndAtInfinity) {
    Light d;
    d.type = LightType::Directional;
    d.direction = {0, 3, 4}; // normalised to (0, 0.6, 0.8)
    const auto l = make_light(d);
    for (const V3d &x : {V3d(0, 0, 0), V3d(100, -5, 3)}) {
        const LightArrival a = l->at(x);
        EXPECT_NEAR((a.omega - V3d(0, 0.6, 0.8)).length(), 0, 1e-15);
        EXPECT_TRUE(std::isinf(a.D));
        EXPECT_EQ(a.V, 1.0);
    }
    EXPECT_TRUE(l->place().directional);
    d.direction = {0, 0, 0};
    EXPECT_EQ(make_light(d), nullptr) << "a keyframed direction through zero adds nothing";
}

TEST(Light, SpotConeIsASmoothstepOfTheCosine) {
    // θ_o = 30°, softness 10°: 1 within 20°, 0 beyond 30°, smoothstep of cos θ between.
    const auto l = make_light(spot(30, 10));
    EXPECT_EQ(l->at(at_angle(0)).V, 1.0);
    EXPECT_EQ(l->at(at_angle(19.9)).V, 1.0);
    EXPECT_EQ(l->at(at_angle(30.1)).V, 0.0);
    EXPECT_EQ(l->at(at_angle(120)).V, 0.0) << "behind the spot";
    const double c25 = std::cos(25 * M_PI / 180), c30 = std::cos(30 * M_PI / 180), c20 = std::cos(20 * M_PI / 180);
    const double s = (c25 - c30) / (c20 - c30);
    EXPECT_NEAR(l->at(at_angle(25)).V, s * s * (3 - 2 * s), 1e-12);
}

TEST(Light, SpotWithoutSoftnessHasAHardEdge) {
    const auto l = make_light(spot(30, 0));
    EXPECT_EQ(l->at(at_angle(29.99)).V, 1.0);
    EXPECT_EQ(l->at(at_angle(30.01)).V, 0.0);
}

TEST(Light, SpotFallsOffWithDistanceToo) {
    Light s = spot(30, 5);
    s.falloff = Falloff::InverseSquare;
    EXPECT_DOUBLE_EQ(make_light(s)->at({0, 0, -4}).V, 1.0 / 16);
}

TEST(Light, CosinesAlongARayAreThoseOfAt) {
    // The closed form along a ray, μ = (b − s)/√((b − s)² + p²), against ω_l·n̂ from at(): the
    // same within rounding (a few ulps of μ, 1e-14), for each kind, through a light and beyond.
    Light point;
    point.position = {0.3, 0.1, -2};
    Light sun;
    sun.type = LightType::Directional;
    sun.direction = {1, 2, 2};
    Light cone = spot(30, 5);
    const V3d o(0.2, 0.1, 3), dir = V3d(0.05, 0, -1).normalized();
    for (const Light &l : {point, sun, cone}) {
        const auto light = make_light(l);
        constexpr size_t n = 13;
        double s[n], mu[n];
        for (size_t i = 0; i < n; ++i)
            s[i] = 0.45 * double(i);
        light->cosines_along(o, dir, s, n, mu);
        for (size_t i = 0; i < n; ++i)
            EXPECT_NEAR(mu[i], light->at(o + s[i] * dir).omega.dot(dir), 1e-14) << "s = " << s[i];
    }
    // A sample at the light itself: ω_l is (0, 0, 1), as at() has it, not 0/0.
    Light at_two;
    at_two.position = {2, 0, 0};
    const auto light = make_light(at_two);
    const V3d along(1, 0, 0);
    const double s_at[1] = {2};
    double mu_at[1];
    light->cosines_along(V3d(0, 0, 0), along, s_at, 1, mu_at);
    EXPECT_EQ(mu_at[0], light->at({2, 0, 0}).omega.dot(along));
    EXPECT_EQ(mu_at[0], 0.0);
}

// A smooth ball (smooth_puff) of a warm colour: its optical depth along any segment has a
// closed form.
Puff smooth_ball(const V3d &c, double r, double density) {
    Puff p = smooth_puff(c, r, density);
    p.color = {0.9, 0.7, 0.5};
    return p;
}

// The lit integral of one ball and one light along a camera ray, by a fine midpoint rule with
// the closed-form ρ, T and Q: L = ∫ c·F·V·Q·P(ω_l·n̂)·ρ·T ds with the ball's phase P, and the
// pixel's alpha.
Color reference_pixel(const Puff &p, const LightSource &light, double kappa, const Ray &ray, double &alpha) {
    const V3d to_c = p.center - ray.origin;
    const double t_c = to_c.dot(ray.dir), b2 = (to_c - t_c * ray.dir).length2(), r2 = p.radius * p.radius;
    alpha = 0;
    if (b2 >= r2)
        return {0, 0, 0};
    const double h = std::sqrt(r2 - b2);
    const Phase P{p.anisotropy, p.anisotropy2, p.lobe_mix};
    constexpr int kSteps = 4000; // the rule's error ~(2h/4000)²: far below the 1% compared
    const double ds = 2 * h / kSteps;
    double L = 0, tau = 0;
    for (int i = 0; i < kSteps; ++i) {
        const double u = -h + (i + 0.5) * ds;
        const double rho = p.density * (h * h - u * u) / r2;
        const V3d x = ray.origin + (t_c + u) * ray.dir;
        const LightArrival a = light.at(x);
        const double Q = std::exp(-kappa * smooth_puff_depth(p, x, a.omega, a.D));
        const double T = std::exp(-kappa * (tau + 0.5 * rho * ds));
        L += a.V * Q * P(a.omega.dot(ray.dir)) * rho * T * ds;
        tau += rho * ds;
    }
    alpha = 1 - std::exp(-kappa * tau);
    return Color(float(L)) * to_color(p.color) * light.color();
}

// How far the render of one ball lit by `light` lies from reference_pixel, over every pixel
// and channel, as a fraction of the reference's brightest value.
double lit_ball_error(const Light &light, Shadows shadows, const Phase &phase = {}) {
    Scene s = ball_scene(smooth_ball({0, 0, 0}, 1.0, 2.0), Lighting::Lit);
    s.march.shadows = shadows;
    s.puffs[0].anisotropy = phase.g1;
    s.puffs[0].anisotropy2 = phase.g2;
    s.puffs[0].lobe_mix = phase.w;
    s.lights.push_back(light);
    const Image image = render(s);
    const auto source = make_light(light);
    const Camera camera(s.camera, s.image.width, s.image.height);
    Image reference(s.image.width, s.image.height);
    for (int y = 0; y < s.image.height; ++y)
        for (int x = 0; x < s.image.width; ++x) {
            double alpha;
            const Color L = reference_pixel(s.puffs[0], *source, s.march.kappa, camera.ray(x + 0.5, y + 0.5), alpha);
            float *px = reference.pixel(x, y);
            px[0] = L.x, px[1] = L.y, px[2] = L.z, px[3] = float(alpha);
        }
    const ImageDifference d = image_difference(reference, image);
    EXPECT_GT(d.brightest, 0.05) << "a lit ball worth comparing";
    return d.relative();
}

// Each light type against the closed-form integral, within the format's 1% of the brightest
// value at Δs = Δs′ = 0.01 (the midpoint rule reaches about 0.1% on this smooth ball), with
// every shadow ray marched and through the light cache.
TEST(Light, DirectionalLightMatchesTheIntegral) {
    Light sun;
    sun.type = LightType::Directional;
    sun.direction = {1, 1, 0.3}; // from the upper right, a little in front
    for (Shadows shadows : {Shadows::Exact, Shadows::Cached})
        EXPECT_LT(lit_ball_error(sun, shadows), 0.01) << to_string(shadows);
}

TEST(Light, InverseSquarePointLightMatchesTheIntegral) {
    Light p = point_light({1.5, 1.2, 1.0}, {4, 4, 4});
    p.falloff = Falloff::InverseSquare;
    for (Shadows shadows : {Shadows::Exact, Shadows::Cached})
        EXPECT_LT(lit_ball_error(p, shadows), 0.01) << to_string(shadows);
}

TEST(Light, SpotWhoseConeCutsTheBallMatchesTheIntegral) {
    // A spot 3 units off aimed past the ball's edge: its soft edge crosses the ball.
    Light s;
    s.type = LightType::Spot;
    s.position = {3, 0.5, 1};
    s.look_at = {0, -0.6, 0};
    s.cone = 15;
    s.cone_softness = 6;
    s.color = {2, 2, 2};
    for (Shadows shadows : {Shadows::Exact, Shadows::Cached})
        EXPECT_LT(lit_ball_error(s, shadows), 0.01) << to_string(shadows);
}

// The phase against the same integral: a sun behind the ball (forward scattering lights its
// rim, a silver lining) and one in front (back scattering), with one lobe and with two.
TEST(Phase, AnisotropicBallMatchesTheIntegral) {
    Light behind;
    behind.type = LightType::Directional;
    behind.direction = {0.5, 0.4, -1}; // towards the light: behind the ball, seen from the camera
    Light front = behind;
    front.direction = {0.5, 0.4, 1};
    for (const Phase &phase : {Phase{0.7, 0, 0}, Phase{0.8, -0.3, 0.35}})
        for (const Light &sun : {behind, front})
            for (Shadows shadows : {Shadows::Exact, Shadows::Cached})
                EXPECT_LT(lit_ball_error(sun, shadows, phase), 0.01)
                    << "g1 " << phase.g1 << " g2 " << phase.g2 << " w " << phase.w << " sun z " << sun.direction.z
                    << " " << to_string(shadows);
}

} // namespace
} // namespace pyroclast
