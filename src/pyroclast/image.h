// A float RGBA image: premultiplied linear radiance L and alpha 1 − T_total, no background.
#pragma once

#include "pyroclast/scene.h"

#include <cstddef>
#include <vector>

namespace pyroclast {

class Image {
  public:
    Image() = default;
    /// A width × height image, all channels 0 (transparent black).
    Image(int width, int height) : width_(width), height_(height), rgba_(size_t(width) * size_t(height) * 4, 0.0f) {}

    int width() const { return width_; }
    int height() const { return height_; }

    /// The 4 channels of pixel (x, y), x from the left, y from the top.
    float *pixel(int x, int y) { return &rgba_[(size_t(y) * size_t(width_) + size_t(x)) * 4]; }
    const float *pixel(int x, int y) const { return &rgba_[(size_t(y) * size_t(width_) + size_t(x)) * 4]; }

    /// Row-major RGBA floats, top row first.
    const std::vector<float> &data() const { return rgba_; }
    std::vector<float> &data() { return rgba_; }

    /// Per pixel, row-major: the camera-space depth (distance along the camera's forward axis,
    /// world units) of the volume, weighted by the opacity each sample adds; 0 where A = 0.
    /// Empty unless the renderer filled it.
    const std::vector<float> &depth() const { return depth_; }
    std::vector<float> &depth() { return depth_; }

  private:
    int width_ = 0, height_ = 0;
    std::vector<float> rgba_;
    std::vector<float> depth_;
};

/// The displayed pixel of an RGBA sample: L + (1 − A)·bg ("over") or L + bg ("add").
Color composite(const float *rgba, const Color &background, BackgroundBlend blend);

/// The sRGB encoding of IEC 61966-2-1 of a linear value clamped to [0, 1].
float srgb_encode(float linear);

/// floor(255·v + 0.5) of the sRGB-encoded linear value, the format's 8-bit quantisation.
unsigned char srgb_quantize(float linear);

} // namespace pyroclast
