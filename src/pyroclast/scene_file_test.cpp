#include "pyroclast/scene_file.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <vector>

namespace pyroclast {
namespace {

// The error a scene text raises; fails the test when it parses.
SceneError error_of(const std::string &text, const std::vector<std::string> &overrides = {}) {
    try {
        parse_scene(text, "scene.toml", overrides);
    } catch (const SceneError &e) {
        return e;
    }
    ADD_FAILURE() << "no error for:\n" << text;
    return SceneError("", 0, 0, "");
}

// A scene text, the part of the error it must raise, and the line it must name.
struct ErrorCase {
    const char *text;
    const char *expect;
    unsigned line;
};

void expect_errors(const std::vector<ErrorCase> &cases) {
    for (const ErrorCase &c : cases) {
        const SceneError e = error_of(c.text);
        EXPECT_NE(e.message().find(c.expect), std::string::npos) << c.text << " gave: " << e.what();
        EXPECT_EQ(e.line(), c.line) << c.text;
    }
}

constexpr const char *kMinimal = "[[puff]]\ncenter = [0, 0, -3]\n";

TEST(SceneFile, DefaultsAreTheFormats) {
    const Scene s = parse_scene(kMinimal, "scene.toml");
    EXPECT_EQ(s.format, 1);
    EXPECT_EQ(s.image.width, 300);
    EXPECT_EQ(s.image.height, 300);
    EXPECT_EQ(s.image.background, V3d(0, 0, 0));
    EXPECT_EQ(s.image.background_blend, BackgroundBlend::Over);
    EXPECT_EQ(s.image.samples, 1);
    EXPECT_EQ(s.camera.position, V3d(0, 0, 0));
    EXPECT_EQ(s.camera.look_at, V3d(0, 0, -1));
    EXPECT_EQ(s.camera.up, V3d(0, 1, 0));
    EXPECT_EQ(s.camera.fov, 60);
    EXPECT_EQ(s.march.step, 0.02);
    EXPECT_EQ(s.march.shadow_step, 0.02);
    EXPECT_EQ(s.march.kappa, 1);
    EXPECT_EQ(s.march.lighting, Lighting::Emissive) << "no light: emissive";
    EXPECT_EQ(s.march.shadows, Shadows::Cached);
    EXPECT_FALSE(s.march.jitter);
    EXPECT_EQ(s.march.seed, 0u);
    ASSERT_EQ(s.puffs.size(), 1u);
    const Puff &p = s.puffs[0];
    EXPECT_EQ(p.radius, 1);
    EXPECT_EQ(p.color, V3d(1, 1, 1));
    EXPECT_EQ(p.density, 8);
    EXPECT_EQ(p.thickness, 0.6);
    EXPECT_EQ(p.amplitude, 0.55);
    EXPECT_EQ(p.frequency, 1.7);
    EXPECT_EQ(p.octaves, 6);
    EXPECT_EQ(p.softness, 0.1);
    EXPECT_EQ(p.seed, 1u) << "the puff's index from 1";
}

TEST(SceneFile, DerivedDefaults) {
    const Scene s = parse_scene("[march]\nstep = 0.05\n[[light]]\nposition = [1, 2, 3]\n"
                                "[[puff]]\ncenter = [0, 0, -3]\n[[puff]]\ncenter = [1, 0, -3]\nseed = 0\n"
                                "[[puff]]\ncenter = [2, 0, -3]\n",
                                "scene.toml");
    EXPECT_EQ(s.march.shadow_step, 0.05) << "shadow_step defaults to step";
    EXPECT_EQ(s.march.lighting, Lighting::Lit) << "a light: lit";
    EXPECT_EQ(s.lights[0].color, V3d(1, 1, 1));
    EXPECT_EQ(s.puffs[0].seed, 1u);
    EXPECT_EQ(s.puffs[1].seed, 0u);
    EXPECT_EQ(s.puffs[2].seed, 3u);
}

TEST(SceneFile, IntegerAcceptedForFloatNotTheReverse) {
    EXPECT_EQ(parse_scene("[camera]\nfov = 45\n", "s.toml").camera.fov, 45.0);
    const SceneError e = error_of("[image]\nwidth = 300.0\n");
    EXPECT_EQ(e.line(), 2u);
    EXPECT_EQ(e.column(), 9u);
    EXPECT_NE(e.message().find("expected an integer, got a float"), std::string::npos) << e.what();
}

TEST(SceneFile, MalformedTomlReportsLineAndColumn) {
    const SceneError e = error_of("[image]\nwidth = 300\nheight = = 2\n");
    EXPECT_EQ(e.source(), "scene.toml");
    EXPECT_EQ(e.line(), 3u);
    EXPECT_GE(e.column(), 9u);
    EXPECT_NE(std::string(e.what()).find("scene.toml:3:"), std::string::npos) << e.what();
    EXPECT_NE(e.message().find("malformed TOML"), std::string::npos);
}

TEST(SceneFile, UnknownTableSuggestsClosest) {
    const SceneError e = error_of("# a comment\n[camra]\nfov = 40\n");
    EXPECT_EQ(e.line(), 2u);
    EXPECT_EQ(e.column(), 2u);
    EXPECT_NE(e.message().find("unknown table 'camra'; did you mean 'camera'?"), std::string::npos) << e.what();
    EXPECT_NE(e.message().find("expected one of: format, image, camera, march, light, sky, puff"), std::string::npos);
}

TEST(SceneFile, UnknownKeySuggestsClosest) {
    const SceneError e = error_of("[march]\nstep = 0.01\nshadowstep = 0.02\n");
    EXPECT_EQ(e.line(), 3u);
    EXPECT_EQ(e.column(), 1u);
    EXPECT_NE(e.message().find("unknown key 'shadowstep' in [march]; did you mean 'shadow_step'?"),
              std::string::npos)
        << e.what();
    // No suggestion for a name far from every key, but still the list.
    const SceneError far = error_of("[[puff]]\ncenter = [0,0,0]\nzzzzzzzz = 1\n");
    EXPECT_EQ(far.message().find("did you mean"), std::string::npos) << far.what();
    EXPECT_NE(far.message().find("in [[puff]] 1 (expected one of: center, radius"), std::string::npos) << far.what();
}

TEST(SceneFile, WrongTypeNamesWhatWasExpected) {
    const SceneError e = error_of("[[puff]]\ncenter = [0, 0]\n");
    EXPECT_EQ(e.line(), 2u);
    EXPECT_EQ(e.column(), 10u);
    EXPECT_NE(e.message().find("[[puff]] 1 center: expected an array of 3 numbers, got an array of 2"),
              std::string::npos)
        << e.what();
    const SceneError s = error_of("[march]\nlighting = 3\n");
    EXPECT_NE(s.message().find("expected one of \"emissive, lit\", got an integer"), std::string::npos) << s.what();
    const SceneError c = error_of("[[light]]\nposition = [0, 'a', 0]\n");
    EXPECT_EQ(c.column(), 16u);
    EXPECT_NE(c.message().find("element 2 is a string"), std::string::npos) << c.what();
}

TEST(SceneFile, EnumValueListsTheAllowedOnes) {
    const SceneError e = error_of("[image]\nbackground_blend = \"ovr\"\n");
    EXPECT_EQ(e.line(), 2u);
    EXPECT_NE(e.message().find("unknown value 'ovr' in [image] background_blend; did you mean 'over'? (expected one "
                               "of: over, add)"),
              std::string::npos)
        << e.what();
}

TEST(SceneFile, OutOfRangeValues) {
    struct Case {
        const char *text;
        const char *expect;
    };
    const Case cases[] = {
        {"[march]\nstep = 0\n", "[march] step: must be > 0, got 0"},
        {"[march]\nkappa = -1\n", "[march] kappa: must be > 0, got -1"},
        {"[camera]\nfov = 180\n", "[camera] fov: must be in (0, 180), got 180"},
        {"[image]\nwidth = 0\n", "[image] width: must be in [1, 32768], got 0"},
        {"[image]\nsamples = 5\n", "samples: must be a square"},
        {"[march]\nseed = -1\n", "[march] seed: must be in [0, 4294967295], got -1"},
        {"[march]\nstep = nan\n", "expected a finite number"},
        {"[[puff]]\ncenter = [0,0,0]\noctaves = 17\n", "octaves: must be in [0, 16], got 17"},
        {"[[puff]]\ncenter = [0,0,0]\nsoftness = 0\n", "softness: must be > 0"},
        {"[[puff]]\ncenter = [0,0,0]\ndensity = -0.5\n", "density: must be >= 0"},
        {"[[puff]]\ncenter = [0,0,0]\ncolor = [1, -1, 0]\n", "each component must be >= 0, got -1"},
        {"format = 7\n", "format 7 is newer than this Pyroclast reads (6)"},
    };
    for (const Case &c : cases) {
        const SceneError e = error_of(c.text);
        EXPECT_NE(e.message().find(c.expect), std::string::npos) << c.text << " gave: " << e.what();
        EXPECT_GT(e.line(), 0u) << c.text;
    }
}

TEST(SceneFile, MissingRequiredKeyPointsAtItsTable) {
    const SceneError e = error_of("[[puff]]\ncenter = [0,0,0]\n\n[[puff]]\nradius = 2\n");
    EXPECT_EQ(e.line(), 4u);
    EXPECT_NE(e.message().find("[[puff]] 2: missing required key 'center'"), std::string::npos) << e.what();
    const SceneError l = error_of("[[light]]\ncolor = [1,1,1]\n");
    EXPECT_NE(l.message().find("[[light]] 1: missing required key 'position'"), std::string::npos) << l.what();
}

TEST(SceneFile, InconsistentScenes) {
    const SceneError lit = error_of("[march]\nlighting = \"lit\"\n");
    EXPECT_EQ(lit.line(), 2u);
    EXPECT_NE(lit.message().find("needs at least one [[light]]"), std::string::npos) << lit.what();
    const SceneError up = error_of("[camera]\nposition = [0, 0, 0]\nlook_at = [0, 5, 0]\n");
    EXPECT_NE(up.message().find("[camera] up: must not be parallel"), std::string::npos) << up.what();
    const SceneError same = error_of("[camera]\nposition = [1, 2, 3]\nlook_at = [1, 2, 3]\n");
    EXPECT_EQ(same.line(), 3u);
    EXPECT_NE(same.message().find("look_at: must differ from position"), std::string::npos) << same.what();
    const SceneError table = error_of("[puff]\ncenter = [0,0,0]\n");
    EXPECT_NE(table.message().find("write [[puff]]"), std::string::npos) << table.what();
}

TEST(SceneFile, OverridesSetAnyKey) {
    const Scene s = parse_scene(std::string(kMinimal) + "[[puff]]\ncenter = [1, 0, -3]\n[[light]]\nposition = [0,5,0]\n",
                                "s.toml",
                                {"march.step=0.01", "image.width=1920", "march.lighting=emissive",
                                 "puff.2.color=[1,0,0]", "light.1.color = [0.5, 0.5, 0.5]", "format=1"});
    EXPECT_EQ(s.march.step, 0.01);
    EXPECT_EQ(s.march.shadow_step, 0.01) << "defaults follow the overridden key";
    EXPECT_EQ(s.image.width, 1920);
    EXPECT_EQ(s.march.lighting, Lighting::Emissive) << "a bare word is a string";
    EXPECT_EQ(s.puffs[1].color, V3d(1, 0, 0));
    EXPECT_EQ(s.puffs[0].color, V3d(1, 1, 1));
    EXPECT_EQ(s.lights[0].color, V3d(0.5, 0.5, 0.5));
}

TEST(SceneFile, OverrideErrorsNameTheOption) {
    struct Case {
        const char *option;
        const char *expect;
    };
    const Case cases[] = {
        {"march.stp=0.01", "unknown key 'stp' in [march]; did you mean 'step'?"},
        {"marhc.step=0.01", "unknown table 'marhc'; did you mean 'march'?"},
        {"puff.2.color=[1,0,0]", "index 2 is past the last [[puff]] (the scene has 1)"},
        {"light.1.color=[1,0,0]", "index 1 is past the last [[light]] (the scene has 0)"},
        {"puff.color=[1,0,0]", "expected puff.N.KEY=VALUE"},
        {"puff.0.color=[1,0,0]", "expected an index from 1"},
        {"march.step", "expected TABLE.KEY=VALUE"},
        {"march.step=-1", "[march] step: must be > 0, got -1"},
        {"march.step=fast", "[march] step: expected a number, got a string"},
    };
    for (const Case &c : cases) {
        const SceneError e = error_of(kMinimal, {c.option});
        EXPECT_EQ(e.source(), std::string("option --set ") + c.option);
        EXPECT_NE(e.message().find(c.expect), std::string::npos) << c.option << " gave: " << e.what();
    }
}

TEST(SceneFile, ResolvedTomlReadsBackTheSame) {
    const Scene s = parse_scene(std::string(kMinimal) + "[[light]]\nposition = [0,5,0]\ncolor = [1, 0.5, 0.25]\n"
                                                        "[image]\nbackground = [0.1, 0.2, 0.3]\nsamples = 4\n",
                                "s.toml");
    const std::string text = to_toml(s);
    const Scene t = parse_scene(text, "resolved.toml");
    EXPECT_EQ(to_toml(t), text);
    EXPECT_EQ(t.image.samples, 4);
    EXPECT_EQ(t.lights[0].color, V3d(1, 0.5, 0.25));
    EXPECT_EQ(t.march.lighting, Lighting::Lit);
    EXPECT_NE(text.find("[[puff]]"), std::string::npos);
    EXPECT_NE(to_json(s).find("\"background_blend\""), std::string::npos);
}

TEST(SceneFile, LightTypesReadTheirOwnKeys) {
    const Scene s = parse_scene(R"(format = 5
[[light]]
type = "directional"
direction = [0, 2, 0]
color = [1, 0.9, 0.8]
[[light]]
type = "spot"
position = [0, 4, 0]
look_at = [0, 0, 0]
cone = 20
falloff = "inverse_square"
[[light]]
position = [1, 1, 1]
[[puff]]
center = [0, 0, 0]
)",
                                "s.toml");
    ASSERT_EQ(s.lights.size(), 3u);
    EXPECT_EQ(s.lights[0].type, LightType::Directional);
    EXPECT_EQ(s.lights[0].direction, V3d(0, 2, 0));
    EXPECT_EQ(s.lights[1].type, LightType::Spot);
    EXPECT_EQ(s.lights[1].cone, 20);
    EXPECT_EQ(s.lights[1].cone_softness, 5) << "min(5, cone)";
    EXPECT_EQ(s.lights[1].falloff, Falloff::InverseSquare);
    EXPECT_EQ(s.lights[2].type, LightType::Point) << "the default type";
    EXPECT_EQ(s.lights[2].falloff, Falloff::None);
    EXPECT_EQ(parse_scene("format = 5\n[[light]]\ntype = \"spot\"\nposition = [0,1,0]\nlook_at = [0,0,0]\ncone = 3\n",
                          "s.toml")
                  .lights[0]
                  .cone_softness,
              3)
        << "min(5, cone) for a narrow cone";
    // Written out and read back: the same scene, each light with its type's keys.
    const std::string text = to_toml(s);
    EXPECT_EQ(to_toml(parse_scene(text, "resolved.toml")), text);
    EXPECT_NE(text.find("type = 'directional'"), std::string::npos) << text;
}

TEST(SceneFile, SkyReadsColorAndGroundAndCountsAsALight) {
    const Scene s = parse_scene("format = 5\n[sky]\ncolor = [0.4, 0.5, 0.7]\n", "s.toml");
    EXPECT_EQ(s.sky.color, Rgb(0.4, 0.5, 0.7));
    EXPECT_EQ(s.sky.ground_color(), Rgb(0.4, 0.5, 0.7)) << "ground defaults to color";
    EXPECT_EQ(s.march.lighting, Lighting::Lit) << "a sky and no [[light]]: lit";
    const Scene g = parse_scene("format = 5\n[sky]\ncolor = [0.4, 0.5, 0.7]\nground = [0.1, 0.1, 0]\n", "s.toml");
    EXPECT_EQ(g.sky.ground_color(), Rgb(0.1, 0.1, 0));
    // Written out and read back: the same scene; an unset ground stays unset.
    for (const Scene &scene : {s, g}) {
        const std::string text = to_toml(scene);
        EXPECT_EQ(to_toml(parse_scene(text, "resolved.toml")), text);
        EXPECT_EQ(text.find("\nground = ") != std::string::npos, scene.sky.ground.has_value()) << text;
    }
    EXPECT_EQ(parse_scene("format = 5\n[sky]\ncolor = [0, 0, 0]\n", "s.toml").march.lighting, Lighting::Emissive)
        << "a black sky adds no light";
    EXPECT_EQ(parse_scene("format = 5\n[sky]\ncolor = [0.1, 0.1, 0.1]\n", "s.toml", {"sky.ground=[0.3, 0.2, 0.1]"}).sky.ground_color(),
              Rgb(0.3, 0.2, 0.1));
}

TEST(SceneFile, ScatteringReadsWritesAndLightsEmission) {
    constexpr const char *kFire = "format = 5\n[[puff]]\ncenter = [0, 0, 0]\nemission = [1, 0.5, 0]\n";
    EXPECT_EQ(parse_scene(kFire, "s.toml").march.scattering, Scattering::Single) << "the default";
    EXPECT_EQ(parse_scene(kFire, "s.toml").march.lighting, Lighting::Emissive);
    const Scene s = parse_scene(std::string(kFire) + "[march]\nscattering = \"multiple\"\n", "s.toml");
    EXPECT_EQ(s.march.scattering, Scattering::Multiple);
    EXPECT_EQ(s.march.lighting, Lighting::Lit) << "scattered emission lights the scene";
    const std::string text = to_toml(s);
    EXPECT_NE(text.find("scattering = 'multiple'"), std::string::npos) << text;
    EXPECT_EQ(to_toml(parse_scene(text, "resolved.toml")), text);
    EXPECT_EQ(to_toml(parse_scene(kMinimal, "s.toml")).find("scattering"), std::string::npos)
        << "format 1 writes no format-5 key";
    EXPECT_EQ(parse_scene(kFire, "s.toml", {"march.scattering=multiple"}).march.scattering, Scattering::Multiple);
}

TEST(SceneFile, BadScatteringIsAnError) {
    expect_errors({
        {"format = 4\n[march]\nscattering = \"multiple\"\n", "[march] scattering needs scene format 5", 3},
        {"format = 5\n[march]\nscattering = \"all\"\n", "(expected one of: single, multiple)", 3},
        {"format = 5\n[[puff]]\ncenter = [0, 0, 0]\n[march]\nscattering = \"multiple\"\nlighting = \"emissive\"\n",
         "\"multiple\" needs lighting = \"lit\"", 6},
        {"format = 5\n[sky]\ncolor = [1, 1, 1]\n[[puff]]\ncenter = [0, 0, 0]\ncolor = [1, 1.5, 1]\n[march]\n"
         "scattering = \"multiple\"\n",
         "[[puff]] 1 color: [1, 1.5, 1] exceeds kappa = 1", 6},
        {"format = 5\n[sky]\ncolor = [1, 1, 1]\n[[puff]]\ncenter = [0, 0, 0]\n[march]\nkappa = 0.5\n"
         "scattering = \"multiple\"\n",
         "[[puff]] 1 color: [1, 1, 1] exceeds kappa = 0.5", 8},
    });
}

TEST(SceneFile, BadSkiesAreErrors) {
    expect_errors({
        {"format = 4\n[sky]\ncolor = [1, 1, 1]\n", "[sky] needs scene format 5", 2},
        {"format = 5\n[sky]\ncolour = [1, 1, 1]\n", "unknown key 'colour' in [sky]", 3},
        {"format = 5\n[sky]\ncolor = [1, -1, 1]\n", "[sky] color", 3},
        {"format = 5\n[sky]\ncolor = [0, 0, 0]\n[march]\nlighting = \"lit\"\n", "needs at least one [[light]] or a [sky]", 5},
    });
}

TEST(SceneFile, LightKeysOfAnotherTypeAndBadLightsAreErrors) {
    expect_errors({
        {"format = 5\n[[light]]\nposition = [0,1,0]\ncone = 10\n",
         "[[light]] 1 cone: not a key of a point light (its keys: type, position, falloff, color)", 4},
        {"format = 5\n[[light]]\ntype = \"directional\"\ndirection = [0,1,0]\nposition = [0,1,0]\n",
         "[[light]] 1 position: not a key of a directional light", 5},
        {"format = 5\n[[light]]\ntype = \"directional\"\ndirection = [0,1,0]\nfalloff = \"none\"\n",
         "not a key of a directional light", 5},
        {"format = 5\n[[light]]\ntype = \"directional\"\ndirection = [0,0,0]\n",
         "[[light]] 1 direction: must not be [0, 0, 0]", 4},
        {"format = 5\n[[light]]\ntype = \"directional\"\n", "missing required key 'direction'", 2},
        {"format = 5\n[[light]]\ntype = \"spot\"\nposition = [0,1,0]\nlook_at = [0,1,0]\n",
         "[[light]] 1 look_at: must differ from position", 5},
        {"format = 5\n[[light]]\ntype = \"spot\"\nposition = [0,1,0]\nlook_at = [0,0,0]\ncone = 95\n",
         "cone: must be in (0, 90], got 95", 6},
        {"format = 5\n[[light]]\ntype = \"spot\"\nposition = [0,1,0]\nlook_at = [0,0,0]\ncone = 10\n"
         "cone_softness = 12\n",
         "cone_softness: must be in [0, 10], got 12", 7},
        {"format = 5\n[[light]]\ntype = \"sun\"\n",
         "unknown value 'sun' in [[light]] 1 type (expected one of: point, directional, spot)", 3},
        {"format = 5\n[[light]]\nposition = [0,1,0]\nfalloff = \"quadratic\"\n",
         "(expected one of: none, inverse_square)", 4},
        {"format = 4\n[[light]]\ntype = \"point\"\nposition = [0,1,0]\n",
         "[[light]] 1 type needs scene format 5: write format = 5", 3},
    });
    // --set reaches the new keys, and checks them as the file would.
    const std::string sun = "format = 5\n[[light]]\ntype = \"directional\"\ndirection = [0,1,0]\n";
    EXPECT_EQ(parse_scene(sun, "s.toml", {"light.1.direction=[1,0,0]"}).lights[0].direction, V3d(1, 0, 0));
    EXPECT_NE(error_of(sun, {"light.1.cone=10"}).message().find("not a key of a directional light"), std::string::npos);
}

TEST(SceneFile, PhaseKeysOfFormat5) {
    const Scene s = parse_scene("format = 5\n[[puff]]\ncenter = [0,0,0]\nanisotropy = 0.6\nanisotropy2 = -0.3\n"
                                "lobe_mix = 0.25\n",
                                "s.toml");
    EXPECT_EQ(s.puffs[0].anisotropy, 0.6);
    EXPECT_EQ(s.puffs[0].anisotropy2, -0.3);
    EXPECT_EQ(s.puffs[0].lobe_mix, 0.25);
    const std::string text = to_toml(s);
    EXPECT_EQ(to_toml(parse_scene(text, "resolved.toml")), text);
    EXPECT_NE(error_of("format = 4\n[[puff]]\ncenter = [0,0,0]\nanisotropy = 0.5\n")
                  .message()
                  .find("[[puff]] 1 anisotropy needs scene format 5"),
              std::string::npos);
    EXPECT_NE(error_of("format = 5\n[[puff]]\ncenter = [0,0,0]\nanisotropy2 = -1\n").message().find("must be in (-1, 1)"),
              std::string::npos);
    EXPECT_NE(error_of("format = 5\n[[puff]]\ncenter = [0,0,0]\nlobe_mix = 1.5\n").message().find("must be in [0, 1]"),
              std::string::npos);
}

TEST(SceneFile, EmissionKeysOfFormat5) {
    const Scene s = parse_scene("format = 5\n[[puff]]\ncenter = [0,0,0]\nemission = [1, 0.5, 0]\n"
                                "temperature = [800, 3000]\ntemperature_falloff = 2\nblackbody_intensity = 0.5\n",
                                "s.toml");
    const Puff &p = s.puffs[0];
    EXPECT_EQ(p.emission, V3d(1, 0.5, 0));
    EXPECT_TRUE(p.blackbody);
    EXPECT_EQ(p.temperature_edge, 800);
    EXPECT_EQ(p.temperature_core, 3000);
    EXPECT_EQ(p.temperature_falloff, 2);
    EXPECT_EQ(p.blackbody_intensity, 0.5);
    EXPECT_FALSE(parse_scene("format = 5\n[[puff]]\ncenter = [0,0,0]\n", "s.toml").puffs[0].blackbody);
    const std::string text = to_toml(s);
    EXPECT_EQ(to_toml(parse_scene(text, "resolved.toml")), text);
    struct Case {
        const char *text, *expect;
        unsigned column;
    };
    const Case cases[] = {
        {"temperature = [800]\n", "temperature: expected [T_edge, T_core], two numbers of kelvin in [0, 40000]", 15},
        {"temperature = [800, 50000]\n", "two numbers of kelvin in [0, 40000]", 21},
        {"temperature = [800, 'hot']\n", "two numbers of kelvin", 21},
        {"temperature_falloff = 0\n", "temperature_falloff: must be > 0", 23},
        {"blackbody_intensity = -1\n", "blackbody_intensity: must be >= 0", 23},
        {"emission = [1, -1, 0]\n", "emission: each component must be >= 0", 16},
    };
    for (const Case &c : cases) {
        const SceneError e = error_of(std::string("format = 5\n[[puff]]\ncenter = [0,0,0]\n") + c.text);
        EXPECT_NE(e.message().find(c.expect), std::string::npos) << c.text << " gave: " << e.what();
        EXPECT_EQ(e.line(), 4u) << c.text;
        EXPECT_EQ(e.column(), c.column) << c.text;
    }
    EXPECT_NE(error_of("format = 4\n[[puff]]\ncenter = [0,0,0]\ntemperature = [800, 3000]\n")
                  .message()
                  .find("temperature needs scene format 5"),
              std::string::npos);
}

TEST(SceneFile, MissingFileIsASceneError) {
    try {
        load_scene("no/such/scene.toml");
        FAIL();
    } catch (const SceneError &e) {
        EXPECT_NE(std::string(e.what()).find("no/such/scene.toml: cannot read scene file"), std::string::npos);
    }
}

TEST(SceneFile, ClosestName) {
    EXPECT_EQ(closest_name("widht", {"width", "height"}), "width");
    EXPECT_EQ(closest_name("colour", {"color", "center"}), "color");
    EXPECT_EQ(closest_name("xyz", {"width", "height"}), "");
}

} // namespace
} // namespace pyroclast
