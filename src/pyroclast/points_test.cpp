#include "pyroclast/points.h"

#include "pyroclast/animation.h"
#include "pyroclast/openvdb_init.h"
#include "pyroclast/render.h"
#include "pyroclast/scene_file.h"
#include "pyroclast/test_dir.h"

#include <openvdb/openvdb.h>
#include <openvdb/points/PointConversion.h>

#include <gtest/gtest.h>

#include <cstring>
#include <filesystem>
#include <fstream>

namespace pyroclast {
namespace {

namespace fs = std::filesystem;

// A folder of its own per test, removed afterwards.
class PointsFileTest : public ::testing::Test {
  protected:
    void SetUp() override { dir_ = test_dir(); }
    void TearDown() override { fs::remove_all(dir_); }

    fs::path write(const std::string &name, const std::string &text) const {
        const fs::path p = dir_ / name;
        std::ofstream(p, std::ios::binary) << text;
        return p;
    }

    Scene scene(const std::string &toml) const {
        const fs::path p = write("scene.toml", toml);
        return load_scene(p);
    }

    // The SceneError that reading `csv` as a points file throws.
    SceneError csv_error(const std::string &csv) const {
        write("bad.csv", csv);
        const Scene s = scene("format = 4\n[[points]]\nfile = \"bad.csv\"\n");
        try {
            with_points(s, 1);
        } catch (const SceneError &e) {
            return e;
        }
        ADD_FAILURE() << "no error for:\n" << csv;
        return SceneError("", 0, 0, "");
    }

