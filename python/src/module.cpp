// The pyroclast Python module (nanobind): the scene, its keys as attributes, rendering to numpy,
// image writing and baking, mirroring the C++ library one to one in snake_case.
#include "pyroclast/animation.h"
#include "pyroclast/bake.h"
#include "pyroclast/image_io.h"
#include "pyroclast/light_cache.h"
#include "pyroclast/memory.h"
#include "pyroclast/noise.h"
#include "pyroclast/pipeline.h"
#include "pyroclast/points.h"
#include "pyroclast/preview.h"
#include "pyroclast/render.h"
#include "pyroclast/scene_file.h"

#include "entry_binding.h"

#include <nanobind/nanobind.h>
#include <nanobind/ndarray.h>
#include <nanobind/stl/bind_vector.h>
#include <nanobind/stl/filesystem.h>
#include <nanobind/stl/optional.h>
#include <nanobind/stl/pair.h>
#include <nanobind/stl/string.h>
#include <nanobind/stl/vector.h>

#include <array>
#include <cmath>
#include <atomic>
#include <chrono>
#include <condition_variable>
#include <filesystem>
#include <mutex>
#include <thread>

namespace nb = nanobind;
using namespace nb::literals;
using namespace pyroclast;
using pyroclast::python::EntryBinding;
using pyroclast::python::key_value;

// A point, direction or colour: any sequence of 3 numbers in, a tuple of 3 floats out.
namespace nanobind::detail {
template <> struct type_caster<Imath::V3d> {
    NB_TYPE_CASTER(Imath::V3d, const_name("tuple[float, float, float]"))

    bool from_python(handle src, uint8_t, cleanup_list *) noexcept {
        if (PyUnicode_Check(src.ptr()) || PyBytes_Check(src.ptr()))
            return false;
        PyObject *seq = PySequence_Fast(src.ptr(), "");
        if (!seq) {
            PyErr_Clear();
            return false;
        }
        bool ok = PySequence_Fast_GET_SIZE(seq) == 3;
        for (Py_ssize_t i = 0; ok && i < 3; ++i) {
            const double v = PyFloat_AsDouble(PySequence_Fast_GET_ITEM(seq, i));
            if (v == -1.0 && PyErr_Occurred()) {
                PyErr_Clear();
                ok = false;
            }
            value[int(i)] = v;
        }
        Py_DECREF(seq);
        return ok;
    }

    static handle from_cpp(const Imath::V3d &v, rv_policy, cleanup_list *) noexcept {
        return Py_BuildValue("(ddd)", v.x, v.y, v.z);
    }
};
} // namespace nanobind::detail

NB_MAKE_OPAQUE(std::vector<Light>)
NB_MAKE_OPAQUE(std::vector<Puff>)
NB_MAKE_OPAQUE(std::vector<Volume>)
NB_MAKE_OPAQUE(std::vector<Points>)

