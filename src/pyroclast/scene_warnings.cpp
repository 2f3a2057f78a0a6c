#include "pyroclast/scene_warnings.h"

#include "pyroclast/camera.h"

#include <cstdio>
#include <limits>

namespace pyroclast {

namespace {

std::string format(const char *fmt, double a, double b = 0, double c = 0, double d = 0) {
    char line[400];
    std::snprintf(line, sizeof line, fmt, a, b, c, d);
    return line;
}

} // namespace

std::vector<std::string> scene_warnings(const Scene &scene, const Medium &medium) {
    std::vector<std::string> out;
    const auto &sources = medium.sources();
    if (sources.empty()) {
        out.push_back("the scene has no puffs, volumes or points: the image will be its background alone");
        return out;
    }
    // The camera inside a bounding sphere (the first of each kind is enough to say so).
    const V3d &eye = scene.camera.position;
    size_t inside = 0, first = 0;
    for (size_t i = 0; i < sources.size(); ++i) {
        const Sphere &s = medium.spheres()[i];
        if (s.radius > 0 && (eye - s.center).length2() < s.radius * s.radius && inside++ == 0)
            first = i;
    }
    if (inside > 0) {
        const std::string kind = sources[first]->kind();
        size_t index = 1; // counted from 1 among the sources of its kind, as the scene lists them
        for (size_t i = 0; i < first; ++i)
            index += kind == sources[i]->kind();
        out.push_back(format("the camera at [%g, %g, %g] is inside the bounding sphere of ", eye.x, eye.y, eye.z) +
                      kind + " " + std::to_string(index) +
                      (inside > 1 ? " (and " + std::to_string(inside - 1) + " more)" : "") +
                      ": it sees that source from within, not as a puff in front of it");
    }
    // The step against the finest detail and the smallest puff.
    const double feature = medium.finest_feature(), step = scene.march.step;
    if (std::isfinite(feature) && step * kStepBelowFeature < feature)
        out.push_back(format("march.step = %g is %.0f times below the scene's finest detail (%g world units): the "
                             "render takes that many times the samples of a step that resolves it (try %g)",
                             step, feature / step, feature, 0.25 * feature));
    const double shadow_step = scene.march.shadow_step;
    if (std::isfinite(feature) && shadow_step > kShadowStepAboveFeature * feature)
        out.push_back(format("march.shadow_step = %g is %.1f times the scene's finest detail (%g world units): "
                             "shadows at this step are not converged, they change as it halves (try %g)",
                             shadow_step, shadow_step / feature, feature, feature));
    double smallest = std::numeric_limits<double>::infinity();
    for (const auto &s : sources)
        if (const double r = s->layout_sphere().radius; r > 0)
            smallest = std::min(smallest, r);
    if (std::isfinite(smallest) && step > 0.5 * smallest)
        out.push_back(format("march.step = %g is more than half of the smallest puff's radius (%g): samples may "
                             "step over it, and the image changes with the step",
                             step, smallest));
    return out;
}

std::vector<std::string> preview_warnings(const Scene &scene) {
    std::vector<std::string> out;
    const Camera camera(scene.camera, scene.image.width, scene.image.height);
    for (size_t i = 0; i < scene.lights.size(); ++i) {
        const V3d &p = scene.lights[i].position;
        if (scene.lights[i].type == LightType::Directional) {
            const V3d &w = scene.lights[i].direction;
            out.push_back("light " + std::to_string(i + 1) + format(" is directional (towards [%g, %g, %g]): the preview does not draw it", w.x, w.y, w.z));
            continue;
        }
        double x = 0, y = 0;
        const bool front = camera.project(p, x, y);
        if (front && x >= 0 && y >= 0 && x < scene.image.width && y < scene.image.height)
            continue;
        out.push_back("light " + std::to_string(i + 1) + format(" at [%g, %g, %g] is ", p.x, p.y, p.z) +
                      (front ? "outside the preview's frame" : "behind the camera") + ": the preview does not draw it");
    }
    return out;
}

} // namespace pyroclast
