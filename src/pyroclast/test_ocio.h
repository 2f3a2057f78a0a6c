// For the tests: a small OpenColorIO config with known answers, written where a test asks.
#pragma once

#include <filesystem>
#include <fstream>

namespace pyroclast {

/// Writes `config.ocio` into `dir` and returns its path. Its scene_linear space is "linear";
/// display "sRGB" (the default) has the views "Gamma 2.2" (the default: v^(1/2.2), in colour
/// space "gamma22") and "Raw" (v as it is); display "other" has the view "other" (gamma 2.2).
inline std::filesystem::path write_test_ocio_config(const std::filesystem::path &dir) {
    std::filesystem::create_directories(dir);
    const std::filesystem::path path = dir / "config.ocio";
    std::ofstream(path) << R"(ocio_profile_version: 2

roles:
  default: linear
  scene_linear: linear

displays:
  sRGB:
    - !<View> {name: Gamma 2.2, colorspace: gamma22}
    - !<View> {name: Raw, colorspace: linear}
  other:
    - !<View> {name: other, colorspace: gamma22}

colorspaces:
  - !<ColorSpace>
    name: linear
    family: scene
    isdata: false
  - !<ColorSpace>
    name: gamma22
    family: display
    from_scene_reference: !<ExponentTransform> {value: [2.2, 2.2, 2.2, 1], direction: inverse}
)";
    return path;
}

} // namespace pyroclast
