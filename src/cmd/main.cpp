// pyroclast: the command-line program (render, flipbook, bake, check, preview).
#include "progress.h"

#include "pyroclast/animation.h"
#include "pyroclast/bake.h"
#include "pyroclast/image_io.h"
#include "pyroclast/memory.h"
#include "pyroclast/points.h"
#include "pyroclast/preview.h"
#include "pyroclast/render.h"
#include "pyroclast/scene_file.h"
#include "pyroclast/scene_keys.h"
#include "pyroclast/scene_warnings.h"
#include "pyroclast/sky.h"

#include <CLI/CLI.hpp>
#include <toml++/toml.h>

#include <atomic>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <csignal>
#include <cstdlib>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <sstream>
#include <string_view>
#include <optional>
#include <set>
#include <thread>
#include <tuple>

#include <fcntl.h>
#include <sys/types.h>
#include <unistd.h>

namespace fs = std::filesystem;
using namespace pyroclast;

namespace {

// Exit statuses, as the README documents them.
constexpr int kExitOk = 0;
constexpr int kExitFailure = 1;
constexpr int kExitUsage = 2; // bad option, bad scene, unknown output extension

std::atomic<bool> g_interrupted{false};
std::atomic<int> g_signal{0}; // the first SIGINT or SIGTERM

extern "C" void on_interrupt(int sig) {
    int none = 0;
    g_signal.compare_exchange_strong(none, sig);
    g_interrupted = true;
    // A second Ctrl-C stops at once (no file is open for writing while rendering).
    std::signal(SIGINT, SIG_DFL);
    std::signal(SIGTERM, SIG_DFL);
}

// The exit status after a signal, as a shell reports a process it ended: 128 + its number
// (130 for SIGINT, 143 for SIGTERM).
// Most worker threads an option may ask for.
constexpr int kMaxThreads = 4096;

int interrupted_exit() { return 128 + (g_signal ? g_signal.load() : SIGINT); }

// How long the work may take to notice a signal before the process ends anyway. Pyroclast's own
// loops stop within tens of milliseconds; a library call cannot be asked to (OpenVDB reading a
// damaged file can loop for minutes, see fuzz/README.md), and a farm's SIGKILL comes later.
constexpr auto kStopGrace = std::chrono::milliseconds(500);

// Ends the process kStopGrace after the first signal if the work has not returned by then.
void start_stop_watchdog() {
    std::thread([] {
        while (!g_interrupted.load(std::memory_order_relaxed))
            std::this_thread::sleep_for(std::chrono::milliseconds(20));
        std::this_thread::sleep_for(kStopGrace);
        std::fprintf(stderr, "pyroclast: interrupted inside a library call that cannot be stopped; ending now\n");
        std::_Exit(interrupted_exit());
    }).detach();
}

// Prints a warning once per process (a sequence's frames mostly share theirs).
void warn(const std::string &message) {
    static std::set<std::string> said;
    if (said.insert(message).second)
        std::fprintf(stderr, "pyroclast: warning: %s\n", message.c_str());
}

struct UsageError : std::runtime_error {
    using std::runtime_error::runtime_error;
};

// The output path must name a known format, not be a folder, and lie in a folder that exists
// and takes a new file: checked before any work, by creating and removing the temporary that
// the write will use (what access() says is not what a read-only or full disk, or root, does).
void check_output(const fs::path &out, bool image) {
    std::error_code ec;
    if (fs::is_directory(out, ec))
        throw UsageError(out.string() + ": is a folder; name a file in it, as in " + (out / "render.exr").string());
    if (image && !image_format_for(out))
        throw UsageError(out.string() + ": unknown image extension '" + out.extension().string() + "' (expected " +
                         image_extensions() + ")");
    const fs::path dir = out.parent_path().empty() ? fs::path(".") : out.parent_path();
    if (!fs::is_directory(dir, ec))
        throw UsageError(out.string() + ": folder '" + dir.string() + "' does not exist");
    const fs::path probe = temporary_path_for(out);
    const int fd = ::open(probe.c_str(), O_WRONLY | O_CREAT | O_EXCL, 0644);
    if (fd < 0 && errno != EEXIST)
        throw UsageError(out.string() + ": cannot write in folder '" + dir.string() + "': " + std::strerror(errno));
    if (fd >= 0) {
        ::close(fd);
        ::unlink(probe.c_str());
    }
}

ImageWriteOptions write_options(const Scene &scene) {
    ImageWriteOptions o;
    o.background = to_color(scene.image.background);
    o.background_blend = scene.image.background_blend;
    // No timestamp: identical renders stay identical files.
    o.metadata = {{"Software", std::string("Pyroclast ") + PYROCLAST_VERSION},
                  {"pyroclast:version", PYROCLAST_VERSION},
                  {"pyroclast:scene", to_toml(scene)}};
    return o;
}

void write_text_atomically(const fs::path &path, const std::string &text) {
    const fs::path tmp = temporary_path_for(path);
    {
        std::ofstream out(tmp, std::ios::binary);
        out << text;
        if (!out.flush())
            throw std::runtime_error(path.string() + ": cannot write");
    }
    fs::rename(tmp, path);
}

struct CommonOptions {
    std::string scene;
    std::vector<std::string> overrides;
    bool quiet = false;
};

void add_common(CLI::App &cmd, CommonOptions &o) {
    cmd.add_option("scene", o.scene, "Scene file (TOML)")->required();
    cmd.add_option("--set", o.overrides,
                   "Override a scene key: TABLE.KEY=VALUE, or puff.N.KEY=VALUE, light.N.KEY=VALUE, volume.N.KEY=VALUE (N from 1); "
                   "the value as in TOML, a bare word as a string. Repeatable")
        ->take_all()
        ->allow_extra_args(false);
    cmd.add_flag("-q,--quiet", o.quiet, "No progress and no summary");
}

// An image this large would not fit in this machine's memory: a clear error now rather than
// an allocation failure, or the kernel's out-of-memory killer, later.
struct RenderFlags {
    bool alpha = false;
    std::vector<std::string> aovs;
    std::string frames; // a frame list; empty: the scene's first frame alone
    bool frames_given = false; // --frames was on the command line (an empty list is an error)
    bool skip_existing = false;
};

ImageAovs parse_aovs(const std::vector<std::string> &names, const fs::path &output) {
    ImageAovs aovs;
    for (const std::string &name : names) {
        if (name == "depth")
            aovs.depth = true;
        else if (name == "transmittance")
            aovs.transmittance = true;
        else
            throw UsageError("--aov: unknown layer '" + name + "' (expected depth, transmittance)");
    }
    if (!names.empty() && image_format_for(output) != ImageFormat::Exr)
        throw UsageError("--aov: extra layers need an .exr output, got '" + output.string() + "'");
    return aovs;
}

// Density samples per second of a render: camera, shadow, light- and sky-cache samples together.
double samples_per_second(const RenderStats &stats) {
    const double samples =
        double(stats.samples.camera_samples + stats.samples.shadow_samples + stats.light_cache_samples +
               stats.sky_cache_samples);
    return stats.seconds > 0 ? samples / stats.seconds : 0.0;
}

// One frame's render and write; false when interrupted (nothing written).
struct FrameResult {
    bool written = false;
    RenderStats stats;
};

// Renders `scene` under a progress bar labelled `label`; nullopt when interrupted.
std::optional<Image> render_with_bar(const Scene &scene, int threads, bool quiet, const std::string &label,
                                     RenderStats &stats) {
    cmd::ProgressBar bar(!quiet, label);
    RenderOptions options;
    options.threads = threads;
    options.cancel = &g_interrupted;
    options.progress = [&](const RenderProgress &p) { bar.update(p); };
    options.warning = warn;
    Image image = render(scene, options, &stats);
    bar.finish();
    if (stats.cancelled || g_interrupted)
        return std::nullopt;
    return image;
}

// "frame 7 (3/24)": the bar's label for the n-th (from 0) of `count` frames.
std::string frame_label(int frame, size_t n, size_t count) {
    return "frame " + std::to_string(frame) + " (" + std::to_string(n + 1) + "/" + std::to_string(count) + ")";
}

// Renders the frame's scene `scene` to `output`; the image's metadata describes `loaded`, the
// scene as read (keyframes as keys, [[points]] entries as written, not a [[puff]] per point:
// a particle cache would fill the header), as Python's write_image(scene=...) does.
FrameResult render_frame(const Scene &scene, const Scene &loaded, const std::string &output, int threads,
                         const ImageAovs &aovs, bool alpha, bool quiet, const std::string &label, int frame) {
    FrameResult result;
    const std::optional<Image> image = render_with_bar(scene, threads, quiet, label, result.stats);
    if (!image)
        return result;
    ImageWriteOptions write = write_options(loaded);
    if (scene.format >= kAnimationFormat)
        write.metadata.emplace_back("pyroclast:frame", std::to_string(frame));
    write.straight_alpha = alpha;
    write.aovs = aovs;
    write_image(output, *image, write);
    result.written = true;
    const RenderStats &stats = result.stats;
    if (!quiet) {
        std::string cache;
        if (stats.light_cache_bytes > 0) {
            std::string layout;
            for (const std::string &l : stats.light_cache_layout)
                layout += (layout.empty() ? "" : "/") + l;
            cache = ", light cache " + layout + " " + cmd::si(double(stats.light_cache_bytes)) + "B (" +
                    cmd::si(double(stats.light_cache_samples)) + " samples)";
        }
        if (stats.sky_cache_bytes > 0)
            cache += ", sky cache " + cmd::si(double(stats.sky_cache_bytes)) + "B (" +
                     cmd::si(double(stats.sky_cache_samples)) + " samples)";
        if (stats.scattering_walks > 0)
            cache += ", multiple scattering " + std::to_string(stats.scattering_grid[0]) + "x" +
                     std::to_string(stats.scattering_grid[1]) + "x" + std::to_string(stats.scattering_grid[2]) +
                     " grid (" + cmd::si(double(stats.scattering_walks)) + " walks, " +
                     cmd::si(double(stats.scattering_events)) + " collisions)";
        if (!cache.empty())
            cache += " in " + cmd::duration(stats.light_cache_seconds);
        std::fprintf(stderr, "%dx%d in %s: %s camera samples, %s shadow samples%s, %s samples/s -> %s\n",
                     scene.image.width, scene.image.height, cmd::duration(stats.seconds).c_str(),
                     cmd::si(double(stats.samples.camera_samples)).c_str(),
                     cmd::si(double(stats.samples.shadow_samples)).c_str(), cache.c_str(),
                     cmd::si(samples_per_second(stats)).c_str(),
                     output.c_str());
    }
    return result;
}

toml::table stats_table(const RenderStats &stats) {
    toml::array layout;
    for (const std::string &l : stats.light_cache_layout)
        layout.push_back(l);
    auto numbers = [](const std::vector<double> &v) {
        toml::array a;
        for (double x : v)
            a.push_back(x);
        return a;
    };
    return toml::table{
        {"light_cache_layout", std::move(layout)},
        {"light_cache_estimates", toml::table{{"per_puff", numbers(stats.light_cache_cost_per_puff)},
                                              {"shared", numbers(stats.light_cache_cost_shared)},
                                              {"exact", numbers(stats.light_cache_cost_exact)}}},
        {"seconds", stats.seconds},
        {"camera_rays", int64_t(stats.camera_rays)},
        {"camera_samples", int64_t(stats.samples.camera_samples)},
        {"shadow_samples", int64_t(stats.samples.shadow_samples)},
        {"light_cache_samples", int64_t(stats.light_cache_samples)},
        {"light_cache_bytes", int64_t(stats.light_cache_bytes)},
        {"light_cache_seconds", stats.light_cache_seconds},
        {"sky_cache_samples", int64_t(stats.sky_cache_samples)},
        {"sky_cache_bytes", int64_t(stats.sky_cache_bytes)},
        {"scattering_walks", int64_t(stats.scattering_walks)},
        {"scattering_events", int64_t(stats.scattering_events)},
        {"scattering_bytes", int64_t(stats.scattering_bytes)},
        {"samples_per_second", samples_per_second(stats)},
    };
}

// The frames a sequence asks for that the scene has; the others are skipped with a warning
// (farm managers sometimes pass a chunk's end past the range).
std::vector<int> frames_in_range(const Scene &scene, const std::vector<int> &asked, bool quiet) {
    std::vector<int> frames, outside;
    for (int f : asked)
        (f >= scene.animation.start && f <= scene.animation.end ? frames : outside).push_back(f);
    if (!outside.empty() && !quiet) {
        std::string list;
        for (size_t i = 0; i < outside.size() && i < 10; ++i)
            list += (i ? ", " : "") + std::to_string(outside[i]);
        if (outside.size() > 10)
            list += ", ...";
        std::fprintf(stderr, "pyroclast: warning: skipping %zu frame(s) outside the scene's range %d-%d: %s\n",
                     outside.size(), scene.animation.start, scene.animation.end, list.c_str());
    }
    return frames;
}

int run_render(const CommonOptions &common, const std::string &output, int threads, const std::string &stats_path,
               const RenderFlags &flags) {
    check_output(output, true);
    const ImageAovs aovs = parse_aovs(flags.aovs, output);
    if (flags.alpha && image_format_for(output) != ImageFormat::Png)
        throw UsageError("--alpha: straight alpha is for .png outputs (EXR always carries premultiplied alpha), got '" +
                         output + "'");
    if (!stats_path.empty())
        check_output(stats_path, false);
    if (flags.frames_given && flags.frames.empty())
        throw UsageError("--frames: empty frame list (expected frames like 1-48, 1-100:4 or 1,5,10-12)");
    if (!flags.frames_given && has_frame_field(output))
        throw UsageError(output + ": the # run is for a frame number, which needs --frames (as in --frames 1-24); "
                                  "without it name one file");
    const std::vector<int> asked = flags.frames.empty() ? std::vector<int>{} : parse_frames(flags.frames);
    if (asked.size() > 1 && !has_frame_field(output))
        throw UsageError("--frames: " + std::to_string(asked.size()) + " frames need a # run in the output name for "
                         "the frame number, as in out.####.exr; got '" + output + "'");
    const Scene scene = load_scene(common.scene, common.overrides);
    require_memory(render_memory(scene), "a render of " + std::to_string(scene.image.width) + "x" +
                                             std::to_string(scene.image.height), threads);
    const bool sequence = !flags.frames.empty();
    const std::vector<int> frames = sequence ? frames_in_range(scene, asked, common.quiet)
                                             : std::vector<int>{scene.animation.start};

    toml::array per_frame;
    RenderStats total;
    int failed = 0, skipped = 0, done = 0;
    const auto start = std::chrono::steady_clock::now();
    for (size_t n = 0; n < frames.size(); ++n) {
        const int frame = frames[n];
        const std::string path = sequence ? frame_path(output, frame) : output;
        if (flags.skip_existing) {
            remove_stale_temporaries(path);
            std::error_code ec;
            if (fs::exists(path, ec)) {
                ++skipped;
                if (!common.quiet)
                    std::fprintf(stderr, "frame %d: %s exists, skipped\n", frame, path.c_str());
                per_frame.push_back(toml::table{{"frame", frame}, {"output", path}, {"skipped", true}});
                continue;
            }
        }
        const std::string label = sequence ? frame_label(frame, n, frames.size()) : "render";
        FrameResult r;
        try {
            r = render_frame(scene_at_frame(scene, frame), scene, path, threads, aovs, flags.alpha, common.quiet, label,
                             frame);
        } catch (const SceneError &) {
            throw; // the scene is wrong for every frame
        } catch (const MemoryLimitError &) {
            throw; // and too large for every frame
        } catch (const std::exception &e) {
            if (!sequence)
                throw;
            ++failed;
            std::fprintf(stderr, "pyroclast: error: frame %d: %s\n", frame, e.what());
            continue;
        }
        if (!r.written) {
            std::fprintf(stderr, "pyroclast: interrupted; %s not written\n", path.c_str());
            return interrupted_exit();
        }
        ++done;
        total.seconds += r.stats.seconds;
        total.samples += r.stats.samples;
        total.camera_rays += r.stats.camera_rays;
        total.light_cache_samples += r.stats.light_cache_samples;
        total.light_cache_bytes = std::max(total.light_cache_bytes, r.stats.light_cache_bytes);
        total.light_cache_seconds += r.stats.light_cache_seconds;
        total.sky_cache_samples += r.stats.sky_cache_samples;
        total.sky_cache_bytes = std::max(total.sky_cache_bytes, r.stats.sky_cache_bytes);
        total.scattering_walks += r.stats.scattering_walks;
        total.scattering_events += r.stats.scattering_events;
        total.scattering_bytes = std::max(total.scattering_bytes, r.stats.scattering_bytes);
        std::copy(r.stats.scattering_grid, r.stats.scattering_grid + 3, total.scattering_grid);
        // The layout and estimates of the last frame rendered (a sequence's frames mostly agree).
        total.light_cache_layout = r.stats.light_cache_layout;
        total.light_cache_cost_per_puff = r.stats.light_cache_cost_per_puff;
        total.light_cache_cost_shared = r.stats.light_cache_cost_shared;
        total.light_cache_cost_exact = r.stats.light_cache_cost_exact;
        toml::table entry = stats_table(r.stats);
        entry.insert("frame", frame);
        entry.insert("output", path);
        per_frame.push_back(std::move(entry));
        if (sequence && !common.quiet && n + 1 < frames.size()) {
            const double elapsed = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
            const size_t left = frames.size() - n - 1;
            std::fprintf(stderr, "frames: %d of %zu done, %zu left, %s elapsed, about %s to go\n", done + skipped,
                         frames.size(), left, cmd::duration(elapsed).c_str(),
                         cmd::duration(elapsed / double(done) * double(left)).c_str());
        }
    }
    if (sequence && !common.quiet) {
        // The closing line, whatever the last frame did (rendered, skipped or failed).
        const double elapsed = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
        std::fprintf(stderr, "frames: %d rendered, %d skipped, %d failed of %zu in %s\n", done, skipped, failed,
                     frames.size(), cmd::duration(elapsed).c_str());
    }
    if (!stats_path.empty()) {
        toml::table summary = stats_table(total);
        summary.insert("version", PYROCLAST_VERSION);
        summary.insert("scene", common.scene);
        summary.insert("output", output);
        summary.insert("width", scene.image.width);
        summary.insert("height", scene.image.height);
        summary.insert("samples_per_pixel", scene.image.samples);
        summary.insert("threads", threads > 0 ? threads : int(std::thread::hardware_concurrency()));
        if (sequence) {
            summary.insert("frames_rendered", done);
            summary.insert("frames_skipped", skipped);
            summary.insert("frames_failed", failed);
            summary.insert("frames", std::move(per_frame));
        }
        std::ostringstream os;
        os << toml::json_formatter(summary) << "\n";
        write_text_atomically(stats_path, os.str());
    }
    return failed > 0 ? kExitFailure : kExitOk;
}

// The rate that plays a flipbook's frames in the scene's time: the scene's fps over the stride
// of evenly spaced frames (1-24:2 at 24 fps plays at 12), the scene's own otherwise.
double sheet_fps(const Scene &scene, const std::vector<int> &frames) {
    if (frames.size() < 2)
        return scene.animation.fps;
    const int stride = frames[1] - frames[0];
    for (size_t i = 1; i < frames.size(); ++i)
        if (frames[i] - frames[i - 1] != stride)
            return scene.animation.fps;
    return stride > 0 ? scene.animation.fps / stride : scene.animation.fps;
}

struct FlipbookFlags {
    std::string frames;
    std::string grid; // "CxR", empty: near-square
    std::string tile; // "N" or "WxH", empty: the scene's image size
};

// "4x4" or "256" (square) as two positive integers.
std::pair<int, int> parse_pair(const std::string &option, const std::string &text, bool square_ok) {
    int a = 0, b = 0;
    char x = 0, rest = 0;
    const int n = std::sscanf(text.c_str(), "%d%c%d%c", &a, &x, &b, &rest);
    if (n == 1 && square_ok && a > 0)
        return {a, a};
    if (n == 3 && (x == 'x' || x == 'X') && a > 0 && b > 0)
        return {a, b};
    throw UsageError(option + ": expected " + (square_ok ? "N or WxH" : "CxR") + " with positive whole numbers, got '" +
                     text + "'");
}

int run_flipbook(const CommonOptions &common, const std::string &output, int threads, const FlipbookFlags &flags) {
    check_output(output, true);
    const auto format = image_format_for(output);
    if (format == ImageFormat::Bmp)
        throw UsageError(output + ": a flipbook needs alpha: write .png (straight alpha) or .exr (premultiplied)");
    Scene scene = load_scene(common.scene, common.overrides);
    const std::vector<int> frames = frames_in_range(
        scene, parse_frames(flags.frames.empty() ? std::to_string(scene.animation.start) + "-" +
                                                       std::to_string(scene.animation.end)
                                                 : flags.frames),
        common.quiet);
    if (frames.empty())
        throw UsageError("--frames: no frame of '" + flags.frames + "' is in the scene's range " +
                         std::to_string(scene.animation.start) + "-" + std::to_string(scene.animation.end));
    const int count = int(frames.size());
    int columns = int(std::ceil(std::sqrt(double(count)))), rows = (count + columns - 1) / columns;
    if (!flags.grid.empty()) {
        std::tie(columns, rows) = parse_pair("--grid", flags.grid, false);
        if (columns * rows < count)
            throw UsageError("--grid " + flags.grid + " has " + std::to_string(columns * rows) + " cells for " +
                             std::to_string(count) + " frames");
    }
    if (!flags.tile.empty())
        std::tie(scene.image.width, scene.image.height) = parse_pair("--tile", flags.tile, true);
    const int tw = scene.image.width, th = scene.image.height;
    // The sheet (RGBA) beside each frame's render.
    require_memory(double(tw) * columns * double(th) * rows * 4 * sizeof(float) + render_memory(scene),
                   "a sprite sheet of " + std::to_string(tw * columns) + "x" + std::to_string(th * rows), threads);
    if (double(tw) * columns * double(th) * rows > 1.1e9)
        throw UsageError("the sheet would be " + std::to_string(tw * columns) + "x" + std::to_string(th * rows) +
                         " pixels: choose a smaller --tile");

    Image sheet(tw * columns, th * rows);
    const auto start = std::chrono::steady_clock::now();
    for (int n = 0; n < count; ++n) {
        RenderStats stats;
        const std::optional<Image> tile =
            render_with_bar(scene_at_frame(scene, frames[size_t(n)]), threads, common.quiet,
                            frame_label(frames[size_t(n)], size_t(n), size_t(count)), stats);
        if (!tile) {
            std::fprintf(stderr, "pyroclast: interrupted; %s not written\n", output.c_str());
            return interrupted_exit();
        }
        // Row-major from the top left.
        const int x0 = (n % columns) * tw, y0 = (n / columns) * th;
        for (int y = 0; y < th; ++y)
            std::copy(tile->pixel(0, y), tile->pixel(0, y) + 4 * tw, sheet.pixel(x0, y0 + y));
    }
    ImageWriteOptions write = write_options(scene);
    write.straight_alpha = format == ImageFormat::Png;
    write_image(output, sheet, write);

    // The layout, as flipbook nodes (Unity's Texture Sheet Animation, Unreal's Flipbook) take it.
    toml::array frame_numbers;
    for (int f : frames)
        frame_numbers.push_back(f);
    const toml::table layout{
        {"image", fs::path(output).filename().string()},
        {"frames", count},
        {"columns", columns},
        {"rows", rows},
        {"tile_width", tw},
        {"tile_height", th},
        {"width", tw * columns},
        {"height", th * rows},
        {"fps", sheet_fps(scene, frames)},
        {"order", "row-major from the top left"},
        {"alpha", format == ImageFormat::Png ? "straight" : "premultiplied"},
        {"frame_numbers", std::move(frame_numbers)},
    };
    const fs::path json = fs::path(output).replace_extension(".json");
    std::ostringstream os;
    os << toml::json_formatter(layout) << "\n";
    write_text_atomically(json, os.str());
    if (!common.quiet)
        std::fprintf(stderr, "%d frames as %dx%d tiles of %dx%d in %s -> %s, %s\n", count, columns, rows, tw, th,
                     cmd::duration(std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count())
                         .c_str(),
                     output.c_str(), json.string().c_str());
    return kExitOk;
}

int run_bake(const CommonOptions &common, const std::string &output, double voxel_size, int threads,
             std::optional<double> frame) {
    check_output(output, false);
    if (fs::path(output).extension() != ".vdb")
        throw UsageError(output + ": a bake writes an OpenVDB file: expected the extension .vdb, got '" +
                         fs::path(output).extension().string() + "'");
    const Scene loaded = load_scene(common.scene, common.overrides);
    if (frame && (*frame < loaded.animation.start || *frame > loaded.animation.end))
        warn("--frame " + cmd::number(*frame) + " is outside the scene's range " +
             std::to_string(loaded.animation.start) + "-" + std::to_string(loaded.animation.end) +
             ": its keys hold their first or last values there");
    const Scene scene = scene_at_frame(loaded, frame.value_or(loaded.animation.start));
    cmd::ProgressBar bar(!common.quiet, "bake");
    BakeOptions options;
    options.voxel_size = voxel_size;
    options.threads = threads;
    options.cancel = &g_interrupted;
    options.progress = [&](uint64_t done, uint64_t total) {
        RenderProgress p;
        p.pixels_done = done;
        p.pixels_total = total;
        p.stats.camera_samples = done;
        bar.update(p);
    };
    const BakeStats stats = bake_vdb(scene, to_toml(loaded), output, options);
    bar.finish();
    if (stats.cancelled || g_interrupted) {
        std::fprintf(stderr, "pyroclast: interrupted; %s not written\n", output.c_str());
        return interrupted_exit();
    }
    if (!common.quiet)
        std::fprintf(stderr,
                     "voxel %g in %s: %s voxels sampled, %s active in %s leaves, %sB of grids, bounds [%g, %g, %g] to "
                     "[%g, %g, %g] -> %s\n",
                     stats.voxel_size, cmd::duration(stats.seconds).c_str(), cmd::si(double(stats.voxels_sampled)).c_str(),
                     cmd::si(double(stats.active_voxels)).c_str(), cmd::si(double(stats.leaves)).c_str(),
                     cmd::si(double(stats.bytes)).c_str(), stats.ws_min.x, stats.ws_min.y, stats.ws_min.z,
                     stats.ws_max.x, stats.ws_max.y, stats.ws_max.z, output.c_str());
    return kExitOk;
}

// The Python that has the pyroclast package: $PYROCLAST_PYTHON, the build's virtual environment
// beside this program (build/venv, where `make python` installs it), or python3 on the PATH.
std::string package_python() {
    if (const char *p = std::getenv("PYROCLAST_PYTHON"); p && *p)
        return p;
    std::error_code ec;
    const std::filesystem::path exe = std::filesystem::read_symlink("/proc/self/exe", ec);
    if (!ec) {
        const std::filesystem::path venv = exe.parent_path() / "venv" / "bin" / "python";
        if (std::filesystem::exists(venv, ec))
            return venv.string();
    }
    return "python3";
}

// Hands over to the Python package's server (python -m pyroclast.serve): it does not return
// unless the handover fails.
int run_serve(const std::vector<std::string> &args) {
    const std::string python = package_python();
    // A missing package or server library is an error of this program's, not a traceback.
    const char *launcher =
        "import sys\n"
        "try:\n"
        "    from pyroclast.serve import main\n"
        "except ImportError as e:\n"
        "    print(f'pyroclast: error: serve needs the Python package and its server (make python): {e}',\n"
        "          file=sys.stderr)\n"
        "    sys.exit(2)\n"
        "sys.exit(main(sys.argv[1:]))\n";
    std::vector<std::string> argv_s = {python, "-c", launcher};
    argv_s.insert(argv_s.end(), args.begin(), args.end());
    std::vector<char *> argv;
    for (std::string &a : argv_s)
        argv.push_back(a.data());
    argv.push_back(nullptr);
    std::fflush(stdout);
    execvp(python.c_str(), argv.data());
    throw UsageError("serve: cannot start " + python + ": " + std::strerror(errno) +
                     " (set PYROCLAST_PYTHON to the Python that has the pyroclast package)");
}

// Prints the key table, of one table where `table` names it.
int run_keys(const std::string &table, bool markdown) {
    std::optional<Section> only;
    if (!table.empty()) {
        std::vector<std::string_view> names;
        for (Section s : kSections)
            if (s != Section::Top) {
                names.push_back(to_string(s));
                if (table == to_string(s))
                    only = s;
            }
        if (!only) {
            const std::string close = closest_name(table, names);
            std::string all;
            for (std::string_view n : names)
                all.append(all.empty() ? "" : ", ").append(n);
            throw UsageError("keys: unknown table '" + table + "'" + (close.empty() ? "" : "; did you mean '" + close + "'?") +
                             " (expected one of: " + all + ")");
        }
    }
    if (markdown && only)
        throw UsageError("keys: --markdown prints every table; leave out '" + table + "'");
    const std::string text = markdown ? key_table_markdown() : key_table_text(only);
    std::fwrite(text.data(), 1, text.size(), stdout);
    return 0;
}

int run_check(const CommonOptions &common) {
    const auto start = std::chrono::steady_clock::now();
    const Scene loaded = load_scene(common.scene, common.overrides);
    std::vector<PointsFile> files;
    const Scene scene = scene_at_frame(with_points(loaded, loaded.animation.start, &files), loaded.animation.start);
    // Reads each volume's file once; no puff needs its displacement bound for an estimate.
    const Medium medium(scene, Medium::no_samples, Cancel(&g_interrupted));
    const WorkEstimate est = estimate_work(scene, medium, Cancel(&g_interrupted));
    // -q: the warnings alone (and errors, as ever).
    for (const std::string &w : scene_warnings(scene, medium))
        warn(w);
    if (common.quiet)
        return kExitOk;
    std::printf("# %s, resolved: every default filled in\n", common.scene.c_str());
    std::fputs(to_toml(loaded).c_str(), stdout);
    const size_t explicit_puffs = loaded.puffs.size();
    std::printf("\n# bounding spheres, outside which a puff's density is zero (world units)\n");
    for (size_t i = 0; i < explicit_puffs; ++i) {
        const Puff &p = scene.puffs[i];
        std::printf("#   puff %zu: center [%g, %g, %g], radius %g, bounding radius %g\n", i + 1, p.center.x,
                    p.center.y, p.center.z, p.radius, bounding_radius(p));
    }
    for (size_t i = 0, first = explicit_puffs; i < files.size(); ++i) {
        const PointsFile &f = files[i];
        const size_t count = f.count;
        double r_max = 0;
        for (size_t k = first; k < first + count; ++k)
            r_max = std::max(r_max, bounding_radius(scene.puffs[k]));
        std::printf("#   points %zu: %s, %s points (puffs %zu-%zu), centres in [%g, %g, %g] to [%g, %g, %g], "
                    "bounding radius up to %g\n",
                    i + 1, f.path.c_str(), cmd::si(double(count)).c_str(), first + 1, first + count, f.ws_min.x,
                    f.ws_min.y, f.ws_min.z, f.ws_max.x, f.ws_max.y, f.ws_max.z, r_max);
        if (!f.ignored.empty()) {
            std::string names;
            for (const std::string &c : f.ignored)
                names += (names.empty() ? "" : ", ") + c;
            std::printf("#     ignored columns: %s\n", names.c_str());
        }
        first += count;
    }
    // Every other kind of source speaks for itself (the puffs, thousands of them, are above).
    for (size_t i = 0, n = 0; i < medium.sources().size(); ++i)
        if (const DensitySource &s = *medium.sources()[i]; std::string_view(s.kind()) != "puff")
            std::printf("#   %s %zu: %s\n", s.kind(), ++n, s.summary().c_str());
    std::printf("# estimated work (upper bounds: no early ray termination, no zero-density skipping)\n");
    std::printf("#   camera samples: %s\n#   shadow samples: %s%s\n", cmd::si(est.camera_samples).c_str(),
                cmd::si(est.shadow_samples).c_str(),
                scene.march.shadows == Shadows::Cached && est.shadow_samples > 0
                    ? " with shadows = \"exact\" (the light cache takes far fewer)"
                    : "");
    if (est.sky_cache_points > 0)
        std::printf("#   sky: %d directions, a shadow map each per grid; grids of %s points (%sB)\n",
                    2 * kSkyDirectionsPerHemisphere, cmd::si(est.sky_cache_points).c_str(),
                    cmd::si(est.sky_cache_bytes).c_str());
    if (est.scattering_bytes > 0)
        std::printf("#   multiple scattering: random walks on a %dx%dx%d grid (%sB while they run)\n",
                    est.scattering_grid[0], est.scattering_grid[1], est.scattering_grid[2],
                    cmd::si(est.scattering_bytes).c_str());
    const MemoryLimit limit = memory_limit(0);
    std::printf("#   memory: %s at most (%sB for %zu puffs of %zu bytes, the image and its file's pixels), the "
                "light cache within %s more; %s leaves %s\n",
                bytes_text(render_memory(scene)).c_str(), cmd::si(double(scene.puffs.size() * bytes_per_puff())).c_str(),
                scene.puffs.size(), bytes_per_puff(),
                bytes_text(light_cache_memory_budget(scene)).c_str(),
                limit.reason.c_str(), bytes_text(limit.bytes).c_str());
    if (scene.format >= kAnimationFormat)
        std::printf("# frames %d-%d at %g fps (estimates for frame %d)\n", scene.animation.start, scene.animation.end,
                    scene.animation.fps, scene.animation.start);
    std::printf("# checked in %.2f s (after the program's start)\n",
                std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count());
    return kExitOk;
}

int run_preview(const CommonOptions &common, const std::string &output) {
    check_output(output, true);
    const Scene loaded = load_scene(common.scene, common.overrides);
    const Scene scene = scene_at_frame(loaded, loaded.animation.start);
    for (const std::string &w : preview_warnings(scene))
        warn(w);
    const Image image = render_preview(scene, Cancel(&g_interrupted));
    ImageWriteOptions options = write_options(scene);
    options.background_blend = BackgroundBlend::Over;
    write_image(output, image, options);
    if (!common.quiet)
        std::fprintf(stderr, "layout preview of %zu puffs and %zu lights -> %s\n", scene.puffs.size(),
                     scene.lights.size(), output.c_str());
    return kExitOk;
}

} // namespace

