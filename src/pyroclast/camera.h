// The scene format's pinhole camera.
#pragma once

#include "pyroclast/scene.h"

namespace pyroclast {

/// A ray in world space: ws_o + s·dir, dir of unit length, s in world units.
struct Ray {
    V3d origin;
    V3d dir;
};

/// Pinhole camera: forward = normalize(look_at − position), right = normalize(forward × up),
/// up' = right × forward; vertical field of view fov.
class Camera {
  public:
    /// The camera of `settings` for an image of width × height pixels. The settings must be
    /// valid (see validate in scene_file.h): position ≠ look_at, up not parallel to forward.
    Camera(const CameraSettings &settings, int width, int height);

    /// The ray through image point (x, y) in pixels, x from the left edge, y from the top edge:
    /// pixel (i, j) with sub-pixel offset (u, v) is the point (i + u, j + v).
    Ray ray(double x, double y) const;

    /// Projects ws_p to image coordinates (pixels, as in ray); false when behind the camera.
    bool project(const V3d &ws_p, double &x, double &y) const;

    const V3d &position() const { return position_; }
    const V3d &forward() const { return forward_; }

  private:
    V3d position_, forward_, right_, up_;
    double width_, height_, tan_half_fov_, aspect_;
};

} // namespace pyroclast
