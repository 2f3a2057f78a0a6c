// A [[volume]] of a scene: an OpenVDB density grid (and optionally a colour grid) placed in the
// world, sampled trilinearly, with empty space skipped over the grid's active leaves. OpenVDB's
// headers stay in volume_grid.cpp.
#pragma once

#include "pyroclast/camera.h"
#include "pyroclast/scene.h"

#include <cstdint>
#include <memory>
#include <vector>

namespace pyroclast {

struct Interval;
struct MediumSample;

class VolumeGrid {
  public:
    /// Opens volume.path and reads its grids. Throws SceneError at the scene's `file` key for a
    /// missing or unreadable file, a missing grid (listing those the file has) or a grid of the
    /// wrong type (density: float or double; colour: a Vec3 grid) or with non-uniform voxels.
    explicit VolumeGrid(const Volume &volume);
    ~VolumeGrid();
    VolumeGrid(const VolumeGrid &) = delete;
    VolumeGrid &operator=(const VolumeGrid &) = delete;

    /// Adds ρ and ρc at ws_p[i] (world space), trilinear in the grids, to out[i].
    void sample_batch(const V3d *ws_p, size_t n, MediumSample *out) const;

    /// Adds ρ at ws_p[i] to rho[i].
    void add_density_batch(const V3d *ws_p, size_t n, float *rho) const;

    /// Appends to `out` (unsorted, unmerged) the parts of [t_min, t_max] of the ray where it
    /// crosses an active leaf of the density grid, grown by one voxel for the trilinear
    /// stencil: ρ = 0 on the rest of the ray.
    void intersect(const Ray &ray, double t_min, double t_max, std::vector<Interval> &out) const;

    /// World-space box around every active voxel (and its trilinear reach).
    V3d ws_min() const;
    /// World-space box around every active voxel (and its trilinear reach).
    V3d ws_max() const;
    /// Active voxels of the density grid.
    uint64_t active_voxels() const;
    /// Voxel size in world units (the file's voxel size times the placement's scale).
    double voxel_size() const;

  private:
    struct Impl;
    std::unique_ptr<Impl> impl_;
};

} // namespace pyroclast
