// How display-referred outputs (PNG, BMP, the live view) encode the renderer's linear light:
// an OpenColorIO display and view, or without a config the sRGB curve of IEC 61966-2-1.
#pragma once

#include <cstddef>
#include <memory>
#include <string>
#include <utility>
#include <vector>

namespace pyroclast {

/// What the scene's [image] asks of the display (format 6), the config resolved.
struct DisplaySettings {
    /// An OpenColorIO config file, as opened; empty: the one $OCIO names; neither: no config.
    std::string ocio_config;
    std::string display;  ///< a display of the config; empty: its default display
    std::string view;     ///< a view of that display; empty: the display's default view
    double exposure = 0;  ///< stops: linear light × 2^exposure before the view
    bool from_environment = false; ///< ocio_config came from $OCIO (for messages)
};

struct ImageSettings;

/// The display settings of a scene's [image]: its config as opened, or else the file $OCIO
/// names (read now), its display, view and exposure.
DisplaySettings display_settings(const ImageSettings &image);

/// The displays of the OpenColorIO config at `config` and each one's views: the default
/// display first, then the config's order, and in each the default view first. Throws SceneError.
std::vector<std::pair<std::string, std::vector<std::string>>> display_views(const std::string &config);

/// A display transform, made once and applied to many images. Copies share one processor.
class DisplayTransform {
  public:
    /// The transform `settings` describe. Throws SceneError (without a location: the caller
    /// knows where the setting came from) naming the config, and for an unknown display or
    /// view the ones the config has.
    explicit DisplayTransform(const DisplaySettings &settings);

    /// Linear RGB (the config's scene_linear space) to display-referred values, in place: `n`
    /// pixels of 3 floats each. Without a config, only the exposure: the sRGB curve is applied
    /// as the 8-bit code is made (display_code).
    void apply(float *rgb, size_t n) const;

    /// The 8-bit code of one display-referred channel from apply(): with a config
    /// floor(255·clamp(v, 0, 1) + 0.5); without one the sRGB curve's (srgb_quantize), so that
    /// a scene without a config writes the bytes it always did.
    unsigned char display_code(float v) const;

    /// Whether an OpenColorIO config is in use.
    bool uses_config() const;
    /// The colour space the 8-bit pixels are in, as image metadata names it: "sRGB" without a
    /// config, else the display and view's colour space (or "DISPLAY/VIEW" when the view has none).
    const std::string &color_space() const;
    /// The scene-linear colour space of the config's scene_linear role ("Linear" without one):
    /// the space Pyroclast's RGB, and its EXR files, are taken to be in.
    const std::string &linear_space() const;
    const std::string &config() const;  ///< the config file used; empty without one
    const std::string &display() const; ///< the display used; empty without a config
    const std::string &view() const;    ///< the view used; empty without a config

  private:
    struct Impl;
    std::shared_ptr<const Impl> impl_;
};

} // namespace pyroclast
