// The scene: what a scene file describes, with every default filled in (scene format 2).
#pragma once

#include <Imath/ImathVec.h>

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

namespace pyroclast {

using Imath::V3d;
using Imath::V3f;

/// Linear RGB, as the renderer computes with it.
using Color = Imath::V3f;
/// Linear RGB, as a scene holds it.
using Rgb = Imath::V3d;

/// The newest scene format this renderer reads. Format 2 adds [[volume]], format 3 animation
/// ([animation], keyframes, evolving noise), format 4 [[points]], format 5 the looks (light
/// types, phase, sky, emission), format 6 colour management; an older file means what it
/// always meant.
inline constexpr int kSceneFormat = 6;

/// The first scene format with colour management: [image] ocio_config, display, view, exposure.
inline constexpr int kDisplayFormat = 6;

/// The first scene format with the looks: light types, phase, sky, emission.
inline constexpr int kLooksFormat = 5;

/// The first scene format with [[points]] entries.
inline constexpr int kPointsFormat = 4;

/// The first scene format with animation.
inline constexpr int kAnimationFormat = 3;

/// The first scene format with [[volume]] entries.
inline constexpr int kVolumeFormat = 2;

enum class BackgroundBlend { Over, Add };
enum class Lighting { Emissive, Lit };
enum class Shadows { Cached, Exact };
enum class Scattering { Single, Multiple };
enum class LightType { Point, Directional, Spot };
enum class Falloff { None, InverseSquare };

struct ImageSettings {
    int width = 300;                                    ///< pixels
    int height = 300;                                   ///< pixels
    Rgb background{0, 0, 0};                            ///< linear RGB behind the volume
    BackgroundBlend background_blend = BackgroundBlend::Over; ///< over: L + T·bg; add: L + bg
    int samples = 1;                                    ///< camera rays per pixel, a square k²
    /// PNG, BMP and the live view (format 6): an OpenColorIO config as written (empty: $OCIO,
    /// and without that the sRGB curve), a display and view of it (empty: its defaults), and
    /// an exposure in stops. EXR stays scene-linear.
    std::string ocio_config;
    std::string ocio_config_path; ///< the config as opened (relative to the scene's folder)
    std::string display;
    std::string view;
    double exposure = 0;
};

struct CameraSettings {
    V3d position{0, 0, 0}; ///< world space
    V3d look_at{0, 0, -1}; ///< world space
    V3d up{0, 1, 0};       ///< world space, need not be orthogonal to the view direction
    double fov = 60;       ///< vertical field of view, degrees
};

struct MarchSettings {
    double step = 0.02;        ///< Δs along camera rays, world units
    double shadow_step = 0.02; ///< Δs' along shadow rays, world units (defaults to step)
    double kappa = 1;          ///< κ, extinction per unit density
    Lighting lighting = Lighting::Emissive;
    Shadows shadows = Shadows::Cached;
    /// single: the lights' and the sky's first scattering; multiple: every order (format 5)
    Scattering scattering = Scattering::Single;
    bool jitter = false; ///< offset each camera ray's samples by a random fraction of a step
    uint32_t seed = 0;   ///< seed of the jitter
};

/// A [[light]] entry. Each type reads its own keys (scene format 5): point (position,
/// falloff), directional (direction), spot (position, look_at, cone, cone_softness, falloff).
struct Light {
    LightType type = LightType::Point;
    V3d position{0, 0, 0};    ///< x_l, world space (point and spot)
    V3d direction{0, 1, 0};   ///< from the scene toward the light, world space (directional); any length > 0
    V3d look_at{0, 0, -1};    ///< the spot's axis runs from position to here, world space
    double cone = 30;         ///< the spot's half-angle θ_o, degrees, in (0, 90]
    double cone_softness = 5; ///< degrees inwards from θ_o over which the spot's edge fades, in [0, cone]
    Falloff falloff = Falloff::None; ///< point and spot: inverse_square divides F by D²
    Rgb color{1, 1, 1};       ///< F
};

/// The [sky] table (scene format 5): light arriving from every direction ω, `color` where
/// ω_y > 0 and `ground` where ω_y < 0, self-shadowed by the medium. Not seen directly.
struct SkySettings {
    Rgb color{0, 0, 0};         ///< K above the horizon, linear RGB (black: no sky)
    std::optional<Rgb> ground;  ///< K below it; unset: `color`