namespace {

// A render stopped by the cancel event it was given.
struct RenderCancelled : std::exception {
    const char *what() const noexcept override { return "the render was cancelled"; }
};

using Vec3Array = nb::ndarray<const double, nb::shape<-1, 3>, nb::c_contig, nb::device::cpu>;
using ValueArray = nb::ndarray<const double, nb::ndim<1>, nb::c_contig, nb::device::cpu>;
using SeedArray = nb::ndarray<const int64_t, nb::ndim<1>, nb::c_contig, nb::device::cpu>;

// Scene.add_points: one puff per row, as a [[points]] entry makes them from a file's rows.
void add_points(Scene &scene, Vec3Array positions, std::optional<ValueArray> radius, std::optional<Vec3Array> color,
                std::optional<ValueArray> density, std::optional<SeedArray> seed, const std::optional<Puff> &puff,
                uint32_t seed_offset, const Imath::V3d &translate, double scale, std::optional<ValueArray> temperature,
                std::optional<ValueArray> anisotropy) {
    const size_t n = positions.shape(0);
    auto check = [n](size_t rows, const char *name) {
        if (rows != n)
            throw SceneError("add_points", 0, 0,
                             std::string(name) + ": expected " + std::to_string(n) + " rows, one per position, got " +
                                 std::to_string(rows));
    };
    PointArrays a;
    a.count = n;
    a.xyz = positions.data();
    if (radius) {
        check(radius->shape(0), "radius");
        a.radius = radius->data();
    }
    if (color) {
        check(color->shape(0), "color");
        a.rgb = color->data();
    }
    if (density) {
        check(density->shape(0), "density");
        a.density = density->data();
    }
    if (seed) {
        check(seed->shape(0), "seed");
        a.seed = seed->data();
    }
    if (temperature) {
        check(temperature->shape(0), "temperature");
        a.temperature = temperature->data();
    }
    if (anisotropy) {
        check(anisotropy->shape(0), "anisotropy");
        a.anisotropy = anisotropy->data();
    }
    if (!(scale > 0) || !std::isfinite(scale))
        throw SceneError("add_points", 0, 0, "scale: must be > 0, got " + std::to_string(scale));
    Points entry;
    entry.puff = puff.value_or(Puff());
    entry.seed_offset = seed_offset;
    entry.translate = translate;
    entry.scale = scale;
    append_points(entry, a, "add_points", scene.puffs);
}

// A [[volume]] or [[points]] entry made in Python: errors about its file name "scene" as the
// entry's source, where a file's entries name the scene file.
template <class Entry> Entry made_in_python() {
    Entry e;
    e.source = "scene";
    return e;
}

using RgbaArray = nb::ndarray<nb::numpy, float, nb::ndim<3>>;

PyObject *g_scene_error = nullptr;

// An edited scene, checked as a file would be: the same ranges, types and rules. The lines of
// the generated TOML mean nothing to the user, so errors name the entry and key alone.
Scene validated(const Scene &scene) {
    Scene out;
    // The config as it was found from the scene's folder: the text below has no folder.
    Scene located = scene;
    if (!scene.image.ocio_config_path.empty())
        located.image.ocio_config = scene.image.ocio_config_path;
    try {
        out = parse_scene(to_toml(located), "scene");
    } catch (const SceneError &e) {
        // Only a message about an entry needs the note on how entries are counted.
        const bool entry = e.message().find("[[") != std::string::npos;
        throw SceneError("scene", 0, 0,
                         e.message() + (entry ? " (entries counted from 1 here: puffs[0] is [[puff]] 1)" : ""));
    }
    out.image.ocio_config = scene.image.ocio_config;
    out.image.ocio_config_path = scene.image.ocio_config_path;
    for (size_t i = 0; i < out.volumes.size(); ++i)
        out.volumes[i].path = scene.volumes[i].path;
    // Files as they were found from the scene's folder, and errors about them where they are
    // written in the scene file.
    for (size_t i = 0; i < out.points.size(); ++i) {
        Points &p = out.points[i];
        const Points &q = scene.points[i];
        p.path = q.path;
        p.source = q.source;
        p.line = q.line;
        p.column = q.column;
    }
    return out;
}

std::string choice_error(const char *key, const std::string &got, const char *allowed) {
    return std::string(key) + ": expected one of " + allowed + ", got '" + got + "'";
}

BackgroundBlend blend_of(const std::string &s) {
    if (s == "over")
        return BackgroundBlend::Over;
    if (s == "add")
        return BackgroundBlend::Add;
    throw nb::value_error(choice_error("background_blend", s, "'over', 'add'").c_str());
}

// Runs `work` on its own thread with the GIL released, while this (the Python) thread polls for
// Ctrl-C and reports progress: signals reach Python's main thread only, and progress
// callbacks then run where Python code expects them. Returns false when interrupted.
template <class Work>
void run_interruptible(Work work, std::atomic<bool> &cancel, const std::function<void()> &poll) {
    std::exception_ptr error;
    std::optional<nb::python_error> python_error;
    std::mutex m;
    std::condition_variable cv;
    bool finished = false;
    {
        nb::gil_scoped_release release;
        std::thread worker([&] {
            try {
                work();
            } catch (...) {
                error = std::current_exception();
            }
            std::lock_guard lock(m);
            finished = true;
            cv.notify_one();
        });
        std::unique_lock lock(m);
        while (!finished) {
            cv.wait_for(lock, std::chrono::milliseconds(10));
            if (finished || python_error)
                continue;
            lock.unlock();
            {
                nb::gil_scoped_acquire acquire;
                try {
                    if (PyErr_CheckSignals() != 0)
                        throw nb::python_error();
                    poll();
                } catch (nb::python_error &e) {
                    python_error.emplace(std::move(e));
                    cancel = true;
                }
            }
            lock.lock();
        }
        lock.unlock();
        worker.join();
    }
    if (python_error)
        throw std::move(*python_error);
    if (error)
        std::rethrow_exception(error);
}

// The render of a frame, on its own thread (see run_interruptible). `cancel`: None or an object
// with is_set() (a threading.Event), polled every 10 ms: once set, the render stops and raises
// Cancelled. `stats`: None or a dict, filled with what the render did.
std::unique_ptr<Image> render_image(const Scene &scene, int threads, nb::object progress, std::optional<double> frame,
                                    nb::object cancel_event = nb::none(), nb::object stats_out = nb::none()) {
    if (threads < 0)
        throw nb::value_error("threads: must be >= 0 (0 = all cores)");
    const Scene checked = scene_at_frame(validated(scene), frame.value_or(scene.animation.start));
    std::atomic<bool> cancel{false};
    std::atomic<uint64_t> done{0}, total{0};
    std::vector<std::string> warnings;
    RenderOptions options;
    options.threads = threads;
    options.cancel = &cancel;
    options.progress = [&](const RenderProgress &p) {
        done = p.pixels_done;
        total = p.pixels_total;
    };
    options.warning = [&](const std::string &w) { warnings.push_back(w); };
    auto image = std::make_unique<Image>();
    RenderStats stats;
    uint64_t reported = ~uint64_t(0);
    bool cancelled = false;
    run_interruptible([&] { *image = render(checked, options, &stats); }, cancel, [&] {
        if (!cancel_event.is_none() && nb::cast<bool>(cancel_event.attr("is_set")())) {
            cancelled = true;
            cancel = true;
        }
        if (!progress.is_none() && total > 0 && done != reported) {
            reported = done;
            progress(double(reported) / double(total));
        }
    });
    if (cancelled || stats.cancelled)
        throw RenderCancelled();
    if (!progress.is_none() && reported != total)
        progress(1.0);
    if (!stats_out.is_none()) {
        nb::dict d = nb::cast<nb::dict>(stats_out);
        d["seconds"] = stats.seconds;
        d["camera_rays"] = stats.camera_rays;
        d["camera_samples"] = stats.samples.camera_samples;
        d["shadow_samples"] = stats.samples.shadow_samples;
        d["light_cache_bytes"] = stats.light_cache_bytes;
        d["light_cache_samples"] = stats.light_cache_samples;
        d["light_cache_layout"] = stats.light_cache_layout;
        d["sky_cache_bytes"] = stats.sky_cache_bytes;
        d["scattering_walks"] = stats.scattering_walks;
        d["scattering_bytes"] = stats.scattering_bytes;
        d["warnings"] = warnings;
    }
    return image;
}

// A numpy array that owns `values`, of the given shape.
template <size_t D> nb::ndarray<nb::numpy, float, nb::ndim<D>> owned_array(std::vector<float> &&values, std::array<size_t, D> shape) {
    auto *held = new std::vector<float>(std::move(values));
    nb::capsule owner(held, [](void *p) noexcept { delete static_cast<std::vector<float> *>(p); });
    return nb::ndarray<nb::numpy, float, nb::ndim<D>>(held->data(), D, shape.data(), owner);
}

RgbaArray render_scene(const Scene &scene, int threads, nb::object progress, std::optional<double> frame,
                       nb::object cancel, nb::object stats) {
    std::unique_ptr<Image> image = render_image(scene, threads, progress, frame, cancel, stats);
    const size_t h = size_t(image->height()), w = size_t(image->width());
    return owned_array<3>(std::move(image->data()), {h, w, 4});
}

nb::dict render_layers(const Scene &scene, int threads, nb::object progress, std::optional<double> frame) {
    std::unique_ptr<Image> image = render_image(scene, threads, progress, frame);
    const size_t h = size_t(image->height()), w = size_t(image->width());
    std::vector<float> T(h * w);
    for (size_t i = 0; i < h * w; ++i)
        T[i] = 1.0f - image->data()[i * 4 + 3];
    nb::dict out;
    out["depth"] = owned_array<2>(std::move(image->depth()), {h, w});
    out["transmittance"] = owned_array<2>(std::move(T), {h, w});
    out["rgba"] = owned_array<3>(std::move(image->data()), {h, w, 4});
    return out;
}

void write_rgba(const std::filesystem::path &path,
                nb::ndarray<const float, nb::shape<-1, -1, 4>, nb::c_contig, nb::device::cpu> rgba,
                const Imath::V3d &background, const std::string &blend, const Scene *scene, bool alpha,
                std::optional<int> frame,
                std::optional<nb::ndarray<const float, nb::ndim<2>, nb::c_contig, nb::device::cpu>> depth,
                bool transmittance) {
    if (!image_format_for(path))
        throw nb::value_error((path.string() + ": unknown image extension '" + path.extension().string() +
                               "' (expected " + image_extensions() + ")")
                                  .c_str());
    Image image(int(rgba.shape(1)), int(rgba.shape(0)));
    std::copy(rgba.data(), rgba.data() + rgba.size(), image.data().begin());
    ImageWriteOptions o;
    o.background = to_color(background);
    o.background_blend = blend_of(blend);
    if (alpha && image_format_for(path) != ImageFormat::Png)
        throw nb::value_error("alpha: straight alpha is for .png files (EXR always carries premultiplied alpha)");
    o.straight_alpha = alpha;
    if ((depth || transmittance) && image_format_for(path) != ImageFormat::Exr)
        throw nb::value_error("depth and transmittance layers need an .exr file");
    if (depth) {
        if (depth->shape(0) != rgba.shape(0) || depth->shape(1) != rgba.shape(1))
            throw nb::value_error("depth: expected the shape (height, width) of rgba");
        image.depth().assign(depth->data(), depth->data() + depth->size());
        o.aovs.depth = true;
    }
    o.aovs.transmittance = transmittance;
    o.metadata = image_metadata(scene, frame);
    // PNG and BMP through the scene's display and view (or $OCIO's defaults, or the sRGB curve).
    o.display.emplace(display_settings(scene ? scene->image : ImageSettings{}));
    nb::gil_scoped_release release;
    write_image(path, image, o);
}

const char *status_name(FrameReport::Status s) {
    switch (s) {
    case FrameReport::Status::Started:
        return "started";
    case FrameReport::Status::Rendered:
        return "rendered";
    case FrameReport::Status::Skipped:
        return "skipped";
    case FrameReport::Status::Failed:
        return "failed";
    case FrameReport::Status::Cancelled:
        return "cancelled";
    }
    return "";
}

// A job's progress as the worker thread leaves it for the Python thread's poll.
struct JobProgress {
    std::mutex m;
    int frame = 0;
    size_t index = 0, count = 0;
    double fraction = 0;
    uint64_t generation = 0; // bumped at every change
};

// Runs a pipeline job on its own thread (run_interruptible): `progress(frame, index, count,
// fraction)` on the Python thread, `cancel` an object with is_set(); raises Cancelled.
template <class Work>
void run_job(Work work, nb::object progress, nb::object cancel_event, JobCallbacks &cb, std::atomic<bool> &cancel,
             std::vector<std::string> &warnings) {
    JobProgress state;
    std::mutex warnings_m;
    cb.cancel = &cancel;
    cb.warning = [&](const std::string &w) {
        std::lock_guard lock(warnings_m);
        if (std::find(warnings.begin(), warnings.end(), w) == warnings.end())
            warnings.push_back(w);
    };
    cb.frame = [&](const FrameReport &r) {
        std::lock_guard lock(state.m);
        state.frame = r.frame;
        state.index = r.index;
        state.count = r.count;
        state.fraction = r.status == FrameReport::Status::Started ? 0.0 : 1.0;
        ++state.generation;
    };
    cb.progress = [&](const RenderProgress &p) {
        std::lock_guard lock(state.m);
        state.fraction = p.pixels_total > 0 ? double(p.pixels_done) / double(p.pixels_total) : 0.0;
        ++state.generation;
    };
    uint64_t reported = 0;
    auto report = [&] {
        if (progress.is_none())
            return;
        int frame;
        size_t index, count;
        double fraction;
        {
            std::lock_guard lock(state.m);
            if (state.generation == reported)
                return;
            reported = state.generation;
            frame = state.frame;
            index = state.index;
            count = state.count;
            fraction = state.fraction;
        }
        progress(frame, index, count, fraction);
    };
    bool cancelled = false;
    run_interruptible(work, cancel, [&] {
        if (!cancel_event.is_none() && nb::cast<bool>(cancel_event.attr("is_set")())) {
            cancelled = true;
            cancel = true;
        }
        report();
    });
    report(); // the last frame's end, after the poll's last turn
    if (cancelled)
        throw RenderCancelled();
}

nb::dict render_to_file(const Scene &scene, const std::filesystem::path &output, std::optional<std::vector<int>> frames,
                        int threads, bool alpha, const std::vector<std::string> &aovs, bool skip_existing,
                        std::optional<std::filesystem::path> stats, nb::object progress, nb::object cancel_event) {
    if (threads < 0)
        throw nb::value_error("threads: must be >= 0 (0 = all cores)");
    RenderJob job;
    job.output = output;
    job.frames = std::move(frames);
    job.threads = threads;
    job.straight_alpha = alpha;
    job.aovs = parse_aovs(aovs);
    job.skip_existing = skip_existing;
    job.stats = stats.value_or(std::filesystem::path());
    check_render_job(job);
    const Scene checked = validated(scene);
    std::atomic<bool> cancel{false};
    std::vector<std::string> warnings;
    JobCallbacks cb;
    JobReport report;
    run_job([&] { report = render_job(checked, job, cb); }, progress, cancel_event, cb, cancel, warnings);
    if (report.cancelled)
        throw RenderCancelled();
    nb::list per_frame;
    for (const FrameReport &r : report.frames) {
        nb::dict d;
        d["frame"] = r.frame;
        d["output"] = r.output;
        d["status"] = status_name(r.status);
        d["seconds"] = r.stats.seconds;
        if (!r.error.empty())
            d["error"] = r.error;
        per_frame.append(d);
    }
    nb::dict out;
    out["frames"] = per_frame;
    out["rendered"] = report.rendered;
    out["skipped"] = report.skipped;
    out["failed"] = report.failed;
    out["seconds"] = report.seconds;
    out["warnings"] = warnings;
    return out;
}

nb::dict flipbook_to_file(const Scene &scene, const std::filesystem::path &output, std::optional<std::vector<int>> frames,
                          std::optional<std::pair<int, int>> grid, std::optional<std::pair<int, int>> tile, int threads,
                          nb::object progress, nb::object cancel_event) {
    if (threads < 0)
        throw nb::value_error("threads: must be >= 0 (0 = all cores)");
    FlipbookJob job;
    job.output = output;
    job.frames = std::move(frames);
    job.threads = threads;
    if (grid)
        std::tie(job.columns, job.rows) = *grid;
    if (tile)
        std::tie(job.tile_width, job.tile_height) = *tile;
    check_flipbook_job(job);
    const Scene checked = validated(scene);
    std::atomic<bool> cancel{false};
    std::vector<std::string> warnings;
    JobCallbacks cb;
    FlipbookReport report;
    run_job([&] { report = render_flipbook(checked, job, cb); }, progress, cancel_event, cb, cancel, warnings);
    if (report.cancelled)
        throw RenderCancelled();
    nb::dict out;
    out["frames"] = report.frames;
    out["grid"] = nb::make_tuple(report.columns, report.rows);
    out["tile"] = nb::make_tuple(report.tile_width, report.tile_height);
    out["fps"] = report.fps;
    out["layout"] = report.layout;
    out["seconds"] = report.seconds;
    out["warnings"] = warnings;
    return out;
}

nb::dict bake_scene(const Scene &scene, std::optional<std::filesystem::path> path, double voxel_size, int threads,
                    std::optional<double> frame) {
    if (voxel_size < 0)
        throw nb::value_error("voxel_size: must be > 0 (or 0 for the scene's march.step)");
    if (threads < 0)
        throw nb::value_error("threads: must be >= 0 (0 = all cores)");
    const Scene resolved = validated(scene);
    const Scene checked = scene_at_frame(resolved, frame.value_or(resolved.animation.start));
    std::atomic<bool> cancel{false};
    BakeOptions options;
    options.voxel_size = voxel_size;
    options.threads = threads;
    options.cancel = &cancel;
    BakeStats stats;
    auto dense = std::make_unique<DenseGrid>();
    if (path) {
        if (path->extension() != ".vdb")
            throw nb::value_error((path->string() + ": expected the extension .vdb").c_str());
        run_interruptible([&] { stats = bake_vdb(checked, to_toml(resolved), *path, options); }, cancel, [] {});
    } else {
        run_interruptible([&] { *dense = bake_dense(checked, options, &stats); }, cancel, [] {});
    }
    nb::dict out;
    out["voxel_size"] = stats.voxel_size;
    out["voxels_sampled"] = stats.voxels_sampled;
    out["active_voxels"] = stats.active_voxels;
    out["bytes"] = stats.bytes;
    out["seconds"] = stats.seconds;
    if (path) {
        out["path"] = *path;
        out["leaves"] = stats.leaves;
        out["bounds"] = nb::make_tuple(stats.ws_min, stats.ws_max);
        return out;
    }
    const size_t nx = size_t(dense->nx), ny = size_t(dense->ny), nz = size_t(dense->nz);
    auto *grid = dense.release();
    nb::capsule owner(grid, [](void *p) noexcept { delete static_cast<DenseGrid *>(p); });
    out["density"] = nb::ndarray<nb::numpy, float, nb::ndim<3>>(grid->density.data(), {nz, ny, nx}, owner);
    out["color"] = nb::ndarray<nb::numpy, float, nb::ndim<4>>(grid->color.data(), {nz, ny, nx, 3}, owner);
    out["origin"] = grid->ws_origin;
    out["index"] = nb::make_tuple(grid->index[0], grid->index[1], grid->index[2]);
    return out;
}

// Scene.estimate: what `pyroclast check` estimates, before any render.
nb::dict estimate_scene(const Scene &scene, std::optional<double> frame) {
    const Scene resolved = validated(scene);
    const Scene checked = scene_at_frame(resolved, frame.value_or(resolved.animation.start));
    WorkEstimate est;
    double memory = 0, cache = 0;
    MemoryLimit limit;
    {
        nb::gil_scoped_release release;
        est = estimate_work(checked);
        memory = render_memory(checked);
        cache = light_cache_memory_budget(checked);
        limit = memory_limit(0);
    }
    nb::dict out;
    out["camera_samples"] = est.camera_samples;
    out["shadow_samples"] = est.shadow_samples;
    out["memory_bytes"] = memory;
    out["light_cache_bytes"] = cache;
    out["memory_limit_bytes"] = limit.bytes;
    out["memory_limit_reason"] = limit.reason;
    return out;
}

} // namespace

