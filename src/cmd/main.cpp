// pyroclast: the command-line program (render, flipbook, bake, check, preview).
#include "progress.h"

#include "pyroclast/animation.h"
#include "pyroclast/bake.h"
#include "pyroclast/image_io.h"
#include "pyroclast/memory.h"
#include "pyroclast/pipeline.h"
#include "pyroclast/points.h"
#include "pyroclast/preview.h"
#include "pyroclast/render.h"
#include "pyroclast/scene_file.h"
#include "pyroclast/scene_keys.h"
#include "pyroclast/scene_warnings.h"
#include "pyroclast/sky.h"

#include <CLI/CLI.hpp>

#include <atomic>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <csignal>
#include <cstdlib>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <iostream>
#include <string_view>
#include <optional>
#include <set>
#include <thread>
#include <tuple>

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

// The render subcommand's own flags.
struct RenderFlags {
    bool alpha = false;
    std::vector<std::string> aovs;
    std::string frames; // a frame list; empty: the scene's first frame alone
    bool frames_given = false; // --frames was on the command line (an empty list is an error)
    bool skip_existing = false;
};


// The light cache, sky cache and multiple-scattering figures of a render, for its summary line.
std::string cache_text(const RenderStats &stats) {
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
    return cache;
}

// The terminal's side of a job: a progress bar per frame, a line per frame, the warnings.
struct TerminalJob {
    bool quiet = false;
    bool sequence = false;
    std::optional<cmd::ProgressBar> bar;
    std::chrono::steady_clock::time_point start = std::chrono::steady_clock::now();
    int done = 0;

    JobCallbacks callbacks() {
        JobCallbacks cb;
        cb.cancel = &g_interrupted;
        cb.warning = warn;
        cb.progress = [this](const RenderProgress &p) {
            if (bar)
                bar->update(p);
        };
        cb.frame = [this](const FrameReport &r) { on_frame(r); };
        return cb;
    }

    void on_frame(const FrameReport &r) {
        using S = FrameReport::Status;
        if (r.status == S::Started) {
            bar.emplace(!quiet, sequence ? "frame " + std::to_string(r.frame) + " (" + std::to_string(r.index + 1) +
                                               "/" + std::to_string(r.count) + ")"
                                         : std::string("render"));
            return;
        }
        if (bar) {
            bar->finish();
            bar.reset();
        }
        if (r.status == S::Cancelled) {
            std::fprintf(stderr, "pyroclast: interrupted; %s not written\n", r.output.c_str());
            return;
        }
        if (r.status == S::Failed) {
            std::fprintf(stderr, "pyroclast: error: frame %d: %s\n", r.frame, r.error.c_str());
            return;
        }
        if (quiet)
            return;
        if (r.status == S::Skipped) {
            std::fprintf(stderr, "frame %d: %s exists, skipped\n", r.frame, r.output.c_str());
            return;
        }
        const RenderStats &stats = r.stats;
        ++done;
        std::fprintf(stderr, "%s in %s: %s camera samples, %s shadow samples%s, %s samples/s -> %s\n",
                         size_text.c_str(), cmd::duration(stats.seconds).c_str(),
                         cmd::si(double(stats.samples.camera_samples)).c_str(),
                         cmd::si(double(stats.samples.shadow_samples)).c_str(), cache_text(stats).c_str(),
                         cmd::si(samples_per_second(stats)).c_str(), r.output.c_str());
        if (sequence && r.index + 1 < r.count) {
            const double elapsed = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
            const size_t left = r.count - r.index - 1;
            std::fprintf(stderr, "frames: %zu of %zu done, %zu left, %s elapsed, about %s to go\n", r.index + 1,
                         r.count, left, cmd::duration(elapsed).c_str(),
                         cmd::duration(elapsed / double(done) * double(left)).c_str());
        }
    }

    std::string size_text; // "640x360"
};

