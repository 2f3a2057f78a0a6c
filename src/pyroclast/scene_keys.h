// The table of scene keys: every key of every scene format, once, with its type, range, default,
// the first format that has it, whether it can be keyframed and its documentation. The reader,
// the writer, --set, keyframes, the Python bindings and the docs' key table all read it.
#pragma once

#include "pyroclast/scene.h"

#include <Imath/ImathVec.h>

#include <cstdint>
#include <functional>
#include <limits>
#include <optional>
#include <stdexcept>
#include <string>
#include <string_view>
#include <variant>
#include <vector>

namespace pyroclast {

using Imath::V2d;

/// Where a key is written in a scene file.
enum class Section { Top, Image, Camera, March, Light, Sky, Puff, Points, Volume, Animation };

/// The sections in the order of the docs.
inline constexpr Section kSections[] = {Section::Top,  Section::Image,  Section::Camera, Section::March,
                                        Section::Light, Section::Sky,   Section::Puff,   Section::Volume,
                                        Section::Points, Section::Animation};

/// The section's name as `--set` and a file's headings write it ("puff"); "" for the top level.
const char *to_string(Section s);
/// The section as a file's heading writes it: "[image]", "[[puff]]", "(top)".
std::string section_heading(Section s);
/// Whether the section is an array of entries ([[light]], [[puff]], [[volume]], [[points]]).
bool is_entry_array(Section s);

/// What a key holds, and how a file writes it.
enum class KeyKind {
    Integer,     ///< an integer
    Number,      ///< a number (an integer is accepted)
    Boolean,     ///< true or false
    Vec3,        ///< [x, y, z]
    Color,       ///< [r, g, b]
    Choice,      ///< one of a list of strings
    String,      ///< a non-empty string
    Temperature, ///< [T_edge, T_core], or absent
    ColorOrGrid, ///< [r, g, b], or the name of a colour grid
};

/// An allowed interval of a number (of each component of a vector).
struct KeyRange {
    double lo = -std::numeric_limits<double>::infinity(), hi = std::numeric_limits<double>::infinity();
    bool lo_open = false, hi_open = false;

    /// Whether v lies in the interval.
    bool contains(double v) const { return (lo_open ? v > lo : v >= lo) && (hi_open ? v < hi : v <= hi); }
    /// "> 0", "in [0, 1]", or "" for every number.
    std::string describe() const;
};

/// A key's value as the table moves it between files, scenes and Python: nothing (an optional
/// key that is unset), a boolean, an integer, a number, [T_edge, T_core], a vector or colour, or
/// a string (a choice by its name, a file, a grid's name).
using KeyValue = std::variant<std::monostate, bool, int64_t, double, V2d, V3d, std::string>;

/// How a key reads and writes its member of an Entry (a choice as the index of its name).
template <class Entry> struct KeyAccess {
    std::function<KeyValue(const Entry &)> get;
    std::function<void(Entry &, const KeyValue &)> set;
};

/// The accessor of a key of any section.
using AnyKeyAccess = std::variant<KeyAccess<Scene>, KeyAccess<ImageSettings>, KeyAccess<CameraSettings>,
                                  KeyAccess<MarchSettings>, KeyAccess<Light>, KeyAccess<SkySettings>, KeyAccess<Puff>,
                                  KeyAccess<Points>, KeyAccess<Volume>, KeyAccess<Animation>>;

/// Bit of a light type in SceneKey::light_types.
constexpr unsigned light_bit(LightType t) { return 1u << unsigned(t); }
/// Every light type.
inline constexpr unsigned kAllLightTypes = 0b111;

/// One key of the scene format.
struct SceneKey {
    Section section;
    std::string_view name;
    KeyKind kind;
    KeyRange range;                        ///< of numbers, integers and each vector component
    std::vector<std::string_view> choices; ///< Choice: the names, in the order of the enum's values
    int format = 1;                        ///< the first scene format with the key
    bool keyable = false;                  ///< whether keyframes (format 3) may give its value
    bool required = false;                 ///< whether every entry must have it (of the light types that read it)
    bool in_points = false;                ///< a [[puff]] key that [[points]] entries take too
    unsigned light_types = kAllLightTypes; ///< [[light]]: the types that read it (bits of light_bit)
    std::string_view type_text;            ///< what it takes, as the docs and errors say it; empty: from kind and range
    std::string_view default_text;         ///< its default, as the docs write it
    std::string_view doc;                  ///< what it means, one line of Markdown
    AnyKeyAccess access;

    /// The key's value in `e` (a choice by its name).
    template <class Entry> KeyValue get(const Entry &e) const;
    /// Sets the key's value in `e`; `v` must be of the key's kind (a choice by one of its names).
    template <class Entry> void set(Entry &e, const KeyValue &v) const;
    /// Whether the key's member lives in an Entry.
    template <class Entry> bool lives_in() const { return std::holds_alternative<KeyAccess<Entry>>(access); }
    /// What the key takes: "number > 0", "[r, g, b], each ≥ 0", "\"over\" or \"add\"".
    std::string type_description() const;
};

/// Every key of every scene format, in the order of the docs.
const std::vector<SceneKey> &scene_keys();

/// The keys a section's table may hold: its own, and for [[points]] the [[puff]] keys it shares.
std::vector<const SceneKey *> section_keys(Section s);

/// The names of section_keys(s).
std::vector<std::string_view> section_key_names(Section s);

/// The key `name` of the section (for [[points]] a shared [[puff]] key too), or nullptr.
const SceneKey *find_key(Section s, std::string_view name);

/// The value of `key` (a key of `section`) in entry `index` of that section of `scene`, the
/// index ignored for a table ([image], [sky]…); throws std::out_of_range past the last entry.
KeyValue get_key(const Scene &scene, Section section, size_t index, const SceneKey &key);

/// Sets the value of `key` (a key of `section`) in entry `index` of that section of `scene`.
void set_key(Scene &scene, Section section, size_t index, const SceneKey &key, const KeyValue &v);

/// Markdown as plain text: a link as its text, without backticks or emphasis.
std::string plain_text(std::string_view markdown);

/// The keys of `section` (every section where it is nullopt) as plain text for a terminal:
/// per key its name, type, default, first format, whether it can be keyframed, and its doc.
std::string key_table_text(std::optional<Section> section = std::nullopt);

/// The key table of the docs (docs/scene-format.md), as Markdown.
std::string key_table_markdown();

template <class Entry> KeyValue SceneKey::get(const Entry &e) const {
    KeyValue v = std::get<KeyAccess<Entry>>(access).get(e);
    if (kind == KeyKind::Choice)
        return std::string(choices.at(size_t(std::get<int64_t>(v))));
    return v;
}

template <class Entry> void SceneKey::set(Entry &e, const KeyValue &v) const {
    if (kind == KeyKind::Choice) {
        const std::string &name = std::get<std::string>(v);
        for (size_t i = 0; i < choices.size(); ++i)
            if (choices[i] == name)
                return std::get<KeyAccess<Entry>>(access).set(e, int64_t(i));
        throw std::invalid_argument(std::string(name) + " is not a value of " + std::string(this->name));
    }
    std::get<KeyAccess<Entry>>(access).set(e, v);
}

} // namespace pyroclast
