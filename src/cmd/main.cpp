// pyroclast: the command-line program (render, bake, check, preview).
#include "progress.h"

#include "pyroclast/bake.h"
#include "pyroclast/image_io.h"
#include "pyroclast/preview.h"
#include "pyroclast/render.h"
#include "pyroclast/scene_file.h"

#include <CLI/CLI.hpp>
#include <toml++/toml.h>

#include <atomic>
#include <csignal>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <sstream>
#include <thread>

namespace fs = std::filesystem;
using namespace pyroclast;

namespace {

// Exit statuses, as the README documents them.
constexpr int kExitOk = 0;
constexpr int kExitFailure = 1;
constexpr int kExitUsage = 2; // bad option, bad scene, unknown output extension
constexpr int kExitInterrupted = 130;

std::atomic<bool> g_interrupted{false};

extern "C" void on_interrupt(int) {
    g_interrupted = true;
    // A second Ctrl-C stops at once (no file is open for writing while rendering).
    std::signal(SIGINT, SIG_DFL);
    std::signal(SIGTERM, SIG_DFL);
}

struct UsageError : std::runtime_error {
    using std::runtime_error::runtime_error;
};

// The output path must name a known format and an existing folder: checked before any work.
void check_output(const fs::path &out, bool image) {
    if (image && !image_format_for(out))
        throw UsageError(out.string() + ": unknown image extension '" + out.extension().string() + "' (expected " +
                         image_extensions() + ")");
    const fs::path dir = out.parent_path().empty() ? fs::path(".") : out.parent_path();
    std::error_code ec;
    if (!fs::is_directory(dir, ec))
        throw UsageError(out.string() + ": folder '" + dir.string() + "' does not exist");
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

struct RenderFlags {
    bool alpha = false;
    std::vector<std::string> aovs;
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

int run_render(const CommonOptions &common, const std::string &output, int threads, const std::string &stats_path,
               const RenderFlags &flags) {
    check_output(output, true);
    const ImageAovs aovs = parse_aovs(flags.aovs, output);
    if (flags.alpha && image_format_for(output) != ImageFormat::Png)
        throw UsageError("--alpha: straight alpha is for .png outputs (EXR always carries premultiplied alpha), got '" +
                         output + "'");
    if (!stats_path.empty())
        check_output(stats_path, false);
    const Scene scene = load_scene(common.scene, common.overrides);

    cmd::ProgressBar bar(!common.quiet, "render");
    RenderOptions options;
    options.threads = threads;
    options.cancel = &g_interrupted;
    options.progress = [&](const RenderProgress &p) { bar.update(p); };
    RenderStats stats;
    const Image image = render(scene, options, &stats);
    bar.finish();
    if (stats.cancelled || g_interrupted) {
        std::fprintf(stderr, "pyroclast: interrupted; %s not written\n", output.c_str());
        return kExitInterrupted;
    }
    ImageWriteOptions write = write_options(scene);
    write.straight_alpha = flags.alpha;
    write.aovs = aovs;
    write_image(output, image, write);

    const double samples =
        double(stats.samples.camera_samples + stats.samples.shadow_samples + stats.light_cache_samples);
    const double rate = stats.seconds > 0 ? samples / stats.seconds : 0;
    if (!common.quiet) {
        std::string cache;
        if (stats.light_cache_bytes > 0)
            cache = ", light cache " + cmd::si(double(stats.light_cache_bytes)) + "B (" +
                    cmd::si(double(stats.light_cache_samples)) + " samples, " +
                    cmd::duration(stats.light_cache_seconds) + ")";
        std::fprintf(stderr, "%dx%d in %s: %s camera samples, %s shadow samples%s, %s samples/s -> %s\n",
                     scene.image.width, scene.image.height, cmd::duration(stats.seconds).c_str(),
                     cmd::si(double(stats.samples.camera_samples)).c_str(),
                     cmd::si(double(stats.samples.shadow_samples)).c_str(), cache.c_str(), cmd::si(rate).c_str(),
                     output.c_str());
    }
    if (!stats_path.empty()) {
        const toml::table summary{
            {"version", PYROCLAST_VERSION},
            {"scene", common.scene},
            {"output", output},
            {"width", scene.image.width},
            {"height", scene.image.height},
            {"samples_per_pixel", scene.image.samples},
            {"threads", threads > 0 ? threads : int(std::thread::hardware_concurrency())},
            {"seconds", stats.seconds},
            {"camera_rays", int64_t(stats.camera_rays)},
            {"camera_samples", int64_t(stats.samples.camera_samples)},
            {"shadow_samples", int64_t(stats.samples.shadow_samples)},
            {"light_cache_samples", int64_t(stats.light_cache_samples)},
            {"light_cache_bytes", int64_t(stats.light_cache_bytes)},
            {"light_cache_seconds", stats.light_cache_seconds},
            {"samples_per_second", rate},
        };
        std::ostringstream os;
        os << toml::json_formatter(summary) << "\n";
        write_text_atomically(stats_path, os.str());
    }
    return kExitOk;
}

int run_bake(const CommonOptions &common, const std::string &output, double voxel_size, int threads) {
    if (fs::path(output).extension() != ".vdb")
        throw UsageError(output + ": a bake writes an OpenVDB file: expected the extension .vdb, got '" +
                         fs::path(output).extension().string() + "'");
    check_output(output, false);
    const Scene scene = load_scene(common.scene, common.overrides);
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
    const BakeStats stats = bake_vdb(scene, to_toml(scene), output, options);
    bar.finish();
    if (stats.cancelled || g_interrupted) {
        std::fprintf(stderr, "pyroclast: interrupted; %s not written\n", output.c_str());
        return kExitInterrupted;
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

int run_check(const CommonOptions &common) {
    const Scene scene = load_scene(common.scene, common.overrides);
    const WorkEstimate est = estimate_work(scene);
    std::printf("# %s, resolved: every default filled in\n", common.scene.c_str());
    std::fputs(to_toml(scene).c_str(), stdout);
    std::printf("\n# bounding spheres, outside which a puff's density is zero (world units)\n");
    for (size_t i = 0; i < scene.puffs.size(); ++i) {
        const Puff &p = scene.puffs[i];
        std::printf("#   puff %zu: center [%g, %g, %g], radius %g, bounding radius %g\n", i + 1, p.center.x,
                    p.center.y, p.center.z, p.radius, bounding_radius(p));
    }
    for (size_t i = 0; i < scene.volumes.size(); ++i) {
        const VolumeGrid grid(scene.volumes[i]);
        const V3d lo = grid.ws_min(), hi = grid.ws_max();
        std::printf("#   volume %zu: %s grid '%s', %s active voxels of %g, box [%g, %g, %g] to [%g, %g, %g]\n", i + 1,
                    scene.volumes[i].path.c_str(), scene.volumes[i].grid.c_str(),
                    cmd::si(double(grid.active_voxels())).c_str(), grid.voxel_size(), lo.x, lo.y, lo.z, hi.x, hi.y,
                    hi.z);
    }
    std::printf("# estimated work (upper bounds: no early ray termination, no zero-density skipping)\n");
    std::printf("#   camera samples: %s\n#   shadow samples: %s\n", cmd::si(est.camera_samples).c_str(),
                cmd::si(est.shadow_samples).c_str());
    return kExitOk;
}

int run_preview(const CommonOptions &common, const std::string &output) {
    check_output(output, true);
    const Scene scene = load_scene(common.scene, common.overrides);
    const Image image = render_preview(scene);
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
        ->check(CLI::NonNegativeNumber)
        ->default_val(0);
    render_cmd->add_option("--stats", stats_path, "Write the end-of-render summary as JSON to this file");
    RenderFlags render_flags;
    render_cmd->add_flag("--alpha", render_flags.alpha,
                         "PNG with straight alpha and a transparent background (sprites, compositing)");
    render_cmd->add_option("--aov", render_flags.aovs,
                           "Extra EXR layers, comma-separated: depth (depth.Z), transmittance (transmittance.Y)")
        ->delimiter(',');

    CommonOptions bake_common;
    std::string bake_output;
    double voxel_size = 0;
    int bake_threads = 0;
    CLI::App *bake_cmd = app.add_subcommand("bake", "Bake the scene's density to an OpenVDB file (density and color grids)");
    add_common(*bake_cmd, bake_common);
    bake_cmd->add_option("-o,--output", bake_output, "Output OpenVDB file (.vdb)")->required();
    bake_cmd->add_option("--voxel-size", voxel_size, "Voxel size, world units (default: the scene's march.step)")
        ->check(CLI::PositiveNumber);
    bake_cmd->add_option("-t,--threads", bake_threads, "Worker threads, 0 = all cores")
        ->check(CLI::NonNegativeNumber)
        ->default_val(0);

    CLI::App *check_cmd = app.add_subcommand("check", "Validate a scene and print it resolved, without rendering");
    add_common(*check_cmd, check_common);

    CLI::App *preview_cmd =
        app.add_subcommand("preview", "Draw the puffs' spheres and the lights as the camera sees them");
    add_common(*preview_cmd, preview_common);
    preview_cmd->add_option("-o,--output", preview_output, "Output image")->required();

    try {
        app.parse(argc, argv);
    } catch (const CLI::ParseError &e) {
        const int code = app.exit(e);
        return code == 0 ? kExitOk : kExitUsage;
    }

    std::signal(SIGINT, on_interrupt);
    std::signal(SIGTERM, on_interrupt);
    try {
        if (*render_cmd)
            return run_render(render_common, render_output, threads, stats_path, render_flags);
        if (*bake_cmd)
            return run_bake(bake_common, bake_output, voxel_size, bake_threads);
        if (*check_cmd)
            return run_check(check_common);
        return run_preview(preview_common, preview_output);
    } catch (const SceneError &e) {
        std::fprintf(stderr, "pyroclast: error: %s\n", e.what());
        return kExitUsage;
    } catch (const UsageError &e) {
        std::fprintf(stderr, "pyroclast: error: %s\n", e.what());
        return kExitUsage;
    } catch (const std::exception &e) {
        std::fprintf(stderr, "pyroclast: error: %s\n", e.what());
        return kExitFailure;
    }
}
