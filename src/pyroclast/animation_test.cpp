#include "pyroclast/animation.h"

#include "pyroclast/error.h"
#include "pyroclast/noise.h"
#include "pyroclast/render.h"
#include "pyroclast/scene_file.h"

#include <gtest/gtest.h>

#include <cstring>
#include <random>

namespace pyroclast {
namespace {

const char *kAnimated = R"(
format = 3
[animation]
start = 1
end = 24
fps = 24
[image]
width = 32
height = 32
[camera]
position = [0, 0, 5]
look_at = [0, 0, 0]
[march]
step = 0.05
[[light]]
position = [3, 4, 3]
color = { keys = [[1, [1, 1, 1]], [24, [0, 0, 1]]] }
[[puff]]
center = { keys = [[1, [0, 0, 0]], [11, [1, 0, 0]]], ease = "smooth" }
radius = { keys = [[1, 0.5], [24, 1.4]] }
evolve = 2
loop = 12
)";

bool same_bits(const Image &a, const Image &b) {
    return a.data().size() == b.data().size() &&
           std::memcmp(a.data().data(), b.data().data(), a.data().size() * sizeof(float)) == 0;
}

// The sky's colours keyframe like an entry's (format 5): a sunset's sky dims and reddens.
TEST(Animation, SkyColoursInterpolate) {
    const Scene s = parse_scene("format = 5\n[animation]\nend = 11\n[sky]\n"
                                "color = { keys = [[1, [0.2, 0.4, 0.8]], [11, [0.6, 0.3, 0.1]]] }\n"
                                "ground = { keys = [[1, [0.1, 0.1, 0.1]], [11, [0, 0, 0]]] }\n",
                                "sky.toml");
    ASSERT_EQ(s.tracks.size(), 2u);
    EXPECT_EQ(s.sky.color, V3d(0.2, 0.4, 0.8)) << "the table holds the first key";
    const Scene mid = scene_at_frame(s, 6);
    EXPECT_NEAR((mid.sky.color - V3d(0.4, 0.35, 0.45)).length(), 0, 1e-12);
    EXPECT_NEAR((mid.sky.ground_color() - V3d(0.05, 0.05, 0.05)).length(), 0, 1e-12);
    // Written with its keyframes and read back the same.
    const std::string text = to_toml(s);
    EXPECT_NE(text.find("keys = [ [ 1.0, [ 0.2"), std::string::npos) << text;
    EXPECT_EQ(to_toml(parse_scene(text, "resolved.toml")), text);
}

TEST(Animation, LinearKeysInterpolateAndHoldOutsideTheirRange) {
    const Scene s = parse_scene(kAnimated, "anim.toml");
    ASSERT_EQ(s.tracks.size(), 3u);
    EXPECT_DOUBLE_EQ(s.puffs[0].radius, 0.5) << "the entry holds the first key";
    EXPECT_DOUBLE_EQ(scene_at_frame(s, 1).puffs[0].radius, 0.5);
    EXPECT_DOUBLE_EQ(scene_at_frame(s, 24).puffs[0].radius, 1.4);
    // Linear: 0.5 + 0.9·(12.5 − 1)/23 = 0.95 at frame 12.5.
    EXPECT_NEAR(scene_at_frame(s, 12.5).puffs[0].radius, 0.95, 1e-12);
    EXPECT_DOUBLE_EQ(scene_at_frame(s, -10).puffs[0].radius, 0.5) << "before the first key";
    EXPECT_DOUBLE_EQ(scene_at_frame(s, 100).puffs[0].radius, 1.4) << "after the last key";
    EXPECT_EQ(scene_at_frame(s, 24).lights[0].color, Rgb(0, 0, 1));
}

TEST(Animation, SmoothKeysEaseInAndOut) {
    const Scene s = parse_scene(kAnimated, "anim.toml");
    // Smoothstep: half way at the middle, a quarter of the way at u = 0.3406 (3u² − 2u³ = ¼),
    // and flat at both keys.
    EXPECT_NEAR(scene_at_frame(s, 6).puffs[0].center.x, 0.5, 1e-12);
    EXPECT_NEAR(scene_at_frame(s, 1 + 10 * 0.1).puffs[0].center.x, 3 * 0.01 - 2 * 0.001, 1e-12);
    EXPECT_LT(scene_at_frame(s, 1.1).puffs[0].center.x, 0.01 * 0.1) << "slope 0 at the first key";
}

TEST(Animation, LoopingNoiseRepeatsAfterItsPeriod) {
    const Scene s = parse_scene(kAnimated, "anim.toml");
    const Scene a = scene_at_frame(s, 3), b = scene_at_frame(s, 3 + 12);
    EXPECT_EQ(a.puffs[0].noise_w, b.puffs[0].noise_w);
    EXPECT_EQ(a.puffs[0].noise_period, 1) << "K = round(evolve·loop/fps) = round(2·12/24) cells";
    EXPECT_NE(a.puffs[0].noise_w, scene_at_frame(s, 9).puffs[0].noise_w);
}

TEST(Animation, LoopedFramesRenderTheSameBits) {
    // Only the noise changes: a scene whose one animated thing is looping noise.
    Scene s = parse_scene(R"(
format = 3
[animation]
end = 48
[image]
width = 24
height = 24
[camera]
position = [0, 0, 5]
look_at = [0, 0, 0]
[march]
step = 0.05
[[puff]]
center = [0, 0, 0]
evolve = 3
loop = 16
)",
                          "loop.toml");
    const Image first = render(scene_at_frame(s, 1)), again = render(scene_at_frame(s, 17));
    const Image between = render(scene_at_frame(s, 9));
    EXPECT_TRUE(same_bits(first, again)) << "frame 1 + loop is frame 1";
    EXPECT_FALSE(same_bits(first, between)) << "the noise moves in between";
}

