// A scene to files: single renders, frame sequences and flipbooks, with the output checks, the
// image metadata and the JSON summaries. The command line, Python, Dask and the live view all
// render to files through these, so that each writes the same bytes and says the same things.
#pragma once

#include "pyroclast/image_io.h"
#include "pyroclast/render.h"
#include "pyroclast/scene.h"

#include <atomic>
#include <filesystem>
#include <functional>
#include <optional>
#include <string>
#include <vector>

namespace pyroclast {

/// What an output file holds, for check_output.
enum class OutputKind {
    Image, ///< .png, .bmp or .exr
    Vdb,   ///< .vdb
    Text,  ///< any name (a JSON summary)
};

/// Checks, before any work, that `path` can be written: a known extension for its kind, not a
/// folder, in a folder that exists and takes a new file (tried by creating and removing the
/// temporary that the write will use: what access() says is not what a read-only or full disk,
/// or root, does). Throws OutputError.
void check_output(const std::filesystem::path &path, OutputKind kind);

/// The metadata of an image Pyroclast writes: Software, pyroclast:version, and where given the
/// scene as read (`loaded`: keyframes as keys, [[points]] entries as written, not a [[puff]] per
/// point) and the frame. No timestamp: identical renders stay identical files.
ImageMetadata image_metadata(const Scene *loaded, std::optional<int> frame);

/// How an image of `loaded` at `frame` is written: its background and blend, its metadata
/// (the frame from format 3 on).
ImageWriteOptions image_write_options(const Scene &loaded, std::optional<int> frame);

/// The frames of `asked` in the scene's [animation] range, in order; for the others one warning
/// through `warning` (farm managers sometimes pass a chunk's end past the range).
std::vector<int> frames_in_range(const Scene &scene, const std::vector<int> &asked,
                                 const std::function<void(const std::string &)> &warning);

/// One frame of a job, as the callbacks and the report see it.
struct FrameReport {
    enum class Status { Started, Rendered, Skipped, Failed, Cancelled };
    Status status = Status::Started;
    int frame = 0;
    size_t index = 0; ///< its place in the job, from 0
    size_t count = 0; ///< the job's frames
    std::filesystem::path output;
    RenderStats stats; ///< Rendered only
    std::string error; ///< Failed only: what went wrong
};

/// What a job tells its caller while it runs. Every member may be empty.
struct JobCallbacks {
    const std::atomic<bool> *cancel = nullptr;               ///< raised: stop within tens of ms, write nothing more
    std::function<void(const std::string &)> warning;         ///< the scene's and the job's warnings
    std::function<void(const FrameReport &)> frame;           ///< each frame's start and its end
    std::function<void(const RenderProgress &)> progress;     ///< within the frame under way
};

/// A render to image files: one image, or a sequence.
struct RenderJob {
    /// The image; for a sequence its last run of # takes the zero-padded frame (out.####.exr).
    std::filesystem::path output;
    /// Frames to render; nullopt: the scene's first frame alone, to `output` as named.
    std::optional<std::vector<int>> frames;
    int threads = 0;            ///< 0: every core
    bool straight_alpha = false; ///< .png only: straight alpha, no background (sprites)
    ImageAovs aovs;             ///< .exr only: extra layers
    bool skip_existing = false; ///< leave frames whose file exists (a farm's retried chunk)
    std::filesystem::path stats; ///< where to write the JSON summary; empty: none
    std::string scene_name;     ///< the scene file, as the summary names it
};

/// The extra layers named as --aov and Python's aovs= name them ("depth", "transmittance").
/// Throws OutputError for any other name.
ImageAovs parse_aovs(const std::vector<std::string> &names);

/// Checks a job's options and outputs before the scene is read: extensions, alpha and layers
/// for the format, a # run when there are several frames (and frames when there is a # run).
/// Throws OutputError.
void check_render_job(const RenderJob &job);

/// What a job did.
struct JobReport {
    std::vector<FrameReport> frames; ///< every frame of the job, in order, rendered or not
    RenderStats total;              ///< sums over the rendered frames (caches: the largest)
    int rendered = 0, skipped = 0, failed = 0;
    bool cancelled = false; ///< stopped by JobCallbacks::cancel: the frame under way not written
    double seconds = 0;     ///< wall time of the whole job
};

/// Renders `loaded` (as from load_scene) as `job` says. A scene or memory error stops the job
/// (every frame would meet it); in a sequence, any other error of a frame marks that frame
/// failed and the job goes on. Throws OutputError, SceneError, MemoryLimitError, ImageError.
JobReport render_job(const Scene &loaded, const RenderJob &job, const JobCallbacks &callbacks = {});

/// Density samples per second of a render: camera, shadow, light- and sky-cache samples together.
double samples_per_second(const RenderStats &stats);

/// The JSON summary of a finished job, as `render --stats` writes it.
std::string job_summary_json(const Scene &loaded, const RenderJob &job, const JobReport &report);

/// Frames of an animation tiled into one sprite sheet (Unity's Texture Sheet Animation,
/// Unreal's Flipbook), with its layout in a JSON file beside it.
struct FlipbookJob {
    std::filesystem::path output;           ///< .png (straight alpha) or .exr (premultiplied)
    std::optional<std::vector<int>> frames; ///< nullopt: the scene's whole range
    int columns = 0, rows = 0;              ///< 0, 0: near-square, row-major from the top left
    int tile_width = 0, tile_height = 0;    ///< pixels; 0, 0: the scene's image size
    int threads = 0;
};

/// What a flipbook came out as.
struct FlipbookReport {
    int frames = 0, columns = 0, rows = 0, tile_width = 0, tile_height = 0;
    double fps = 0;                 ///< the rate that plays the sheet in the scene's time
    std::filesystem::path layout;   ///< the JSON file
    bool cancelled = false;         ///< nothing written
    double seconds = 0;
};

/// Checks a flipbook's output before the scene is read. Throws OutputError.
void check_flipbook_job(const FlipbookJob &job);

/// Renders the sheet and writes it with its layout JSON (the output's name with .json).
/// Throws OutputError, SceneError, MemoryLimitError, ImageError.
FlipbookReport render_flipbook(const Scene &loaded, const FlipbookJob &job, const JobCallbacks &callbacks = {});

/// Writes `text` to `path` atomically (a temporary beside it, then a rename). Throws OutputError.
void write_text_atomically(const std::filesystem::path &path, const std::string &text);

} // namespace pyroclast
