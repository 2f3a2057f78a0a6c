#include "pyroclast/volume_grid.h"

#include "pyroclast/error.h"
#include "pyroclast/openvdb_init.h"

#include <openvdb/openvdb.h>
#include <openvdb/tools/Interpolation.h>
#include <openvdb/tools/Morphology.h>
#include <openvdb/tools/RayIntersector.h>
#include <openvdb/tree/LeafManager.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <mutex>
#include <new>
#include <optional>

namespace pyroclast {

void initialize_openvdb() {
    static std::once_flag once;
    std::call_once(once, [] { openvdb::initialize(); });
}

namespace {

// The most voxels a density grid's active tiles may hold: expanded into leaves they take about
// 0.4 byte each in the empty-space mask (a bool leaf of 512 voxels is about 200 bytes).
constexpr double kMaxTileVoxels = double(1 << 28);

// Leaf-level (8³ voxels) hierarchical DDA over a mask of the voxels whose trilinear stencil
// touches an active density voxel.
using MaskIntersector = openvdb::tools::VolumeRayIntersector<openvdb::BoolGrid, 0>;

std::string grid_names(openvdb::io::File &file) {
    std::string names;
    for (auto it = file.beginName(); it != file.endName(); ++it)
        names += (names.empty() ? "" : ", ") + it.gridName();
    return names.empty() ? "none" : names;
}

} // namespace

void append_volume_sources(const Scene &scene, DensitySources &out) {
    for (const Volume &v : scene.volumes)
        out.push_back(std::make_unique<VolumeGrid>(v));
}

struct VolumeGrid::Impl {
    openvdb::FloatGrid::Ptr density;
    openvdb::Vec3SGrid::Ptr color; // null: constant colour
    Color constant_color;
    float density_scale = 1;
    V3d translate;
    double scale = 1;
    openvdb::BoolGrid::Ptr mask;
    std::unique_ptr<MaskIntersector> intersector; // null for an empty grid
    V3d ws_min{0, 0, 0}, ws_max{0, 0, 0};

    // The file's world space from ours: ls_p = (ws_p − translate)/scale.
    openvdb::Vec3d local(const V3d &ws_p) const {
        const V3d ls = (ws_p - translate) / scale;
        return {ls.x, ls.y, ls.z};
    }

