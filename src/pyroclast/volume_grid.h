// A [[volume]] of a scene: an OpenVDB density grid (and optionally a colour grid) placed in the
// world, sampled trilinearly, with empty space skipped over the grid's active leaves. OpenVDB's
// headers stay in volume_grid.cpp.
#pragma once

#include "pyroclast/density_source.h"
#include "pyroclast/scene.h"

#include <cstdint>
#include <memory>
#include <vector>

namespace pyroclast {

/// Appends a VolumeGrid for each of the scene's volumes (reading each file).
void append_volume_sources(const Scene &scene, DensitySources &out);

class VolumeGrid final : public DensitySource {
  public:
    /// Opens volume.path and reads its grids. Throws SceneError at the scene's `file` key for a
    /// missing or unreadable file, a missing grid (listing those the file has) or a grid of the
    /// wrong type (density: float or double; colour: a Vec3 grid) or with non-uniform voxels.
    explicit VolumeGrid(const Volume &volume);
    ~VolumeGrid();
    VolumeGrid(const VolumeGrid &) = delete;
    VolumeGrid &operator=(const VolumeGrid &) = delete;

    const char *kind() const override { return "volume"; }
    /// The file, the grid, its active voxels, voxel size and box.
    std::string summary() const override;
    /// The sphere around the box (ws_min, ws_max).
    Sphere bounding_sphere() const override;
    Box bounds() const override { return {ws_min(), ws_max()}; }
    /// The largest value of the density grid times the volume's `density`.
    double max_density() const override { return max_density_; }
    /// The active voxels' volume.
    double support_volume() const override;
    /// The sum of the active values times the volume of a voxel.
    double mass() const override { return mass_; }
    /// A voxel (voxel_size()).
    double finest_feature() const override { return voxel_size(); }

    /// Adds ρ and ρc at ws_p[i] (world space), trilinear in the grids, to out[i].
    void add_sample_batch(const V3d *ws_p, size_t n, MediumSample *out) const override;

    /// Adds ρ at ws_p[i] to rho[i].
    void add_density_batch(const V3d *ws_p, size_t n, float *rho) const override;

    /// Appends to `out` (unsorted, unmerged) the parts of [t_min, t_max] of the ray where it
    /// crosses an active leaf of the density grid, grown by one voxel for the trilinear
    /// stencil: ρ = 0 on the rest of the ray.
    void intersect(const Ray &ray, double t_min, double t_max, std::vector<Interval> &out) const override;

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
    std::string path_, grid_;
    double max_density_ = 0, mass_ = 0;
};

} // namespace pyroclast
