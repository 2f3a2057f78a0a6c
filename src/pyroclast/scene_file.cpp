#include "pyroclast/scene_file.h"

#include "pyroclast/display.h"

#include "pyroclast/scene_keys.h"

#include <toml++/toml.h>

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cerrno>
#include <cstring>
#include <fstream>
#include <iterator>
#include <limits>
#include <map>
#include <optional>
#include <type_traits>
#include <variant>
#include <sstream>

namespace pyroclast {

namespace {

using namespace std::string_view_literals;
using Names = std::vector<std::string_view>;

const Names kTopKeys = {"format", "image", "camera", "march", "light", "sky", "puff", "volume", "points", "animation"};
const Names kTrackKeys = {"keys", "ease"};

// Overrides are parsed as TOML documents whose source path is this prefix and the option.
constexpr std::string_view kOverridePrefix = "--set ";

// The section a table's name heads, or nullopt.
std::optional<Section> section_of(std::string_view table) {
    for (Section s : kSections)
        if (s != Section::Top && table == to_string(s))
            return s;
    return std::nullopt;
}

std::string join(const Names &names) {
    std::string out;
    for (std::string_view n : names) {
        if (!out.empty())
            out += ", ";
        out += n;
    }
    return out;
}

[[noreturn]] void fail(const toml::source_region &where, const std::string &message) {
    const std::string source = where.path ? *where.path : std::string();
    if (source.starts_with(kOverridePrefix))
        throw SceneError("option " + source, 0, 0, message);
    throw SceneError(source, where.begin.line, where.begin.column, message);
}

// `what` exists from scene format `format` on: an error at `where` when the file is older.
void require_format(const toml::source_region &where, int file_format, int format, const std::string &what) {
    if (file_format < format)
        fail(where, what + " needs scene format " + std::to_string(format) + ": write format = " +
                        std::to_string(format) + " at the top of the file");
}

const char *type_name(const toml::node &n) {
    switch (n.type()) {
    case toml::node_type::string:
        return "a string";
    case toml::node_type::integer:
        return "an integer";
    case toml::node_type::floating_point:
        return "a float";
    case toml::node_type::boolean:
        return "a boolean";
    case toml::node_type::array:
        return "an array";
    case toml::node_type::table:
        return "a table";
    default:
        return "a date or time";
    }
}

std::string value_text(const toml::node &n) {
    std::ostringstream os;
    n.visit([&](const auto &v) { os << v; });
    return os.str();
}

std::string unknown_name_message(std::string_view what, std::string_view name, std::string_view where,
                                 const Names &valid) {
    std::string msg = "unknown " + std::string(what) + " '" + std::string(name) + "'";
    if (!where.empty())
        msg += " in " + std::string(where);
    const std::string guess = closest_name(name, valid);
    if (!guess.empty())
        msg += "; did you mean '" + guess + "'?";
    return msg + " (expected one of: " + join(valid) + ")";
}

using Range = KeyRange;

const Range kAny{};

// Reads one table of the scene, key by key, checking types and ranges.
class TableReader {
  public:
    TableReader(const toml::table &table, std::string context, const Names &keys) : t_(table), context_(context) {
        for (auto &&[key, node] : table)
            if (std::find(keys.begin(), keys.end(), key.str()) == keys.end())
                fail(key.source(), unknown_name_message("key", key.str(), context_, keys));
    }

    const toml::node *find(std::string_view key) const { return t_.get(key); }
    const toml::table &table() const { return t_; }

    double number(std::string_view key, double fallback, const Range &range) const {
        const toml::node *n = find(key);
        return n ? number_of(*n, key, range) : fallback;
    }

    int64_t integer(std::string_view key, int64_t fallback, int64_t lo, int64_t hi) const {
        const toml::node *n = find(key);
        if (!n)
            return fallback;
        auto i = n->as_integer();
        if (!i)
            fail(n->source(), name(key) + ": expected an integer, got " + type_name(*n));
        if (i->get() < lo || i->get() > hi)
            fail(n->source(), name(key) + ": must be in [" + std::to_string(lo) + ", " + std::to_string(hi) +
                                  "], got " + std::to_string(i->get()));
        return i->get();
    }

    bool boolean(std::string_view key, bool fallback) const {
        const toml::node *n = find(key);
        if (!n)
            return fallback;
        auto b = n->as_boolean();
        if (!b)
            fail(n->source(), name(key) + ": expected true or false, got " + type_name(*n));
        return b->get();
    }

    // One of `choices`, returned as its index.
    size_t choice(std::string_view key, size_t fallback, const Names &choices) const {
        const toml::node *n = find(key);
        if (!n)
            return fallback;
        auto s = n->as_string();
        if (!s)
            fail(n->source(), name(key) + ": expected one of \"" + join(choices) + "\", got " + type_name(*n));
        const auto it = std::find(choices.begin(), choices.end(), std::string_view(s->get()));
        if (it == choices.end())
            fail(n->source(), unknown_name_message("value", s->get(), name(key), choices));
        return size_t(it - choices.begin());
    }

