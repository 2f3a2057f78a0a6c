#include "pyroclast/preview.h"

#include "pyroclast/camera.h"
#include "pyroclast/medium.h"
#include "pyroclast/memory.h"
#include "pyroclast/points.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <limits>

namespace pyroclast {

namespace {

// Entry and exit distances of a unit-direction ray through a sphere; false if it misses or the
// sphere lies behind the ray.
bool hit_sphere(const Ray &ray, const V3d &center, double radius, double &t0, double &t1) {
    return sphere_chord({center, radius}, ray, t0, t1) && t1 > 0;
}

constexpr int kSubsamples = 3;       // 3×3 rays per pixel: smooth silhouettes
constexpr float kVeil = 0.18f;       // opacity of a bounding sphere's veil
constexpr double kLightRadius = 5.0; // pixels

} // namespace

Image render_preview(const Scene &scene, const Cancel &cancel) {
    const int width = scene.image.width, height = scene.image.height;
    const Camera camera(scene.camera, width, height);
    const Color background = to_color(scene.image.background);
    // Every kind of source draws as its layout sphere and its bounding sphere, found through
    // the medium's hierarchy (a thousand puffs cost a ray what a few do).
    require_memory(double(width) * height * 4 * sizeof(float) + double(scene.puffs.size()) * double(bytes_per_puff()),
                   "a preview of " + std::to_string(width) + "x" + std::to_string(height), 0);
    const Medium medium(scene, Medium::no_samples, cancel);
    Image image(width, height);

    tbb::parallel_for(tbb::blocked_range<int>(0, height), [&](const tbb::blocked_range<int> &rows) {
        for (int y = rows.begin(); y != rows.end(); ++y) {
            cancel.check();
            for (int x = 0; x < width; ++x) {
                Color sum(0, 0, 0);
                for (int b = 0; b < kSubsamples; ++b)
                    for (int a = 0; a < kSubsamples; ++a) {
                        const Ray ray = camera.ray(x + (a + 0.5) / kSubsamples, y + (b + 0.5) / kSubsamples);
                        // The nearest solid sphere, Lambert-shaded from the camera.
                        double t_solid = std::numeric_limits<double>::infinity();
                        Color c = background;
                        const std::vector<uint32_t> &near =
                            medium.sources_along(ray, 0.0, std::numeric_limits<double>::infinity());
                        for (uint32_t i : near) {
                            const DensitySource &s = *medium.sources()[i];
                            const Sphere solid = s.layout_sphere();
                            double t0, t1;
                            if (solid.radius > 0 && hit_sphere(ray, solid.center, solid.radius, t0, t1) && t0 > 0 &&
                                t0 < t_solid) {
                                t_solid = t0;
                                const V3d n = (ray.origin + t0 * ray.dir - solid.center).normalized();
                                c = s.layout_color() * float(0.25 + 0.75 * std::abs(n.dot(ray.dir)));
                            }
                        }
                        // Veils of the bounding spheres in front of it, each a faint tint.
                        for (uint32_t i : near) {
                            const Sphere &bound = medium.spheres()[i];
                            double t0, t1;
                            if (bound.radius > 0 && hit_sphere(ray, bound.center, bound.radius, t0, t1) && t0 < t_solid)
                                c = c * (1.0f - kVeil) + medium.sources()[i]->layout_color() * kVeil;
                        }
                        sum += c;
                    }
                float *px = image.pixel(x, y);
                const Color c = sum / float(kSubsamples * kSubsamples);
                px[0] = c.x;
                px[1] = c.y;
                px[2] = c.z;
                px[3] = 1.0f;
            }
        }
    });

    // Lights on top, wherever they are in depth: a disc of the light's colour in a dark ring.
    for (const Light &light : scene.lights) {
        double lx, ly;
        if (light.type == LightType::Directional || !camera.project(light.position, lx, ly))
            continue;
        const Color lc = to_color(light.color);
        const Color fill = lc / std::max({lc.x, lc.y, lc.z, 1e-6f});
        const int r = int(std::ceil(kLightRadius + 2));
        for (int y = int(ly) - r; y <= int(ly) + r; ++y)
            for (int x = int(lx) - r; x <= int(lx) + r; ++x) {
                if (x < 0 || y < 0 || x >= width || y >= height)
                    continue;
                const double d = std::hypot(x + 0.5 - lx, y + 0.5 - ly);
                float *px = image.pixel(x, y);
                if (d <= kLightRadius) {
                    px[0] = fill.x;
                    px[1] = fill.y;
                    px[2] = fill.z;
                } else if (d <= kLightRadius + 2) {
                    px[0] = px[1] = px[2] = 0.0f;
                }
            }
    }
    return image;
}

} // namespace pyroclast
