#include "pyroclast/scene_warnings.h"

#include "pyroclast/scene_file.h"

#include <gtest/gtest.h>

namespace pyroclast {
namespace {

Scene two_puffs() {
    return parse_scene(R"(
[camera]
position = [0, 0, 6]
look_at = [0, 0, 0]
[march]
step = 0.02
[[light]]
position = [1, 0.5, 3]
[[puff]]
center = [-0.8, 0, 0]
[[puff]]
center = [0.8, 0, 0]
radius = 0.5
)",
                       "two.toml");
}

// The warnings of a scene whose sources are read as a render reads them.
std::vector<std::string> warnings_of(const Scene &scene) { return scene_warnings(scene, Medium(scene, Medium::no_samples)); }

bool any_has(const std::vector<std::string> &warnings, const std::string &text) {
    for (const std::string &w : warnings)
        if (w.find(text) != std::string::npos)
            return true;
    return false;
}

TEST(SceneWarnings, AnOrdinaryScenesHasNone) {
    EXPECT_TRUE(warnings_of(two_puffs()).empty());
    EXPECT_TRUE(preview_warnings(two_puffs()).empty());
}

TEST(SceneWarnings, AnEmptySceneRendersTheBackgroundAlone) {
    const std::vector<std::string> w = warnings_of(parse_scene("", "empty.toml"));
    ASSERT_EQ(w.size(), 1u);
    EXPECT_TRUE(any_has(w, "no puffs, volumes or points"));
}

TEST(SceneWarnings, TheCameraInsideAPuffIsNamed) {
    Scene s = two_puffs();
    s.camera.position = V3d(0.9, 0, 0.2); // 1.71 from puff 1, beyond its bounding radius 1.69
    EXPECT_TRUE(any_has(warnings_of(s), "inside the bounding sphere of puff 2"));
}

TEST(SceneWarnings, AStepFarBelowTheFinestDetailOrAbovePuffsSays) {
    Scene s = two_puffs();
    s.march.step = 1e-6;
    EXPECT_TRUE(any_has(warnings_of(s), "times below the scene's finest detail"));
    s.march.step = 0.3; // above half of the small puff's radius 0.5
    EXPECT_TRUE(any_has(warnings_of(s), "more than half of the smallest puff's radius (0.5)"));
    s.march.step = 0.2;
    EXPECT_TRUE(warnings_of(s).empty());
}

TEST(SceneWarnings, AShadowStepAboveTheFinestDetailSaysItIsNotConverged) {
    Scene s = two_puffs();
    const double feature = Medium(s, Medium::no_samples).finest_feature();
    s.march.shadow_step = 2.5 * feature; // within kShadowStepAboveFeature
    EXPECT_FALSE(any_has(warnings_of(s), "march.shadow_step"));
    s.march.shadow_step = 4 * feature;
    EXPECT_TRUE(any_has(warnings_of(s), "4.0 times the scene's finest detail"));
}

TEST(SceneWarnings, LightsThePreviewCannotDrawAreNamed) {
    Scene s = two_puffs();
    s.lights.push_back(point_light(V3d(0, 0, 20)));  // behind the camera
    s.lights.push_back(point_light(V3d(40, 0, 0)));  // far off to the side
    const std::vector<std::string> w = preview_warnings(s);
    ASSERT_EQ(w.size(), 2u);
    EXPECT_TRUE(any_has(w, "light 2 at [0, 0, 20] is behind the camera"));
    EXPECT_TRUE(any_has(w, "light 3 at [40, 0, 0] is outside the preview's frame"));
}

} // namespace
} // namespace pyroclast