    V3d vec3(std::string_view key, const V3d &fallback, const Range &range = kAny) const {
        const toml::node *n = find(key);
        return n ? vec3_of(*n, key, range) : fallback;
    }

    // Where keyframes go: set for [[puff]], [[light]] and [sky] tables.
    void allow_keyframes(std::vector<Track> *tracks, Track::Entity entity, size_t index, int format) {
        tracks_ = tracks;
        entity_ = entity;
        index_ = index;
        format_ = format;
    }

    // A number, or keyframes { keys = [[frame, value], ...], ease = "linear" | "smooth" }:
    // then the value at the first key.
    double animated_number(std::string_view key, double fallback, const Range &range) const {
        const toml::node *n = find(key);
        if (n && n->is_table())
            return track(key, *n->as_table(), false, range).values.front().x;
        return number(key, fallback, range);
    }

    V3d animated_vec3(std::string_view key, const V3d &fallback, const Range &range = kAny) const {
        const toml::node *n = find(key);
        if (n && n->is_table())
            return track(key, *n->as_table(), true, range).values.front();
        return vec3(key, fallback, range);
    }

    std::string name(std::string_view key) const { return context_ + " " + std::string(key); }
    /// The table as errors name it: "[[puff]] 2".
    const std::string &context() const { return context_; }

    // A string, or nullopt when the key is absent.
    std::optional<std::string> string(std::string_view key) const {
        const toml::node *n = find(key);
        if (!n)
            return std::nullopt;
        auto v = n->as_string();
        if (!v)
            fail(n->source(), name(key) + ": expected a string, got " + type_name(*n));
        if (v->get().empty())
            fail(n->source(), name(key) + ": must not be empty");
        return v->get();
    }

  private:
    const Track &track(std::string_view key, const toml::table &t, bool vector, const Range &range) const {
        if (!tracks_)
            fail(t.source(), name(key) + ": keyframes are for [[puff]], [[light]] and [sky] keys");
        require_format(t.source(), format_, kAnimationFormat, name(key) + ": keyframes");
        for (auto &&[k, node] : t)
            if (std::find(kTrackKeys.begin(), kTrackKeys.end(), k.str()) == kTrackKeys.end())
                fail(k.source(), unknown_name_message("key", k.str(), name(key) + " keyframes", kTrackKeys));
        Track tr;
        tr.entity = entity_;
        tr.index = index_;
        tr.key = std::string(key);
        tr.vector = vector;
        const TableReader keys_reader(t, name(key) + " keyframes", kTrackKeys);
        tr.ease = keys_reader.choice("ease", 0, {"linear", "smooth"}) == 0 ? Ease::Linear : Ease::Smooth;
        const toml::node *keys = t.get("keys");
        const toml::array *a = keys ? keys->as_array() : nullptr;
        const std::string expected = vector ? "[[frame, [x, y, z]], ...]" : "[[frame, value], ...]";
        if (!a || a->empty())
            fail(keys ? keys->source() : t.source(), name(key) + ": keyframes need keys = " + expected);
        for (const toml::node &e : *a) {
            const toml::array *pair = e.as_array();
            if (!pair || pair->size() != 2)
                fail(e.source(), name(key) + ": each key is [frame, value], as in keys = " + expected);
            const toml::node &f = *pair->get(0);
            double frame;
            if (auto i = f.as_integer())
                frame = double(i->get());
            else if (auto x = f.as_floating_point())
                frame = x->get();
            else
                fail(f.source(), name(key) + ": a key's frame must be a number, got " + type_name(f));
            if (!tr.frames.empty() && !(frame > tr.frames.back()))
                fail(f.source(), name(key) + ": key frames must increase, got " + value_text(f) + " after " +
                                     std::to_string(tr.frames.back()));
            // The value, checked as the plain key would be.
            const toml::node &v = *pair->get(1);
            V3d value(0, 0, 0);
            if (vector)
                value = vec3_of(v, key, range);
            else
                value.x = number_of(v, key, range);
            tr.frames.push_back(frame);
            tr.values.push_back(value);
        }
        tracks_->push_back(std::move(tr));
        return tracks_->back();
    }

    double number_of(const toml::node &n, std::string_view key, const Range &range) const {
        double v;
        if (auto i = n.as_integer())
            v = double(i->get());
        else if (auto f = n.as_floating_point())
            v = f->get();
        else
            fail(n.source(), name(key) + ": expected a number, got " + type_name(n));
        if (!std::isfinite(v))
            fail(n.source(), name(key) + ": expected a finite number, got " + value_text(n));
        if (!range.contains(v))
            fail(n.source(), name(key) + ": must be " + range.describe() + ", got " + value_text(n));
        return v;
    }

