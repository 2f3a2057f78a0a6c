#include "pyroclast/camera.h"

#include <cmath>
#include <numbers>

namespace pyroclast {

Camera::Camera(const CameraSettings &s, int width, int height)
    : position_(s.position), width_(width), height_(height),
      tan_half_fov_(std::tan(s.fov * std::numbers::pi / 360.0)), aspect_(double(width) / double(height)) {
    forward_ = (s.look_at - s.position).normalized();
    right_ = forward_.cross(s.up).normalized();
    up_ = right_.cross(forward_);
}

Ray Camera::ray(double x, double y) const {
    const double sx = (2.0 * x / width_ - 1.0) * tan_half_fov_ * aspect_;
    const double sy = (1.0 - 2.0 * y / height_) * tan_half_fov_;
    return {position_, (forward_ + sx * right_ + sy * up_).normalized()};
}

bool Camera::project(const V3d &ws_p, double &x, double &y) const {
    const V3d cs_p = ws_p - position_; // camera-relative, world axes
    const double z = cs_p.dot(forward_);
    if (z <= 0)
        return false;
    const double sx = cs_p.dot(right_) / z, sy = cs_p.dot(up_) / z;
    x = (sx / (tan_half_fov_ * aspect_) + 1.0) * 0.5 * width_;
    y = (1.0 - sy / tan_half_fov_) * 0.5 * height_;
    return true;
}

} // namespace pyroclast
