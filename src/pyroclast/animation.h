// Time in a scene: the scene at a frame (keyframes interpolated, noise evolved), frame lists as
// render farms write them, and numbered output paths.
#pragma once

#include "pyroclast/scene.h"

#include <string>
#include <string_view>
#include <vector>

namespace pyroclast {

/// The most frames a frame list may hold: more is a typo, and would take long and much memory to list.
inline constexpr double kMaxFrames = 1e6;

/// A track's value at `frame`: the first key's before it, the last key's after it, and between
/// two keys linear or smoothstep (3u² − 2u³) in u = (frame − f0)/(f1 − f0).
V3d track_value(const Track &track, double frame);

/// The still scene at `frame`: every track's value set into its entry, and each evolving puff's
/// noise time: w = evolve·(frame − start)/fps lattice cells, or, with `loop` = P frames,
/// w = K·((frame − start) mod P)/P with period K = max(1, round(evolve·P/fps)) cells, so that
/// frame start + P repeats frame start exactly. Its [[points]] entries are read at `frame` and
/// become puffs (with_points). A scene without tracks, evolving noise or points comes back
/// unchanged.
Scene scene_at_frame(const Scene &scene, double frame);

/// The frames of a frame list: "7", "1-48", "1-100:4" (every 4th), and lists of those joined
/// by commas ("1,5,10-12"), in the order given, each frame once. Throws SceneError naming
/// `--frames` for anything else, and for a list of more than `max_frames` frames in all
/// (counted before any is listed; fuzz_frames lowers it to reach every path faster).
std::vector<int> parse_frames(std::string_view spec, double max_frames = kMaxFrames);

/// `pattern` with its last run of '#' replaced by `frame`, zero-padded to the run's length
/// ("out.####.exr", 7 → "out.0007.exr"); a negative frame keeps its sign. A pattern without
/// '#' is returned as it is.
std::string frame_path(std::string_view pattern, int frame);

/// Whether `pattern` has a run of '#' for the frame number.
bool has_frame_field(std::string_view pattern);

} // namespace pyroclast
