#include "pyroclast/volume_grid.h"

#include "pyroclast/error.h"
#include "pyroclast/openvdb_init.h"
#include "pyroclast/test_dir.h"

#include <gtest/gtest.h>
#include <openvdb/openvdb.h>

#include <filesystem>

namespace pyroclast {
namespace {

namespace fs = std::filesystem;

// A density grid written with OpenVDB's own API, for the reader's edge cases.
Volume volume_of(const openvdb::FloatGrid::Ptr &grid, const std::string &name) {
    initialize_openvdb();
    const fs::path path = test_dir() / name;
    grid->setName("density");
    openvdb::io::File(path.string()).write({grid});
    Volume v;
    v.file = v.path = path.string();
    v.source = "volume.toml";
    return v;
}

TEST(VolumeGrid, ActiveTilesAreReadAsTheirVoxels) {
    // One active tile of 8³ voxels (a leaf's worth, level 1) and one voxel: the mass counts both.
    initialize_openvdb();
    auto grid = openvdb::FloatGrid::create(0.0f);
    grid->tree().addTile(1, openvdb::Coord(0), 0.5f, true);
    grid->tree().setValue(openvdb::Coord(100, 0, 0), 2.0f);
    const VolumeGrid v(volume_of(grid, "tile.vdb"));
    EXPECT_DOUBLE_EQ(v.mass(), 0.5 * 8 * 8 * 8 + 2.0) << "voxel size 1";
    EXPECT_DOUBLE_EQ(v.max_density(), 2.0);
}

TEST(VolumeGrid, ActiveTilesTooLargeToExpandAreRefused) {
    // fuzz_volume: one damaged byte made a root tile of 4096³ voxels active, and expanding it
    // for the empty-space mask ran out of memory. A grid like it is an error naming the tiles.
    initialize_openvdb();
    auto grid = openvdb::FloatGrid::create(0.0f);
    grid->tree().addTile(3, openvdb::Coord(0), 1.0f, true);
    try {
        const VolumeGrid v(volume_of(grid, "root_tile.vdb"));
        FAIL() << "a 4096³ tile was expanded";
    } catch (const SceneError &e) {
        EXPECT_NE(e.message().find("active tiles of 68719476736 voxels"), std::string::npos) << e.what();
    }
}

} // namespace
} // namespace pyroclast