TEST(Animation, StillScenesAreUnchanged) {
    const Scene s = parse_scene("[[puff]]\ncenter = [0, 0, 0]\n[image]\nwidth = 16\nheight = 16\n", "still.toml");
    EXPECT_TRUE(same_bits(render(s), render(scene_at_frame(s, 1))));
    EXPECT_TRUE(same_bits(render(s), render(scene_at_frame(s, 37))));
}

TEST(Animation, EvolvingNoiseStaysInsideItsBound) {
    // perlin4 is periodic in w when asked, and bounded by kPerlin4Bound (its bounding spheres
    // rely on it): 10⁶ random points stay inside.
    const PermutationTable p = make_permutation(5);
    std::mt19937 rng(42);
    std::uniform_real_distribution<double> u(-50, 50);
    double worst = 0;
    for (int i = 0; i < 1000000; ++i) {
        const double x = u(rng), y = u(rng), z = u(rng), w = u(rng);
        worst = std::max(worst, std::abs(perlin4<double>(p, x, y, z, w, 0)));
        if (i % 1000 == 0) {
            EXPECT_EQ(perlin4<double>(p, x, y, z, w, 7), perlin4<double>(p, x, y, z, w + 7, 7));
        }
    }
    EXPECT_LT(worst, kPerlin4Bound);
    EXPECT_GT(worst, 1.0) << "the bound is not absurdly loose";
}

