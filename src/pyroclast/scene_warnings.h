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
/// puff (samples may step over it), a shadow step coarser than the finest detail (shadows that
/// change with it).
std::vector<std::string> scene_warnings(const Scene &scene, const Medium &medium);

/// Lights that the layout preview cannot draw: behind the camera or outside its frame.
std::vector<std::string> preview_warnings(const Scene &scene);

/// A step this many times below the finest feature resolves nothing more (and costs as many
/// times more samples): the scene format's convergence tests halve the step from a quarter of
/// the feature, and the renders agree to 0.1% well before a hundredth.
inline constexpr double kStepBelowFeature = 100;

/// A shadow step this many times the finest feature leaves the shadows about 1% of the
/// brightest value from converged: halving Δs′ moved bench/cloud_bank.py's 300-puff bank (step
/// 1.45 times its finest feature) by 0.60%, scenes/burst.toml at frame 12 (2.4 times) by
/// 0.90%, the 3000-puff bank (3.1 times) by 1.42% and the 30 puffs of the fine noise (67 times)
/// by 3.1%; there the light cache cannot stay within 1% of the march either
/// (docs/light-cache.md).
inline constexpr double kShadowStepAboveFeature = 3;

} // namespace pyroclast
