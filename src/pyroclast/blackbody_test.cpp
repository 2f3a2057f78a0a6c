#include "pyroclast/blackbody.h"

#include "pyroclast/cie1931_table.h"

#include <gtest/gtest.h>

#include <cmath>

namespace pyroclast {
namespace {

Imath::V2d chromaticity(const Imath::V3d &xyz) {
    const double sum = xyz.x + xyz.y + xyz.z;
    return {xyz.x / sum, xyz.y / sum};
}

TEST(Blackbody, MatrixIsTheSrgbStandards) {
    // IEC 61966-2-1 prints the XYZ → sRGB matrix to 4 decimals: the derived one agrees to
    // rounding (half a unit of the 4th decimal, and the standard's own rounding of the white).
    const double iec[3][3] = {{3.2406, -1.5372, -0.4986}, {-0.9689, 1.8758, 0.0415}, {0.0557, -0.2040, 1.0570}};
    const Imath::M33d &m = xyz_to_rec709();
    for (int r = 0; r < 3; ++r)
        for (int c = 0; c < 3; ++c)
            EXPECT_NEAR(m[c][r], iec[r][c], 6e-4) << "row " << r << " column " << c; // rgb = xyz · m
    // D65 at Y = 1 is RGB (1, 1, 1).
    const Imath::V3d white = Imath::V3d(0.3127 / 0.3290, 1, (1 - 0.3127 - 0.3290) / 0.3290) * m;
    for (int c = 0; c < 3; ++c)
        EXPECT_NEAR(white[c], 1, 1e-12);
}

TEST(Blackbody, TrapezoidRuleMatchesSimpsonsOnTheSameTable) {
    // A direct integration of Planck's law against the table by Simpson's rule (470 intervals,
    // even): the integrand is smooth at 1 nm, so the two rules agree to about 1e-6 relative.
    for (double T : {800.0, 1500.0, 3000.0, 6500.0, 20000.0, 40000.0}) {
        Imath::V3d simpson(0, 0, 0);
        const int n = kCie1931Last - kCie1931First;
        for (int i = 0; i <= n; ++i) {
            const double lambda = (kCie1931First + i) * 1e-9;
            const double B = 1 / (std::pow(lambda, 5) * (std::exp(1.438776877e-2 / (lambda * T)) - 1));
            const double w = (i == 0 || i == n) ? 1.0 / 3 : (i % 2 ? 4.0 / 3 : 2.0 / 3);
            simpson += w * B * Imath::V3d(kCie1931[i][0], kCie1931[i][1], kCie1931[i][2]);
        }
        const Imath::V3d trapezoid = blackbody_xyz(T);
        for (int c = 0; c < 3; ++c)
            EXPECT_NEAR(trapezoid[c] / simpson[c], 1, 1e-5) << "T " << T << " channel " << c;
    }
}

TEST(Blackbody, ChromaticitiesAreThePlanckianLocus) {
    // CIE illuminant A (CIE 15:2004): Planck's law with c₂ = 1.435e-2 m·K at 2848 K, which is
    // 2848 · 1.438776877/1.435 K with today's c₂; its published chromaticity (0.44757, 0.40745).
    const Imath::V2d a = chromaticity(blackbody_xyz(2848 * 1.438776877 / 1.435));
    EXPECT_NEAR(a.x, 0.44757, 1e-4) << "the published figure is from 5 nm steps over 380-780 nm";
    EXPECT_NEAR(a.y, 0.40745, 1e-4);
    // Planckian locus at 6500 K: (0.3135, 0.3236) (Wyszecki & Stiles, table 1(3.11)).
    const Imath::V2d p = chromaticity(blackbody_xyz(6500));
    EXPECT_NEAR(p.x, 0.3135, 2e-4);
    EXPECT_NEAR(p.y, 0.3236, 2e-4);
}

TEST(Blackbody, ColourHasLuminanceOneAndFadesInBelow800K) {
    for (double T : {800.0, 1000.0, 1500.0, 3000.0, 6500.0, 40000.0}) {
        const Rgb B = blackbody(T);
        EXPECT_NEAR(0.2126 * B.x + 0.7152 * B.y + 0.0722 * B.z, 1, 1e-12) << T;
        EXPECT_GE(std::min({B.x, B.y, B.z}), 0) << T;
    }
    // Below about 1000 K the red alone is positive: (1/0.2126, 0, 0).
    const Rgb cool = blackbody(900);
    EXPECT_NEAR(cool.x, 4.70, 0.005);
    EXPECT_EQ(cool.y, 0);
    EXPECT_EQ(cool.z, 0);
    // smoothstep(500, 800, 650) = 1/2, of the same colour.
    const Rgb half = blackbody(650), unfaded = blackbody(800);
    EXPECT_NEAR(half.x, 0.5 * unfaded.x, 1e-12);
    EXPECT_EQ(blackbody(500), Rgb(0, 0, 0));
    EXPECT_EQ(blackbody(0), Rgb(0, 0, 0));
    // Hotter is bluer.
    EXPECT_LT(blackbody(3000).z / blackbody(3000).x, blackbody(6500).z / blackbody(6500).x);
}

} // namespace
TEST(Blackbody, LookupTableIsWithinAThousandthOfTheIntegral) {
    // Every 1 K up to 3000 K (the fade-in and the fast red-to-white change) and every 37 K
    // beyond: the linear table's error is (5 K)²/8·|B''|; under 10⁻³ of B's largest component
    // keeps a fire's pixels far inside the format's 1%.
    double worst = 0;
    for (double T = 0; T <= kMaxTemperature; T += T < 3000 ? 1 : 37) {
        const Rgb exact = blackbody(T);
        const Color table = blackbody_lookup(T);
        for (int c = 0; c < 3; ++c)
            worst = std::max(worst, std::abs(double(table[c]) - exact[c]) / 4.7);
    }
    EXPECT_LT(worst, 1e-3);
    std::printf("blackbody table: largest error %.2g of the red plateau\n", worst);
    EXPECT_EQ(blackbody_lookup(-5), Color(0, 0, 0));
    EXPECT_EQ(blackbody_lookup(1e6), blackbody_lookup(kMaxTemperature)) << "clamped to the table";
}

} // namespace pyroclast
