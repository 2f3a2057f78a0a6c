#include "pyroclast/bake.h"

#include "pyroclast/error.h"
#include "pyroclast/medium.h"
#include "pyroclast/render.h"
#include "pyroclast/scene_file.h"
#include "pyroclast/test_images.h"
#include "pyroclast/test_dir.h"

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>

namespace pyroclast {
namespace {

namespace fs = std::filesystem;

fs::path temp(const std::string &name) { return test_dir() / name; }

// The image, camera and step that the puff and its bakes are seen with: emissive, Δs = 0.01.
const std::string kView = R"(
        format = 2
        [image]
        width = 64
        height = 64
        [camera]
        position = [0, 0, 5]
        look_at = [0, 0, 0]
        fov = 35
        [march]
        step = 0.01
)";

// One default puff of radius 1 in front of the camera.
Scene puff_scene() {
    return parse_scene(kView + R"(
        [[puff]]
        center = [0.1, -0.05, 0.02]
        color = [1, 0.5, 0.25]
    )",
                       "puff.toml");
}

// The same view of a [[volume]] (its `file` on line 13) with `extra` keys.
Scene volume_scene(const fs::path &vdb, const std::string &extra = "") {
    return parse_scene(kView + "        [[volume]]\n        file = \"" + vdb.string() + "\"\n" + extra, "volume.toml");
}

// Mean over pixels and channels of |a − b|.
double mean_abs_difference(const Image &a, const Image &b) {
    double sum = 0;
    for (int y = 0; y < a.height(); ++y)
        for (int x = 0; x < a.width(); ++x)
            for (int c = 0; c < 4; ++c)
                sum += std::abs(double(a.pixel(x, y)[c]) - double(b.pixel(x, y)[c]));
    return sum / (4.0 * a.width() * a.height());
}

TEST(Bake, DenseGridHoldsTheDensityAtVoxelCentres) {
    const Scene s = puff_scene();
    BakeOptions o;
    o.voxel_size = 0.05;
    const DenseGrid g = bake_dense(s, o);
    ASSERT_GT(g.nx * g.ny * g.nz, 0);
    const Medium medium(s);
    double max_rho = 0;
    for (int k = 0; k < g.nz; k += 3)
        for (int j = 0; j < g.ny; j += 3)
            for (int i = 0; i < g.nx; i += 3) {
                const V3d ws_p = V3d(g.index[0] + i, g.index[1] + j, g.index[2] + k) * g.voxel_size;
                const size_t at = (size_t(k) * g.ny + j) * g.nx + i;
                const MediumSample m = medium.sample(ws_p);
                // The same density function at the same point: the same float.
                EXPECT_EQ(g.density[at], m.rho);
                if (m.rho > 0) {
                    EXPECT_FLOAT_EQ(g.color[3 * at + 1], 0.5f);
                }
                max_rho = std::max(max_rho, double(g.density[at]));
            }
    EXPECT_EQ(max_rho, 8.0) << "the saturated core holds `density`";
}

TEST(Bake, VdbRenderConvergesToTheProceduralRenderAsVoxelsShrink) {
    const Scene s = puff_scene();
    const Image procedural = render(s);
    double error[2];
    const double h[2] = {0.02, 0.01};
    for (int i = 0; i < 2; ++i) {
        const fs::path vdb = temp("converge_" + std::to_string(i) + ".vdb");
        BakeOptions o;
        o.voxel_size = h[i];
        const BakeStats stats = bake_vdb(s, to_toml(s), vdb, o);
        EXPECT_GT(stats.active_voxels, 0u);
        EXPECT_EQ(stats.voxel_size, h[i]);
        error[i] = mean_abs_difference(procedural, render(volume_scene(vdb, "color = \"color\"\n")));
    }
    // Trilinear reconstruction of voxel-centre samples errs by O(h²·ρ''), larger where the
    // soft edge (about 0.07 world units wide here) is resolved by few voxels. Measured: mean
    // error 0.78% of the brightest value (1) at h = 0.02, 0.23% at h = 0.01 (3.4× less).
    EXPECT_LT(error[1], 0.005);
    EXPECT_GT(error[0] / error[1], 2.5) << error[0] << " " << error[1];
}

TEST(Bake, EmptyLeavesOfAVolumeAreSkipped) {
    // Two small puffs 3 apart on the x axis, baked, seen end-on: every camera ray crosses the
    // grid's whole 3.8-unit box, but only its stretches through active leaves are sampled.
    const Scene s = parse_scene(R"(
        format = 2
        [image]
        width = 8
        height = 8
        [camera]
        position = [-5, 0, 0]
        look_at = [0, 0, 0]
        fov = 3
        [march]
        step = 0.01
        [[puff]]
        center = [-1.5, 0, 0]
        radius = 0.2
        [[puff]]
        center = [1.5, 0, 0]
        radius = 0.2
    )",
                                "two.toml");
    const fs::path vdb = temp("two.vdb");
    BakeOptions o;
    o.voxel_size = 0.02;
    bake_vdb(s, to_toml(s), vdb, o);
    Scene v = s;
    v.puffs.clear();
    v.volumes = volume_scene(vdb).volumes;
    RenderStats stats;
    render(v, {}, &stats);
    const double per_ray = double(stats.samples.camera_samples) / double(stats.camera_rays);
    // The box: 3.8 units, 380 samples a ray; the two puffs' leaves, padded: under 150.
    std::printf("volume camera samples per ray: %.0f\n", per_ray);
    EXPECT_GT(per_ray, 20);
    EXPECT_LT(per_ray, 150);
}