int run_render(const CommonOptions &common, const std::string &output, int threads, const std::string &stats_path,
               const RenderFlags &flags) {
    RenderJob job;
    job.output = output;
    job.threads = threads;
    job.straight_alpha = flags.alpha;
    job.aovs = parse_aovs(flags.aovs);
    job.skip_existing = flags.skip_existing;
    job.stats = stats_path;
    job.scene_name = common.scene;
    if (flags.frames_given)
        job.frames = flags.frames.empty() ? std::vector<int>{} : parse_frames(flags.frames);
    check_render_job(job);
    const Scene scene = load_scene(common.scene, common.overrides);
    TerminalJob terminal;
    terminal.quiet = common.quiet;
    terminal.sequence = job.frames.has_value();
    terminal.size_text = std::to_string(scene.image.width) + "x" + std::to_string(scene.image.height);
    const JobReport report = render_job(scene, job, terminal.callbacks());
    if (report.cancelled)
        return interrupted_exit();
    if (terminal.sequence && !common.quiet)
        std::fprintf(stderr, "frames: %d rendered, %d skipped, %d failed of %zu in %s\n", report.rendered,
                     report.skipped, report.failed, report.frames.size(), cmd::duration(report.seconds).c_str());
    return report.failed > 0 ? kExitFailure : kExitOk;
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
    FlipbookJob job;
    job.output = output;
    job.threads = threads;
    if (!flags.frames.empty())
        job.frames = parse_frames(flags.frames);
    if (!flags.grid.empty())
        std::tie(job.columns, job.rows) = parse_pair("--grid", flags.grid, false);
    if (!flags.tile.empty())
        std::tie(job.tile_width, job.tile_height) = parse_pair("--tile", flags.tile, true);
    check_flipbook_job(job);
    const Scene scene = load_scene(common.scene, common.overrides);
    TerminalJob terminal;
    terminal.quiet = true; // a line per tile says nothing: the sheet's line below does
    terminal.sequence = true;
    JobCallbacks cb = terminal.callbacks();
    cb.frame = [&](const FrameReport &r) {
        if (r.status == FrameReport::Status::Started)
            terminal.bar.emplace(!common.quiet, "frame " + std::to_string(r.frame) + " (" +
                                                    std::to_string(r.index + 1) + "/" + std::to_string(r.count) + ")");
        else if (terminal.bar) {
            terminal.bar->finish();
            terminal.bar.reset();
        }
        if (r.status == FrameReport::Status::Cancelled)
            std::fprintf(stderr, "pyroclast: interrupted; %s not written\n", output.c_str());
    };
    const FlipbookReport report = render_flipbook(scene, job, cb);
    if (report.cancelled)
        return interrupted_exit();
    if (!common.quiet)
        std::fprintf(stderr, "%d frames as %dx%d tiles of %dx%d in %s -> %s, %s\n", report.frames, report.columns,
                     report.rows, report.tile_width, report.tile_height, cmd::duration(report.seconds).c_str(),
                     output.c_str(), report.layout.string().c_str());
    return kExitOk;
}

int run_bake(const CommonOptions &common, const std::string &output, double voxel_size, int threads,
             std::optional<double> frame) {
    check_output(output, OutputKind::Vdb);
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
    check_output(output, OutputKind::Image);
    const Scene loaded = load_scene(common.scene, common.overrides);
    const Scene scene = scene_at_frame(loaded, loaded.animation.start);
    for (const std::string &w : preview_warnings(scene))
        warn(w);
    const Image image = render_preview(scene, Cancel(&g_interrupted));
    ImageWriteOptions options = image_write_options(scene, std::nullopt);
    options.background_blend = BackgroundBlend::Over;
    write_image(output, image, options);
    if (!common.quiet)
        std::fprintf(stderr, "layout preview of %zu puffs and %zu lights -> %s\n", scene.puffs.size(),
                     scene.lights.size(), output.c_str());
    return kExitOk;
}

} // namespace

int main(int argc, char **argv) {
    // First of all: a signal before the handlers would end the process without its message, or
    // be lost where the parent left it ignored (a shell's background job ignores SIGINT).
    std::signal(SIGINT, on_interrupt);
    std::signal(SIGTERM, on_interrupt);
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
    double serve_max_samples = 2e9;
    serve_cmd->add_option("--max-samples", serve_max_samples,
                          "Refuse edits whose render would take more camera samples (check's estimate)")
        ->check(CLI::PositiveNumber)
        ->default_val(2e9);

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
                                             "--threads", std::to_string(serve_threads), "--max-samples",
                                             cmd::number(serve_max_samples)};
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
    } catch (const OutputError &e) {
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