TEST(Animation, KeyframeErrorsNameTheirPlace) {
    auto message = [](const std::string &text) {
        try {
            parse_scene(text, "bad.toml");
        } catch (const SceneError &e) {
            return std::to_string(e.line()) + ": " + e.message();
        }
        return std::string("no error");
    };
    EXPECT_NE(message("[[puff]]\ncenter = [0,0,0]\nradius = { keys = [[1, 0.5]] }\n").find("keyframes needs scene format 3"),
              std::string::npos);
    const std::string f3 = "format = 3\n[[puff]]\ncenter = [0,0,0]\n";
    EXPECT_NE(message(f3 + "radius = { keys = [[1, 0.5], [1, 0.7]] }\n").find("4: [[puff]] 1 radius: key frames must increase"),
              std::string::npos)
        << message(f3 + "radius = { keys = [[1, 0.5], [1, 0.7]] }\n");
    EXPECT_NE(message(f3 + "radius = { keys = [[1, -0.5]] }\n").find("radius: must be > 0"), std::string::npos);
    EXPECT_NE(message(f3 + "radius = { keys = [[1, 0.5]], ease = \"bouncy\" }\n").find("linear, smooth"),
              std::string::npos);
    EXPECT_NE(message(f3 + "radius = { kyes = [[1, 0.5]] }\n").find("did you mean 'keys'"), std::string::npos);
    EXPECT_NE(message("[animation]\nend = 4\n").find("needs scene format 3"), std::string::npos);
    EXPECT_NE(message("format = 3\n[animation]\nstart = 5\nend = 4\n").find("must be >= start"), std::string::npos);
}

TEST(Animation, ResolvedSceneReadsBackWithItsKeyframes) {
    const Scene s = parse_scene(kAnimated, "anim.toml");
    const Scene back = parse_scene(to_toml(s), "back.toml");
    ASSERT_EQ(back.tracks.size(), s.tracks.size());
    for (double f : {1.0, 5.5, 13.0, 30.0})
        EXPECT_EQ(to_toml(scene_at_frame(back, f)), to_toml(scene_at_frame(s, f)));
}

TEST(FrameList, RangesStepsAndLists) {
    EXPECT_EQ(parse_frames("7"), std::vector<int>({7}));
    EXPECT_EQ(parse_frames("1-4"), std::vector<int>({1, 2, 3, 4}));
    EXPECT_EQ(parse_frames("1-10:4"), std::vector<int>({1, 5, 9}));
    EXPECT_EQ(parse_frames("1,5,10-12"), std::vector<int>({1, 5, 10, 11, 12}));
    EXPECT_EQ(parse_frames("-2-1"), std::vector<int>({-2, -1, 0, 1}));
    EXPECT_EQ(parse_frames("3,1-3"), std::vector<int>({3, 1, 2})) << "each frame once, in the order given";
    for (const char *bad : {"", "a", "1-", "4-1", "1-10:0", "1,,2", "1-5:x", "2.5"})
        EXPECT_THROW(parse_frames(bad), SceneError) << bad;
}

TEST(FrameList, AMillionFramesAtMostOverTheWholeList) {
    // Found by fuzz_frames: the whole int range overflowed the count and listed 4·10⁹ frames;
    // two halves of the limit each passed it; a long list took quadratic time to deduplicate.
    EXPECT_EQ(parse_frames("1-1000000").size(), 1000000u);
    const std::vector<int> odd_then_even = parse_frames("1-999999:2,2-1000000:2");
    ASSERT_EQ(odd_then_even.size(), 1000000u) << "each frame once";
    EXPECT_EQ(odd_then_even[500000], 2) << "in the order given";
    for (const char *bad : {"-2147483648-2147483647", "1-600000,600001-1200000", "1-1000001"})
        EXPECT_THROW(parse_frames(bad), SceneError) << bad;
}

TEST(FrameList, PatternsPadTheFrameNumber) {
    EXPECT_EQ(frame_path("out.####.exr", 7), "out.0007.exr");
    EXPECT_EQ(frame_path("out.#.exr", 123), "out.123.exr");
    EXPECT_EQ(frame_path("shot#/f.##.png", 3), "shot#/f.03.png") << "the last run of #";
    EXPECT_EQ(frame_path("out.####.exr", -3), "out.-0003.exr");
    EXPECT_EQ(frame_path("still.exr", 3), "still.exr");
    EXPECT_TRUE(has_frame_field("a.#.png"));
    EXPECT_FALSE(has_frame_field("a.png"));
}

} // namespace
} // namespace pyroclast