    // ρ at ws_p: the density grid, trilinear between voxel centres, times the scale.
    float density_at(const openvdb::FloatGrid::ConstUnsafeAccessor &acc, const V3d &ws_p) const {
        return density_scale * openvdb::tools::BoxSampler::sample(acc, density->worldToIndex(local(ws_p)));
    }
};

VolumeGrid::VolumeGrid(const Volume &volume) : impl_(std::make_unique<Impl>()), path_(volume.path), grid_(volume.grid) {
    initialize_openvdb();
    auto fail = [&](const std::string &message) {
        throw SceneError(volume.source, uint32_t(volume.line), uint32_t(volume.column), message);
    };
    std::error_code ec;
    if (!std::filesystem::exists(volume.path, ec))
        fail("cannot open VDB file '" + volume.path + "': no such file");
    openvdb::io::File file(volume.path);
    // Runs one read of the file; OpenVDB's failures become errors saying what was read. A
    // damaged file can describe more than any memory (a length read from it): that is a
    // damaged file too, not the machine's failing.
    auto reading = [&](const std::string &what, auto &&read) {
        try {
            return read();
        } catch (const openvdb::Exception &e) {
            fail("cannot read " + what + ": " + e.what());
        } catch (const std::bad_alloc &) {
            fail("cannot read " + what + ": it asks for more memory than there is (a damaged file?)");
        }
        return decltype(read())();
    };
    // Whole grids: the marcher samples them at random.
    reading("VDB file '" + volume.path + "'", [&] { return file.open(false); });
    auto read = [&](const std::string &name, const char *what) -> openvdb::GridBase::Ptr {
        if (!file.hasGrid(name))
            fail("VDB file '" + volume.path + "' has no grid '" + name + "' (" + what + "); its grids: " +
                 grid_names(file));
        return reading("grid '" + name + "' of VDB file '" + volume.path + "'", [&] { return file.readGrid(name); });
    };
    Impl &m = *impl_;
    const openvdb::GridBase::Ptr density = read(volume.grid, "density");
    m.density = openvdb::gridPtrCast<openvdb::FloatGrid>(density);
    if (!m.density)
        fail("grid '" + volume.grid + "' of '" + volume.path + "' holds " + density->valueType() +
             " values; the density grid must be a float grid");
    if (!m.density->hasUniformVoxels() || !m.density->transform().isLinear())
        fail("grid '" + volume.grid + "' of '" + volume.path + "' has non-uniform voxels or a non-linear transform");
    if (!volume.color_grid.empty()) {
        const openvdb::GridBase::Ptr color = read(volume.color_grid, "colour");
        m.color = openvdb::gridPtrCast<openvdb::Vec3SGrid>(color);
        if (!m.color)
            fail("grid '" + volume.color_grid + "' of '" + volume.path + "' holds " + color->valueType() +
                 " values; the colour grid must be a vec3s grid");
        if (!m.color->transform().isLinear())
            fail("grid '" + volume.color_grid + "' of '" + volume.path + "' has a non-linear transform");
    }
    file.close();
    m.constant_color = to_color(volume.color);
    m.density_scale = float(volume.density);
    m.translate = volume.translate;
    m.scale = volume.scale;

    if (m.density->activeVoxelCount() == 0)
        return;
    // The largest active value and their sum, for the light cache's plan: leaf by leaf in
    // parallel, summed in leaf order (the same bits whatever the threads), then the tiles.
    const openvdb::tree::LeafManager<const openvdb::FloatTree> leaves(m.density->tree());
    std::vector<double> leaf_max(leaves.leafCount(), 0.0), leaf_sum(leaves.leafCount(), 0.0);
    tbb::parallel_for(size_t(0), leaves.leafCount(), [&](size_t i) {
        for (auto v = leaves.leaf(i).cbeginValueOn(); v; ++v) {
            leaf_max[i] = std::max(leaf_max[i], double(*v));
            leaf_sum[i] += *v;
        }
    });
    double max_value = 0, sum = 0;
    for (size_t i = 0; i < leaf_sum.size(); ++i) {
        max_value = std::max(max_value, leaf_max[i]);
        sum += leaf_sum[i];
    }
    auto tile = m.density->tree().cbeginValueOn();
    tile.setMaxDepth(openvdb::FloatTree::ValueOnCIter::LEAF_DEPTH - 1);
    double tile_voxels = 0;
    for (; tile; ++tile) {
        max_value = std::max(max_value, double(*tile));
        sum += double(*tile) * double(tile.getVoxelCount());
        tile_voxels += double(tile.getVoxelCount());
    }
    // The empty-space mask below expands active tiles into leaves: a tile of 4096³ voxels (one
    // damaged byte of a file can make one) would take gigabytes, so such grids are refused.
    if (tile_voxels > kMaxTileVoxels)
        fail("grid '" + volume.grid + "' of '" + volume.path + "' has active tiles of " +
             std::to_string(int64_t(tile_voxels)) + " voxels, more than the " +
             std::to_string(int64_t(kMaxTileVoxels)) +
             " Pyroclast expands (voxelize the tiles, e.g. with OpenVDB's tools::voxelizeActiveTiles, or "
             "make them inactive)");
    const double h = voxel_size();
    max_density_ = max_value * volume.density;
    mass_ = std::max(0.0, sum) * volume.density * h * h * h;
    // A sample has a non-zero trilinear value where one of its 8 surrounding voxels is active:
    // within one voxel of the active set in every axis (the 26-neighbourhood).
    m.mask = openvdb::BoolGrid::create(false);
    m.mask->tree().topologyUnion(m.density->tree());
    openvdb::tools::dilateActiveValues(m.mask->tree(), 1, openvdb::tools::NN_FACE_EDGE_VERTEX,
                                       openvdb::tools::EXPAND_TILES);
    m.mask->setTransform(m.density->transform().copy());
    m.intersector = std::make_unique<MaskIntersector>(*m.mask);

    const openvdb::CoordBBox ibox = m.mask->evalActiveVoxelBoundingBox();
    const openvdb::Vec3d lo = m.density->indexToWorld(ibox.min().asVec3d() - openvdb::Vec3d(0.5));
    const openvdb::Vec3d hi = m.density->indexToWorld(ibox.max().asVec3d() + openvdb::Vec3d(0.5));
    for (int a = 0; a < 3; ++a) {
        m.ws_min[a] = std::min(lo[a], hi[a]) * m.scale + m.translate[a];
        m.ws_max[a] = std::max(lo[a], hi[a]) * m.scale + m.translate[a];
    }
}

VolumeGrid::~VolumeGrid() = default;

void VolumeGrid::add_sample_batch(const V3d *ws_p, size_t n, MediumSample *out) const {
    const Impl &m = *impl_;
    if (!m.intersector)
        return;
    const auto density = m.density->getConstUnsafeAccessor();
    std::optional<openvdb::Vec3SGrid::ConstUnsafeAccessor> color;
    if (m.color)
        color.emplace(m.color->getConstUnsafeAccessor());
    for (size_t i = 0; i < n; ++i) {
        const float rho = m.density_at(density, ws_p[i]);
        if (!(rho > 0))
            continue;
        Color c = m.constant_color;
        if (m.color) {
            const openvdb::Vec3s v =
                openvdb::tools::BoxSampler::sample(*color, m.color->worldToIndex(m.local(ws_p[i])));
            c = Color(v.x(), v.y(), v.z());
        }
        out[i].rho += rho;
        out[i].rho_c += rho * c;
    }
}

void VolumeGrid::add_density_batch(const V3d *ws_p, size_t n, float *rho) const {
    const Impl &m = *impl_;
    if (!m.intersector)
        return;
    const auto density = m.density->getConstUnsafeAccessor();
    for (size_t i = 0; i < n; ++i)
        if (const float v = m.density_at(density, ws_p[i]); v > 0)
            rho[i] += v;
}

void VolumeGrid::intersect(const Ray &ray, double t_min, double t_max, std::vector<Interval> &out) const {
    const Impl &m = *impl_;
    if (!m.intersector)
        return;
    // The ray in the file's world space has the same direction and parameter t/scale.
    const openvdb::math::Ray<double> ls_ray(m.local(ray.origin), {ray.dir.x, ray.dir.y, ray.dir.z}, t_min / m.scale,
                                            t_max / m.scale);
    MaskIntersector hits(*m.intersector); // shares the mask; its own DDA state
    if (!hits.setWorldRay(ls_ray))
        return;
    // Index-space t is ls-space t over the voxel size; pad each span by a voxel against the
    // DDA's rounding (the extra samples find ρ = 0).
    const double h = m.density->voxelSize()[0] * m.scale;
    double t0, t1;
    while (hits.march(t0, t1)) {
        const double a = std::max(t_min, t0 * h - h), b = std::min(t_max, t1 * h + h);
        if (a < b)
            out.push_back({a, b});
    }
}

std::string VolumeGrid::summary() const {
    char line[400];
    const V3d lo = ws_min(), hi = ws_max();
    std::snprintf(line, sizeof line,
                  "%s grid '%s', %llu active voxels of %g, box [%g, %g, %g] to [%g, %g, %g]", path_.c_str(),
                  grid_.c_str(), static_cast<unsigned long long>(active_voxels()), voxel_size(), lo.x, lo.y, lo.z,
                  hi.x, hi.y, hi.z);
    return line;
}

Sphere VolumeGrid::bounding_sphere() const {
    if (active_voxels() == 0)
        return {V3d(0, 0, 0), 0.0};
    return {0.5 * (ws_min() + ws_max()), 0.5 * (ws_max() - ws_min()).length()};
}

double VolumeGrid::support_volume() const {
    const double h = voxel_size();
    return double(active_voxels()) * h * h * h;
}

V3d VolumeGrid::ws_min() const { return impl_->ws_min; }
V3d VolumeGrid::ws_max() const { return impl_->ws_max; }
uint64_t VolumeGrid::active_voxels() const { return impl_->density->activeVoxelCount(); }
double VolumeGrid::voxel_size() const { return impl_->density->voxelSize()[0] * impl_->scale; }

} // namespace pyroclast