int main(int argc, char **argv) {
    CLI::App app{"Pyroclast: a volume renderer for procedural pyroclastic puffs", "pyroclast"};
    app.set_version_flag("--version", std::string("pyroclast ") + PYROCLAST_VERSION);
    app.require_subcommand(1);

    CommonOptions render_common, check_common, preview_common;
    std::string render_output, preview_output, stats_path;
    int threads = 0;

    CLI::App *render_cmd = app.add_subcommand("render", "Render a scene to an image (.png, .bmp, .exr)");
    add_common(*render_cmd, render_common);
    render_cmd->add_option("-o,--output", render_output, "Output image; the extension picks the format")->required();
    render_cmd->add_option("-t,--threads", threads, "Worker threads, 0 = all cores")
        ->check(CLI::Range(0, kMaxThreads))
        ->default_val(0);
    render_cmd->add_option("--stats", stats_path, "Write the end-of-render summary as JSON to this file");
    RenderFlags render_flags;
    render_cmd->add_flag("--alpha", render_flags.alpha,
                         "PNG with straight alpha and a transparent background (sprites, compositing)");
    render_cmd->add_option("--aov", render_flags.aovs,
                           "Extra EXR layers, comma-separated: depth (depth.Z), transmittance (transmittance.Y)")
        ->delimiter(',');
    CLI::Option *render_frames =
        render_cmd->add_option("--frames", render_flags.frames,
                               "Render a sequence: frames like 1-48, 1-100:4 or 1,5,10-12; the output's # run "
                               "(out.####.exr) takes the zero-padded frame number");
    render_cmd->add_flag("--skip-existing", render_flags.skip_existing,
                         "Skip frames whose file exists (farm retries), removing temporaries a killed render left");

    CommonOptions bake_common;
    std::string bake_output;
    double voxel_size = 0;
    int bake_threads = 0;
    std::optional<double> bake_frame;
    CLI::App *bake_cmd = app.add_subcommand("bake", "Bake the scene's density to an OpenVDB file (density and color grids)");
    add_common(*bake_cmd, bake_common);
    bake_cmd->add_option("-o,--output", bake_output, "Output OpenVDB file (.vdb)")->required();
    bake_cmd->add_option("--voxel-size", voxel_size, "Voxel size, world units (default: the scene's march.step)")
        ->check(CLI::PositiveNumber);
    bake_cmd->add_option("--frame", bake_frame, "Frame of an animated scene to bake (default: its first)");
    bake_cmd->add_option("-t,--threads", bake_threads, "Worker threads, 0 = all cores")
        ->check(CLI::Range(0, kMaxThreads))
        ->default_val(0);

    CommonOptions flipbook_common;
    std::string flipbook_output;
    int flipbook_threads = 0;
    FlipbookFlags flipbook_flags;
    CLI::App *flipbook_cmd =
        app.add_subcommand("flipbook", "Render frames into one sprite sheet with alpha, and its layout as JSON");
    add_common(*flipbook_cmd, flipbook_common);
    flipbook_cmd->add_option("-o,--output", flipbook_output, "Sprite sheet (.png straight alpha, .exr premultiplied)")
        ->required();
    flipbook_cmd->add_option("--frames", flipbook_flags.frames, "Frames, as for render (default: the scene's range)");
    flipbook_cmd->add_option("--grid", flipbook_flags.grid, "Columns x rows, e.g. 4x4 (default: near-square)");
    flipbook_cmd->add_option("--tile", flipbook_flags.tile, "Tile size in pixels, N or WxH (default: the scene's image)");
    flipbook_cmd->add_option("-t,--threads", flipbook_threads, "Worker threads, 0 = all cores")
        ->check(CLI::Range(0, kMaxThreads))
        ->default_val(0);

    CLI::App *check_cmd = app.add_subcommand("check", "Validate a scene and print it resolved, without rendering");
    add_common(*check_cmd, check_common);

    CLI::App *preview_cmd =
        app.add_subcommand("preview", "Draw the puffs' spheres and the lights as the camera sees them");
    add_common(*preview_cmd, preview_common);
    preview_cmd->add_option("-o,--output", preview_output, "Output image")->required();

    CLI::App *keys_cmd = app.add_subcommand("keys", "List the scene file's keys: type, default, format and meaning");
    std::string keys_section;
    bool keys_markdown = false;
    keys_cmd->add_option("table", keys_section, "Only this table's keys (image, camera, march, light, sky, puff, "
                                                "volume, points, animation)");
    keys_cmd->add_flag("--markdown", keys_markdown, "The table of docs/scene-format.md, as Markdown");

    CLI::App *serve_cmd = app.add_subcommand(
        "serve", "Open a live, progressive view of a scene in the browser, with a control for every key");
    std::string serve_scene, serve_host = "127.0.0.1";
    int serve_port = 8000, serve_threads = 0;
    bool serve_open = false;
    serve_cmd->add_option("scene", serve_scene, "Scene file (TOML)")->required();
    serve_cmd->add_option("--port", serve_port, "TCP port (0: a free one)")->check(CLI::Range(0, 65535))->default_val(8000);
    serve_cmd->add_option("--host", serve_host,
                          "Address to listen on; another than 127.0.0.1 lets that network edit the scene")
        ->default_val("127.0.0.1");
    serve_cmd->add_flag("--open", serve_open, "Open the page in a browser");
    serve_cmd->add_option("-t,--threads", serve_threads, "Render threads (0: every core)")->check(CLI::NonNegativeNumber);

    // A first word that is no subcommand: name the closest (CLI11 would say "A subcommand is
    // required" for `pyroclast rendr`).
    if (argc > 1 && argv[1][0] != '-') {
        std::vector<std::string_view> names;
        for (const CLI::App *sub : app.get_subcommands([](const CLI::App *) { return true; }))
            names.push_back(sub->get_name());
        if (std::find(names.begin(), names.end(), std::string_view(argv[1])) == names.end()) {
            const std::string close = closest_name(argv[1], names);
            std::string expected;
            for (size_t i = 0; i < names.size(); ++i)
                expected.append(i == 0 ? "" : i + 1 == names.size() ? " or " : ", ").append(names[i]);
            std::fprintf(stderr, "pyroclast: error: unknown subcommand '%s'%s (expected %s)\n", argv[1],
                         close.empty() ? "" : ("; did you mean '" + close + "'?").c_str(), expected.c_str());
            return kExitUsage;
        }
    }
    try {
        app.parse(argc, argv);
    } catch (const CLI::CallForHelp &e) {
        return app.exit(e);
    } catch (const CLI::CallForAllHelp &e) {
        return app.exit(e);
    } catch (const CLI::CallForVersion &e) {
        return app.exit(e);
    } catch (const CLI::ParseError &e) {
        // CLI11's words, in the program's own form, and where to look.
        std::fprintf(stderr, "pyroclast: error: %s\nRun 'pyroclast --help' or 'pyroclast SUBCOMMAND --help' for the "
                             "options.\n",
                     e.what());
        return kExitUsage;
    }

    std::signal(SIGINT, on_interrupt);
    std::signal(SIGTERM, on_interrupt);
    start_stop_watchdog();
    try {
        if (*render_cmd) {
            render_flags.frames_given = render_frames->count() > 0;
            return run_render(render_common, render_output, threads, stats_path, render_flags);
        }
        if (*flipbook_cmd)
            return run_flipbook(flipbook_common, flipbook_output, flipbook_threads, flipbook_flags);
        if (*bake_cmd)
            return run_bake(bake_common, bake_output, voxel_size, bake_threads, bake_frame);
        if (*check_cmd)
            return run_check(check_common);
        if (*keys_cmd)
            return run_keys(keys_section, keys_markdown);
        if (*serve_cmd) {
            std::error_code ec;
            if (!std::filesystem::is_regular_file(serve_scene, ec))
                throw SceneError(serve_scene, 0, 0, "cannot read scene file: no such file");
            std::vector<std::string> args = {serve_scene, "--port", std::to_string(serve_port), "--host", serve_host,
                                             "--threads", std::to_string(serve_threads)};
            if (serve_open)
                args.push_back("--open");
            return run_serve(args);
        }
        return run_preview(preview_common, preview_output);
    } catch (const Cancelled &) {
        std::fprintf(stderr, "pyroclast: interrupted; nothing written\n");
        return interrupted_exit();
    } catch (const SceneError &e) {
        std::fprintf(stderr, "pyroclast: error: %s\n", e.what());
        return kExitUsage;
    } catch (const UsageError &e) {
        std::fprintf(stderr, "pyroclast: error: %s\n", e.what());
        return kExitUsage;
    } catch (const MemoryLimitError &e) {
        std::fprintf(stderr, "pyroclast: error: %s\n", e.what());
        return kExitUsage;
    } catch (const std::exception &e) {
        std::fprintf(stderr, "pyroclast: error: %s\n", e.what());
        return kExitFailure;
    }
}
