// Baking a scene's medium to voxels: a sparse OpenVDB file (density and colour grids) or a
// dense array. OpenVDB's headers stay in bake.cpp.
#pragma once

#include "pyroclast/scene.h"

#include <atomic>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <vector>

namespace pyroclast {

struct BakeOptions {
    double voxel_size = 0; ///< world units; 0 = the scene's march step
    int threads = 0;       ///< worker threads; 0 = all cores
    /// Called with the voxels sampled so far and in all, never concurrently.
    std::function<void(uint64_t done, uint64_t total)> progress;
    /// Set from anywhere to stop soon; the bake then writes nothing.
    const std::atomic<bool> *cancel = nullptr;
};

/// What a bake did.
struct BakeStats {
    double voxel_size = 0;       ///< world units
    uint64_t voxels_sampled = 0; ///< voxel centres where the density was evaluated
    uint64_t active_voxels = 0;  ///< voxels with ρ > 0 (stored in the sparse grid)
    uint64_t leaves = 0;         ///< 8³ leaf nodes of the sparse grid
    size_t bytes = 0;            ///< memory of the density and colour grids
    V3d ws_min{0, 0, 0};         ///< world-space box of the active voxels' cells
    V3d ws_max{0, 0, 0};         ///< world-space box of the active voxels' cells
    double seconds = 0;
    bool cancelled = false;
};

/// The medium on a dense grid of voxel centres (index + (i, j, k))·voxel_size over every
/// puff's bounding sphere and every volume's box, x fastest: density[(k·ny + j)·nx + i] and
/// color[3·that + channel] (the density-weighted colour, 0 where ρ = 0). For numpy that is an
/// array of shape (nz, ny, nx).
struct DenseGrid {
    int nx = 0, ny = 0, nz = 0;
    int index[3] = {0, 0, 0}; ///< the first voxel's index in the sparse grid's index space
    V3d ws_origin{0, 0, 0};   ///< centre of voxel (0, 0, 0), world space: index·voxel_size
    double voxel_size = 0;  ///< world units
    std::vector<float> density;
    std::vector<float> color;
};

/// Writes the scene's density to `path` as an OpenVDB file: a FloatGrid "density" (fog
/// volume, ρ > 0 active, the rest inactive 0) and a Vec3SGrid "color" on the same voxels, both
/// with the transform that puts voxel (i, j, k)'s centre at (i, j, k)·voxel_size in world
/// units, and metadata naming the Pyroclast version and the resolved scene (`scene_toml`).
/// Written atomically (temporary file, rename). Throws SceneError for a bad voxel size or a
/// grid too large, std::runtime_error when the file cannot be written.
BakeStats bake_vdb(const Scene &scene, const std::string &scene_toml, const std::filesystem::path &path,
                   const BakeOptions &options = {});

/// The same samples as bake_vdb, on a dense grid (for numpy).
DenseGrid bake_dense(const Scene &scene, const BakeOptions &options = {}, BakeStats *stats = nullptr);

} // namespace pyroclast