NB_MODULE(_pyroclast, m) {
    m.doc() = "Pyroclast: a volume renderer for procedural pyroclastic puffs";
    m.attr("__version__") = PYROCLAST_VERSION;
    m.attr("SCENE_FORMAT") = kSceneFormat;

    g_scene_error = PyErr_NewExceptionWithDoc(
        "pyroclast.SceneError",
        "A scene the user can fix: a ValueError carrying .file, .line and .column (from 1; 0 when "
        "unknown) and .message (without the location).",
        PyExc_ValueError, nullptr);
    m.attr("SceneError") = nb::handle(g_scene_error);
    nb::exception<ImageError>(m, "ImageError", PyExc_OSError);
    // An output path or option that does not fit: a ValueError, as a bad argument is.
    nb::exception<OutputError>(m, "OutputError", PyExc_ValueError);
    // Work too large for this process's memory: Python's own MemoryError, with the estimate and
    // the limit in its message.
    nb::exception<MemoryLimitError>(m, "MemoryLimitError", PyExc_MemoryError);
    // A render stopped by its cancel event.
    nb::exception<RenderCancelled>(m, "Cancelled");
    nb::register_exception_translator([](const std::exception_ptr &p, void *) {
        try {
            std::rethrow_exception(p);
        } catch (const SceneError &e) {
            nb::object error = nb::handle(g_scene_error)(e.what());
            error.attr("file") = e.source();
            error.attr("line") = e.line();
            error.attr("column") = e.column();
            error.attr("message") = e.message();
            PyErr_SetObject(g_scene_error, error.ptr());
        }
    });

    EntryBinding<ImageSettings>(m, "ImageSettings", "The [image] table")
        .key(
            "ocio_config", [](const ImageSettings &im) { return im.ocio_config; },
            [](ImageSettings &im, nb::handle h) {
                im.ocio_config = im.ocio_config_path = key_value<std::string>("ImageSettings", "ocio_config", h);
            },
            "the OpenColorIO config of PNG and BMP pixels ('': $OCIO, or the sRGB curve); set from Python, a "
            "relative path is from the current folder")
        .keys(Section::Image, {"ocio_config"});

    EntryBinding<CameraSettings>(m, "CameraSettings", "The [camera] table (world space)").keys(Section::Camera);

    EntryBinding<MarchSettings>(m, "MarchSettings", "The [march] table").keys(Section::March);

    EntryBinding<Light>(m, "Light", "A [[light]] entry: a point, directional or spot light (scene format 5)")
        .keys(Section::Light)
        .init([] { return Light{}; }, {"position", "color"});

    EntryBinding<Puff>(m, "Puff", "A [[puff]] entry: a sphere displaced by fBm")
        .keys(Section::Puff)
        .init([] { return Puff{}; },
              {"center", "radius", "color", "density", "thickness", "amplitude", "frequency", "octaves", "softness",
               "seed"})
        .cls()
        .def_prop_ro("bounding_radius", [](const Puff &p) { return bounding_radius(p); },
                     "radius outside which the density is zero, world units");

    EntryBinding<Volume>(m, "Volume", "A [[volume]] entry: an OpenVDB density grid placed in the world")
        .key(
            "file", [](const Volume &v) { return v.file; },
            [](Volume &v, nb::handle h) { v.file = v.path = key_value<std::string>("Volume", "file", h); },
            "the OpenVDB file; set from Python, a relative path is from the current folder")
        .keys(Section::Volume, {"file", "color"})
        .key(
            "color_grid",
            [](const Volume &v) { return v.color_grid.empty() ? std::nullopt : std::optional(v.color_grid); },
            [](Volume &v, nb::handle h) {
                v.color_grid = h.is_none() ? "" : key_value<std::string>("Volume", "color_grid", h);
            },
            "name of a vec3s colour grid, or None for the constant colour (the file's color = \"NAME\")")
        .key("color", &Volume::color, "c where there is no colour grid")
        .init(made_in_python<Volume>,
            {"file", "grid", "color_grid", "color", "density", "translate", "scale"}, {"file"})
        .cls()
        .def_ro("path", &Volume::path, "the file as opened (relative paths resolved)");

    EntryBinding<Points>(m, "Points", "A [[points]] entry: one puff per point of a CSV or OpenVDB points file")
        .key(
            "file", [](const Points &p) { return p.file; },
            [](Points &p, nb::handle h) { p.file = p.path = key_value<std::string>("Points", "file", h); },
            "the points file (a run of # is the frame number); set from Python, a relative path is from the current folder")
        .nested("puff", &Points::puff, "the values of points that do not carry their own (center unused)")
        .key("seed_offset", &Points::seed_offset, "a point without a seed takes its index from 1 plus this")
        .keys(Section::Points, {"file", "seed"})
        .init(made_in_python<Points>,
            {"file"}, {"file"})
        .cls()
        .def_rw("path", &Points::path,
                "the file as opened (relative paths resolved, # kept); set it to open another file while the scene "
                "keeps `file` as written");

    nb::bind_vector<std::vector<Light>, nb::rv_policy::reference_internal>(m, "LightList");
    nb::bind_vector<std::vector<Points>, nb::rv_policy::reference_internal>(m, "PointsList");
    EntryBinding<SkySettings>(m, "SkySettings", "The [sky] table (format 5): light from every direction, self-shadowed")
        .keys(Section::Sky);

    nb::bind_vector<std::vector<Puff>, nb::rv_policy::reference_internal>(m, "PuffList");
    nb::bind_vector<std::vector<Volume>, nb::rv_policy::reference_internal>(m, "VolumeList");

    nb::class_<Scene>(m, "Scene", "A scene: what a scene file describes, every default filled in")
        .def(nb::init<>(), "An empty scene of format 1 with every default")
        .def_static(
            "load", [](const std::filesystem::path &path, const std::vector<std::string> &overrides) {
                return load_scene(path, overrides);
            },
            "path"_a, "overrides"_a = std::vector<std::string>{},
            "Reads a scene file; overrides as the command line's --set (entries counted from 1)")
        .def_static(
            "from_toml",
            [](const std::string &text, const std::vector<std::string> &overrides, const std::filesystem::path &base_dir,
               const std::string &name) { return parse_scene(text, name, overrides, base_dir); },
            "text"_a, "overrides"_a = std::vector<std::string>{}, "base_dir"_a = std::filesystem::path(),
            "name"_a = "scene",
            "Reads a scene from TOML text; [[volume]] and [[points]] files are found from base_dir, and "
            "errors name the text `name` (file:line:column)")
        .def("to_toml", [](const Scene &s) { return to_toml(s); }, "The scene as a complete TOML document")
        .def("at_frame", [](const Scene &s, double frame) { return scene_at_frame(s, frame); }, "frame"_a,
             "The still scene at a frame: keyframes interpolated, evolving noise advanced")
        .def_prop_ro("frames", [](const Scene &s) { return std::make_pair(s.animation.start, s.animation.end); },
                     "(start, end) of the [animation] range, inclusive")
        .def_prop_ro("fps", [](const Scene &s) { return s.animation.fps; })
        .def("validate", [](const Scene &s) { validated(s); },
             "Raises SceneError where the scene breaks the format's rules (as a file would)")
        .def_rw("format", &Scene::format)
        .def_rw("image", &Scene::image)
        .def_rw("camera", &Scene::camera)
        .def_rw("march", &Scene::march)
        .def_rw("lights", &Scene::lights, "the [[light]] entries, indexed from 0")
        .def_rw("sky", &Scene::sky, "the [sky] table (format 5)")
        .def_rw("puffs", &Scene::puffs, "the [[puff]] entries, indexed from 0")
        .def_rw("volumes", &Scene::volumes, "the [[volume]] entries, indexed from 0")
        .def_rw("points", &Scene::points, "the [[points]] entries, indexed from 0 (read into puffs at render)")
        .def("add_points", &add_points, "positions"_a, "radius"_a = nb::none(), "color"_a = nb::none(),
             "density"_a = nb::none(), "seed"_a = nb::none(), "puff"_a = nb::none(), "seed_offset"_a = 0,
             "translate"_a = Imath::V3d(0, 0, 0), "scale"_a = 1.0, "temperature"_a = nb::none(),
             "anisotropy"_a = nb::none(),
             "Appends one puff per point, as a [[points]] entry does for a file's rows: positions (N, 3) "
             "are x, y, z in world units (right-handed, y up) before scale and translate; radius (N,), "
             "color (N, 3) linear RGB, density (N,), seed (N,) integers, and from scene format 5 "
             "temperature (N,) kelvin (each point's T_core) and anisotropy (N,) are optional per point; "
             "puff gives every other key (and the values of points without their own); a point "
             "without a seed takes its index from 1 plus seed_offset")
        .def("render", &render_scene, "threads"_a = 0, "progress"_a = nb::none(), "frame"_a = nb::none(),
             "cancel"_a = nb::none(), "stats"_a = nb::none(),
             "Renders `frame` (default: the scene's first) to a float32 array of shape (height, width, 4): premultiplied linear RGBA "
             "without the background, row 0 at the top, alpha = 1 − T. The GIL is released; "
             "progress(fraction) is called on this thread; Ctrl-C stops the render, and so does cancel "
             "(a threading.Event, polled every 10 ms) once set, raising Cancelled; stats, a dict, is "
             "filled with what the render did (seconds, samples, caches, warnings)")
        .def(
            "preview",
            [](const Scene &scene, std::optional<double> frame) {
                const Scene checked = scene_at_frame(validated(scene), frame.value_or(scene.animation.start));
                Image image;
                {
                    nb::gil_scoped_release release;
                    image = render_preview(checked);
                }
                const size_t h = size_t(image.height()), w = size_t(image.width());
                return owned_array<3>(std::move(image.data()), {h, w, 4});
            },
            "frame"_a = nb::none(),
            "The layout preview of `pyroclast preview` (each puff's sphere, its bounding sphere, the lights) "
            "as a float32 (height, width, 4) array, opaque, in linear light")
        .def("render_layers", &render_layers, "threads"_a = 0, "progress"_a = nb::none(), "frame"_a = nb::none(),
             "As render, with the command line's --aov layers: a dict of rgba (height, width, 4), depth "
             "(height, width: opacity-weighted camera-space depth, 0 where alpha is 0) and "
             "transmittance (height, width: 1 − alpha)")
        .def(
            "display_views",
            [](const Scene &s) {
                nb::dict out;
                const DisplaySettings d = display_settings(validated(s).image);
                if (!d.ocio_config.empty())
                    for (const auto &[display, views] : display_views(d.ocio_config))
                        out[display.c_str()] = views;
                return out;
            },
            "The displays of the scene's OpenColorIO config ([image] ocio_config, else $OCIO) and each "
            "one's views, defaults first: {display: [view, ...]}; empty without a config")
        .def("estimate", &estimate_scene, "frame"_a = nb::none(),
             "What `pyroclast check` estimates for the frame (None: the first), before any work: "
             "camera_samples and shadow_samples (upper bounds: no early termination, every shadow ray "
             "marched), memory_bytes (render_memory: image, puffs, file pixels), light_cache_bytes "
             "(the cache's budget), memory_limit_bytes and memory_limit_reason (what this process may use)")
        .def("bake", &bake_scene, "path"_a = nb::none(), "voxel_size"_a = 0.0, "threads"_a = 0, "frame"_a = nb::none(),
             "Bakes the density to an OpenVDB file at path (density and color grids), or with no "
             "path to dense arrays: a dict with density (nz, ny, nx), color (nz, ny, nx, 3), "
             "origin (the centre of voxel [0, 0, 0], world space) and voxel_size. voxel_size 0 = "
             "the scene's march.step")
        .def("__repr__", [](const Scene &s) {
            return "<pyroclast.Scene " + std::to_string(s.image.width) + "x" + std::to_string(s.image.height) + ", " +
                   std::to_string(s.puffs.size()) + " puffs, " + std::to_string(s.lights.size()) + " lights, " +
                   std::to_string(s.volumes.size()) + " volumes>";
        });

    m.def(
        "write_image",
        [](const std::filesystem::path &path, nb::ndarray<const float, nb::shape<-1, -1, 4>, nb::c_contig, nb::device::cpu> rgba,
           const Imath::V3d &background, const std::string &blend, const Scene *scene, bool alpha,
           std::optional<int> frame,
           std::optional<nb::ndarray<const float, nb::ndim<2>, nb::c_contig, nb::device::cpu>> depth,
           bool transmittance) {
            write_rgba(path, rgba, background, blend, scene, alpha, frame, depth, transmittance);
        },
        "path"_a, "rgba"_a, "background"_a = Imath::V3d(0, 0, 0), "blend"_a = "over", "scene"_a = nb::none(),
        "alpha"_a = false, "frame"_a = nb::none(), "depth"_a = nb::none(), "transmittance"_a = false,
        "Writes a (height, width, 4) premultiplied linear RGBA array: .exr as float RGBA as it is, "
        ".png and .bmp as 8-bit pixels over background through the display transform (scene's "
        "[image] ocio_config, display, view and exposure, else $OCIO's defaults, else the sRGB "
        "curve); atomically. alpha: a .png with straight alpha "
        "and a transparent background instead. scene (and frame): stored as metadata, as the "
        "command line stores them. depth (height, width) and transmittance=True: the .exr's "
        "depth.Z and transmittance.Y layers, as --aov writes them");
    m.def("render_to_file", &render_to_file, "scene"_a, "output"_a, "frames"_a = nb::none(), "threads"_a = 0,
          "alpha"_a = false, "aovs"_a = std::vector<std::string>{}, "skip_existing"_a = false, "stats"_a = nb::none(),
          "progress"_a = nb::none(), "cancel"_a = nb::none(),
          "Renders scene to image files as `pyroclast render` does (the same bytes, metadata and checks): "
          "frames None: its first frame to output; a list: a sequence, output's last run of # taking the "
          "zero-padded frame. alpha: straight-alpha PNG. aovs: 'depth', 'transmittance' (EXR). "
          "skip_existing: leave frames whose file exists. stats: a path for the JSON summary. "
          "progress(frame, index, count, fraction) on this thread; cancel: an object with is_set() "
          "(a threading.Event): raises Cancelled. Returns the report: frames (frame, output, status "
          "rendered/skipped/failed, seconds, error), rendered, skipped, failed, seconds, warnings. A frame "
          "of a sequence that fails is reported and the others go on; a single frame raises");
    m.def("render_flipbook", &flipbook_to_file, "scene"_a, "output"_a, "frames"_a = nb::none(), "grid"_a = nb::none(),
          "tile"_a = nb::none(), "threads"_a = 0, "progress"_a = nb::none(), "cancel"_a = nb::none(),
          "Renders frames (None: the scene's range) into one sprite sheet (.png straight alpha, .exr "
          "premultiplied) and its layout JSON beside it, as `pyroclast flipbook` does. grid (columns, "
          "rows), tile (width, height) in pixels; None: near-square, the scene's image size. Returns "
          "frames, grid, tile, fps, layout (the JSON's path), seconds, warnings");
    m.def("parse_frames", [](const std::string &spec) { return parse_frames(spec); }, "spec"_a,
          "The frames of a frame list as the command line's --frames reads it: '1-48', '1-100:4', '1,5,10-12'");
    m.def("frame_path", [](const std::string &pattern, int frame) { return frame_path(pattern, frame); }, "pattern"_a,
          "frame"_a, "The pattern with its last run of # replaced by the zero-padded frame: out.####.exr");
    m.def(
        "read_image",
        [](const std::filesystem::path &path) {
            auto file = std::make_unique<ImageFile>();
            {
                nb::gil_scoped_release release;
                *file = read_image(path);
            }
            const size_t h = size_t(file->image.height()), w = size_t(file->image.width());
            nb::dict metadata;
            for (const auto &[name, value] : file->metadata)
                metadata[name.c_str()] = value;
            ImageFile *owned = file.release();
            nb::capsule owner(owned, [](void *p) noexcept { delete static_cast<ImageFile *>(p); });
            return nb::make_tuple(RgbaArray(owned->image.data().data(), {h, w, 4}, owner), metadata);
        },
        "path"_a,
        "Reads an image as (rgba, metadata): float32 (height, width, 4) (8-bit files as stored / 255, "
        "not linearised) and a dict of its string metadata");
    m.def(
        "scene_keys",
        [] {
            nb::list out;
            for (Section section : kSections)
                for (const SceneKey *k : section_keys(section)) {
                    if (section == Section::Points && k->section != Section::Points)
                        continue; // the shared [[puff]] keys are listed under puff
                    nb::dict d;
                    d["table"] = to_string(section);
                    d["name"] = std::string(k->name);
                    d["type"] = plain_text(k->type_description());
                    static const char *const kinds[] = {"integer", "number", "boolean", "vec3", "color",
                                                        "choice", "string", "temperature", "color_or_grid"};
                    d["kind"] = kinds[int(k->kind)];
                    nb::list types;
                    for (LightType t : {LightType::Point, LightType::Directional, LightType::Spot})
                        if (k->light_types & light_bit(t))
                            types.append(to_string(t));
                    d["light_types"] = types;
                    d["range"] = nb::make_tuple(k->range.lo, k->range.hi, k->range.lo_open, k->range.hi_open);
                    nb::list choices;
                    for (std::string_view c : k->choices)
                        choices.append(std::string(c));
                    d["choices"] = choices;
                    d["default"] = plain_text(k->default_text);
                    d["format"] = k->format;
                    d["keyframes"] = k->keyable;
                    d["required"] = k->required;
                    d["in_points"] = k->in_points;
                    d["doc"] = plain_text(k->doc);
                    out.append(d);
                }
            return out;
        },
        "Every key of the scene format, as `pyroclast keys` lists them: a dict per key of its table ('' for "
        "the top level), name, type (as the docs say it), kind (integer, number, boolean, vec3, color, "
        "choice, string, temperature, color_or_grid), range (lo, hi, lo_open, hi_open), choices, "
        "light_types (the light types that read it), default, the first format with it, whether it "
        "takes keyframes, is required or is shared by [[points]], and its doc");
    m.def("simd_target", &simd_target, "The SIMD unit the noise runs on here (AVX3, AVX2, SSE4…)");
}
