// Puffs from a points file (scene format 4): one puff per particle of a CSV file or an OpenVDB
// PointDataGrid, as a particle system writes them.
#pragma once

#include "pyroclast/scene.h"

#include <cstddef>
#include <string>
#include <vector>

namespace pyroclast {

/// What a points file holds, read by read_points.
struct PointsFile {
    std::string path;                 ///< the file read (the entry's path at this frame)
    std::vector<Puff> puffs;          ///< one per point, in file order
    size_t count = 0;                 ///< points read (puffs.size(), also once the puffs are moved)
    std::vector<std::string> ignored; ///< columns or attributes that no key reads
    V3d ws_min{0, 0, 0}, ws_max{0, 0, 0}; ///< box of the puffs' centres, world space (no puffs: zeros)
};

/// Memory a puff takes once read and ready to render (its Puff and PuffDensity), bytes: what
/// read_points estimates a file's memory from before it allocates any.
size_t bytes_per_puff();

/// The puffs of `entry` at `frame` (its path's '#' run replaced by the frame, rounded to the
/// nearest integer): the CSV rows or OpenVDB points of the file, each a copy of entry.puff with
/// the values the point carries, placed by entry.translate and entry.scale. Counts the points
/// first and throws SceneError, with the estimate, when they would take more than half of
/// memory_limit(). Throws SceneError naming the file, line (or point) and column for a
/// missing, unreadable or malformed file.
PointsFile read_points(const Points &entry, double frame);

/// Per-point values held in arrays, as a particle system or numpy holds them: positions x, y, z
/// interleaved (3 per point, in the points' own space, before translate and scale), and
/// optional radius, colour (r, g, b interleaved), density, seed, and (scene format 5)
/// temperature (T_core, as the CSV column) and anisotropy; nullptr for values the points do
/// not carry.
struct PointArrays {
    size_t count = 0;
    const double *xyz = nullptr;
    const double *radius = nullptr;
    const double *rgb = nullptr;
    const double *density = nullptr;
    const int64_t *seed = nullptr;
    const double *temperature = nullptr;
    const double *anisotropy = nullptr;
};

/// Appends one puff per point to `puffs`, exactly as a [[points]] entry makes them from a
/// file's rows (the i-th point, from 1, is row i). Throws SceneError naming `source`, the
/// point (from 0, as arrays count) and the value for a non-finite or out-of-range value.
void append_points(const Points &entry, const PointArrays &points, const std::string &source, std::vector<Puff> &puffs);

/// `scene` with every [[points]] entry read at `frame` and appended to its puffs, in order (and
/// `points` emptied); a scene without points comes back unchanged. `files`, if given, receives
/// what each entry's file held (its puffs moved into the scene, the rest kept).
Scene with_points(const Scene &scene, double frame, std::vector<PointsFile> *files = nullptr);

} // namespace pyroclast