    /// K below the horizon.
    Rgb ground_color() const { return ground.value_or(color); }
    /// Whether the sky adds light (some K is not black).
    bool lights() const { return color != Rgb(0, 0, 0) || ground_color() != Rgb(0, 0, 0); }
};

/// A point light at ws_position (world space) of colour F, without falloff.
inline Light point_light(const V3d &ws_position, const Rgb &F = {1, 1, 1}) {
    Light l;
    l.position = ws_position;
    l.color = F;
    return l;
}

struct Puff {
    V3d center{0, 0, 0};     ///< x_s, world space
    double radius = 1;       ///< r, world units
    Rgb color{1, 1, 1};      ///< c
    double density = 8;      ///< scale of ρ
    double thickness = 0.6;  ///< a
    double amplitude = 0.55; ///< A, gain between octaves
    double frequency = 1.7;  ///< f, lacunarity
    int octaves = 6;         ///< L
    double softness = 0.1;   ///< width of the edge ramp, in units of the implicit function
    double anisotropy = 0;   ///< g₁ of the phase's first Henyey–Greenstein lobe, in (−1, 1) (format 5)
    double anisotropy2 = 0;  ///< g₂ of its second lobe, in (−1, 1)
    double lobe_mix = 0;     ///< w, the second lobe's weight, in [0, 1]
    Rgb emission{0, 0, 0};   ///< e, light emitted per unit density, linear RGB (format 5)
    bool blackbody = false;  ///< whether `temperature` is set: the puff also emits I·B(T(x))
    double temperature_edge = 0, temperature_core = 0; ///< [T_edge, T_core], kelvin, each in [0, 40000]
    double temperature_falloff = 1; ///< k > 0: T(x) = T_edge + (T_core − T_edge)·u^k
    double blackbody_intensity = 1; ///< I ≥ 0
    uint32_t seed = 1;       ///< noise permutation seed
    double evolve = 0;       ///< speed of the noise's evolution in time, lattice cells per second (0: still)
    int loop = 0;            ///< frames after which the evolution repeats exactly (0: never)
    /// Set per frame by scene_at_frame, not read from files: the evolving noise's fourth
    /// coordinate and its period in lattice cells (0: none).
    double noise_w = 0;
    int noise_period = 0;
};

/// A density grid from an OpenVDB file, placed in the world: ws_p = scale · vdb_p + translate,
/// where vdb_p is a point in the file's own world space.
struct Volume {
    std::string file;           ///< as written in the scene: absolute, or relative to the scene's folder
    std::string path;           ///< `file` resolved against the scene's folder (what is opened)
    std::string grid = "density"; ///< name of the FloatGrid of density
    std::string color_grid;     ///< name of a Vec3 grid of colour; empty: the constant `color`
    Rgb color{1, 1, 1};         ///< c where there is no colour grid
    double density = 1;         ///< scale of the grid's values: ρ = density · grid value
    V3d translate{0, 0, 0};     ///< world units
    double scale = 1;           ///< uniform scale about the file's origin
    std::string source;         ///< the scene file, for errors about the VDB file
    int line = 0, column = 0;   ///< where `file` is written in it
};

/// A [[points]] entry (scene format 4): one puff per point of a CSV or OpenVDB points file,
/// placed in the world as ws_center = scale · p + translate, radius = scale · radius.
struct Points {
    std::string file;       ///< as written in the scene; a run of '#' is the frame number
    std::string path;       ///< `file` resolved against the scene's folder (its '#' run kept)
    Puff puff;              ///< the values of points that do not carry their own (center unused)
    uint32_t seed_offset = 0; ///< a point without a seed takes its index in the file (from 1) plus this
    int format = kPointsFormat; ///< the scene's format: the columns of format 5 are read from 5 on
    V3d translate{0, 0, 0}; ///< world units
    double scale = 1;       ///< uniform scale about the file's origin
    std::string source;     ///< the scene file, for errors about the points file
    int line = 0, column = 0; ///< where `file` is written in it
};

/// The [animation] table: the frame range and rate of a sequence.
struct Animation {
    int start = 1;   ///< first frame
    int end = 1;     ///< last frame, inclusive
    double fps = 24; ///< frames per second
};

enum class Ease { Linear, Smooth };

/// A keyframed key of a [[puff]], a [[light]] or the [sky]: its value at frames, interpolated between them
/// and held before the first and after the last.
struct Track {
    enum class Entity { Puff, Light, Sky } entity = Entity::Puff;
    size_t index = 0;         ///< the entry, from 0
    std::string key;          ///< as in the file ("radius", "center"…)
    bool vector = false;      ///< a 3-vector key (values' x alone otherwise)
    Ease ease = Ease::Linear; ///< smooth: smoothstep between each pair of keys
    std::vector<double> frames; ///< strictly increasing
    std::vector<V3d> values;
};

struct Scene {
    int format = 1;
    ImageSettings image;
    CameraSettings camera;
    MarchSettings march;
    std::vector<Light> lights;
    SkySettings sky; ///< format 5
    std::vector<Puff> puffs;
    std::vector<Volume> volumes;
    /// [[points]] entries, read into `puffs` (after the explicit ones, in order) by scene_at_frame.
    std::vector<Points> points;
    Animation animation;       ///< meaningful in format 3; a still scene is frame 1 of 1
    std::vector<Track> tracks; ///< keyframed keys; the entries hold their values at the first key
};

/// A scene colour in the renderer's precision.
inline Color to_color(const Rgb &c) { return Color(float(c.x), float(c.y), float(c.z)); }

/// Whether the puff emits light of its own (emission or a blackbody temperature).
inline bool emits(const Puff &p) {
    return p.emission != Rgb(0, 0, 0) || (p.blackbody && p.blackbody_intensity > 0);
}

/// Empty where colour c may scatter with extinction κ under multiple scattering (c ≤ κ in every
/// channel: an albedo c/κ above 1 would create light); else what is wrong, for an error message.
std::string albedo_excess(const Rgb &c, double kappa);

/// Radius of the sphere outside which a puff's density is zero, in world units:
/// r·sqrt(max(0, a + B·Σ_ℓ |A|^(ℓ−1))), B = 1.04, or 1.5 for evolving noise.
double bounding_radius(const Puff &puff);

/// Name of an enum value as written in a scene file.
const char *to_string(BackgroundBlend v);
/// Name of an enum value as written in a scene file.
const char *to_string(Lighting v);
/// Name of an enum value as written in a scene file.
const char *to_string(Shadows v);
/// Name of an enum value as written in a scene file.
const char *to_string(Scattering v);
/// Name of an enum value as written in a scene file.
const char *to_string(Ease v);
/// Name of an enum value as written in a scene file.
const char *to_string(LightType v);
/// Name of an enum value as written in a scene file.
const char *to_string(Falloff v);

} // namespace pyroclast
