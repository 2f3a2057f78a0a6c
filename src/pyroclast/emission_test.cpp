// Emission and blackbody emission (scene format 5, "Emission") against the integral.
#include "pyroclast/blackbody.h"
#include "pyroclast/camera.h"
#include "pyroclast/render.h"
#include "pyroclast/scene_file.h"
#include "pyroclast/test_images.h"

#include <gtest/gtest.h>

#include <cmath>
#include <functional>

namespace pyroclast {
namespace {

// A smooth ball (smooth_puff): f = 1 − d²/r², ρ = density·f inside, u = clamp(f / max(a,
// softness)) = f, so T(x) = T_edge + (T_core − T_edge)·f^k. Black: its emission alone shows.
Puff smooth_ball() {
    Puff p = smooth_puff({0, 0, 0}, 1, 2);
    p.color = {0, 0, 0};
    return p;
}

// The emission integral L = ∫ e(x)·ρ·T ds along each pixel's ray through the ball (midpoint
// rule of `steps` steps over the chord: 400 err by about (2/400)²/24·|ρ''|, far below the 1%
// compared), e(x) the emission per unit density as a function of f, against the render: the
// largest difference over the pixels and channels, as a fraction of the reference's brightest.
double emission_error(const Scene &s, const std::function<Rgb(double f)> &e, int steps = 4000) {
    const Image image = render(s);
    const Camera camera(s.camera, s.image.width, s.image.height);
    const Puff &p = s.puffs[0];
    const double kappa = s.march.kappa;
    Image reference(s.image.width, s.image.height);
    for (int y = 0; y < s.image.height; ++y)
        for (int x = 0; x < s.image.width; ++x) {
            const Ray ray = camera.ray(x + 0.5, y + 0.5);
            const V3d to_c = p.center - ray.origin;
            const double t_c = to_c.dot(ray.dir), b2 = (to_c - t_c * ray.dir).length2();
            Rgb L(0, 0, 0);
            double tau = 0;
            if (b2 < 1) {
                const double h = std::sqrt(1 - b2);
                const double ds = 2 * h / steps;
                for (int i = 0; i < steps; ++i) {
                    const double u = -h + (i + 0.5) * ds;
                    const double f = h * h - u * u; // 1 − d²
                    const double rho = p.density * f;
                    L += e(f) * (rho * std::exp(-kappa * (tau + 0.5 * rho * ds)) * ds);
                    tau += rho * ds;
                }
            }
            float *px = reference.pixel(x, y);
            px[0] = float(L.x), px[1] = float(L.y), px[2] = float(L.z), px[3] = float(1 - std::exp(-kappa * tau));
        }
    const ImageDifference d = image_difference(reference, image);
    EXPECT_GT(d.brightest, 0.05) << "a glow worth comparing";
    return d.relative();
}

TEST(Emission, ConstantEmissionMatchesTheIntegral) {
    Puff p = smooth_ball();
    p.emission = {1.5, 0.6, 0.2};
    for (Lighting lighting : {Lighting::Emissive, Lighting::Lit}) {
        Scene s = ball_scene(p, lighting);
        if (lighting == Lighting::Lit)
            s.lights.push_back(point_light({3, 3, 3}, {0, 0, 0.0001})); // lit, with no light to speak of
        EXPECT_LT(emission_error(s, [&](double) { return p.emission; }), 0.01) << to_string(lighting);
    }
}

TEST(Emission, EmissiveColourAndEmissionAdd) {
    // In "emissive" lighting a puff's colour stays its emission (format 1) and e adds to it.
    Puff p = smooth_ball();
    p.color = {0.2, 0.3, 0.4};
    p.emission = {0.5, 0.1, 0};
    EXPECT_LT(emission_error(ball_scene(p, Lighting::Emissive), [&](double) { return p.color + p.emission; }), 0.01);
}

TEST(Emission, BlackbodyTemperatureMatchesTheIntegral) {
    // Hot core, cool edge, a falloff of 2 and an intensity of 0.3: every sample's T from its f,
    // B(T) from the direct integration (blackbody), not from the renderer's table.
    Puff p = smooth_ball();
    p.blackbody = true;
    p.temperature_edge = 900;
    p.temperature_core = 6500;
    p.temperature_falloff = 2;
    p.blackbody_intensity = 0.3;
    const auto e = [&](double f) {
        const double T = p.temperature_edge + (p.temperature_core - p.temperature_edge) * std::pow(f, p.temperature_falloff);
        return p.blackbody_intensity * blackbody(T);
    };
    // B by direct integration costs 471 Planck terms a sample: a smaller image, fewer steps.
    Scene s = ball_scene(p, Lighting::Emissive);
    s.image.width = 20;
    s.image.height = 16;
    EXPECT_LT(emission_error(s, e, 400), 0.01);
}

TEST(Emission, TemperatureIsHotInTheCoreOfANoisyPuff) {
    // The default puff: u = clamp(f / max(a, softness)) reaches 1 where f ≥ a, deep inside, so
    // the image's centre is whiter (bluer relative to red) than its rim.
    Scene s = parse_scene(R"(format = 5
[image]
width = 48
height = 48
[camera]
position = [0, 0, 4]
fov = 40
[march]
step = 0.01
[[puff]]
center = [0, 0, -1]
color = [0, 0, 0]
density = 2
temperature = [1000, 6000]
)",
                          "fire.toml");
    const Image image = render(s);
    const float *centre = image.pixel(24, 24);
    EXPECT_GT(centre[0], 0.05f);
    EXPECT_GT(centre[2] / centre[0], 0.3f) << "white-hot in the middle";
    // The outermost pixel of the row with any glow sees only the cool edge: far redder.
    for (int x = 47; x > 24; --x) {
        const float *px = image.pixel(x, 24);
        if (px[0] > 1e-3f) {
            EXPECT_LT(px[2] / px[0], 0.5f * centre[2] / centre[0]) << "redder at the edge, x = " << x;
            return;
        }
    }
    ADD_FAILURE() << "no glowing rim pixel";
}

} // namespace
} // namespace pyroclast
