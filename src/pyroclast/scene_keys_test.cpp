#include "pyroclast/scene_keys.h"

#include "pyroclast/animation.h"
#include "pyroclast/scene_file.h"
#include "pyroclast/test_dir.h"
#include "test_ocio.h"

#include <gtest/gtest.h>

#include <fstream>
#include <iterator>
#include <set>

namespace pyroclast {
namespace {

// The test's OpenColorIO config, for the colour keys' values.
std::string test_config() {
    static const std::string path = write_test_ocio_config(test_dir()).string();
    return path;
}

// A scene of the newest format with one entry of every section, each key at its default (a
// spot light where a key is the spot's alone, a config where a key needs one), so that any
// one key can be changed on its own.
Scene base_scene(const SceneKey &key) {
    Scene s;
    s.format = kSceneFormat;
    if (key.name == "display" || key.name == "view")
        s.image.ocio_config = test_config();
    Light light = point_light(V3d(3, 4, 5));
    if (!(key.light_types & light_bit(LightType::Point)))
        light.type = key.light_types & light_bit(LightType::Spot) ? LightType::Spot : LightType::Directional;
    s.lights.push_back(light);
    s.puffs.push_back(Puff{});
    Points points;
    points.file = points.path = "p.csv";
    s.points.push_back(points);
    Volume volume;
    volume.file = volume.path = "v.vdb";
    s.volumes.push_back(volume);
    s.animation.end = 10;
    s.march.lighting = Lighting::Lit;
    return s;
}

// A valid value of `key` that differs from `now`: the first candidate of its kind inside its
// range (20 first, so that a spot's cone stays wider than its default softness).
KeyValue other_value(const SceneKey &key, const KeyValue &now) {
    switch (key.kind) {
    case KeyKind::Integer:
        for (int64_t v : {4, 9, 2, 16})
            if (key.range.contains(double(v)) && KeyValue(v) != now)
                return v;
        break;
    case KeyKind::Number:
        for (double v : {20.0, 0.5, 0.25, 1.5})
            if (key.range.contains(v) && KeyValue(v) != now)
                return v;
        break;
    case KeyKind::Boolean:
        return !std::get<bool>(now);
    case KeyKind::Vec3:
    case KeyKind::Color:
        return V3d(0.25, 0.5, 0.75);
    case KeyKind::Choice:
        for (std::string_view c : key.choices)
            if (KeyValue(std::string(c)) != now)
                return std::string(c);
        break;
    case KeyKind::String:
        // The colour keys: the test config, its display "other" and its default display's "Raw".
        if (key.name == "ocio_config")
            return test_config();
        if (key.name == "view")
            return std::string("Raw");
        return std::string("other") + (key.name == "file" ? ".csv" : "");
    case KeyKind::Temperature:
        return V2d(1000, 3000);
    case KeyKind::ColorOrGrid:
        return std::string("Cd");
    }
    ADD_FAILURE() << "no other value for " << key.name;
    return now;
}

// The key as --set names it: `section.1.key` for the first entry of an array, `section.key`.
std::string set_path(Section section, const SceneKey &key) {
    return std::string(to_string(section)) + (is_entry_array(section) ? ".1." : ".") + std::string(key.name);
}

std::string label(const SceneKey &key) { return section_heading(key.section) + " " + std::string(key.name); }

// Every (section, key) pair that a file can hold, [[points]]' shared [[puff]] keys included.
std::vector<std::pair<Section, const SceneKey *>> every_key() {
    std::vector<std::pair<Section, const SceneKey *>> out;
    for (Section s : kSections)
        for (const SceneKey *k : section_keys(s))
            out.emplace_back(s, k);
    return out;
}

TEST(SceneKeys, NamesAreUniqueInEachSection) {
    for (Section s : kSections) {
        std::set<std::string_view> names;
        for (std::string_view n : section_key_names(s))
            EXPECT_TRUE(names.insert(n).second) << section_heading(s) << " lists " << n << " twice";
    }
}

TEST(SceneKeys, DefaultsLieInTheirRanges) {
    for (auto [section, key] : every_key()) {
        const KeyValue v = get_key(base_scene(*key), section, 0, *key);
        if (const double *x = std::get_if<double>(&v)) {
            EXPECT_TRUE(key->range.contains(*x)) << label(*key);
        }
        if (const int64_t *i = std::get_if<int64_t>(&v)) {
            EXPECT_TRUE(key->range.contains(double(*i))) << label(*key);
        }
        EXPECT_FALSE(key->doc.empty()) << label(*key);
        EXPECT_FALSE(key->default_text.empty()) << label(*key);
    }
}

// What the writer writes, the reader reads back: every key, each at a value other than its
// default, in turn.
TEST(SceneKeys, EveryKeyRoundTripsThroughAFile) {
    for (auto [section, key] : every_key()) {
        if (key->section == Section::Top)
            continue;
        Scene s = base_scene(*key);
        const KeyValue v = other_value(*key, get_key(s, section, 0, *key));
        set_key(s, section, 0, *key, v);
        const std::string text = to_toml(s);
        Scene back;
        try {
            back = parse_scene(text, "scene.toml");
        } catch (const SceneError &e) {
            ADD_FAILURE() << label(*key) << " = " << toml_text(v) << ": " << e.what() << "\n" << text;
            continue;
        }
        EXPECT_EQ(get_key(back, section, 0, *key), v) << label(*key) << " = " << toml_text(v);
    }
}

// --set reaches every key: `section.1.key=value` for entries, `section.key=value` for tables.
TEST(SceneKeys, EveryKeyCanBeSetFromTheCommandLine) {
    for (auto [section, key] : every_key()) {
        // (A light's type is set with the keys of its type: --set light.1.type=directional on a
        // point light leaves it a position, which the reader refuses.)
        if (section == Section::Top || (section == Section::Light && key->name == "type"))
            continue;
        const Scene s = base_scene(*key);
        const KeyValue v = other_value(*key, get_key(s, section, 0, *key));
        const std::string path = set_path(section, *key);
        const std::string option = path + "=" + toml_text(v);
        try {
            const Scene back = parse_scene(to_toml(s), "scene.toml", {option});
            EXPECT_EQ(get_key(back, section, 0, *key), v) << option;
        } catch (const SceneError &e) {
            ADD_FAILURE() << option << ": " << e.what();
        }
    }
}

// A keyframed key is its first key's value before it, its last's after, and halfway between
// two keys (linear ease) the mean of their values.
TEST(SceneKeys, EveryKeyableKeyFollowsItsKeyframes) {
    for (auto [section, key] : every_key()) {
        if (!key->keyable || section == Section::Points)
            continue;
        Scene s = base_scene(*key);
        s.points.clear(); // (no file to read at each frame)
        const KeyValue a = get_key(s, section, 0, *key), b = other_value(*key, a);
        const std::string path = set_path(section, *key);
        // An unset sky ground keys from the sky's colour.
        const KeyValue from = std::holds_alternative<std::monostate>(a) ? KeyValue(s.sky.color) : a;
        const std::string option =
            path + "={ keys = [[1, " + toml_text(from) + "], [3, " + toml_text(b) + "]] }";
        Scene keyed;
        try {
            keyed = parse_scene(to_toml(s), "scene.toml", {option});
        } catch (const SceneError &e) {
            ADD_FAILURE() << option << ": " << e.what();
            continue;
        }
        EXPECT_EQ(get_key(scene_at_frame(keyed, 0), section, 0, *key), from) << option;
        EXPECT_EQ(get_key(scene_at_frame(keyed, 5), section, 0, *key), b) << option;
        const KeyValue mid = get_key(scene_at_frame(keyed, 2), section, 0, *key);
        if (const double *x = std::get_if<double>(&b)) {
            EXPECT_DOUBLE_EQ(std::get<double>(mid), 0.5 * (std::get<double>(from) + *x)) << option;
        } else {
            EXPECT_EQ(std::get<V3d>(mid), 0.5 * (std::get<V3d>(from) + std::get<V3d>(b))) << option;
        }
    }
}

// A key a scene's format lacks is an error naming the format to write, at the key's line.
TEST(SceneKeys, AKeyBeforeItsFormatIsAnError) {
    for (auto [section, key] : every_key()) {
        // (A [[points]] entry's evolve needs format 3, but [[points]] itself 4.)
        if (key->format <= 1 || key->section == Section::Top || (section == Section::Points && key->format <= kPointsFormat))
            continue;
        Scene s = base_scene(*key);
        const KeyValue v = other_value(*key, get_key(s, section, 0, *key));
        set_key(s, section, 0, *key, v);
        const std::string text = to_toml(s);
        // The same file, one format older: the sections that format lacks dropped, but the key's.
        Scene older = s;
        older.format = key->format - 1;
        if (older.format < kPointsFormat && section != Section::Points)
            older.points.clear();
        if (older.format < kVolumeFormat && section != Section::Volume)
            older.volumes.clear();
        if (older.format < kAnimationFormat && section != Section::Animation)
            older.animation = Animation{};
        if (older.format < kDisplayFormat && key->name != "ocio_config")
            older.image.ocio_config.clear();
        try {
            parse_scene(to_toml(older), "scene.toml");
            ADD_FAILURE() << label(*key) << " read in format " << older.format;
        } catch (const SceneError &e) {
            const std::string what = is_entry_array(section) || section == Section::Sky || section == Section::Animation
                                         ? section_heading(section)
                                         : std::string(key->name);
            EXPECT_NE(e.message().find("needs scene format " + std::to_string(key->format)), std::string::npos)
                << label(*key) << ": " << e.what();
            EXPECT_NE(e.message().find(what), std::string::npos) << label(*key) << ": " << e.what();
        }
    }
}

// A number below its range is refused with the range in the message.
TEST(SceneKeys, ANumberOutsideItsRangeIsRefusedWithTheRange) {
    for (auto [section, key] : every_key()) {
        if (key->kind != KeyKind::Number || !std::isfinite(key->range.lo))
            continue;
        const Scene s = base_scene(*key);
        const std::string path = set_path(section, *key);
        const std::string option = path + "=" + std::to_string(key->range.lo - 1);
        try {
            parse_scene(to_toml(s), "scene.toml", {option});
            ADD_FAILURE() << option << " was read";
        } catch (const SceneError &e) {
            EXPECT_NE(e.message().find("must be " + key->range.describe()), std::string::npos) << option << ": "
                                                                                                 << e.what();
        }
    }
}

// The docs' key table is the one this table makes (docs/scene-format.md, between its markers):
// regenerate it with `pyroclast keys --markdown`.
TEST(SceneKeys, TheDocsTableIsTheTable) {
    std::ifstream in(PYROCLAST_DOCS_DIR "/scene-format.md");
    ASSERT_TRUE(in) << PYROCLAST_DOCS_DIR "/scene-format.md";
    const std::string docs{std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
    const std::string begin = "<!-- keys: generated by `pyroclast keys --markdown` -->\n", end = "<!-- end of keys -->";
    const size_t b = docs.find(begin), e = docs.find(end);
    ASSERT_NE(b, std::string::npos);
    ASSERT_NE(e, std::string::npos);
    EXPECT_EQ(docs.substr(b + begin.size(), e - b - begin.size()), key_table_markdown());
}

} // namespace
} // namespace pyroclast