TEST(Bake, LitVolumeWithTheLightCacheIsWithinOnePercentOfExact) {
    // The light cache covers volumes too (one frustum per light around each grid's box, rays a
    // voxel apart); the format holds "cached" within 1% of the brightest "exact" value.
    const Scene s = puff_scene();
    const fs::path vdb = temp("lit.vdb");
    BakeOptions o;
    o.voxel_size = 0.02;
    bake_vdb(s, to_toml(s), vdb, o);
    Scene lit = volume_scene(vdb, "color = \"color\"\n[[light]]\nposition = [3, 4, 3]\n");
    const Image cached = render(lit);
    lit.march.shadows = Shadows::Exact;
    const Image exact = render(lit);
    const ImageDifference d = image_difference(exact, cached);
    std::printf("volume, cached vs exact: max diff %.2f%% of the brightest\n", 100 * d.relative());
    EXPECT_GT(d.brightest, 0.0);
    EXPECT_LT(d.relative(), 0.01);
}

TEST(Bake, VolumePlacementTranslatesAndScales) {
    const Scene s = puff_scene();
    const fs::path vdb = temp("place.vdb");
    BakeOptions o;
    o.voxel_size = 0.04;
    bake_vdb(s, to_toml(s), vdb, o);
    const Medium plain(volume_scene(vdb));
    const Scene moved = volume_scene(vdb, "translate = [1, 2, 3]\nscale = 2\n");
    const Medium placed(moved);
    for (const V3d &p : {V3d(0.1, -0.05, 0.02), V3d(0.5, 0.2, -0.3), V3d(-0.9, 0.4, 0.1)})
        EXPECT_FLOAT_EQ(placed.sample(2.0 * p + V3d(1, 2, 3)).rho, plain.sample(p).rho);
}

TEST(Bake, BadVolumeFilesAreSceneErrorsAtTheFileKey) {
    const Scene s = puff_scene();
    const fs::path vdb = temp("errors.vdb");
    BakeOptions o;
    o.voxel_size = 0.08;
    bake_vdb(s, to_toml(s), vdb, o);
    auto message = [](const Scene &scene) {
        try {
            const Medium m(scene);
        } catch (const SceneError &e) {
            EXPECT_EQ(e.source(), "volume.toml");
            EXPECT_EQ(e.line(), 13u) << "the line of `file = ...`";
            return e.message();
        }
        return std::string("no error");
    };
    EXPECT_NE(message(volume_scene(temp("missing.vdb"))).find("no such file"), std::string::npos);
    const std::string no_grid = message(volume_scene(vdb, "grid = \"densty\"\n"));
    EXPECT_NE(no_grid.find("no grid 'densty'"), std::string::npos) << no_grid;
    EXPECT_NE(no_grid.find("its grids: "), std::string::npos) << no_grid;
    const std::string wrong_type = message(volume_scene(vdb, "grid = \"color\"\n"));
    EXPECT_NE(wrong_type.find("must be a float grid"), std::string::npos) << wrong_type;
    const std::string not_vdb = [&] {
        const fs::path junk = temp("junk.vdb");
        std::ofstream(junk) << "not a VDB file";
        return message(volume_scene(junk));
    }();
    EXPECT_NE(not_vdb.find("cannot read VDB file"), std::string::npos) << not_vdb;
}

TEST(Bake, VolumeNeedsFormatTwo) {
    try {
        parse_scene("[[volume]]\nfile = \"a.vdb\"\n", "v1.toml");
        FAIL() << "format 1 accepted a [[volume]]";
    } catch (const SceneError &e) {
        EXPECT_EQ(e.line(), 1u);
        EXPECT_NE(e.message().find("format = 2"), std::string::npos) << e.message();
    }
    EXPECT_THROW(parse_scene("format = 2\n[[volume]]\ngrid = \"density\"\n", "v2.toml"), SceneError)
        << "file is required";
}

TEST(Bake, RelativeVolumePathsAreFromTheSceneFolder) {
    const fs::path dir = temp("scene_dir");
    fs::create_directories(dir / "sub");
    std::ofstream(dir / "sub" / "s.toml") << "format = 2\n[[volume]]\nfile = \"../grids/a.vdb\"\n";
    const Scene s = load_scene(dir / "sub" / "s.toml");
    ASSERT_EQ(s.volumes.size(), 1u);
    EXPECT_EQ(fs::path(s.volumes[0].path), (dir / "grids" / "a.vdb").lexically_normal());
    EXPECT_EQ(s.volumes[0].file, "../grids/a.vdb") << "written back as the user wrote it";
}

} // namespace
} // namespace pyroclast
