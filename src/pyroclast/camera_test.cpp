#include "pyroclast/camera.h"

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>

namespace pyroclast {
namespace {

CameraSettings settings() {
    CameraSettings s;
    s.position = {1, 2, 3};
    s.look_at = {1, 2, -7};
    s.up = {0, 3, 0.5}; // not orthogonal to forward: the camera orthogonalises it
    s.fov = 50;
    return s;
}

TEST(Camera, CentreRayIsForward) {
    const Camera cam(settings(), 64, 32);
    const Ray r = cam.ray(32, 16);
    EXPECT_NEAR((r.dir - V3d(0, 0, -1)).length(), 0, 1e-15);
    EXPECT_EQ(r.origin, V3d(1, 2, 3));
}

TEST(Camera, EdgesSpanTheVerticalFov) {
    const Camera cam(settings(), 64, 32);
    // Top edge centre: angle fov/2 above forward; right edge centre: atan(tan(fov/2)·aspect).
    const V3d top = cam.ray(32, 0).dir, right = cam.ray(64, 16).dir;
    const double half = 25 * std::numbers::pi / 180;
    EXPECT_NEAR(std::acos(top.dot(V3d(0, 0, -1))), half, 1e-12);
    EXPECT_GT(top.y, 0) << "row 0 is the top";
    EXPECT_NEAR(std::acos(right.dot(V3d(0, 0, -1))), std::atan(std::tan(half) * 2), 1e-12);
    EXPECT_GT(right.x, 0) << "right = forward × up: +x when looking down −z with y up";
}

TEST(Camera, ProjectInvertsRay) {
    const Camera cam(settings(), 64, 32);
    for (double x : {0.5, 10.25, 63.5})
        for (double y : {0.5, 17.75, 31.5}) {
            const Ray r = cam.ray(x, y);
            double px, py;
            ASSERT_TRUE(cam.project(r.origin + 4.2 * r.dir, px, py));
            EXPECT_NEAR(px, x, 1e-9);
            EXPECT_NEAR(py, y, 1e-9);
        }
    double px, py;
    EXPECT_FALSE(cam.project({1, 2, 10}, px, py)) << "behind the camera";
}

} // namespace
} // namespace pyroclast
