#include "pyroclast/bake.h"

#include "pyroclast/error.h"
#include "pyroclast/image_io.h"
#include "pyroclast/medium.h"
#include "pyroclast/memory.h"
#include "pyroclast/openvdb_init.h"

#include <openvdb/openvdb.h>
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <memory>
#include <mutex>
#include <optional>

namespace pyroclast {

namespace {

using openvdb::Coord;
using FloatLeaf = openvdb::FloatTree::LeafNodeType;
using ColorLeaf = openvdb::Vec3STree::LeafNodeType;
constexpr int kLeafDim = int(FloatLeaf::DIM); // 8

// More voxel centres than this (about 64 GiB of dense float RGBA) is surely a typo'd voxel size.
constexpr double kMaxVoxels = 4e9;

// Inclusive ranges of voxel indices whose centres i·h lie in some puff's bounding box or some
// volume's box: outside them ρ = 0.
struct Extent {
    Coord lo, hi;
};

std::vector<Extent> extents_of(const Medium &medium, double h) {
    std::vector<Extent> out;
    auto add = [&](const V3d &lo, const V3d &hi) {
        Extent e;
        for (int a = 0; a < 3; ++a) {
            e.lo[a] = int32_t(std::ceil(lo[a] / h));
            e.hi[a] = int32_t(std::floor(hi[a] / h));
        }
        if (e.lo.x() <= e.hi.x() && e.lo.y() <= e.hi.y() && e.lo.z() <= e.hi.z())
            out.push_back(e);
    };
    for (const auto &s : medium.sources())
        if (const Box b = s->bounds(); !b.empty())
            add(b.lo, b.hi);
    return out;
}

double voxel_size_of(const Scene &scene, const BakeOptions &options) {
    const double h = options.voxel_size > 0 ? options.voxel_size : scene.march.step;
    if (!(h > 0) || !std::isfinite(h))
        throw SceneError("--voxel-size", 0, 0, "must be a finite number > 0");
    return h;
}

void check_size(double voxels, double h) {
    if (voxels > kMaxVoxels)
        throw SceneError("--voxel-size", 0, 0,
                         "voxel size " + std::to_string(h) + " needs " + std::to_string(voxels) +
                             " voxels (at most 4e9): choose a larger voxel size");
}

// Runs body(i) for i < n on `threads` threads (0: all), reporting progress (each item is
// `voxels` voxels) and stopping early on cancel. Each i's work depends on i alone, so results
// do not depend on the threads.
template <class Body>
bool parallel_items(size_t n, uint64_t voxels, const BakeOptions &options, Body body) {
    std::atomic<size_t> done{0};
    std::mutex report;
    bool cancelled = false;
    tbb::task_arena arena(options.threads > 0 ? options.threads : tbb::task_arena::automatic);
    arena.execute([&] {
        tbb::parallel_for(tbb::blocked_range<size_t>(0, n, 1), [&](const tbb::blocked_range<size_t> &r) {
            for (size_t i = r.begin(); i != r.end(); ++i) {
                if (options.cancel && options.cancel->load(std::memory_order_relaxed))
                    return;
                body(i);
                const size_t d = ++done;
                if (options.progress) {
                    std::unique_lock lock(report, std::try_to_lock);
                    if (lock.owns_lock())
                        options.progress(d * voxels, n * voxels);
                }
            }
        });
    });
    if (options.cancel && options.cancel->load())
        cancelled = true;
    return !cancelled;
}

// ρ and ρc at the voxel centres ws_p[i] = (ijk[i])·h, batch by batch.
// The samples a source takes in a bake of voxel h: the voxels its bounding sphere holds.
Medium::SampleEstimate voxels_of(double h) {
    return [h](const Sphere &s) {
        const double cells = s.radius / h;
        return 4.18879 * cells * cells * cells; // (4π/3)·(R/h)³
    };
}

// The scene's medium set up for a bake of voxel h; none when cancelled during the set-up.
std::optional<Medium> medium_for_bake(const Scene &scene, double h, const BakeOptions &options) {
    try {
        return std::optional<Medium>(std::in_place, scene, voxels_of(h), Cancel(options.cancel));
    } catch (const Cancelled &) {
        return std::nullopt;
    }
}

void sample_voxels(const Medium &medium, const V3d *ws_p, size_t n, MediumSample *out) {
    for (size_t b = 0; b < n; b += Medium::kMaxBatch)
        medium.sample_batch(ws_p + b, std::min(Medium::kMaxBatch, n - b), out + b);
}

} // namespace

BakeStats bake_vdb(const Scene &scene, const std::string &scene_toml, const std::filesystem::path &path,
                   const BakeOptions &options) {
    initialize_openvdb();
    const auto start = std::chrono::steady_clock::now();
    const double h = voxel_size_of(scene, options);
    const std::optional<Medium> set_up = medium_for_bake(scene, h, options);
    BakeStats stats;
    stats.voxel_size = h;
    if (!set_up) {
        stats.cancelled = true;
        return stats;
    }
    const Medium &medium = *set_up;

    // The leaves (8³ blocks of voxels, origins multiples of 8) that some extent touches.
    std::vector<Coord> blocks;
    const std::vector<Extent> extents = extents_of(medium, h);
    const Cancel cancel(options.cancel);
    auto floor8 = [](int32_t v) { return v & ~(kLeafDim - 1); };
    // A few large extents (puffs, grids): the blocks of the box around them that meet one, in
    // order and once each, polling the flag per slab (a fine voxel's box holds millions of
    // blocks). Many small ones (particles): each one's blocks, sorted and made unique below.
    constexpr size_t kFewExtents = 64;
    std::vector<Extent> sweeps = extents;
    if (extents.size() > 1 && extents.size() <= kFewExtents) {
        Extent all = extents[0];
        for (const Extent &e : extents)
            for (int a = 0; a < 3; ++a) {
                all.lo[a] = std::min(all.lo[a], e.lo[a]);
                all.hi[a] = std::max(all.hi[a], e.hi[a]);
            }
        sweeps = {all};
    }
    try {
        for (const Extent &e : extents)
            check_size(double(e.hi.x() - e.lo.x() + 1) * (e.hi.y() - e.lo.y() + 1) * (e.hi.z() - e.lo.z() + 1), h);
        for (const Extent &e : sweeps)
            for (int32_t x = floor8(e.lo.x()); x <= e.hi.x(); x += kLeafDim) {
                cancel.check();
                for (int32_t y = floor8(e.lo.y()); y <= e.hi.y(); y += kLeafDim)
                    for (int32_t z = floor8(e.lo.z()); z <= e.hi.z(); z += kLeafDim) {
                        const Coord b(x, y, z);
                        if (sweeps.size() == extents.size() ||
                            std::any_of(extents.begin(), extents.end(), [&](const Extent &o) {
                                for (int a = 0; a < 3; ++a)
                                    if (b[a] + kLeafDim - 1 < o.lo[a] || b[a] > o.hi[a])
                                        return false;
                                return true;
                            }))
                            blocks.push_back(b);
                    }
            }
    } catch (const Cancelled &) {
        stats.cancelled = true;
        return stats;
    }
    if (sweeps.size() > 1) {
        std::sort(blocks.begin(), blocks.end());
        blocks.erase(std::unique(blocks.begin(), blocks.end()), blocks.end());
    }
    check_size(double(blocks.size()) * FloatLeaf::NUM_VOXELS, h);
    // At most every block filled: a float and a colour per voxel, with the leaves' masks.
    require_memory(double(blocks.size()) * (sizeof(FloatLeaf) + sizeof(ColorLeaf)),
                   "a bake at voxel size " + std::to_string(h), options.threads, "choose a larger voxel size");

    std::vector<std::unique_ptr<FloatLeaf>> density_leaves(blocks.size());
    std::vector<std::unique_ptr<ColorLeaf>> color_leaves(blocks.size());
    const bool complete = parallel_items(blocks.size(), FloatLeaf::NUM_VOXELS, options, [&](size_t b) {
        constexpr size_t n = FloatLeaf::NUM_VOXELS;
        V3d ws_p[n];
        for (size_t o = 0; o < n; ++o) {
            const Coord ijk = blocks[b] + FloatLeaf::offsetToLocalCoord(openvdb::Index(o));
            ws_p[o] = V3d(ijk.x(), ijk.y(), ijk.z()) * h;
        }
        MediumSample m[n];
        sample_voxels(medium, ws_p, n, m);
        if (std::none_of(m, m + n, [](const MediumSample &s) { return s.rho > 0; }))
            return;
        auto rho = std::make_unique<FloatLeaf>(blocks[b], 0.0f, false);
        auto color = std::make_unique<ColorLeaf>(blocks[b], openvdb::Vec3s(0.0f), false);
        for (size_t o = 0; o < n; ++o)
            if (m[o].rho > 0) {
                const Color c = m[o].color();
                rho->setValueOn(openvdb::Index(o), m[o].rho);
                color->setValueOn(openvdb::Index(o), openvdb::Vec3s(c.x, c.y, c.z));
            }
        density_leaves[b] = std::move(rho);
        color_leaves[b] = std::move(color);
    });
    stats.voxels_sampled = uint64_t(blocks.size()) * FloatLeaf::NUM_VOXELS;
    if (!complete) {
        stats.cancelled = true;
        return stats;
    }

    openvdb::FloatGrid::Ptr density = openvdb::FloatGrid::create(0.0f);
    openvdb::Vec3SGrid::Ptr color = openvdb::Vec3SGrid::create(openvdb::Vec3s(0.0f));
    for (size_t b = 0; b < blocks.size(); ++b)
        if (density_leaves[b]) {
            density->tree().addLeaf(density_leaves[b].release());
            color->tree().addLeaf(color_leaves[b].release());
        }
    // Voxel (i, j, k)'s centre at (i, j, k)·h: OpenVDB's index space has voxel centres at integers.
    const openvdb::math::Transform::Ptr xform = openvdb::math::Transform::createLinearTransform(h);
    const std::string version = PYROCLAST_VERSION;
    density->setName("density");
    density->setGridClass(openvdb::GRID_FOG_VOLUME);
    color->setName("color");
    color->setVectorType(openvdb::VEC_INVARIANT);
    for (openvdb::GridBase *g : {static_cast<openvdb::GridBase *>(density.get()), static_cast<openvdb::GridBase *>(color.get())}) {
        g->setTransform(xform->copy());
        g->setCreator("Pyroclast " + version);
        g->insertMeta("pyroclast:version", openvdb::StringMetadata(version));
    }

    stats.active_voxels = density->activeVoxelCount();
    stats.leaves = density->tree().leafCount();
    stats.bytes = density->memUsage() + color->memUsage();
    if (stats.active_voxels > 0) {
        const openvdb::CoordBBox box = density->evalActiveVoxelBoundingBox();
        for (int a = 0; a < 3; ++a) {
            stats.ws_min[a] = (box.min()[a] - 0.5) * h;
            stats.ws_max[a] = (box.max()[a] + 0.5) * h;
        }
    }

    openvdb::MetaMap file_meta;
    file_meta.insertMeta("creator", openvdb::StringMetadata("Pyroclast " + version));
    file_meta.insertMeta("pyroclast:version", openvdb::StringMetadata(version));
    file_meta.insertMeta("pyroclast:scene", openvdb::StringMetadata(scene_toml));
    const std::filesystem::path tmp = temporary_path_for(path);
    try {
        openvdb::io::File file(tmp.string());
        file.write(openvdb::GridPtrVec{density, color}, file_meta);
        file.close();
        std::filesystem::rename(tmp, path);
    } catch (const std::exception &e) {
        std::error_code ignored;
        std::filesystem::remove(tmp, ignored);
        throw std::runtime_error(path.string() + ": cannot write VDB file: " + e.what());
    }
    stats.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    return stats;
}

DenseGrid bake_dense(const Scene &scene, const BakeOptions &options, BakeStats *stats) {
    const auto start = std::chrono::steady_clock::now();
    const double h = voxel_size_of(scene, options);
    const std::optional<Medium> set_up = medium_for_bake(scene, h, options);
    DenseGrid grid;
    grid.voxel_size = h;
    if (!set_up) {
        if (stats) {
            *stats = BakeStats{};
            stats->voxel_size = h;
            stats->cancelled = true;
        }
        return grid;
    }
    const Medium &medium = *set_up;
    const std::vector<Extent> extents = extents_of(medium, h);
    if (!extents.empty()) {
        Extent all = extents[0];
        for (const Extent &e : extents)
            for (int a = 0; a < 3; ++a) {
                all.lo[a] = std::min(all.lo[a], e.lo[a]);
                all.hi[a] = std::max(all.hi[a], e.hi[a]);
            }
        grid.nx = all.hi.x() - all.lo.x() + 1;
        grid.ny = all.hi.y() - all.lo.y() + 1;
        grid.nz = all.hi.z() - all.lo.z() + 1;
        for (int a = 0; a < 3; ++a)
            grid.index[a] = all.lo[a];
        grid.ws_origin = V3d(all.lo.x(), all.lo.y(), all.lo.z()) * h;
    }
    const size_t nx = size_t(grid.nx), ny = size_t(grid.ny), nz = size_t(grid.nz);
    check_size(double(nx) * double(ny) * double(nz), h);
    require_memory(double(nx) * double(ny) * double(nz) * 4 * sizeof(float),
                   "a dense bake at voxel size " + std::to_string(h), options.threads, "choose a larger voxel size");
    grid.density.assign(nx * ny * nz, 0.0f);
    grid.color.assign(3 * nx * ny * nz, 0.0f);
    // One row of x per item.
    const bool complete = parallel_items(ny * nz, nx, options, [&](size_t row) {
        const size_t j = row % ny, k = row / ny;
        const int32_t x0 = grid.index[0], y = grid.index[1] + int32_t(j), z = grid.index[2] + int32_t(k);
        V3d ws_p[Medium::kMaxBatch];
        MediumSample m[Medium::kMaxBatch];
        for (size_t i0 = 0; i0 < nx; i0 += Medium::kMaxBatch) {
            const size_t n = std::min(Medium::kMaxBatch, nx - i0);
            // The same centres as bake_vdb: integer indices times h.
            for (size_t i = 0; i < n; ++i)
                ws_p[i] = V3d(double(x0 + int32_t(i0 + i)), y, z) * h;
            medium.sample_batch(ws_p, n, m);
            for (size_t i = 0; i < n; ++i) {
                const size_t at = (k * ny + j) * nx + i0 + i;
                grid.density[at] = m[i].rho;
                const Color c = m[i].color();
                grid.color[3 * at] = c.x;
                grid.color[3 * at + 1] = c.y;
                grid.color[3 * at + 2] = c.z;
            }
        }
    });
    if (stats) {
        *stats = BakeStats{};
        stats->voxel_size = h;
        stats->voxels_sampled = nx * ny * nz;
        stats->cancelled = !complete;
        stats->active_voxels = uint64_t(std::count_if(grid.density.begin(), grid.density.end(), [](float v) { return v > 0; }));
        stats->bytes = (grid.density.size() + grid.color.size()) * sizeof(float);
        stats->seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    }
    return grid;
}

} // namespace pyroclast