    V3d vec3_of(const toml::node &n, std::string_view key, const Range &range) const {
        const toml::array *a = n.as_array();
        if (!a || a->size() != 3)
            fail(n.source(), name(key) + ": expected an array of 3 numbers, got " +
                                 (a ? "an array of " + std::to_string(a->size()) : std::string(type_name(n))));
        double v[3];
        for (size_t i = 0; i < 3; ++i) {
            const toml::node &e = *a->get(i);
            if (auto x = e.as_integer())
                v[i] = double(x->get());
            else if (auto f = e.as_floating_point())
                v[i] = f->get();
            else
                fail(e.source(), name(key) + ": expected an array of 3 numbers, element " + std::to_string(i + 1) +
                                     " is " + type_name(e));
            if (!std::isfinite(v[i]))
                fail(e.source(), name(key) + ": expected finite numbers, got " + value_text(e));
            if (!range.contains(v[i]))
                fail(e.source(), name(key) + ": each component must be " + range.describe() + ", got " +
                                     value_text(e));
        }
        return V3d(v[0], v[1], v[2]);
    }

    const toml::table &t_;
    std::string context_;
    std::vector<Track> *tracks_ = nullptr;
    Track::Entity entity_ = Track::Entity::Puff;
    size_t index_ = 0;
    int format_ = 1;
};

// The table `name` of the root, or nullptr; an error if it is there but not a table.
const toml::table *sub_table(const toml::table &root, std::string_view name) {
    const toml::node *n = root.get(name);
    if (!n)
        return nullptr;
    if (!n->is_table())
        fail(n->source(), "'" + std::string(name) + "' must be a table: write [" + std::string(name) + "]");
    return n->as_table();
}

// The array of tables `name` of the root ([[name]]); an error if it is anything else.
std::vector<const toml::table *> table_array(const toml::table &root, std::string_view name) {
    std::vector<const toml::table *> out;
    const toml::node *n = root.get(name);
    if (!n)
        return out;
    const toml::array *a = n->as_array();
    if (!a || !a->is_array_of_tables())
        fail(n->source(), "'" + std::string(name) + "' must be an array of tables: write [[" + std::string(name) +
                              "]] before each entry");
    for (const toml::node &e : *a)
        out.push_back(e.as_table());
    return out;
}

// Multiple scattering transports light with albedo c/κ per channel: above 1 a scattering would
// create light, so every colour that scatters must be at most κ (scene format 5).
void check_albedo(const toml::table &root, const Scene &scene, const toml::node &scattering) {
    const double kappa = scene.march.kappa;
    auto check = [&](const Rgb &c, const std::string &name, const toml::table *t) {
        const std::string excess = albedo_excess(c, kappa);
        if (excess.empty())
            return;
        const toml::node *n = t ? t->get("color") : nullptr;
        fail(n ? n->source() : scattering.source(), name + " color: " + excess);
    };
    const std::vector<const toml::table *> puffs = table_array(root, "puff"), points = table_array(root, "points"),
                                           volumes = table_array(root, "volume");
    for (size_t i = 0; i < scene.puffs.size(); ++i)
        check(scene.puffs[i].color, "[[puff]] " + std::to_string(i + 1), i < puffs.size() ? puffs[i] : nullptr);
    for (size_t i = 0; i < scene.points.size(); ++i)
        check(scene.points[i].puff.color, "[[points]] " + std::to_string(i + 1), i < points.size() ? points[i] : nullptr);
    for (size_t i = 0; i < scene.volumes.size(); ++i)
        check(scene.volumes[i].color, "[[volume]] " + std::to_string(i + 1), i < volumes.size() ? volumes[i] : nullptr);
    for (const Track &track : scene.tracks)
        if (track.key == "color" && track.entity == Track::Entity::Puff)
            for (const V3d &v : track.values)
                check(v, "[[puff]] " + std::to_string(track.index + 1) + " keyframed",
                      track.index < puffs.size() ? puffs[track.index] : nullptr);
}

// The value of `key` where r's table has it, read and checked as the key's kind and range say
// (keyframes where the key and the reader allow them), or nothing.
std::optional<KeyValue> read_value(const TableReader &r, const SceneKey &key) {
    const toml::node *n = r.find(key.name);
    if (!n)
        return std::nullopt;
    switch (key.kind) {
    case KeyKind::Integer:
        return r.integer(key.name, 0, int64_t(key.range.lo), int64_t(key.range.hi));
    case KeyKind::Number:
        return key.keyable ? r.animated_number(key.name, 0, key.range) : r.number(key.name, 0, key.range);
    case KeyKind::Boolean:
        return r.boolean(key.name, false);
    case KeyKind::Vec3:
    case KeyKind::Color:
        return key.keyable ? r.animated_vec3(key.name, V3d(0, 0, 0), key.range) : r.vec3(key.name, V3d(0, 0, 0), key.range);
    case KeyKind::Choice:
        return std::string(key.choices[r.choice(key.name, 0, key.choices)]);
    case KeyKind::String:
        return *r.string(key.name);
    case KeyKind::ColorOrGrid:
        if (n->is_string())
            return *r.string(key.name);
        return r.vec3(key.name, V3d(0, 0, 0), key.range);
    case KeyKind::Temperature: {
        const toml::array *a = n->as_array();
        double T[2];
        for (size_t i = 0; i < 2; ++i) {
            const toml::node *e = a && a->size() == 2 ? a->get(i) : nullptr;
            const std::optional<double> v = e ? e->value<double>() : std::nullopt;
            if (!v || !std::isfinite(*v) || !key.range.contains(*v))
                fail((e ? e : n)->source(), r.name(key.name) + ": expected [T_edge, T_core], two numbers of kelvin " +
                                                key.range.describe());
            T[i] = *v;
        }
        return V2d(T[0], T[1]);
    }
    }
    return std::nullopt;
}

// Reads every key of `section` that r's table holds into `e` (a [[points]] entry's shared
// [[puff]] keys into its puff), those of light type `light_type` alone for a [[light]]: first
// the format each key needs, then each key's value in the table's order.
template <class Entry>
void read_keys(const TableReader &r, Section section, int format, Entry &e, unsigned light_types = kAllLightTypes) {
    const std::vector<const SceneKey *> keys = section_keys(section);
    for (const SceneKey *k : keys)
        if (const toml::node *n = r.find(k->name))
            require_format(n->source(), format, k->format, r.name(k->name));
    for (const SceneKey *k : keys) {
        if (!(k->light_types & light_types))
            continue;
        if (k->required && !r.find(k->name))
            fail(r.table().source(), r.context() + ": missing required key '" + std::string(k->name) + "' (expected " +
                                         k->type_description() + ")");
        const std::optional<KeyValue> v = read_value(r, *k);
        if (!v)
            continue;
        if constexpr (std::is_same_v<Entry, Points>)
            if (k->lives_in<Puff>()) {
                k->set(e.puff, *v);
                continue;
            }
        k->set(e, *v);
    }
}

// Where the `file` of a [[volume]] or [[points]] entry is opened (resolved against the scene's
// folder) and where it is written (for errors about that file).
template <class Entry> void locate_file(const TableReader &r, const std::filesystem::path &base_dir, Entry &e) {
    const toml::source_region &where = r.find("file")->source();
    e.path = (base_dir / std::filesystem::path(e.file)).lexically_normal().string();
    e.source = where.path ? *where.path : std::string();
    e.line = int(where.begin.line);
    e.column = int(where.begin.column);
    if (e.source.starts_with(kOverridePrefix)) {
        e.source = "option " + e.source;
        e.line = e.column = 0;
    }
}

const toml::table &empty_table() {
    static const toml::table t;
    return t;
}

// The reader of the table `t` of `section`, its unknown keys refused.
TableReader section_reader(const toml::table *t, Section section, const std::string &context) {
    static const std::map<Section, Names> names = [] {
        std::map<Section, Names> out;
        for (Section s : kSections)
            out[s] = section_key_names(s);
        return out;
    }();
    return TableReader(t ? *t : empty_table(), context, names.at(section));
}

Scene read_scene(const toml::table &root, const std::filesystem::path &base_dir) {
    for (auto &&[key, node] : root)
        if (std::find(kTopKeys.begin(), kTopKeys.end(), key.str()) == kTopKeys.end())
            fail(key.source(), unknown_name_message(node.is_table() ? "table" : "key", key.str(), "", kTopKeys));

    Scene scene;
    if (const toml::node *n = root.get("format")) {
        auto i = n->as_integer();
        if (!i)
            fail(n->source(), std::string("format: expected an integer, got ") + type_name(*n));
        if (i->get() > kSceneFormat)
            fail(n->source(), "format " + std::to_string(i->get()) + " is newer than this Pyroclast reads (" +
                                  std::to_string(kSceneFormat) + "): update Pyroclast");
        if (i->get() < 1)
            fail(n->source(), "format: must be >= 1, got " + std::to_string(i->get()));
        scene.format = int(i->get());
    }

    {
        const TableReader r = section_reader(sub_table(root, "image"), Section::Image, "[image]");
        ImageSettings &im = scene.image;
        read_keys(r, Section::Image, scene.format, im);
        const int k = int(std::lround(std::sqrt(double(im.samples))));
        if (k * k != im.samples)
            fail(r.find("samples")->source(),
                 "[image] samples: must be a square k² (1, 4, 9, 16, ...), got " + std::to_string(im.samples));
        if (!im.ocio_config.empty())
            im.ocio_config_path = (base_dir / std::filesystem::path(im.ocio_config)).lexically_normal().string();
        // A config, display or view the file names is checked here, where its line is known.
        if (r.find("ocio_config") || r.find("display") || r.find("view")) {
            try {
                DisplayTransform{display_settings(im)};
            } catch (const SceneError &e) {
                const std::string &m = e.message();
                const char *key = m.starts_with("[image] view") ? "view"
                                  : m.starts_with("[image] display") ? "display"
                                                                     : "ocio_config";
                const toml::node *n = r.find(key) ? r.find(key) : r.find("ocio_config");
                fail(n ? n->source() : r.table().source(), m);
            }
        }
    }

    {
        const TableReader r = section_reader(sub_table(root, "camera"), Section::Camera, "[camera]");
        CameraSettings &cam = scene.camera;
        read_keys(r, Section::Camera, scene.format, cam);
        const V3d view = cam.look_at - cam.position;
        if (view.length() <= 1e-12 * std::max(1.0, cam.position.length())) {
            const toml::node *n = r.find("look_at") ? r.find("look_at") : r.find("position");
            fail(n ? n->source() : r.table().source(), "[camera] look_at: must differ from position");
        }
        const double up_len = cam.up.length();
        if (up_len == 0 || view.normalized().cross(cam.up / up_len).length() < 1e-6) {
            const toml::node *n = r.find("up") ? r.find("up") : r.find("look_at");
            fail(n ? n->source() : r.table().source(),
                 "[camera] up: must not be parallel to the view direction look_at - position");
        }
    }

    const SceneKey &type_key = *find_key(Section::Light, "type");
    for (const toml::table *t : table_array(root, "light")) {
        const size_t index = scene.lights.size();
        TableReader r = section_reader(t, Section::Light, "[[light]] " + std::to_string(index + 1));
        r.allow_keyframes(&scene.tracks, Track::Entity::Light, index, scene.format);
        Light light;
        // Each type reads its own keys (scene format 5): any other is refused before values are read.
        if (const toml::node *n = r.find("type"))
            require_format(n->source(), scene.format, type_key.format, r.name("type"));
        const size_t type = r.choice("type", 0, type_key.choices);
        Names allowed;
        for (const SceneKey *k : section_keys(Section::Light))
            if (k->light_types & light_bit(LightType(type)))
                allowed.push_back(k->name);
        for (auto &&[key, node] : *t)
            if (std::find(allowed.begin(), allowed.end(), key.str()) == allowed.end())
                fail(key.source(), r.name(key.str()) + ": not a key of a " + std::string(type_key.choices[type]) +
                                       " light (its keys: " + join(allowed) + ")");
        read_keys(r, Section::Light, scene.format, light, light_bit(LightType(type)));
        if (light.type == LightType::Directional && !(light.direction.length() > 0))
            fail(r.find("direction")->source(), r.name("direction") + ": must not be [0, 0, 0]");
        if (light.type == LightType::Spot) {
            if (!r.find("cone_softness"))
                light.cone_softness = std::min(5.0, light.cone);
            // The softness is at most the cone, at every key of either.
            const Range softness{0, light.cone};
            for (const Track &tr : scene.tracks)
                if (tr.entity == Track::Entity::Light && tr.index == index && tr.key == "cone_softness")
                    for (const V3d &v : tr.values)
                        if (!softness.contains(v.x))
                            fail(r.find("cone_softness")->source(), r.name("cone_softness") + ": must be " +
                                                                        softness.describe() + ", got " +
                                                                        std::to_string(v.x));
            if (!softness.contains(light.cone_softness))
                fail(r.find("cone_softness")->source(), r.name("cone_softness") + ": must be " + softness.describe() +
                                                            ", got " + value_text(*r.find("cone_softness")));
            if (!((light.look_at - light.position).length() > 0))
                fail(r.find("look_at")->source(), r.name("look_at") + ": must differ from position");
        }
        scene.lights.push_back(light);
    }

    for (const toml::table *t : table_array(root, "puff")) {
        const size_t index = scene.puffs.size();
        TableReader r = section_reader(t, Section::Puff, "[[puff]] " + std::to_string(index + 1));
        r.allow_keyframes(&scene.tracks, Track::Entity::Puff, index, scene.format);
        Puff p;
        p.seed = uint32_t(index + 1);
        read_keys(r, Section::Puff, scene.format, p);
        scene.puffs.push_back(p);
    }

    const std::vector<const toml::table *> points_tables = table_array(root, "points");
    if (!points_tables.empty())
        require_format(root.get("points")->source(), scene.format, kPointsFormat, "[[points]]");
    for (const toml::table *t : points_tables) {
        const TableReader r = section_reader(t, Section::Points, "[[points]] " + std::to_string(scene.points.size() + 1));
        Points e;
        read_keys(r, Section::Points, scene.format, e);
        locate_file(r, base_dir, e);
        e.format = scene.format;
        scene.points.push_back(e);
    }

    const std::vector<const toml::table *> volume_tables = table_array(root, "volume");
    if (!volume_tables.empty())
        require_format(root.get("volume")->source(), scene.format, kVolumeFormat, "[[volume]]");
    for (const toml::table *t : volume_tables) {
        const TableReader r = section_reader(t, Section::Volume, "[[volume]] " + std::to_string(scene.volumes.size() + 1));
        Volume v;
        read_keys(r, Section::Volume, scene.format, v);
        locate_file(r, base_dir, v);
        scene.volumes.push_back(v);
    }

    if (const toml::table *anim_t = sub_table(root, "animation")) {
        require_format(anim_t->source(), scene.format, kAnimationFormat, "[animation]");
        const TableReader r = section_reader(anim_t, Section::Animation, "[animation]");
        Animation &a = scene.animation;
        read_keys(r, Section::Animation, scene.format, a);
        if (!r.find("end"))
            a.end = std::max(a.start, Animation{}.end);
        if (a.end < a.start)
            fail(r.find("end")->source(), "[animation] end: must be >= start (" + std::to_string(a.start) + "), got " +
                                              std::to_string(a.end));
    }

    if (const toml::table *sky_t = sub_table(root, "sky")) {
        require_format(sky_t->source(), scene.format, kLooksFormat, "[sky]");
        TableReader r = section_reader(sky_t, Section::Sky, "[sky]");
        r.allow_keyframes(&scene.tracks, Track::Entity::Sky, 0, scene.format);
        read_keys(r, Section::Sky, scene.format, scene.sky);
    }

    {
        const TableReader r = section_reader(sub_table(root, "march"), Section::March, "[march]");
        MarchSettings &m = scene.march;
        read_keys(r, Section::March, scene.format, m);
        if (!r.find("shadow_step"))
            m.shadow_step = m.step;
        // A sky that is not black counts as a light (scene format 5), and so does emission
        // where it is scattered.
        const bool scattered_emission =
            m.scattering == Scattering::Multiple &&
            (std::any_of(scene.puffs.begin(), scene.puffs.end(), [](const Puff &p) { return emits(p); }) ||
             std::any_of(scene.points.begin(), scene.points.end(), [](const Points &p) { return emits(p.puff); }));
        const bool lights = !scene.lights.empty() || scene.sky.lights() || scattered_emission;
        if (!r.find("lighting"))
            m.lighting = lights ? Lighting::Lit : Lighting::Emissive;
        if (m.lighting == Lighting::Lit && !lights)
            fail(r.find("lighting")->source(), "[march] lighting: \"lit\" needs at least one [[light]] or a [sky]");
        if (m.scattering == Scattering::Multiple) {
            if (m.lighting == Lighting::Emissive)
                fail(r.find("lighting") ? r.find("lighting")->source() : r.find("scattering")->source(),
                     "[march] scattering: \"multiple\" needs lighting = \"lit\" (in \"emissive\" lighting a "
                     "puff's color is emitted, not scattered)");
            check_albedo(root, scene, *r.find("scattering"));
        }
    }
    return scene;
}

// A bare word is a string: quote it as a TOML basic string so that its source is the option.
std::string toml_value_text(std::string_view value) {
    toml::table probe;
    try {
        probe = toml::parse("v = " + std::string(value), "probe"sv);
        return std::string(value);
    } catch (const toml::parse_error &) {
        std::ostringstream os;
        os << toml::value<std::string>(std::string(value));
        return os.str();
    }
}

void apply_override(toml::table &root, const std::string &text) {
    const std::string source = std::string(kOverridePrefix) + text;
    auto error = [&](const std::string &message) -> SceneError { return SceneError("option " + source, 0, 0, message); };
    const size_t eq = text.find('=');
    if (eq == std::string::npos || eq == 0)
        throw error("expected TABLE.KEY=VALUE (or puff.N.KEY=VALUE, light.N.KEY=VALUE, volume.N.KEY=VALUE, "
                        "points.N.KEY=VALUE)");
    auto trim = [](std::string_view v) {
        const size_t b = v.find_first_not_of(" \t"), e = v.find_last_not_of(" \t");
        return b == std::string_view::npos ? std::string() : std::string(v.substr(b, e - b + 1));
    };
    const std::string path = trim(std::string_view(text).substr(0, eq));
    const std::string value_text = trim(std::string_view(text).substr(eq + 1));
    std::vector<std::string> parts;
    for (size_t start = 0;;) {
        const size_t dot = path.find('.', start);
        parts.push_back(path.substr(start, dot - start));
        if (dot == std::string::npos)
            break;
        start = dot + 1;
    }

    const std::string &table = parts[0];
    if (std::find(kTopKeys.begin(), kTopKeys.end(), table) == kTopKeys.end())
        throw error(unknown_name_message("table", table, "", kTopKeys));
    toml::table *target = &root;
    std::string key;
    if (table == "format") {
        if (parts.size() != 1)
            throw error("format is a top-level key: write format=N");
        key = table;
    } else if (table == "puff" || table == "light" || table == "volume" || table == "points") {
        if (parts.size() != 3)
            throw error("expected " + table + ".N.KEY=VALUE, N counting [[" + table + "]] entries from 1");
        const Names keys = section_key_names(*section_of(table));
        size_t index = 0;
        const auto [ptr, ec] = std::from_chars(parts[1].data(), parts[1].data() + parts[1].size(), index);
        if (ec != std::errc() || ptr != parts[1].data() + parts[1].size() || index == 0)
            throw error("expected an index from 1 after '" + table + ".', got '" + parts[1] + "'");
        toml::array *entries = root[table].as_array();
        const size_t count = entries ? entries->size() : 0;
        if (index > count)
            throw error("index " + std::to_string(index) + " is past the last [[" + table + "]] (the scene has " +
                        std::to_string(count) + ")");
        if (std::find(keys.begin(), keys.end(), parts[2]) == keys.end())
            throw error(unknown_name_message("key", parts[2], "[[" + table + "]]", keys));
        target = entries->get(index - 1)->as_table();
        if (!target)
            throw error("[[" + table + "]] " + std::to_string(index) + " is not a table");
        key = parts[2];
    } else {
        if (parts.size() != 2)
            throw error("expected " + table + ".KEY=VALUE");
        const Names keys = section_key_names(*section_of(table));
        if (std::find(keys.begin(), keys.end(), parts[1]) == keys.end())
            throw error(unknown_name_message("key", parts[1], "[" + table + "]", keys));
        if (!root.contains(table))
            root.insert(table, toml::table{});
        target = root[table].as_table();
        if (!target)
            throw error("'" + table + "' in the scene is not a table");
        key = parts[1];
    }

    toml::table parsed;
    try {
        parsed = toml::parse("v = " + toml_value_text(value_text), std::string_view(source));
    } catch (const toml::parse_error &e) {
        throw error("cannot read the value: " + std::string(e.description()));
    }
    toml::node *value = parsed.get("v");
    target->insert_or_assign(toml::key(key, toml::source_region(value->source())), std::move(*value));
}

Scene parse_table(toml::table root, const std::vector<std::string> &overrides, const std::filesystem::path &base_dir) {
    for (const std::string &o : overrides)
        apply_override(root, o);
    return read_scene(root, base_dir);
}

toml::array to_array(const V3d &v) { return toml::array{v.x, v.y, v.z}; }

// Inserts `v` into t as `name`, as a file writes it; an unset optional key is left out.
void insert_value(toml::table &t, std::string_view name, const KeyValue &v) {
    std::visit(
        [&](const auto &x) {
            using T = std::decay_t<decltype(x)>;
            if constexpr (std::is_same_v<T, V3d>)
                t.insert(name, to_array(x));
            else if constexpr (std::is_same_v<T, V2d>)
                t.insert(name, toml::array{x.x, x.y});
            else if constexpr (!std::is_same_v<T, std::monostate>)
                t.insert(name, x);
        },
        v);
}

// The keys of `section` in `e` (of light type `light_types` alone for a [[light]]): each key
// that the scene's format has, and where the format lacks it each that is not at its default
// (reading the file back then says which format to write).
template <class Entry>
toml::table write_keys(Section section, int format, const Entry &e, unsigned light_types = kAllLightTypes) {
    toml::table t;
    for (const SceneKey *k : section_keys(section)) {
        if (!(k->light_types & light_types))
            continue;
        KeyValue v, d;
        if constexpr (std::is_same_v<Entry, Points>) {
            if (k->lives_in<Puff>()) {
                v = k->get(e.puff);
                d = k->get(Puff{});
            } else {
                v = k->get(e);
                d = k->get(Entry{});
            }
        } else {
            v = k->get(e);
            d = k->get(Entry{});
        }
        // An unset string (a config that $OCIO names, a default view) is left out, not written "".
        const bool unset = std::holds_alternative<std::string>(v) && std::get<std::string>(v).empty();
        if ((format >= k->format && !unset) || v != d)
            insert_value(t, k->name, v);
    }
    return t;
}

toml::table to_table(const Scene &s) {
    toml::array lights, puffs, points, volumes;
    for (const Light &l : s.lights)
        lights.push_back(write_keys(Section::Light, s.format, l, light_bit(l.type)));
    for (const Puff &p : s.puffs)
        puffs.push_back(write_keys(Section::Puff, s.format, p));
    for (const Points &e : s.points)
        points.push_back(write_keys(Section::Points, s.format, e));
    for (const Volume &v : s.volumes)
        volumes.push_back(write_keys(Section::Volume, s.format, v));
    // The sky where it lights or says where the ground is (a scene without one has no [sky]).
    toml::array sky;
    sky.push_back(s.sky.lights() || s.sky.ground ? write_keys(Section::Sky, s.format, s.sky) : toml::table{});
    // Keyframed keys as written: { keys = [[frame, value], ...], ease = "..." }.
    for (const Track &t : s.tracks) {
        toml::array *entries = t.entity == Track::Entity::Puff ? &puffs : t.entity == Track::Entity::Light ? &lights : &sky;
        if (t.index >= entries->size())
            continue;
        toml::array keys;
        for (size_t k = 0; k < t.frames.size(); ++k) {
            toml::array pair;
            pair.push_back(t.frames[k]);
            if (t.vector)
                pair.push_back(to_array(t.values[k]));
            else
                pair.push_back(t.values[k].x);
            keys.push_back(std::move(pair));
        }
        entries->get(t.index)->as_table()->insert_or_assign(t.key, toml::table{{"keys", std::move(keys)}, {"ease", to_string(t.ease)}});
    }
    toml::table root = write_keys(Section::Top, s.format, s);
    auto insert_table = [&root](std::string_view name, toml::table t) {
        if (!t.empty())
            root.insert(name, std::move(t));
    };
    insert_table("image", write_keys(Section::Image, s.format, s.image));
    insert_table("camera", write_keys(Section::Camera, s.format, s.camera));
    insert_table("march", write_keys(Section::March, s.format, s.march));
    insert_table("animation", write_keys(Section::Animation, s.format, s.animation));
    insert_table("sky", std::move(*sky.get(0)->as_table()));
    for (auto [name, entries] : {std::pair{"light", &lights}, std::pair{"puff", &puffs}, std::pair{"points", &points},
                                 std::pair{"volume", &volumes}})
        if (!entries->empty())
            root.insert(name, std::move(*entries));
    return root;
}

} // namespace

Scene parse_scene(std::string_view text, std::string_view source_name, const std::vector<std::string> &overrides,
                  const std::filesystem::path &base_dir) {
    toml::table root;
    try {
        root = toml::parse(text, source_name);
    } catch (const toml::parse_error &e) {
        throw SceneError(std::string(source_name), e.source().begin.line, e.source().begin.column,
                         "malformed TOML: " + std::string(e.description()));
    }
    return parse_table(std::move(root), overrides, base_dir);
}

Scene load_scene(const std::filesystem::path &path, const std::vector<std::string> &overrides) {
    std::error_code ec;
    if (!std::filesystem::exists(path, ec))
        throw SceneError(path.string(), 0, 0, "cannot read scene file: no such file");
    if (std::filesystem::is_directory(path, ec))
        throw SceneError(path.string(), 0, 0, "cannot read scene file: it is a directory");
    errno = 0;
    std::ifstream in(path, std::ios::binary);
    if (!in)
        throw SceneError(path.string(), 0, 0,
                         std::string("cannot read scene file: ") + (errno ? std::strerror(errno) : "unreadable"));
    // An empty file is an empty scene (every default, nothing in it: check and render warn).
    const std::string text{std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
    if (in.bad())
        throw SceneError(path.string(), 0, 0, "cannot read scene file: read error");
    return parse_scene(text, path.string(), overrides, path.parent_path());
}

std::string to_toml(const Scene &scene) {
    std::ostringstream os;
    os << toml::toml_formatter(to_table(scene));
    return os.str() + "\n";
}

std::string toml_text(const KeyValue &v) {
    toml::table t;
    insert_value(t, "v", v);
    const toml::node *n = t.get("v");
    if (!n)
        return {};
    std::ostringstream os;
    n->visit([&](const auto &x) { os << x; });
    return os.str();
}

std::string to_json(const Scene &scene) {
    std::ostringstream os;
    os << toml::json_formatter(to_table(scene));
    return os.str();
}

std::string closest_name(std::string_view name, const Names &valid) {
    // Levenshtein distance; a name within a third of its length (at least 2 edits, so that a
    // swapped pair of letters counts, at most 3) of a valid one is taken for a typo of it.
    auto distance = [](std::string_view a, std::string_view b) {
        std::vector<size_t> row(b.size() + 1);
        for (size_t j = 0; j <= b.size(); ++j)
            row[j] = j;
        for (size_t i = 1; i <= a.size(); ++i) {
            size_t diag = row[0];
            row[0] = i;
            for (size_t j = 1; j <= b.size(); ++j) {
                const size_t up = row[j];
                row[j] = std::min({row[j] + 1, row[j - 1] + 1, diag + (a[i - 1] == b[j - 1] ? 0 : 1)});
                diag = up;
            }
        }
        return row[b.size()];
    };
    std::string best;
    size_t best_d = std::min<size_t>(3, std::max<size_t>(2, name.size() / 3)) + 1;
    for (std::string_view v : valid) {
        const size_t d = distance(name, v);
        if (d < best_d) {
            best_d = d;
            best = v;
        }
    }
    return best;
}

} // namespace pyroclast
