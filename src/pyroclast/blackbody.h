// Blackbody emission colour (scene format 5, "Emission"): Planck's law seen through the CIE 1931
// 2° observer, in linear Rec.709, normalised to luminance 1.
#pragma once

#include "pyroclast/scene.h"

#include <Imath/ImathMatrix.h>

namespace pyroclast {

/// XYZ → linear Rec.709 RGB, derived from the sRGB primaries (0.64, 0.33), (0.30, 0.60),
/// (0.15, 0.06) and the D65 white point (0.3127, 0.3290) at Y = 1; row vectors: rgb = xyz · M.
const Imath::M33d &xyz_to_rec709();

/// Planck's spectral radiance per unit wavelength at T kelvin integrated against x̄, ȳ, z̄ at
/// their 1 nm steps from 360 to 830 nm (trapezoid rule), up to a constant factor (the
/// normalisation of blackbody() removes it). T ≤ 0: zero.
Imath::V3d blackbody_xyz(double T);

/// B(T), the colour of a black body at T kelvin: blackbody_xyz(T) in linear Rec.709, negative
/// components clamped to 0, scaled to luminance 0.2126 R + 0.7152 G + 0.0722 B = 1, times
/// smoothstep(500 K, 800 K, T). Below about 1000 K pure red, (4.70, 0, 0); 0 at and below 500 K.
Rgb blackbody(double T);

/// The temperatures blackbody_lookup tabulates: 0 to this, kelvin (the scene format's range).
inline constexpr double kMaxTemperature = 40000;

/// B(T) from a table of blackbody() every 5 K from 0 to kMaxTemperature, linear between (built
/// once, on first use): what a march reads per sample. T is clamped to the table.
Color blackbody_lookup(double T);

} // namespace pyroclast
