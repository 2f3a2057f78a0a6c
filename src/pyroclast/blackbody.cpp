#include "pyroclast/blackbody.h"

#include "pyroclast/cie1931_table.h"
#include "pyroclast/smoothstep.h"

#include <algorithm>
#include <cmath>
#include <vector>

namespace pyroclast {

namespace {

// Planck's second radiation constant c₂ = h·c/k_B, metre kelvin (CODATA 2018, exact).
constexpr double kC2 = 1.438776877e-2;

Imath::M33d derive_xyz_to_rec709() {
    // RGB → XYZ: the primaries' XYZ at Y = 1 as rows, each scaled so that RGB (1, 1, 1) is the
    // white point (Poynton, "Digital Video and HD", the derivation of the sRGB matrix).
    const double xy[3][2] = {{0.64, 0.33}, {0.30, 0.60}, {0.15, 0.06}};
    Imath::M33d P;
    for (int i = 0; i < 3; ++i) {
        const double x = xy[i][0], y = xy[i][1];
        P[i][0] = x / y;
        P[i][1] = 1;
        P[i][2] = (1 - x - y) / y;
    }
    const double wx = 0.3127, wy = 0.3290;
    const Imath::V3d W(wx / wy, 1, (1 - wx - wy) / wy);
    const Imath::V3d S = W * P.inverse(); // W = S · P, row vectors
    Imath::M33d rgb_to_xyz;
    for (int i = 0; i < 3; ++i)
        for (int j = 0; j < 3; ++j)
            rgb_to_xyz[i][j] = S[i] * P[i][j];
    return rgb_to_xyz.inverse();
}

} // namespace

const Imath::M33d &xyz_to_rec709() {
    static const Imath::M33d m = derive_xyz_to_rec709();
    return m;
}

Imath::V3d blackbody_xyz(double T) {
    Imath::V3d xyz(0, 0, 0);
    if (!(T > 0))
        return xyz;
    for (int i = 0; i <= kCie1931Last - kCie1931First; ++i) {
        const double lambda = (kCie1931First + i) * 1e-9; // metres
        // Planck: B_λ(T) = 2hc²/λ⁵ / (exp(c₂/(λT)) − 1), the constant 2hc² left out.
        const double B = 1 / (std::pow(lambda, 5) * std::expm1(kC2 / (lambda * T)));
        const double w = (i == 0 || i == kCie1931Last - kCie1931First) ? 0.5 : 1.0; // trapezoid
        xyz += w * B * Imath::V3d(kCie1931[i][0], kCie1931[i][1], kCie1931[i][2]);
    }
    return xyz;
}

Color blackbody_lookup(double T) {
    constexpr double kStep = 5; // kelvin: the error (5 K)²/8·|B''| stays under 10⁻³ of the red plateau (test)
    constexpr int kEntries = int(kMaxTemperature / kStep) + 1;
    static const std::vector<Color> table = [] {
        std::vector<Color> t(kEntries);
        for (int i = 0; i < kEntries; ++i)
            t[size_t(i)] = to_color(blackbody(i * kStep));
        return t;
    }();
    const double x = std::clamp(T, 0.0, kMaxTemperature) / kStep;
    const int i = std::min(int(x), kEntries - 2);
    const float w = float(x - i);
    return table[size_t(i)] + w * (table[size_t(i) + 1] - table[size_t(i)]);
}

Rgb blackbody(double T) {
    const double fade = smoothstep(500, 800, T);
    if (fade == 0)
        return Rgb(0, 0, 0);
    Imath::V3d rgb = blackbody_xyz(T) * xyz_to_rec709();
    for (int c = 0; c < 3; ++c)
        rgb[c] = std::max(rgb[c], 0.0);
    const double Y = 0.2126 * rgb.x + 0.7152 * rgb.y + 0.0722 * rgb.z;
    return Y > 0 ? rgb * (fade / Y) : Rgb(0, 0, 0);
}

} // namespace pyroclast
