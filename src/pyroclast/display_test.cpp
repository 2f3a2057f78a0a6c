#include "pyroclast/display.h"

#include "pyroclast/error.h"
#include "pyroclast/image.h"
#include "pyroclast/image_io.h"
#include "pyroclast/pipeline.h"
#include "pyroclast/scene_file.h"
#include "pyroclast/test_dir.h"
#include "test_ocio.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>

namespace pyroclast {
namespace {

namespace fs = std::filesystem;

fs::path config_dir() { return test_dir(); }

// The 8-bit code of one linear value through `t`.
int code(const DisplayTransform &t, float linear) {
    float rgb[3] = {linear, linear, linear};
    t.apply(rgb, 1);
    return t.display_code(rgb[0]);
}

TEST(Display, WithoutAConfigItIsTheSrgbCurveBitForBit) {
    const DisplayTransform t{DisplaySettings{}};
    EXPECT_FALSE(t.uses_config());
    EXPECT_EQ(t.color_space(), "sRGB");
    for (int i = 0; i <= 1000; ++i) {
        const float v = float(i) / 800.0f; // past 1, where both clamp
        ASSERT_EQ(code(t, v), srgb_quantize(v)) << v;
    }
}

TEST(Display, TheConfigsViewIsApplied) {
    DisplaySettings s;
    s.ocio_config = write_test_ocio_config(config_dir()).string();
    const DisplayTransform gamma{s};
    EXPECT_TRUE(gamma.uses_config());
    EXPECT_EQ(gamma.display(), "sRGB") << "the first display is the default";
    EXPECT_EQ(gamma.view(), "Gamma 2.2") << "and its first view";
    EXPECT_EQ(gamma.color_space(), "gamma22");
    EXPECT_EQ(gamma.linear_space(), "linear");
    // 0.5^(1/2.2) = 0.72974 → floor(255·0.72974 + 0.5) = 186; the sRGB curve would give 188.
    EXPECT_EQ(code(gamma, 0.5f), 186);
    EXPECT_EQ(code(gamma, 0.0f), 0);
    EXPECT_EQ(code(gamma, 1.0f), 255);
    EXPECT_EQ(code(gamma, 4.0f), 255) << "display values clamp to [0, 1]";
    s.view = "Raw";
    EXPECT_EQ(code(DisplayTransform{s}, 0.5f), 128) << "floor(127.5 + 0.5)";
}

TEST(Display, ExposureIsStopsOfLinearLight) {
    DisplaySettings s;
    s.exposure = 1;
    s.ocio_config = write_test_ocio_config(config_dir()).string();
    EXPECT_EQ(code(DisplayTransform{s}, 0.25f), 186) << "0.25 · 2¹ = 0.5 through gamma 2.2";
    DisplaySettings plain;
    plain.exposure = -1;
    EXPECT_EQ(code(DisplayTransform{plain}, 1.0f), srgb_quantize(0.5f)) << "without a config too";
}

TEST(Display, AnUnknownDisplayOrViewListsTheChoices) {
    DisplaySettings s;
    s.ocio_config = write_test_ocio_config(config_dir()).string();
    s.view = "Filmic";
    try {
        DisplayTransform{s};
        ADD_FAILURE() << "accepted view Filmic";
    } catch (const SceneError &e) {
        EXPECT_NE(std::string(e.what()).find("'Filmic' is not a view of display 'sRGB'"), std::string::npos) << e.what();
        EXPECT_NE(std::string(e.what()).find("expected one of: Gamma 2.2, Raw"), std::string::npos) << e.what();
    }
    s.view.clear();
    s.display = "P3";
    EXPECT_THROW(DisplayTransform{s}, SceneError);
    DisplaySettings none;
    none.view = "Raw";
    EXPECT_THROW(DisplayTransform{none}, SceneError) << "a view needs a config";
    DisplaySettings missing;
    missing.ocio_config = (config_dir() / "no_such.ocio").string();
    EXPECT_THROW(DisplayTransform{missing}, SceneError);
}

TEST(Display, TheConfigsDisplaysAndViewsAreListedDefaultsFirst) {
    const auto all = display_views(write_test_ocio_config(config_dir()).string());
    ASSERT_EQ(all.size(), 2u);
    EXPECT_EQ(all[0].first, "sRGB");
    EXPECT_EQ(all[0].second, (std::vector<std::string>{"Gamma 2.2", "Raw"}));
    EXPECT_EQ(all[1].first, "other");
    EXPECT_THROW(display_views((config_dir() / "none.ocio").string()), SceneError);
}

TEST(Display, ASceneNamesItsConfigRelativeToItsFolderWithItsKeysLines) {
    write_test_ocio_config(config_dir());
    const std::string text = "format = 6\n[image]\nocio_config = \"config.ocio\"\nview = \"Raw\"\n";
    const Scene s = parse_scene(text, "scene.toml", {}, config_dir());
    EXPECT_EQ(fs::path(s.image.ocio_config_path), (config_dir() / "config.ocio").lexically_normal());
    EXPECT_EQ(DisplayTransform{display_settings(s.image)}.view(), "Raw");
    try {
        parse_scene("format = 6\n[image]\nocio_config = \"config.ocio\"\nview = \"Log\"\n", "scene.toml", {},
                    config_dir());
        ADD_FAILURE() << "accepted view Log";
    } catch (const SceneError &e) {
        EXPECT_EQ(e.line(), 4u) << e.what();
        EXPECT_EQ(e.column(), 8u) << e.what();
    }
    try {
        parse_scene("format = 5\n[image]\nview = \"Raw\"\n", "scene.toml");
        ADD_FAILURE() << "accepted a format 6 key in format 5";
    } catch (const SceneError &e) {
        EXPECT_NE(std::string(e.what()).find("format 6"), std::string::npos) << e.what();
    }
}

TEST(Display, OcioInTheEnvironmentIsTheConfigWhenTheSceneNamesNone) {
    const fs::path config = write_test_ocio_config(config_dir());
    ::setenv("OCIO", config.c_str(), 1);
    const DisplaySettings s = display_settings(ImageSettings{});
    ::unsetenv("OCIO");
    EXPECT_EQ(s.ocio_config, config.string());
    EXPECT_TRUE(s.from_environment);
    ImageSettings named;
    named.ocio_config_path = "own.ocio";
    ::setenv("OCIO", config.c_str(), 1);
    EXPECT_EQ(display_settings(named).ocio_config, "own.ocio") << "the scene's own config wins";
    ::setenv("OCIO", (config_dir() / "broken.ocio").c_str(), 1);
    Scene scene;
    try {
        image_write_options(scene, std::nullopt);
        ADD_FAILURE() << "a broken $OCIO was accepted";
    } catch (const SceneError &e) {
        EXPECT_NE(std::string(e.what()).find("$OCIO"), std::string::npos) << e.what();
    }
    ::unsetenv("OCIO");
}

TEST(Display, PngsGoThroughTheViewAndNameItsColourSpace) {
    DisplaySettings s;
    s.ocio_config = write_test_ocio_config(config_dir()).string();
    Image image(2, 1);
    for (int x = 0; x < 2; ++x) {
        float *p = image.pixel(x, 0);
        p[0] = p[1] = p[2] = 0.5f;
        p[3] = 1.0f;
    }
    ImageWriteOptions o;
    o.display.emplace(s);
    const fs::path png = config_dir() / "gamma.png";
    write_image(png, image, o);
    const ImageFile back = read_image(png);
    EXPECT_FLOAT_EQ(back.image.pixel(0, 0)[0], 186.0f / 255.0f);
    bool named = false;
    for (const auto &[k, v] : back.metadata)
        named |= k == "oiio:ColorSpace" && v == "gamma22";
    EXPECT_TRUE(named) << "the metadata names the display's colour space";
    // EXR keeps the renderer's values.
    const fs::path exr = config_dir() / "linear.exr";
    write_image(exr, image, o);
    EXPECT_EQ(read_image(exr).image.data(), image.data());
}

} // namespace
} // namespace pyroclast
