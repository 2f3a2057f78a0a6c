#include "pyroclast/pipeline.h"

#include "pyroclast/animation.h"
#include "pyroclast/scene_file.h"
#include "pyroclast/test_dir.h"

#include <gtest/gtest.h>

#include <fstream>
#include <sstream>

namespace pyroclast {
namespace {

namespace fs = std::filesystem;

// Three frames of a small puff that grows: every frame differs from the others.
const char *kAnimated = R"(
format = 3
[animation]
start = 1
end = 3
fps = 24
[image]
width = 20
height = 12
background = [0.1, 0.2, 0.3]
[camera]
position = [0, 0, 5]
look_at = [0, 0, 0]
[march]
step = 0.05
[[light]]
position = [3, 4, 3]
[[puff]]
center = [0, 0, 0]
radius = { keys = [[1, 0.6], [3, 1.2]] }
)";

fs::path fresh_dir(const std::string &name) {
    const fs::path dir = test_dir() / name;
    fs::remove_all(dir);
    fs::create_directories(dir);
    return dir;
}

std::string bytes_of(const fs::path &p) {
    std::ifstream in(p, std::ios::binary);
    std::ostringstream os;
    os << in.rdbuf();
    return os.str();
}

std::string metadata(const ImageFile &f, const std::string &name) {
    for (const auto &[k, v] : f.metadata)
        if (k == name)
            return v;
    return "";
}

Scene animated() { return parse_scene(kAnimated, "animated.toml"); }

TEST(Pipeline, ASequenceFrameIsTheRenderOfThatFrame) {
    const fs::path dir = fresh_dir("sequence");
    const Scene scene = animated();
    RenderJob job;
    job.output = dir / "f.##.exr";
    job.frames = {1, 2, 3};
    const JobReport report = render_job(scene, job);
    ASSERT_EQ(report.rendered, 3);
    for (int f : {1, 2, 3}) {
        const ImageFile file = read_image(dir / frame_path("f.##.exr", f));
        // EXR stores the renderer's floats as they are: the file is the frame's render, exactly.
        EXPECT_EQ(file.image.data(), render(scene_at_frame(scene, f)).data()) << "frame " << f;
        EXPECT_EQ(metadata(file, "pyroclast:frame"), std::to_string(f));
        EXPECT_EQ(metadata(file, "pyroclast:scene"), to_toml(scene)) << "the scene as read, keyframes as keys";
    }
    // A single render is the sequence's first frame, byte for byte (metadata included).
    RenderJob single;
    single.output = dir / "single.exr";
    render_job(scene, single);
    EXPECT_EQ(bytes_of(single.output), bytes_of(dir / "f.01.exr"));
}

TEST(Pipeline, SkipExistingLeavesFinishedFramesAndRendersTheRest) {
    const fs::path dir = fresh_dir("skip");
    const Scene scene = animated();
    RenderJob job;
    job.output = dir / "f.#.png";
    job.frames = {1, 2};
    render_job(scene, job);
    std::ofstream(dir / "f.1.png") << "a frame another machine wrote";
    job.frames = {1, 2, 3};
    job.skip_existing = true;
    const JobReport report = render_job(scene, job);
    EXPECT_EQ(report.skipped, 2);
    EXPECT_EQ(report.rendered, 1);
    ASSERT_EQ(report.frames.size(), 3u);
    EXPECT_EQ(report.frames[0].status, FrameReport::Status::Skipped);
    EXPECT_EQ(report.frames[2].status, FrameReport::Status::Rendered);
    EXPECT_EQ(bytes_of(dir / "f.1.png"), "a frame another machine wrote");
    EXPECT_TRUE(fs::exists(dir / "f.3.png"));
}

TEST(Pipeline, FramesOutsideTheRangeAreLeftOutWithOneWarning) {
    const fs::path dir = fresh_dir("range");
    RenderJob job;
    job.output = dir / "f.####.png";
    job.frames = {0, 2, 9, 10};
    std::vector<std::string> warnings;
    JobCallbacks cb;
    cb.warning = [&](const std::string &w) { warnings.push_back(w); };
    const JobReport report = render_job(animated(), job, cb);
    ASSERT_EQ(report.frames.size(), 1u);
    EXPECT_EQ(report.frames[0].frame, 2);
    ASSERT_EQ(std::count_if(warnings.begin(), warnings.end(),
                            [](const std::string &w) { return w.find("outside the scene's range 1-3") != w.npos; }),
              1);
    EXPECT_FALSE(fs::exists(dir / "f.0009.png"));
}

TEST(Pipeline, CallbacksSeeEachFrameStartAndEnd) {
    const fs::path dir = fresh_dir("callbacks");
    RenderJob job;
    job.output = dir / "f.#.exr";
    job.frames = {3, 1};
    std::vector<std::pair<int, FrameReport::Status>> events;
    JobCallbacks cb;
    int progress_calls = 0;
    cb.frame = [&](const FrameReport &r) { events.emplace_back(r.frame, r.status); };
    cb.progress = [&](const RenderProgress &) { ++progress_calls; };
    render_job(animated(), job, cb);
    using S = FrameReport::Status;
    const std::vector<std::pair<int, S>> expected = {{3, S::Started}, {3, S::Rendered}, {1, S::Started}, {1, S::Rendered}};
    EXPECT_EQ(events, expected) << "in the order asked for";
    EXPECT_GT(progress_calls, 0);
}

TEST(Pipeline, ACancelledJobWritesNothing) {
    const fs::path dir = fresh_dir("cancel");
    RenderJob job;
    job.output = dir / "f.#.png";
    job.frames = {1, 2};
    job.stats = dir / "stats.json";
    std::atomic<bool> cancel{true};
    JobCallbacks cb;
    cb.cancel = &cancel;
    const JobReport report = render_job(animated(), job, cb);
    EXPECT_TRUE(report.cancelled);
    EXPECT_EQ(report.rendered, 0);
    EXPECT_TRUE(fs::is_empty(dir)) << "no image, no summary, no temporary";
}

TEST(Pipeline, OutputsAreCheckedBeforeAnyWork) {
    const fs::path dir = fresh_dir("checks");
    auto refused = [&](RenderJob job, const std::string &words) {
        try {
            check_render_job(job);
            ADD_FAILURE() << job.output << ": accepted, expected an error saying " << words;
        } catch (const OutputError &e) {
            EXPECT_NE(std::string(e.what()).find(words), std::string::npos) << e.what();
        }
    };
    RenderJob job;
    job.output = dir;
    refused(job, "is a folder");
    job.output = dir / "a.tiff";
    refused(job, "expected .png, .bmp, .exr");
    job.output = dir / "missing" / "a.png";
    refused(job, "does not exist");
    job.output = dir / "a.exr";
    job.straight_alpha = true;
    refused(job, "straight alpha is for .png");
    job.straight_alpha = false;
    job.output = dir / "a.png";
    job.aovs.depth = true;
    refused(job, "need an .exr");
    job.aovs.depth = false;
    job.frames = {1, 2};
    refused(job, "need a # run");
    job.frames = std::vector<int>{};
    refused(job, "empty frame list");
    job.frames.reset();
    job.output = dir / "a.###.png";
    refused(job, "needs --frames");
    EXPECT_TRUE(fs::is_empty(dir));
}

TEST(Pipeline, TheSummaryCountsTheFrames) {
    const fs::path dir = fresh_dir("summary");
    RenderJob job;
    job.output = dir / "f.#.png";
    job.frames = {1, 2};
    job.stats = dir / "stats.json";
    job.scene_name = "animated.toml";
    render_job(animated(), job);
    const std::string json = bytes_of(job.stats);
    EXPECT_NE(json.find("\"frames_rendered\" : 2"), std::string::npos) << json;
    EXPECT_NE(json.find("\"frames_skipped\" : 0"), std::string::npos);
    EXPECT_NE(json.find("\"scene\" : \"animated.toml\""), std::string::npos);
}

TEST(Pipeline, AFlipbookTileIsTheFramesRenderAtTheTileSize) {
    const fs::path dir = fresh_dir("flipbook");
    const Scene scene = animated();
    FlipbookJob job;
    job.output = dir / "sheet.exr";
    job.tile_width = 10;
    job.tile_height = 6;
    const FlipbookReport report = render_flipbook(scene, job);
    EXPECT_EQ(report.frames, 3);
    EXPECT_EQ(report.columns, 2) << "near-square: ceil(sqrt(3)) columns";
    EXPECT_EQ(report.rows, 2);
    const ImageFile sheet = read_image(job.output);
    ASSERT_EQ(sheet.image.width(), 20);
    ASSERT_EQ(sheet.image.height(), 12);
    Scene small = scene;
    small.image.width = 10;
    small.image.height = 6;
    for (int n = 0; n < 3; ++n) {
        const Image tile = render(scene_at_frame(small, n + 1));
        const int x0 = (n % 2) * 10, y0 = (n / 2) * 6;
        for (int y = 0; y < 6; ++y)
            for (int x = 0; x < 10; ++x)
                for (int c = 0; c < 4; ++c)
                    ASSERT_EQ(sheet.image.pixel(x0 + x, y0 + y)[c], tile.pixel(x, y)[c]) << "tile " << n;
    }
    const std::string layout = bytes_of(dir / "sheet.json");
    EXPECT_NE(layout.find("\"columns\" : 2"), std::string::npos) << layout;
    EXPECT_NE(layout.find("\"alpha\" : \"premultiplied\""), std::string::npos);
    EXPECT_NE(layout.find("\"fps\" : 24"), std::string::npos);
}

TEST(Pipeline, AFlipbookOfEveryOtherFramePlaysAtHalfTheRate) {
    const fs::path dir = fresh_dir("flipbook_fps");
    FlipbookJob job;
    job.output = dir / "sheet.png";
    job.frames = {1, 3};
    job.tile_width = job.tile_height = 4;
    EXPECT_DOUBLE_EQ(render_flipbook(animated(), job).fps, 12.0);
    FlipbookJob bmp = job;
    bmp.output = dir / "sheet.bmp";
    EXPECT_THROW(check_flipbook_job(bmp), OutputError) << "a sprite sheet needs alpha";
    job.columns = 1;
    job.rows = 1;
    EXPECT_THROW(render_flipbook(animated(), job), OutputError) << "2 frames in 1 cell";
}

TEST(Pipeline, MetadataNamesTheFrameFromFormat3On) {
    Scene still = animated();
    still.format = 1;
    const ImageWriteOptions o = image_write_options(still, 7);
    for (const auto &[k, v] : o.metadata)
        EXPECT_NE(k, "pyroclast:frame") << "a format 1 scene has no frames";
    const ImageWriteOptions a = image_write_options(animated(), 7);
    EXPECT_NE(std::find(a.metadata.begin(), a.metadata.end(), std::pair<std::string, std::string>("pyroclast:frame", "7")),
              a.metadata.end());
}

} // namespace
} // namespace pyroclast
