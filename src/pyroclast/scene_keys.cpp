#include "pyroclast/scene_keys.h"

#include <algorithm>
#include <cmath>
#include <sstream>
#include <type_traits>

namespace pyroclast {

namespace {

template <class T> KeyValue to_value(const T &v) {
    if constexpr (std::is_same_v<T, bool>)
        return v;
    else if constexpr (std::is_enum_v<T> || std::is_integral_v<T>)
        return int64_t(v);
    else if constexpr (std::is_floating_point_v<T>)
        return double(v);
    else
        return v;
}

template <class T> void from_value(const KeyValue &kv, T &out) {
    if constexpr (std::is_same_v<T, bool>)
        out = std::get<bool>(kv);
    else if constexpr (std::is_enum_v<T> || std::is_integral_v<T>)
        out = T(std::get<int64_t>(kv));
    else if constexpr (std::is_floating_point_v<T>)
        out = T(std::get<double>(kv));
    else
        out = std::get<T>(kv);
}

// The accessor of a plain member: a number, integer, boolean, vector, string or enum.
template <class Entry, class T> AnyKeyAccess member(T Entry::*m) {
    return KeyAccess<Entry>{[m](const Entry &e) { return to_value(e.*m); },
                            [m](Entry &e, const KeyValue &v) { from_value(v, e.*m); }};
}

constexpr double kInf = std::numeric_limits<double>::infinity();
const KeyRange kAny{};
const KeyRange kPositive{0, kInf, true, false};
const KeyRange kNonNegative{0, kInf, false, false};
const KeyRange kSeedRange{0, 4294967295.0};
const KeyRange kG{-1, 1, true, true};

constexpr unsigned kPointAndSpot = light_bit(LightType::Point) | light_bit(LightType::Spot);
constexpr unsigned kSpot = light_bit(LightType::Spot);
constexpr unsigned kDirectional = light_bit(LightType::Directional);

// Each key names only the fields that differ from SceneKey's defaults; GCC 12 warns about the
// others, which designated initializers leave at their defaults by definition.
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wmissing-field-initializers"
std::vector<SceneKey> make_keys() {
    using K = KeyKind;
    using S = Section;
    std::vector<SceneKey> keys = {
        {.section = S::Top, .name = "format", .kind = K::Integer, .range = {1, double(kSceneFormat)},
         .type_text = "integer, 1 to 6", .default_text = "1",
         .doc = "scene format the file needs: 2 for `[[volume]]`, 3 for animation ([docs/animation.md](animation.md)), "
                "4 for `[[points]]`, 5 for the looks (light types, phase, sky, emission, multiple scattering), 6 for "
                "colour management; a newer one than this Pyroclast reads is an error",
         .access = member(&Scene::format)},

        {.section = S::Image, .name = "width", .kind = K::Integer, .range = {1, 32768}, .default_text = "300",
         .doc = "pixels", .access = member(&ImageSettings::width)},
        {.section = S::Image, .name = "height", .kind = K::Integer, .range = {1, 32768}, .default_text = "300",
         .doc = "pixels", .access = member(&ImageSettings::height)},
        {.section = S::Image, .name = "background", .kind = K::Color, .range = kNonNegative, .default_text = "[0, 0, 0]",
         .doc = "linear RGB behind the volume (PNG and BMP only: EXR has no background)",
         .access = member(&ImageSettings::background)},
        {.section = S::Image, .name = "background_blend", .kind = K::Choice, .choices = {"over", "add"},
         .default_text = "`\"over\"`",
         .doc = "`over`: pixel = L + T·background, the physical answer; `add`: pixel = L + background, the "
                "assignment's variant",
         .access = member(&ImageSettings::background_blend)},
        {.section = S::Image, .name = "samples", .kind = K::Integer, .range = {1, 1024},
         .type_text = "integer k², 1 to 1024", .default_text = "1",
         .doc = "camera rays per pixel on a k×k grid of sub-pixel cells, averaged in linear light",
         .access = member(&ImageSettings::samples)},
        {.section = S::Image, .name = "ocio_config", .kind = K::String, .format = 6,
         .type_text = "the path of an OpenColorIO config", .default_text = "`$OCIO`",
         .doc = "the OpenColorIO config that PNG, BMP and `serve` encode through, relative to the scene file's "
                "folder; unset: the one `$OCIO` names; neither: the sRGB curve ([colour](#colour-management-format-6))",
         .access = member(&ImageSettings::ocio_config)},
        {.section = S::Image, .name = "display", .kind = K::String, .format = 6, .type_text = "a display of the config",
         .default_text = "the config's default",
         .doc = "the OpenColorIO display that PNG and BMP pixels are for", .access = member(&ImageSettings::display)},
        {.section = S::Image, .name = "view", .kind = K::String, .format = 6, .type_text = "a view of the display",
         .default_text = "the display's default",
         .doc = "the OpenColorIO view (a look such as Filmic or ACES, or Raw)", .access = member(&ImageSettings::view)},
        {.section = S::Image, .name = "exposure", .kind = K::Number, .range = {-32, 32}, .format = 6,
         .default_text = "0",
         .doc = "stops: PNG and BMP show linear light × 2^exposure (EXR keeps the renderer's values)",
         .access = member(&ImageSettings::exposure)},

        {.section = S::Camera, .name = "position", .kind = K::Vec3, .default_text = "[0, 0, 0]",
         .doc = "pinhole position, world space", .access = member(&CameraSettings::position)},
        {.section = S::Camera, .name = "look_at", .kind = K::Vec3, .default_text = "[0, 0, −1]",
         .doc = "the point at the image centre (must differ from `position`)", .access = member(&CameraSettings::look_at)},
        {.section = S::Camera, .name = "up", .kind = K::Vec3, .default_text = "[0, 1, 0]",
         .doc = "up direction; need not be orthogonal to the view, must not be parallel to it",
         .access = member(&CameraSettings::up)},
        {.section = S::Camera, .name = "fov", .kind = K::Number, .range = {0, 180, true, true}, .default_text = "60",
         .doc = "vertical field of view, degrees", .access = member(&CameraSettings::fov)},

        {.section = S::March, .name = "step", .kind = K::Number, .range = kPositive, .default_text = "0.02",
         .doc = "Δs, the step along camera rays, world units", .access = member(&MarchSettings::step)},
        {.section = S::March, .name = "shadow_step", .kind = K::Number, .range = kPositive, .default_text = "= `step`",
         .doc = "Δs′, the step along shadow rays, world units", .access = member(&MarchSettings::shadow_step)},
        {.section = S::March, .name = "kappa", .kind = K::Number, .range = kPositive, .default_text = "1",
         .doc = "κ, extinction per unit density", .access = member(&MarchSettings::kappa)},
        {.section = S::March, .name = "lighting", .kind = K::Choice, .choices = {"emissive", "lit"},
         .default_text = "`\"lit\"` with a light, a sky or scattered emission, else `\"emissive\"`",
         .doc = "the assignment's RayMarch() (the colour is emitted) or RayMarchWithLights() (it scatters the lights)",
         .access = member(&MarchSettings::lighting)},
        {.section = S::March, .name = "shadows", .kind = K::Choice, .choices = {"cached", "exact"},
         .default_text = "`\"cached\"`",
         .doc = "how Q is found: `exact` marches every shadow ray; `cached` reads Q from a light cache, within 1% "
                "of `exact`; see [The light cache](#the-light-cache)",
         .access = member(&MarchSettings::shadows)},
        {.section = S::March, .name = "scattering", .kind = K::Choice, .choices = {"single", "multiple"}, .format = 5,
         .default_text = "`\"single\"`",
         .doc = "`multiple` adds every order of scattering past the first (and scattered emission) to `lit`, see "
                "[Multiple scattering](#multiple-scattering-format-5); needs c ≤ κ",
         .access = member(&MarchSettings::scattering)},
        {.section = S::March, .name = "jitter", .kind = K::Boolean, .default_text = "false",
         .doc = "offset each camera ray's samples by a random fraction of a step, and each sub-pixel ray within "
                "its cell: noise instead of banding",
         .access = member(&MarchSettings::jitter)},
        {.section = S::March, .name = "seed", .kind = K::Integer, .range = kSeedRange,
         .type_text = "integer in [0, 2³²)", .default_text = "0", .doc = "seed of the jitter",
         .access = member(&MarchSettings::seed)},

        {.section = S::Light, .name = "type", .kind = K::Choice, .choices = {"point", "directional", "spot"},
         .format = 5, .default_text = "`\"point\"`",
         .doc = "the kind of light; each reads its own keys, [below](#lights-format-5)", .access = member(&Light::type)},
        {.section = S::Light, .name = "position", .kind = K::Vec3, .keyable = true, .required = true,
         .light_types = kPointAndSpot, .default_text = "required for point and spot",
         .doc = "x_l, where the light is, world space", .access = member(&Light::position)},
        {.section = S::Light, .name = "direction", .kind = K::Vec3, .format = 5, .keyable = true, .required = true,
         .light_types = kDirectional, .type_text = "[x, y, z], not zero", .default_text = "required for directional",
         .doc = "from the scene **toward** the light (the sun's direction); any length",
         .access = member(&Light::direction)},
        {.section = S::Light, .name = "look_at", .kind = K::Vec3, .format = 5, .keyable = true, .required = true,
         .light_types = kSpot, .default_text = "required for spot", .doc = "the spot's axis runs from `position` to here",
         .access = member(&Light::look_at)},
        {.section = S::Light, .name = "cone", .kind = K::Number, .range = {0, 90, true, false}, .format = 5,
         .keyable = true, .light_types = kSpot, .default_text = "30",
         .doc = "spot: half-angle θ_o of the cone, degrees", .access = member(&Light::cone)},
        {.section = S::Light, .name = "cone_softness", .kind = K::Number, .range = {0, 90}, .format = 5,
         .keyable = true, .light_types = kSpot, .type_text = "number in [0, `cone`]", .default_text = "min(5, `cone`)",
         .doc = "spot: the edge fades inwards over this many degrees (0: a hard edge)",
         .access = member(&Light::cone_softness)},
        {.section = S::Light, .name = "falloff", .kind = K::Choice, .choices = {"none", "inverse_square"}, .format = 5,
         .light_types = kPointAndSpot, .default_text = "`\"none\"`",
         .doc = "point and spot: `inverse_square` divides F by D², D the distance to the light",
         .access = member(&Light::falloff)},
        {.section = S::Light, .name = "color", .kind = K::Color, .range = kNonNegative, .keyable = true,
         .default_text = "[1, 1, 1]", .doc = "F, its colour and strength", .access = member(&Light::color)},

        {.section = S::Sky, .name = "color", .kind = K::Color, .range = kNonNegative, .format = 5, .keyable = true,
         .default_text = "[0, 0, 0]",
         .doc = "K above the horizon (ω_y > 0): light from every direction of the upper half, self-shadowed "
                "([below](#sky-format-5)); black: no sky",
         .access = member(&SkySettings::color)},
        {.section = S::Sky, .name = "ground", .kind = K::Color, .range = kNonNegative, .format = 5, .keyable = true,
         .default_text = "= `color`", .doc = "K below the horizon (ω_y < 0)",
         .access = KeyAccess<SkySettings>{[](const SkySettings &s) -> KeyValue {
                                              if (s.ground)
                                                  return *s.ground;
                                              return std::monostate{};
                                          },
                                          [](SkySettings &s, const KeyValue &v) {
                                              if (std::holds_alternative<V3d>(v))
                                                  s.ground = std::get<V3d>(v);
                                              else
                                                  s.ground.reset();
                                          }}},

        {.section = S::Puff, .name = "center", .kind = K::Vec3, .keyable = true, .required = true,
         .default_text = "required", .doc = "x_s, the centre, world space", .access = member(&Puff::center)},
        {.section = S::Puff, .name = "radius", .kind = K::Number, .range = kPositive, .keyable = true,
         .in_points = true, .default_text = "1", .doc = "r, the undisplaced radius, world units",
         .access = member(&Puff::radius)},
        {.section = S::Puff, .name = "color", .kind = K::Color, .range = kNonNegative, .keyable = true,
         .in_points = true, .default_text = "[1, 1, 1]",
         .doc = "c: emitted (`emissive`) or scattered (`lit`) per unit density", .access = member(&Puff::color)},
        {.section = S::Puff, .name = "density", .kind = K::Number, .range = kNonNegative, .keyable = true,
         .in_points = true, .default_text = "8", .doc = "the density inside the puff", .access = member(&Puff::density)},
        {.section = S::Puff, .name = "thickness", .kind = K::Number, .keyable = true, .in_points = true,
         .default_text = "0.6", .doc = "a: how far the boundary sits out from r", .access = member(&Puff::thickness)},
        {.section = S::Puff, .name = "amplitude", .kind = K::Number, .keyable = true, .in_points = true,
         .default_text = "0.55", .doc = "A, the gain from one octave to the next", .access = member(&Puff::amplitude)},
        {.section = S::Puff, .name = "frequency", .kind = K::Number, .range = kPositive, .keyable = true,
         .in_points = true, .default_text = "1.7", .doc = "f, the lacunarity; the first octave already has frequency f",
         .access = member(&Puff::frequency)},
        {.section = S::Puff, .name = "octaves", .kind = K::Integer, .range = {0, 16}, .in_points = true,
         .default_text = "6", .doc = "L; 0 gives a smooth ball", .access = member(&Puff::octaves)},
        {.section = S::Puff, .name = "softness", .kind = K::Number, .range = kPositive, .keyable = true,
         .in_points = true, .default_text = "0.1", .doc = "width of the edge ramp; small gives the dense, cauliflower edge",
         .access = member(&Puff::softness)},
        {.section = S::Puff, .name = "seed", .kind = K::Integer, .range = kSeedRange,
         .type_text = "integer in [0, 2³²)", .default_text = "the puff's index from 1",
         .doc = "noise permutation: each puff looks different unless told otherwise", .access = member(&Puff::seed)},
        {.section = S::Puff, .name = "evolve", .kind = K::Number, .range = kNonNegative, .format = 3,
         .in_points = true, .default_text = "0",
         .doc = "speed of the noise's evolution in time, lattice cells per second ([animation.md](animation.md))",
         .access = member(&Puff::evolve)},
        {.section = S::Puff, .name = "loop", .kind = K::Integer, .range = {0, 1000000}, .format = 3, .in_points = true,
         .default_text = "0", .doc = "frames after which the evolution repeats exactly (0: never)",
         .access = member(&Puff::loop)},
        {.section = S::Puff, .name = "anisotropy", .kind = K::Number, .range = kG, .format = 5, .keyable = true,
         .in_points = true, .default_text = "0",
         .doc = "g₁, the phase's first Henyey–Greenstein lobe: > 0 scatters forward (a back-lit puff glows), < 0 "
                "back ([below](#phase-format-5))",
         .access = member(&Puff::anisotropy)},
        {.section = S::Puff, .name = "anisotropy2", .kind = K::Number, .range = kG, .format = 5, .keyable = true,
         .in_points = true, .default_text = "0", .doc = "g₂, its second lobe", .access = member(&Puff::anisotropy2)},
        {.section = S::Puff, .name = "lobe_mix", .kind = K::Number, .range = {0, 1}, .format = 5, .keyable = true,
         .in_points = true, .default_text = "0", .doc = "w, the second lobe's weight", .access = member(&Puff::lobe_mix)},
        {.section = S::Puff, .name = "emission", .kind = K::Color, .range = kNonNegative, .format = 5, .keyable = true,
         .in_points = true, .default_text = "[0, 0, 0]",
         .doc = "e, light emitted per unit density ([below](#emission-and-fire-format-5))",
         .access = member(&Puff::emission)},
        {.section = S::Puff, .name = "temperature", .kind = K::Temperature, .range = {0, 40000}, .format = 5,
         .in_points = true, .type_text = "[T_edge, T_core], kelvin, each in [0, 40000]", .default_text = "none",
         .doc = "a blackbody: the puff also emits I·B(T(x)), hot in the core",
         .access = KeyAccess<Puff>{[](const Puff &p) -> KeyValue {
                                       if (p.blackbody)
                                           return V2d(p.temperature_edge, p.temperature_core);
                                       return std::monostate{};
                                   },
                                   [](Puff &p, const KeyValue &v) {
                                       p.blackbody = std::holds_alternative<V2d>(v);
                                       const V2d T = p.blackbody ? std::get<V2d>(v) : V2d(0, 0);
                                       p.temperature_edge = T.x;
                                       p.temperature_core = T.y;
                                   }}},
        {.section = S::Puff, .name = "temperature_falloff", .kind = K::Number, .range = kPositive, .format = 5,
         .keyable = true, .in_points = true, .default_text = "1",
         .doc = "k: T(x) = T_edge + (T_core − T_edge)·u^k", .access = member(&Puff::temperature_falloff)},
        {.section = S::Puff, .name = "blackbody_intensity", .kind = K::Number, .range = kNonNegative, .format = 5,
         .keyable = true, .in_points = true, .default_text = "1", .doc = "I, the blackbody's brightness",
         .access = member(&Puff::blackbody_intensity)},

        {.section = S::Volume, .name = "file", .kind = K::String, .format = 2, .required = true,
         .type_text = "the path of an OpenVDB file", .default_text = "required",
         .doc = "an OpenVDB file, absolute or relative to the scene file's folder", .access = member(&Volume::file)},
        {.section = S::Volume, .name = "grid", .kind = K::String, .format = 2, .default_text = "`\"density\"`",
         .doc = "name of its float grid of density", .access = member(&Volume::grid)},
        {.section = S::Volume, .name = "color", .kind = K::ColorOrGrid, .range = kNonNegative, .format = 2,
         .default_text = "[1, 1, 1]",
         .doc = "c: a constant colour, or the name of a vec3s grid of colour (`\"color\"` in Pyroclast's bakes)",
         .access = KeyAccess<Volume>{[](const Volume &v) -> KeyValue {
                                         if (v.color_grid.empty())
                                             return v.color;
                                         return v.color_grid;
                                     },
                                     [](Volume &v, const KeyValue &kv) {
                                         if (std::holds_alternative<std::string>(kv)) {
                                             v.color_grid = std::get<std::string>(kv);
                                         } else {
                                             v.color_grid.clear();
                                             v.color = std::get<V3d>(kv);
                                         }
                                     }}},
        {.section = S::Volume, .name = "density", .kind = K::Number, .range = kNonNegative, .format = 2,
         .default_text = "1", .doc = "scale of the grid's values: ρ = density · value", .access = member(&Volume::density)},
        {.section = S::Volume, .name = "translate", .kind = K::Vec3, .format = 2, .default_text = "[0, 0, 0]",
         .doc = "placement: world = scale · (the file's world position) + translate",
         .access = member(&Volume::translate)},
        {.section = S::Volume, .name = "scale", .kind = K::Number, .range = kPositive, .format = 2, .default_text = "1",
         .doc = "uniform scale about the file's origin", .access = member(&Volume::scale)},

        {.section = S::Points, .name = "file", .kind = K::String, .format = 4, .required = true,
         .type_text = "the path of a .csv or .vdb points file", .default_text = "required",
         .doc = "a `.csv` file or an OpenVDB `.vdb` file of points, relative to the scene file's folder; a run of "
                "`#` is the frame number ([below](#points-puffs-from-a-particle-file-format-4))",
         .access = member(&Points::file)},
        {.section = S::Points, .name = "translate", .kind = K::Vec3, .format = 4, .default_text = "[0, 0, 0]",
         .doc = "placement: a point's centre is scale · p + translate", .access = member(&Points::translate)},
        {.section = S::Points, .name = "scale", .kind = K::Number, .range = kPositive, .format = 4, .default_text = "1",
         .doc = "and its radius scale · radius", .access = member(&Points::scale)},
        {.section = S::Points, .name = "seed", .kind = K::Integer, .range = kSeedRange, .format = 4,
         .type_text = "integer in [0, 2³²)", .default_text = "0",
         .doc = "an offset: a point without a seed takes its index in the file (from 1) plus this",
         .access = member(&Points::seed_offset)},

        {.section = S::Animation, .name = "start", .kind = K::Integer, .range = {-1000000, 1000000}, .format = 3,
         .default_text = "1", .doc = "first frame", .access = member(&Animation::start)},
        {.section = S::Animation, .name = "end", .kind = K::Integer, .range = {-1000000, 1000000}, .format = 3,
         .type_text = "integer ≥ `start`", .default_text = "max(`start`, 1)", .doc = "last frame, inclusive",
         .access = member(&Animation::end)},
        {.section = S::Animation, .name = "fps", .kind = K::Number, .range = kPositive, .format = 3,
         .default_text = "24", .doc = "frames per second", .access = member(&Animation::fps)},
    };
    return keys;
}
#pragma GCC diagnostic pop

std::string markdown_cell(std::string_view text) {
    std::string out;
    for (char c : text)
        out += c == '|' ? std::string("\\|") : std::string(1, c);
    return out;
}

} // namespace

std::string KeyRange::describe() const {
    std::ostringstream os;
    const bool has_lo = std::isfinite(lo), has_hi = std::isfinite(hi);
    if (has_lo && has_hi)
        os << "in " << (lo_open ? "(" : "[") << lo << ", " << hi << (hi_open ? ")" : "]");
    else if (has_lo)
        os << (lo_open ? "> " : ">= ") << lo;
    else if (has_hi)
        os << (hi_open ? "< " : "<= ") << hi;
    return os.str();
}

const char *to_string(Section s) {
    switch (s) {
    case Section::Top:
        return "";
    case Section::Image:
        return "image";
    case Section::Camera:
        return "camera";
    case Section::March:
        return "march";
    case Section::Light:
        return "light";
    case Section::Sky:
        return "sky";
    case Section::Puff:
        return "puff";
    case Section::Points:
        return "points";
    case Section::Volume:
        return "volume";
    case Section::Animation:
        return "animation";
    }
    return "";
}

bool is_entry_array(Section s) {
    return s == Section::Light || s == Section::Puff || s == Section::Volume || s == Section::Points;
}

std::string section_heading(Section s) {
    if (s == Section::Top)
        return "(top)";
    const bool array = is_entry_array(s);
    std::string out(array ? "[[" : "[");
    out.append(to_string(s)).append(array ? "]]" : "]");
    return out;
}

std::string SceneKey::type_description() const {
    if (!type_text.empty())
        return std::string(type_text);
    std::string r = range.describe();
    for (auto [ascii, unicode] : {std::pair{">=", "≥"}, std::pair{"<=", "≤"}})
        if (const size_t at = r.find(ascii); at != std::string::npos)
            r.replace(at, 2, unicode);
    switch (kind) {
    case KeyKind::Integer:
        return r.empty() ? "integer" : "integer " + r;
    case KeyKind::Number:
        return r.empty() ? "number" : "number " + r;
    case KeyKind::Boolean:
        return "boolean";
    case KeyKind::Vec3:
        return "[x, y, z]";
    case KeyKind::Color:
        return r.empty() ? "[r, g, b]" : "[r, g, b], each " + r;
    case KeyKind::Choice: {
        std::string out;
        for (size_t i = 0; i < choices.size(); ++i)
            out.append(i == 0 ? "" : i + 1 == choices.size() ? " or " : ", ").append("\"").append(choices[i]).append("\"");
        return out;
    }
    case KeyKind::String:
        return "string";
    case KeyKind::Temperature:
        return "[T_edge, T_core]";
    case KeyKind::ColorOrGrid:
        return "[r, g, b] or a grid name";
    }
    return "";
}

const std::vector<SceneKey> &scene_keys() {
    static const std::vector<SceneKey> keys = make_keys();
    return keys;
}

std::vector<const SceneKey *> section_keys(Section s) {
    std::vector<const SceneKey *> out;
    for (const SceneKey &k : scene_keys())
        if (k.section == s)
            out.push_back(&k);
    if (s == Section::Points)
        for (const SceneKey &k : scene_keys())
            if (k.in_points)
                out.push_back(&k);
    return out;
}

std::vector<std::string_view> section_key_names(Section s) {
    std::vector<std::string_view> out;
    for (const SceneKey *k : section_keys(s))
        out.push_back(k->name);
    return out;
}

const SceneKey *find_key(Section s, std::string_view name) {
    for (const SceneKey *k : section_keys(s))
        if (k->name == name)
            return k;
    return nullptr;
}

namespace {

// Calls f with the entry of `section` that `key` lives in: entry `index` of an array, the
// puff of a [[points]] entry for the [[puff]] keys it shares.
template <class SceneT, class F> auto with_entry(SceneT &scene, Section section, size_t index, const SceneKey &key, F f) {
    switch (section) {
    case Section::Top:
        return f(scene);
    case Section::Image:
        return f(scene.image);
    case Section::Camera:
        return f(scene.camera);
    case Section::March:
        return f(scene.march);
    case Section::Light:
        return f(scene.lights.at(index));
    case Section::Sky:
        return f(scene.sky);
    case Section::Puff:
        return f(scene.puffs.at(index));
    case Section::Points:
        if (key.lives_in<Puff>())
            return f(scene.points.at(index).puff);
        return f(scene.points.at(index));
    case Section::Volume:
        return f(scene.volumes.at(index));
    case Section::Animation:
        return f(scene.animation);
    }
    return f(scene);
}

} // namespace

KeyValue get_key(const Scene &scene, Section section, size_t index, const SceneKey &key) {
    return with_entry(scene, section, index, key, [&](const auto &e) { return key.get(e); });
}

void set_key(Scene &scene, Section section, size_t index, const SceneKey &key, const KeyValue &v) {
    with_entry(scene, section, index, key, [&](auto &e) { key.set(e, v); });
}

std::string plain_text(std::string_view md) {
    std::string out;
    for (size_t i = 0; i < md.size(); ++i) {
        if (md[i] == '`' || (md[i] == '*' && i + 1 < md.size() && md[i + 1] == '*') ||
            (md[i] == '*' && i > 0 && md[i - 1] == '*'))
            continue;
        // [text](target): the text alone.
        if (md[i] == '[') {
            const size_t close = md.find("](", i);
            const size_t end = close == std::string_view::npos ? close : md.find(')', close);
            if (end != std::string_view::npos && md.substr(i + 1, close - i - 1).find('[') == std::string_view::npos) {
                out += plain_text(md.substr(i + 1, close - i - 1));
                i = end;
                continue;
            }
        }
        out += md[i];
    }
    return out;
}

std::string key_table_text(std::optional<Section> only) {
    std::ostringstream os;
    for (Section s : kSections) {
        if (only && *only != s)
            continue;
        os << section_heading(s) << "\n";
        for (const SceneKey *k : section_keys(s)) {
            os << "  " << k->name << ": " << plain_text(k->type_description()) << "; default "
               << plain_text(k->default_text);
            if (k->format > 1)
                os << "; format " << k->format;
            if (k->keyable && s != Section::Points)
                os << "; keyframes";
            os << "\n      " << plain_text(k->doc) << "\n";
        }
    }
    return os.str();
}

std::string key_table_markdown() {
    std::ostringstream os;
    os << "| table | key | type | default | format | keyframes | meaning |\n|---|---|---|---|---|---|---|\n";
    for (Section s : kSections) {
        bool first = true;
        auto heading = [&] {
            std::string h;
            if (first)
                h = s == Section::Top ? std::string("(top)") : std::string("`").append(section_heading(s)).append("`");
            first = false;
            return h;
        };
        for (const SceneKey &k : scene_keys()) {
            if (k.section != s)
                continue;
            std::string type = k.type_description();
            if (k.kind == KeyKind::Choice) {
                type.clear();
                for (size_t i = 0; i < k.choices.size(); ++i)
                    type.append(i == 0 ? "" : i + 1 == k.choices.size() ? " or " : ", ")
                        .append("`\"")
                        .append(k.choices[i])
                        .append("\"`");
            }
            os << "| " << heading() << " | `" << k.name << "` | " << markdown_cell(type) << " | "
               << markdown_cell(k.default_text) << " | " << k.format << " | " << (k.keyable ? "yes" : "") << " | "
               << markdown_cell(k.doc) << " |\n";
        }
        if (s == Section::Points)
            os << "| | every other `[[puff]]` key but `center` | as for `[[puff]]` | as for `[[puff]]` | as for "
                  "`[[puff]]` | | the value for each point that does not carry its own |\n";
    }
    return os.str();
}

} // namespace pyroclast
