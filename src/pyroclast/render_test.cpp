#include "pyroclast/render.h"

#include "pyroclast/camera.h"
#include "pyroclast/image_io.h"
#include "pyroclast/noise.h"
#include "pyroclast/scene_file.h"
#include "pyroclast/test_dir.h"

#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <thread>

namespace pyroclast {
namespace {

namespace fs = std::filesystem;

// A small lit scene with two overlapping puffs of different seeds and two lights.
Scene small_scene() {
    return parse_scene(R"(
[image]
width = 40
height = 30
[camera]
position = [0, 0, 5]
look_at = [0, 0, 0]
fov = 45
[march]
step = 0.05
[[light]]
position = [3, 4, 3]
[[light]]
position = [-4, 0, 2]
color = [0.2, 0.3, 0.6]
[[puff]]
center = [-0.6, 0, 0]
color = [1, 0.7, 0.4]
[[puff]]
center = [0.7, 0.2, -0.4]
radius = 0.8
)",
                       "small.toml");
}

bool same_bits(const Image &a, const Image &b) {
    return a.data().size() == b.data().size() &&
           std::memcmp(a.data().data(), b.data().data(), a.data().size() * sizeof(float)) == 0;
}

TEST(Render, SameBitsWhateverTheThreadCount) {
    Scene s = small_scene();
    s.march.jitter = true;
    s.march.seed = 77;
    s.image.samples = 4;
    RenderStats one_stats, all_stats, three_stats;
    const Image one = render(s, {1, {}, nullptr, {}}, &one_stats);
    const Image all = render(s, {0, {}, nullptr, {}}, &all_stats);
    const Image three = render(s, {3, {}, nullptr, {}}, &three_stats);
    EXPECT_TRUE(same_bits(one, all));
    EXPECT_TRUE(same_bits(one, three));
    EXPECT_EQ(one_stats.samples.camera_samples, all_stats.samples.camera_samples);
    EXPECT_EQ(one_stats.samples.shadow_samples, all_stats.samples.shadow_samples);
    EXPECT_EQ(one_stats.camera_rays, 40u * 30u * 4u);
}

TEST(Render, SameBitsOnEverySimdUnit) {
    // Render farms mix machines: the noise, the displacement maps and the light cache's lookups
    // run on the widest SIMD unit there is, and each must give the same image. The small scene
    // lit with cached and exact shadows, and with an evolving puff (4D noise), on each unit.
    Scene cached = small_scene();
    cached.march.step = 0.02;
    Scene exact = cached;
    exact.march.shadows = Shadows::Exact;
    exact.image.width = 20;
    exact.image.height = 15;
    Scene evolving = cached;
    evolving.puffs[1].evolve = 0.5;
    evolving.puffs[1].noise_w = 3.25;
    const std::vector<int64_t> targets = simd_targets();
    ASSERT_FALSE(targets.empty());
    force_simd_target(targets.back()); // the scalar fallback
    const Image expected[] = {render(cached), render(exact), render(evolving)};
    for (int64_t target : targets) {
        force_simd_target(target);
        EXPECT_TRUE(same_bits(render(cached), expected[0])) << simd_target_name(target) << ", cached shadows";
        EXPECT_TRUE(same_bits(render(exact), expected[1])) << simd_target_name(target) << ", exact shadows";
        EXPECT_TRUE(same_bits(render(evolving), expected[2])) << simd_target_name(target) << ", evolving noise";
    }
    force_simd_target(0);
}

TEST(Render, JitterIsSeededAndChangesTheImage) {
    Scene s = small_scene();
    const Image plain = render(s);
    s.march.jitter = true;
    const Image a = render(s), b = render(s);
    s.march.seed = 1;
    const Image c = render(s);
    EXPECT_TRUE(same_bits(a, b)) << "same seed, same image";
    EXPECT_FALSE(same_bits(a, plain));
    EXPECT_FALSE(same_bits(a, c)) << "another seed, other noise";
}

TEST(Render, JitterSamplesAreUniformInUnitInterval) {
    double sum = 0, sum2 = 0;
    const int n = 100000;
    for (int i = 0; i < n; ++i) {
        const double u = jitter_sample(3, i % 317, i / 317, i % 4, i % 3);
        ASSERT_GE(u, 0.0);
        ASSERT_LT(u, 1.0);
        sum += u;
        sum2 += u * u;
    }
    // Mean 1/2 and variance 1/12, within 5 standard errors of n = 10⁵ samples.
    EXPECT_NEAR(sum / n, 0.5, 5 * std::sqrt(1.0 / 12 / n));
    EXPECT_NEAR(sum2 / n - (sum / n) * (sum / n), 1.0 / 12, 5 * 0.0745 / std::sqrt(double(n)));
}

TEST(Render, EmptySceneIsTransparent) {
    Scene s = small_scene();
    s.puffs.clear();
    s.march.lighting = Lighting::Emissive;
    RenderStats stats;
    const Image im = render(s, {}, &stats);
    for (float v : im.data())
        ASSERT_EQ(v, 0.0f);
    EXPECT_EQ(stats.samples.camera_samples, 0u);
}

TEST(Render, SupersamplingAveragesRays) {
    // With k² rays per pixel, a pixel is the mean of k² single-ray renders at the sub-pixel
    // centres; check it against a 2× larger single-ray image on the same view, whose pixel
    // (2i + a, 2j + b) is ray (a, b) of pixel (i, j).
    Scene s = small_scene();
    s.march.lighting = Lighting::Emissive;
    s.image.samples = 4;
    const Image four = render(s);
    s.image.samples = 1;
    s.image.width *= 2;
    s.image.height *= 2;
    const Image big = render(s);
    double max_diff = 0;
    for (int y = 0; y < four.height(); ++y)
        for (int x = 0; x < four.width(); ++x)
            for (int c = 0; c < 4; ++c) {
                const float mean = 0.25f * (big.pixel(2 * x, 2 * y)[c] + big.pixel(2 * x + 1, 2 * y)[c] +
                                            big.pixel(2 * x, 2 * y + 1)[c] + big.pixel(2 * x + 1, 2 * y + 1)[c]);
                max_diff = std::max(max_diff, double(std::abs(mean - four.pixel(x, y)[c])));
            }
    EXPECT_LT(max_diff, 1e-5) << "float summation order only";
}

TEST(Render, CancelStopsAndSaysSo) {
    const std::atomic<bool> cancel{true};
    RenderStats stats;
    render(small_scene(), {0, {}, &cancel, {}}, &stats);
    EXPECT_TRUE(stats.cancelled);
}

TEST(Render, CancelStopsInsideARayAndInsideTheLightCache) {
    // One pixel whose march would take hours (Δs 10⁻⁹), and a light cache of a 16-octave puff
    // at a fine spacing: raised 0.2 s in, each stops within a batch of samples, not at the end
    // of a tile or stage. 0.5 s is the issue's bound (a batch takes microseconds; the rest
    // is the machine's noise).
    Scene forever = small_scene();
    forever.image.width = forever.image.height = 1;
    forever.march.step = forever.march.shadow_step = 1e-9;
    Scene fine_cache = small_scene();
    fine_cache.image.width = fine_cache.image.height = 1600;
    fine_cache.puffs[0].octaves = 16;
    fine_cache.puffs[0].amplitude = 3;
    fine_cache.puffs[0].frequency = 40;
    for (const Scene *scene : {&forever, &fine_cache}) {
        std::atomic<bool> cancel{false};
        std::chrono::steady_clock::time_point raised;
        std::thread raiser([&] {
            std::this_thread::sleep_for(std::chrono::milliseconds(200));
            raised = std::chrono::steady_clock::now();
            cancel = true;
        });
        RenderStats stats;
        render(*scene, {0, {}, &cancel, {}}, &stats);
        const auto stopped = std::chrono::steady_clock::now();
        raiser.join();
        EXPECT_TRUE(stats.cancelled);
        EXPECT_LT(std::chrono::duration<double>(stopped - raised).count(), 0.5);
    }
}

TEST(Render, ProgressReachesTheTotal) {
    uint64_t last = 0, total = 0;
    int calls = 0;
    RenderOptions o;
    o.progress = [&](const RenderProgress &p) {
        EXPECT_GE(p.pixels_done, last) << "monotonic";
        last = p.pixels_done;
        total = p.pixels_total;
        ++calls;
    };
    render(small_scene(), o);
    EXPECT_EQ(last, 40u * 30u);
    EXPECT_EQ(total, 40u * 30u);
    EXPECT_EQ(calls, 3 * 2) << "one call per 16×16 tile";
}

TEST(Render, EstimateBoundsTheWork) {
    const Scene s = small_scene();
    RenderStats stats;
    render(s, {}, &stats);
    const WorkEstimate est = estimate_work(s);
    // Upper bounds (no early termination, no zero-density skipping), within a factor that the
    // probe grid's coarseness explains.
    EXPECT_GT(est.camera_samples, 0.9 * double(stats.samples.camera_samples));
    EXPECT_GT(est.shadow_samples, 0.9 * double(stats.samples.shadow_samples));
    EXPECT_LT(est.camera_samples, 1.5 * double(stats.samples.camera_samples));
}

// With a sky and every shadow ray marched, each sample marches 256 of them: the estimate says
// so (check warns of a render a thousand times dearer), and bounds the sky cache's grids.
TEST(Render, EstimateCountsTheSkysShadowRays) {
    Scene s = small_scene();
    s.format = kLooksFormat;
    s.lights.clear();
    s.sky.color = {0.3, 0.4, 0.6};
    s.image.width = 8;
    s.image.height = 6;
    s.march.step = s.march.shadow_step = 0.1;
    s.march.shadows = Shadows::Exact;
    RenderStats stats;
    render(s, {}, &stats);
    const WorkEstimate est = estimate_work(s);
    EXPECT_GT(est.shadow_samples, 0.9 * double(stats.samples.shadow_samples));
    EXPECT_LT(est.shadow_samples, 10 * double(stats.samples.shadow_samples));
    EXPECT_EQ(est.sky_cache_points, 0) << "no cache when every ray is marched";
    s.march.shadows = Shadows::Cached;
    EXPECT_GT(estimate_work(s).sky_cache_points, 0);
}

} // namespace
} // namespace pyroclast

