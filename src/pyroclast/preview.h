// The layout preview (the assignment's DrawSphere check): where the puffs and lights are, as
// the scene's camera sees them, in a fraction of a second.
#pragma once

#include "pyroclast/cancel.h"
#include "pyroclast/image.h"
#include "pyroclast/scene.h"

namespace pyroclast {

/// Draws each density source's layout sphere (a puff's sphere of radius r) shaded in its colour,
/// its bounding sphere as a faint veil, and each light as a small disc in its colour with a
/// dark ring, over the scene's background, through the scene's camera at the scene's
/// resolution. Opaque (A = 1). Throws Cancelled when `cancel` is raised (polled every row),
/// MemoryLimitError before any work for an image this process cannot hold.
Image render_preview(const Scene &scene, const Cancel &cancel = {});

} // namespace pyroclast
