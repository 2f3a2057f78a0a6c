// What looks wrong in a valid scene: it renders, but most likely not what its author meant.
#pragma once

#include "pyroclast/medium.h"
#include "pyroclast/scene.h"

#include <string>
#include <vector>

namespace pyroclast {

/// Warnings about `scene` (at one frame, points read) and its medium, each one sentence: a
/// scene with nothing in it, a camera inside a source's bounding sphere, a step far below the
/// finest detail (a render many times dearer than one that resolves it) or above the smallest
/// puff (samples may step over it).
std::vector<std::string> scene_warnings(const Scene &scene, const Medium &medium);

/// Lights that the layout preview cannot draw: behind the camera or outside its frame.
std::vector<std::string> preview_warnings(const Scene &scene);

/// A step this many times below the finest feature resolves nothing more (and costs as many
/// times more samples): the scene format's convergence tests halve the step from a quarter of
/// the feature, and the renders agree to 0.1% well before a hundredth.
inline constexpr double kStepBelowFeature = 100;

} // namespace pyroclast