namespace pyroclast {
namespace {

// The format's accuracy promise: with the default puff at Δs = 0.01, no pixel differs from the
// integral by more than 1% of the image's brightest value. The integral is approximated by
// Δs = 0.0025, whose own error is about 16× smaller than that of Δs = 0.01 (second order).
double max_relative_error(Lighting lighting, double step) {
    Scene s = small_scene();
    s.image.width = 64;
    s.image.height = 48;
    s.march.lighting = lighting;
    s.march.step = s.march.shadow_step = 0.0025;
    const Image ref = render(s);
    s.march.step = s.march.shadow_step = step;
    const Image im = render(s);
    float brightest = 0, max_diff = 0;
    for (size_t i = 0; i < ref.data().size(); ++i) {
        if (i % 4 != 3)
            brightest = std::max(brightest, ref.data()[i]);
        max_diff = std::max(max_diff, std::abs(ref.data()[i] - im.data()[i]));
    }
    return max_diff / brightest;
}

TEST(Render, DefaultPuffWithinOnePercentAtStepOneHundredth) {
    const double e = max_relative_error(Lighting::Emissive, 0.01);
    EXPECT_LT(e, 0.01);
    // And the error is the step's: at Δs = 0.04 it is several times larger.
    EXPECT_GT(max_relative_error(Lighting::Emissive, 0.04), 3 * e);
    std::printf("default puff, emissive, max error / brightest at step 0.01: %.4f\n", e);
}

TEST(Render, ExrOverTheBackgroundIsTheOpaquePng) {
    // The format: EXR is L and A = 1 − T without the background; composited "over" the
    // background it gives the PNG's pixel, bit for bit after the same quantisation.
    Scene s = small_scene();
    s.image.background = Rgb(0.2, 0.3, 0.5);
    const Image image = render(s);
    const fs::path exr = test_dir() / "comp.exr", png = test_dir() / "comp.png";
    write_image(exr, image);
    ImageWriteOptions over;
    over.background = to_color(s.image.background);
    write_image(png, image, over);
    const ImageFile e = read_image(exr), p = read_image(png);
    const Color bg = to_color(s.image.background);
    for (int y = 0; y < s.image.height; ++y)
        for (int x = 0; x < s.image.width; ++x) {
            const float *rgba = e.image.pixel(x, y);
            for (int c = 0; c < 3; ++c) {
                const float over = rgba[c] + (1.0f - rgba[3]) * bg[c]; // Porter–Duff over
                EXPECT_EQ(std::lround(p.image.pixel(x, y)[c] * 255), srgb_quantize(over)) << x << "," << y;
            }
        }
}

TEST(Render, DepthOfAnOpaquePuffIsItsFrontSurface) {
    // A smooth puff so dense that all its opacity is gained within a few steps of its surface
    // (ρ = 10⁴·(1 − d²), optical depth 1 within about 0.01 of the surface): the opacity-weighted
    // camera-space depth is the distance to the sphere's front along the camera axis.
    Scene s = parse_scene(R"(
        [image]
        width = 21
        height = 21
        [camera]
        position = [0, 0, 5]
        look_at = [0, 0, 0]
        fov = 30
        [march]
        step = 0.002
        [[puff]]
        center = [0, 0, 0]
        octaves = 0
        thickness = 1
        softness = 1
        density = 10000
    )",
                          "depth.toml");
    const Image image = render(s);
    const Camera camera(s.camera, 21, 21);
    // Off-centre pixels tell camera-space depth from distance along the ray: at (15, 10) and
    // (14, 14) the two differ by 0.03 and 0.04.
    for (const auto &[x, y] : {std::pair{10, 10}, std::pair{15, 10}, std::pair{14, 14}}) {
        const float *px = image.pixel(x, y);
        ASSERT_GT(px[3], 0.999f);
        // Where the ray through the pixel centre meets the unit sphere first.
        const Ray ray = camera.ray(x + 0.5, y + 0.5);
        const double b = ray.origin.dot(ray.dir), c = ray.origin.length2() - 1;
        const double t = -b - std::sqrt(b * b - c);
        const double z = t * ray.dir.dot(camera.forward());
        // Within 0.015: the opacity is gained over the first ~0.01 world units inside
        // (optical depth 10⁴·δ² at δ below the surface).
        EXPECT_NEAR(image.depth()[size_t(y) * 21 + size_t(x)], z, 0.015) << x << "," << y;
    }
    EXPECT_EQ(image.depth()[0], 0.0f) << "0 where nothing is hit";
}

} // namespace
} // namespace pyroclast
