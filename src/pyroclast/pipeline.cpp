#include "pyroclast/pipeline.h"

#include "pyroclast/animation.h"
#include "pyroclast/memory.h"
#include "pyroclast/scene_file.h"

#include <toml++/toml.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstring>
#include <fstream>
#include <sstream>
#include <thread>

#include <fcntl.h>
#include <unistd.h>

namespace pyroclast {

namespace fs = std::filesystem;

namespace {

double seconds_since(std::chrono::steady_clock::time_point start) {
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

bool cancelled(const JobCallbacks &cb) { return cb.cancel && cb.cancel->load(std::memory_order_relaxed); }

// Renders one frame's scene with the job's threads, cancel and callbacks; nullopt if cancelled.
std::optional<Image> render_frame(const Scene &scene, int threads, const JobCallbacks &cb, RenderStats &stats) {
    RenderOptions options;
    options.threads = threads;
    options.cancel = cb.cancel;
    options.progress = cb.progress;
    options.warning = cb.warning;
    Image image = render(scene, options, &stats);
    if (stats.cancelled || cancelled(cb))
        return std::nullopt;
    return image;
}

void add_into(RenderStats &total, const RenderStats &s) {
    total.seconds += s.seconds;
    total.samples += s.samples;
    total.camera_rays += s.camera_rays;
    total.light_cache_samples += s.light_cache_samples;
    total.light_cache_bytes = std::max(total.light_cache_bytes, s.light_cache_bytes);
    total.light_cache_seconds += s.light_cache_seconds;
    total.sky_cache_samples += s.sky_cache_samples;
    total.sky_cache_bytes = std::max(total.sky_cache_bytes, s.sky_cache_bytes);
    total.scattering_walks += s.scattering_walks;
    total.scattering_events += s.scattering_events;
    total.scattering_bytes = std::max(total.scattering_bytes, s.scattering_bytes);
    std::copy(s.scattering_grid, s.scattering_grid + 3, total.scattering_grid);
    // The layout and estimates of the last frame rendered (a sequence's frames mostly agree).
    total.light_cache_layout = s.light_cache_layout;
    total.light_cache_cost_per_puff = s.light_cache_cost_per_puff;
    total.light_cache_cost_composed = s.light_cache_cost_composed;
    total.light_cache_cost_shared = s.light_cache_cost_shared;
    total.light_cache_cost_exact = s.light_cache_cost_exact;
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
                                              {"composed", numbers(stats.light_cache_cost_composed)},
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

std::string json_text(const toml::table &t) {
    std::ostringstream os;
    os << toml::json_formatter(t) << "\n";
    return os.str();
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

} // namespace

void check_output(const fs::path &out, OutputKind kind) {
    std::error_code ec;
    if (fs::is_directory(out, ec))
        throw OutputError(out.string() + ": is a folder; name a file in it, as in " +
                          (out / (kind == OutputKind::Vdb ? "bake.vdb" : "render.exr")).string());
    if (kind == OutputKind::Image && !image_format_for(out))
        throw OutputError(out.string() + ": unknown image extension '" + out.extension().string() + "' (expected " +
                          image_extensions() + ")");
    if (kind == OutputKind::Vdb && out.extension() != ".vdb")
        throw OutputError(out.string() + ": a bake writes an OpenVDB file: expected the extension .vdb, got '" +
                          out.extension().string() + "'");
    const fs::path dir = out.parent_path().empty() ? fs::path(".") : out.parent_path();
    if (!fs::is_directory(dir, ec))
        throw OutputError(out.string() + ": folder '" + dir.string() + "' does not exist");
    const fs::path probe = temporary_path_for(out);
    const int fd = ::open(probe.c_str(), O_WRONLY | O_CREAT | O_EXCL, 0644);
    if (fd < 0 && errno != EEXIST)
        throw OutputError(out.string() + ": cannot write in folder '" + dir.string() + "': " + std::strerror(errno));
    if (fd >= 0) {
        ::close(fd);
        ::unlink(probe.c_str());
    }
}

ImageMetadata image_metadata(const Scene *loaded, std::optional<int> frame) {
    ImageMetadata m = {{"Software", std::string("Pyroclast ") + PYROCLAST_VERSION},
                       {"pyroclast:version", PYROCLAST_VERSION}};
    if (loaded)
        m.emplace_back("pyroclast:scene", to_toml(*loaded));
    if (frame)
        m.emplace_back("pyroclast:frame", std::to_string(*frame));
    return m;
}

ImageWriteOptions image_write_options(const Scene &loaded, std::optional<int> frame) {
    ImageWriteOptions o;
    const DisplaySettings display = display_settings(loaded.image);
    try {
        o.display.emplace(display);
    } catch (const SceneError &e) {
        // The file's own keys were checked as it was read: this is $OCIO's config.
        throw SceneError(display.from_environment ? "$OCIO" : "[image]", 0, 0, e.message());
    }
    o.background = to_color(loaded.image.background);
    o.background_blend = loaded.image.background_blend;
    o.metadata = image_metadata(&loaded, loaded.format >= kAnimationFormat ? frame : std::nullopt);
    return o;
}

std::vector<int> frames_in_range(const Scene &scene, const std::vector<int> &asked,
                                 const std::function<void(const std::string &)> &warning) {
    std::vector<int> frames, outside;
    for (int f : asked)
        (f >= scene.animation.start && f <= scene.animation.end ? frames : outside).push_back(f);
    if (!outside.empty() && warning) {
        std::string list;
        for (size_t i = 0; i < outside.size() && i < 10; ++i)
            list += (i ? ", " : "") + std::to_string(outside[i]);
        if (outside.size() > 10)
            list += ", ...";
        warning("skipping " + std::to_string(outside.size()) + " frame(s) outside the scene's range " +
                std::to_string(scene.animation.start) + "-" + std::to_string(scene.animation.end) + ": " + list);
    }
    return frames;
}

double samples_per_second(const RenderStats &stats) {
    const double samples =
        double(stats.samples.camera_samples + stats.samples.shadow_samples + stats.light_cache_samples +
               stats.sky_cache_samples);
    return stats.seconds > 0 ? samples / stats.seconds : 0.0;
}

ImageAovs parse_aovs(const std::vector<std::string> &names) {
    ImageAovs aovs;
    for (const std::string &name : names) {
        if (name == "depth")
            aovs.depth = true;
        else if (name == "transmittance")
            aovs.transmittance = true;
        else
            throw OutputError("--aov: unknown layer '" + name + "' (expected depth, transmittance)");
    }
    return aovs;
}

void check_render_job(const RenderJob &job) {
    const std::string out = job.output.string();
    check_output(job.output, OutputKind::Image);
    const auto format = image_format_for(job.output);
    if ((job.aovs.depth || job.aovs.transmittance) && format != ImageFormat::Exr)
        throw OutputError("--aov: extra layers need an .exr output, got '" + out + "'");
    if (job.straight_alpha && format != ImageFormat::Png)
        throw OutputError("--alpha: straight alpha is for .png outputs (EXR always carries premultiplied alpha), got '" +
                          out + "'");
    if (!job.stats.empty())
        check_output(job.stats, OutputKind::Text);
    if (job.frames && job.frames->empty())
        throw OutputError("--frames: empty frame list (expected frames like 1-48, 1-100:4 or 1,5,10-12)");
    if (!job.frames && has_frame_field(out))
        throw OutputError(out + ": the # run is for a frame number, which needs --frames (as in --frames 1-24); "
                                "without it name one file");
    if (job.frames && job.frames->size() > 1 && !has_frame_field(out))
        throw OutputError("--frames: " + std::to_string(job.frames->size()) + " frames need a # run in the output "
                          "name for the frame number, as in out.####.exr; got '" + out + "'");
}

JobReport render_job(const Scene &loaded, const RenderJob &job, const JobCallbacks &cb) {
    check_render_job(job);
    require_memory(render_memory(loaded), "a render of " + std::to_string(loaded.image.width) + "x" +
                                              std::to_string(loaded.image.height), job.threads);
    const bool sequence = job.frames.has_value();
    const std::vector<int> frames =
        sequence ? frames_in_range(loaded, *job.frames, cb.warning) : std::vector<int>{loaded.animation.start};
    // The display transform made once, before any work: a bad $OCIO fails now, not after a render.
    const ImageWriteOptions written = image_write_options(loaded, std::nullopt);
    JobReport report;
    const auto start = std::chrono::steady_clock::now();
    for (size_t n = 0; n < frames.size(); ++n) {
        FrameReport r;
        r.frame = frames[n];
        r.index = n;
        r.count = frames.size();
        r.output = sequence ? fs::path(frame_path(job.output.string(), r.frame)) : job.output;
        std::error_code ec;
        if (job.skip_existing) {
            remove_stale_temporaries(r.output);
            if (fs::exists(r.output, ec)) {
                r.status = FrameReport::Status::Skipped;
                ++report.skipped;
                if (cb.frame)
                    cb.frame(r);
                report.frames.push_back(std::move(r));
                continue;
            }
        }
        if (cb.frame)
            cb.frame(r);
        try {
            const std::optional<Image> image = render_frame(scene_at_frame(loaded, r.frame), job.threads, cb, r.stats);
            if (!image) {
                r.status = FrameReport::Status::Cancelled;
                report.cancelled = true;
                if (cb.frame)
                    cb.frame(r);
                report.frames.push_back(std::move(r));
                break;
            }
            ImageWriteOptions write = written;
            write.metadata = image_metadata(&loaded, loaded.format >= kAnimationFormat ? std::optional(r.frame)
                                                                                       : std::nullopt);
            write.straight_alpha = job.straight_alpha;
            write.aovs = job.aovs;
            write_image(r.output, *image, write);
        } catch (const SceneError &) {
            throw; // the scene is wrong for every frame
        } catch (const MemoryLimitError &) {
            throw; // and too large for every frame
        } catch (const std::exception &e) {
            if (!sequence)
                throw;
            r.status = FrameReport::Status::Failed;
            r.error = e.what();
            ++report.failed;
            if (cb.frame)
                cb.frame(r);
            report.frames.push_back(std::move(r));
            continue;
        }
        r.status = FrameReport::Status::Rendered;
        ++report.rendered;
        add_into(report.total, r.stats);
        if (cb.frame)
            cb.frame(r);
        report.frames.push_back(std::move(r));
    }
    report.seconds = seconds_since(start);
    if (!job.stats.empty() && !report.cancelled)
        write_text_atomically(job.stats, job_summary_json(loaded, job, report));
    return report;
}

std::string job_summary_json(const Scene &loaded, const RenderJob &job, const JobReport &report) {
    toml::table summary = stats_table(report.total);
    summary.insert("version", PYROCLAST_VERSION);
    summary.insert("scene", job.scene_name);
    summary.insert("output", job.output.string());
    summary.insert("width", loaded.image.width);
    summary.insert("height", loaded.image.height);
    summary.insert("samples_per_pixel", loaded.image.samples);
    summary.insert("threads", job.threads > 0 ? job.threads : int(std::thread::hardware_concurrency()));
    if (job.frames) {
        toml::array per_frame;
        for (const FrameReport &r : report.frames) {
            if (r.status == FrameReport::Status::Skipped) {
                per_frame.push_back(toml::table{{"frame", r.frame}, {"output", r.output.string()}, {"skipped", true}});
            } else if (r.status == FrameReport::Status::Rendered) {
                toml::table entry = stats_table(r.stats);
                entry.insert("frame", r.frame);
                entry.insert("output", r.output.string());
                per_frame.push_back(std::move(entry));
            }
        }
        summary.insert("frames_rendered", report.rendered);
        summary.insert("frames_skipped", report.skipped);
        summary.insert("frames_failed", report.failed);
        summary.insert("frames", std::move(per_frame));
    }
    return json_text(summary);
}

void check_flipbook_job(const FlipbookJob &job) {
    check_output(job.output, OutputKind::Image);
    if (image_format_for(job.output) == ImageFormat::Bmp)
        throw OutputError(job.output.string() +
                          ": a flipbook needs alpha: write .png (straight alpha) or .exr (premultiplied)");
    if ((job.columns > 0) != (job.rows > 0) || job.columns < 0 || job.rows < 0)
        throw OutputError("--grid: expected columns and rows, both positive");
    if ((job.tile_width > 0) != (job.tile_height > 0) || job.tile_width < 0 || job.tile_height < 0)
        throw OutputError("--tile: expected a width and a height, both positive");
    if (job.frames && job.frames->empty())
        throw OutputError("--frames: empty frame list (expected frames like 1-48, 1-100:4 or 1,5,10-12)");
}

FlipbookReport render_flipbook(const Scene &loaded, const FlipbookJob &job, const JobCallbacks &cb) {
    check_flipbook_job(job);
    const auto start = std::chrono::steady_clock::now();
    ImageWriteOptions write = image_write_options(loaded, std::nullopt);
    Scene scene = loaded;
    std::vector<int> all;
    for (int f = scene.animation.start; f <= scene.animation.end; ++f)
        all.push_back(f);
    const std::vector<int> frames = frames_in_range(scene, job.frames.value_or(all), cb.warning);
    if (frames.empty())
        throw OutputError("--frames: no frame asked for is in the scene's range " +
                          std::to_string(scene.animation.start) + "-" + std::to_string(scene.animation.end));
    FlipbookReport report;
    report.frames = int(frames.size());
    report.columns = int(std::ceil(std::sqrt(double(report.frames))));
    report.rows = (report.frames + report.columns - 1) / report.columns;
    if (job.columns > 0) {
        if (double(job.columns) * job.rows < report.frames)
            throw OutputError("--grid " + std::to_string(job.columns) + "x" + std::to_string(job.rows) + " has " +
                              std::to_string(job.columns * job.rows) + " cells for " + std::to_string(report.frames) +
                              " frames");
        report.columns = job.columns;
        report.rows = job.rows;
    }
    if (job.tile_width > 0) {
        scene.image.width = job.tile_width;
        scene.image.height = job.tile_height;
    }
    const int tw = scene.image.width, th = scene.image.height, columns = report.columns, rows = report.rows;
    report.tile_width = tw;
    report.tile_height = th;
    if (double(tw) * columns * double(th) * rows > 1.1e9)
        throw OutputError("the sheet would be " + std::to_string(tw * columns) + "x" + std::to_string(th * rows) +
                          " pixels: choose a smaller --tile");
    // The sheet (RGBA) beside each frame's render.
    require_memory(double(tw) * columns * double(th) * rows * 4 * sizeof(float) + render_memory(scene),
                   "a sprite sheet of " + std::to_string(tw * columns) + "x" + std::to_string(th * rows), job.threads);

    Image sheet(tw * columns, th * rows);
    for (int n = 0; n < report.frames; ++n) {
        FrameReport r;
        r.frame = frames[size_t(n)];
        r.index = size_t(n);
        r.count = frames.size();
        r.output = job.output;
        if (cb.frame)
            cb.frame(r);
        const std::optional<Image> tile = render_frame(scene_at_frame(scene, r.frame), job.threads, cb, r.stats);
        if (!tile) {
            r.status = FrameReport::Status::Cancelled;
            if (cb.frame)
                cb.frame(r);
            report.cancelled = true;
            report.seconds = seconds_since(start);
            return report;
        }
        // Row-major from the top left.
        const int x0 = (n % columns) * tw, y0 = (n / columns) * th;
        for (int y = 0; y < th; ++y)
            std::copy(tile->pixel(0, y), tile->pixel(0, y) + 4 * tw, sheet.pixel(x0, y0 + y));
        r.status = FrameReport::Status::Rendered;
        if (cb.frame)
            cb.frame(r);
    }
    const bool png = image_format_for(job.output) == ImageFormat::Png;
    write.metadata = image_metadata(&scene, std::nullopt);
    write.straight_alpha = png;
    write_image(job.output, sheet, write);

    // The layout, as flipbook nodes (Unity's Texture Sheet Animation, Unreal's Flipbook) take it.
    report.fps = sheet_fps(scene, frames);
    toml::array frame_numbers;
    for (int f : frames)
        frame_numbers.push_back(f);
    const toml::table layout{
        {"image", job.output.filename().string()},
        {"frames", report.frames},
        {"columns", columns},
        {"rows", rows},
        {"tile_width", tw},
        {"tile_height", th},
        {"width", tw * columns},
        {"height", th * rows},
        {"fps", report.fps},
        {"order", "row-major from the top left"},
        {"alpha", png ? "straight" : "premultiplied"},
        {"frame_numbers", std::move(frame_numbers)},
    };
    report.layout = fs::path(job.output).replace_extension(".json");
    write_text_atomically(report.layout, json_text(layout));
    report.seconds = seconds_since(start);
    return report;
}

void write_text_atomically(const fs::path &path, const std::string &text) {
    const fs::path tmp = temporary_path_for(path);
    {
        std::ofstream out(tmp, std::ios::binary);
        out << text;
        if (!out.flush()) {
            std::error_code ignored;
            fs::remove(tmp, ignored);
            throw OutputError(path.string() + ": cannot write");
        }
    }
    std::error_code ec;
    fs::rename(tmp, path, ec);
    if (ec) {
        fs::remove(tmp, ec);
        throw OutputError(path.string() + ": " + ec.message());
    }
}

} // namespace pyroclast