    fs::path dir_;
};

const char *kCamera = R"(
[image]
width = 48
height = 27
[camera]
position = [0, 0.6, 8]
look_at = [0, 0.3, 0]
fov = 40
[march]
step = 0.05
[[light]]
position = [6, 7, 5]
color = [1.0, 0.85, 0.65]
[[light]]
position = [-7, 1, 3]
color = [0.2, 0.28, 0.45]
)";

bool same_bits(const Image &a, const Image &b) {
    return a.data().size() == b.data().size() &&
           std::memcmp(a.data().data(), b.data().data(), a.data().size() * sizeof(float)) == 0;
}

// The format's meaning of a points file: each point a [[puff]] with its values, in file order,
// after the explicit puffs; so the image is bit for bit that of the puffs written out.
TEST_F(PointsFileTest, RendersTheSameBitsAsThePuffsWrittenOut) {
    write("demo.csv", "# the demo's puffs as points\n"
                      "x, y, z, radius, r, g, b, note\n"
                      "-0.85, -0.1, 0, 0.5, 1.0, 0.97, 0.92, left\n"
                      "\n"
                      "0.75, 0.05, -0.3, , 0.95, 0.95, 1.0, right\n"
                      "0, 0.75, -0.7, 0.4, , , , top\n");
    const Scene points = scene(std::string("format = 4\n") + kCamera + R"(
[[puff]]
center = [0, -1, 0.5]
radius = 0.5
[[points]]
file = "demo.csv"
scale = 2
translate = [0, 0, 0]
radius = 0.6
density = 6
seed = 10
)");
    const Scene puffs = scene(std::string("format = 4\n") + kCamera + R"(
[[puff]]
center = [0, -1, 0.5]
radius = 0.5
[[puff]]
center = [-1.7, -0.2, 0]
radius = 1.0
color = [1.0, 0.97, 0.92]
density = 6
seed = 11
[[puff]]
center = [1.5, 0.1, -0.6]
radius = 1.2
color = [0.95, 0.95, 1.0]
density = 6
seed = 12
[[puff]]
center = [0.0, 1.5, -1.4]
radius = 0.8
density = 6
seed = 13
)");
    const Scene expanded = scene_at_frame(points, 1);
    ASSERT_EQ(expanded.puffs.size(), 4u);
    EXPECT_TRUE(expanded.points.empty());
    // Cached and exact shadows both: every path of the renderer sees the same puffs.
    for (Shadows shadows : {Shadows::Cached, Shadows::Exact}) {
        Scene a = points, b = puffs;
        a.march.shadows = b.march.shadows = shadows;
        EXPECT_TRUE(same_bits(render(scene_at_frame(a, 1)), render(scene_at_frame(b, 1)))) << to_string(shadows);
    }
    const Image image = render(expanded);
    float brightest = 0;
    for (float v : image.data())
        brightest = std::max(brightest, v);
    EXPECT_GT(brightest, 0.1f); // the puffs are in view: the comparison compares something
}

// Multiple scattering's albedo c/κ must stay at most 1 for a point's own colour too.
TEST_F(PointsFileTest, AColourAboveKappaIsAnErrorWithMultipleScattering) {
    write("p.csv", "x,y,z,r,g,b\n0,0,0,0.5,0.5,0.5\n1,0,0,0.9,1.3,0.9\n");
    const std::string text = "format = 5\n[sky]\ncolor = [1, 1, 1]\n[[points]]\nfile = \"p.csv\"\n[march]\n";
    EXPECT_EQ(with_points(scene(text), 1).puffs.size(), 2u) << "single scattering: any colour";
    try {
        with_points(scene(text + "scattering = \"multiple\"\n"), 1);
        ADD_FAILURE() << "no error";
    } catch (const SceneError &e) {
        EXPECT_NE(e.message().find("point 2: its colour [0.9, 1.3, 0.9] exceeds kappa = 1"), std::string::npos)
            << e.what();
        EXPECT_NE(e.source().find("p.csv"), std::string::npos) << e.what();
    }
}

TEST_F(PointsFileTest, ReadsColumnsAndReportsTheIgnoredOnes) {
    write("p.csv", "x,y,z,density,octaves,seed,vx,softness,thickness,amplitude,frequency\n"
                   "1,2,3,4,5,6,0.5,0.2,0.7,0.4,2.1\n"
                   "1,2,3,,,,,,,,\n");
    Points e;
    e.path = (dir_ / "p.csv").string();
    e.puff.density = 2;
    e.seed_offset = 100;
    e.translate = V3d(10, 0, 0);
    const PointsFile f = read_points(e, 1);
    ASSERT_EQ(f.puffs.size(), 2u);
    EXPECT_EQ(f.ignored, std::vector<std::string>{"vx"});
    const Puff &p = f.puffs[0];
    EXPECT_EQ(p.center, V3d(11, 2, 3));
    EXPECT_EQ(p.density, 4);
    EXPECT_EQ(p.octaves, 5);
    EXPECT_EQ(p.seed, 6u);
    EXPECT_EQ(p.softness, 0.2);
    EXPECT_EQ(p.thickness, 0.7);
    EXPECT_EQ(p.amplitude, 0.4);
    EXPECT_EQ(p.frequency, 2.1);
    // Empty cells take the entry's values; the seed is the point's index plus the offset.
    const Puff &q = f.puffs[1];
    EXPECT_EQ(q.density, 2);
    EXPECT_EQ(q.octaves, Puff().octaves);
    EXPECT_EQ(q.seed, 102u);
    EXPECT_EQ(f.ws_min, V3d(11, 2, 3));
}

TEST_F(PointsFileTest, Format5ReadsTemperatureAndAnisotropyColumns) {
    write("t.csv", "x,y,z,temperature,anisotropy\n"
                   "0,0,0,3000,0.6\n"
                   "1,0,0,,\n");
    Points e;
    e.path = (dir_ / "t.csv").string();
    e.format = kLooksFormat;
    PointsFile f = read_points(e, 1);
    ASSERT_EQ(f.puffs.size(), 2u);
    EXPECT_TRUE(f.ignored.empty());
    // Without a temperature on the entry a point burns evenly at its own.
    EXPECT_TRUE(f.puffs[0].blackbody);
    EXPECT_EQ(f.puffs[0].temperature_core, 3000);
    EXPECT_EQ(f.puffs[0].temperature_edge, 3000);
    EXPECT_EQ(f.puffs[0].anisotropy, 0.6);
    EXPECT_FALSE(f.puffs[1].blackbody) << "an empty cell: the entry's (none)";
    // With one, the point's temperature is its core's and the entry keeps the edge's.
    e.puff.blackbody = true;
    e.puff.temperature_edge = 800;
    e.puff.temperature_core = 1500;
    f = read_points(e, 1);
    EXPECT_EQ(f.puffs[0].temperature_edge, 800);
    EXPECT_EQ(f.puffs[0].temperature_core, 3000);
    EXPECT_EQ(f.puffs[1].temperature_core, 1500);
    // Format 4 has neither column: both are ignored, and named.
    e.format = kPointsFormat;
    f = read_points(e, 1);
    EXPECT_EQ(f.ignored, (std::vector<std::string>{"temperature", "anisotropy"}));
    EXPECT_EQ(f.puffs[0].anisotropy, 0);
    // Out of range, with the file, line and column.
    write("bad.csv", "x,y,z,anisotropy\n0,0,0,1\n");
    e.path = (dir_ / "bad.csv").string();
    e.format = kLooksFormat;
    try {
        read_points(e, 1);
        ADD_FAILURE() << "no error";
    } catch (const SceneError &err) {
        EXPECT_EQ(err.line(), 2u);
        EXPECT_EQ(err.column(), 7u);
        EXPECT_NE(err.message().find("anisotropy must be in (-1, 1)"), std::string::npos) << err.what();
    }
}

TEST_F(PointsFileTest, FrameNumberFillsTheHashRun) {
    write("burst.0007.csv", "x,y,z\n0,0,0\n1,1,1\n");
    write("burst.0008.csv", "x,y,z\n0,0,0\n");
    Scene s = scene("format = 4\n[animation]\nstart = 7\nend = 8\n[[points]]\nfile = \"burst.####.csv\"\n");
    EXPECT_EQ(scene_at_frame(s, 7).puffs.size(), 2u);
    EXPECT_EQ(scene_at_frame(s, 8).puffs.size(), 1u);
    try {
        scene_at_frame(s, 9);
        FAIL() << "frame 9 has no file";
    } catch (const SceneError &e) {
        EXPECT_NE(std::string(e.what()).find("burst.0009.csv"), std::string::npos) << e.what();
        EXPECT_NE(std::string(e.what()).find("no such file"), std::string::npos) << e.what();
    }
}

TEST_F(PointsFileTest, BadFilesNameTheLineAndColumn) {
    struct Case {
        std::string csv;
        uint32_t line, column;
        std::string says;
    };
    const std::vector<Case> cases = {
        {"x,y\n1,2\n", 1, 1, "no column 'z'"},
        {"x,y,z\n1,2,3\n1,2\n", 3, 4, "expected 3 fields"},
        {"x,y,z\n1,2,3,4\n", 2, 7, "expected 3 fields"},
        {"x,y,z\n1,abc,3\n", 2, 3, "expected a number, got 'abc'"},
        {"x,y,z\n1,2,inf\n", 2, 5, "finite"},
        {"x,y,z\n1,2,nan\n", 2, 5, "finite"},
        {"x,y,z,radius\n1,2,3,-1\n", 2, 7, "radius must be > 0"},
        {"x,y,z,octaves\n1,2,3,2.5\n", 2, 7, "expected an integer"},
        {"x,y,z,octaves\n1,2,3,17\n", 2, 7, "octaves must be an integer in [0, 16]"},
        {"x,y,z,seed\n1,2,3,-1\n", 2, 7, "seed must be"},
        {"x,y,z,x\n1,2,3,4\n", 1, 7, "appears twice"},
        {"x,y,z,r,g\n1,2,3,1,1\n", 1, 1, "r, g, b"},
        {"x,y,z,r,g,b\n1,2,3,1,,1\n", 2, 7, "r, g, b"},
        {"x,y,z\n1,,3\n", 2, 3, "needs its position"},
        {"", 0, 0, "empty points file"},
        {"# only a comment\n\n", 0, 0, "empty points file"},
    };
    for (const Case &c : cases) {
        const SceneError e = csv_error(c.csv);
        EXPECT_EQ(e.line(), c.line) << c.csv << e.what();
        EXPECT_EQ(e.column(), c.column) << c.csv << e.what();
        EXPECT_NE(e.message().find(c.says), std::string::npos) << c.csv << " -> " << e.what();
        EXPECT_NE(e.source().find("bad.csv"), std::string::npos) << e.what();
    }
}

TEST_F(PointsFileTest, HeaderWithoutRowsIsNoPuffs) {
    // A particle cache's first frames may hold no particles yet.
    write("none.csv", "x,y,z\n");
    EXPECT_TRUE(with_points(scene("format = 4\n[[points]]\nfile = \"none.csv\"\n"), 1).puffs.empty());
}

TEST_F(PointsFileTest, ScenesNeedFormat4AndAFile) {
    write("p.csv", "x,y,z\n0,0,0\n");
    try {
        scene("format = 3\n[[points]]\nfile = \"p.csv\"\n");
        FAIL();
    } catch (const SceneError &e) {
        EXPECT_EQ(e.line(), 2u);
        EXPECT_NE(e.message().find("format = 4"), std::string::npos) << e.what();
    }
    try {
        scene("format = 4\n[[points]]\ncenter = [0, 0, 0]\nfile = \"p.csv\"\n");
        FAIL();
    } catch (const SceneError &e) {
        EXPECT_EQ(e.line(), 3u);
        EXPECT_NE(e.message().find("unknown key 'center'"), std::string::npos) << e.what();
    }
    EXPECT_THROW(with_points(scene("format = 4\n[[points]]\nfile = \"missing.csv\"\n"), 1), SceneError);
    EXPECT_THROW(with_points(scene("format = 4\n[[points]]\nfile = \"p.txt\"\n"), 1), SceneError);
}

TEST_F(PointsFileTest, OverridesReachPointsEntries) {
    write("p.csv", "x,y,z\n0,0,0\n");
    const fs::path p = write("scene.toml", "format = 4\n[[points]]\nfile = \"p.csv\"\n");
    const Scene s = load_scene(p, {"points.1.radius=0.25", "points.1.scale=2"});
    ASSERT_EQ(s.points.size(), 1u);
    EXPECT_EQ(with_points(s, 1).puffs.at(0).radius, 0.5);
    // The resolved scene keeps its [[points]] entry as written, and reads back the same.
    const Scene back = parse_scene(to_toml(s), "back.toml", {}, dir_);
    ASSERT_EQ(back.points.size(), 1u);
    EXPECT_EQ(back.points[0].puff.radius, 0.25);
    EXPECT_EQ(back.points[0].scale, 2);
}

TEST_F(PointsFileTest, ReadsOpenVdbPointsWithHoudiniNames) {
    initialize_openvdb();
    using namespace openvdb;
    const std::vector<Vec3f> positions = {{0, 0, 0}, {1.5f, -0.25f, 2}, {-3, 4, 0.5f}};
    const math::Transform::Ptr xform = math::Transform::createLinearTransform(0.5);
    const auto index = tools::createPointIndexGrid<tools::PointIndexGrid>(points::PointAttributeVector<Vec3f>(positions), *xform);
    points::PointDataGrid::Ptr grid = points::createPointDataGrid<points::NullCodec, points::PointDataGrid>(
        *index, points::PointAttributeVector<Vec3f>(positions), *xform);
    points::appendAttribute<float>(grid->tree(), "pscale");
    points::appendAttribute<Vec3f>(grid->tree(), "Cd");
    points::appendAttribute<int64_t>(grid->tree(), "id");
    points::appendAttribute<float>(grid->tree(), "v");
    const std::vector<float> radii = {0.5f, 0.25f, 2.0f};
    const std::vector<Vec3f> colours = {{1, 0, 0}, {0, 1, 0}, {0, 0, 1}};
    const std::vector<int64_t> ids = {7, 8, 9};
    points::populateAttribute(grid->tree(), index->tree(), "pscale", points::PointAttributeVector<float>(radii));
    points::populateAttribute(grid->tree(), index->tree(), "Cd", points::PointAttributeVector<Vec3f>(colours));
    points::populateAttribute(grid->tree(), index->tree(), "id", points::PointAttributeVector<int64_t>(ids));
    grid->setName("points");
    io::File((dir_ / "p.vdb").string()).write({grid});

    Points e;
    e.path = (dir_ / "p.vdb").string();
    e.scale = 2;
    const PointsFile f = read_points(e, 1);
    ASSERT_EQ(f.puffs.size(), 3u);
    EXPECT_EQ(f.ignored, std::vector<std::string>{"v"});
    // Points come in the grid's leaf order: match each by its id.
    for (const Puff &p : f.puffs) {
        const size_t i = p.seed - 7;
        ASSERT_LT(i, 3u);
        EXPECT_NEAR((p.center - 2.0 * V3d(positions[i].x(), positions[i].y(), positions[i].z())).length(), 0, 1e-5);
        EXPECT_EQ(p.radius, 2.0 * radii[i]);
        EXPECT_EQ(p.color, Rgb(colours[i].x(), colours[i].y(), colours[i].z()));
    }

    // A VDB file of other grids is named as such.
    FloatGrid::Ptr density = FloatGrid::create();
    density->setName("density");
    io::File((dir_ / "fog.vdb").string()).write({density});
    e.path = (dir_ / "fog.vdb").string();
    try {
        read_points(e, 1);
        FAIL();
    } catch (const SceneError &ex) {
        EXPECT_NE(ex.message().find("no PointDataGrid"), std::string::npos) << ex.what();
        EXPECT_NE(ex.message().find("density"), std::string::npos) << ex.what();
    }
}

TEST_F(PointsFileTest, OpenVdbAttributesOfAnotherTypeAreNamed) {
    // fuzz_points_vdb: a damaged or unexpected file failed inside OpenVDB (an exception that was
    // no SceneError: "LookupError: Attribute Out Of Range").
    initialize_openvdb();
    using namespace openvdb;
    const std::vector<Vec3f> positions = {{0, 0, 0}, {1, 2, 3}};
    const math::Transform::Ptr xform = math::Transform::createLinearTransform(0.5);
    const auto index = tools::createPointIndexGrid<tools::PointIndexGrid>(points::PointAttributeVector<Vec3f>(positions), *xform);
    points::PointDataGrid::Ptr grid = points::createPointDataGrid<points::NullCodec, points::PointDataGrid>(
        *index, points::PointAttributeVector<Vec3f>(positions), *xform);
    points::appendAttribute<double>(grid->tree(), "pscale");
    io::File((dir_ / "typed.vdb").string()).write({grid});
    Points e;
    e.path = (dir_ / "typed.vdb").string();
    try {
        read_points(e, 1);
        FAIL();
    } catch (const SceneError &ex) {
        EXPECT_EQ(ex.message(), "attribute 'pscale': expected floats, got double") << ex.what();
    }
}

} // namespace
} // namespace pyroclast
