// Image files through OpenImageIO, written atomically.
#pragma once

#include "pyroclast/display.h"
#include "pyroclast/error.h"
#include "pyroclast/image.h"

#include <filesystem>
#include <optional>
#include <string>
#include <utility>
#include <vector>

namespace pyroclast {

enum class ImageFormat { Png, Bmp, Exr };

/// The format an output path's extension names (.png, .bmp, .exr, any case); nullopt for others.
std::optional<ImageFormat> image_format_for(const std::filesystem::path &path);

/// The extensions image_format_for accepts, for error messages: ".png, .bmp, .exr".
const char *image_extensions();

/// Metadata written into an image: (name, value) string attributes.
using ImageMetadata = std::vector<std::pair<std::string, std::string>>;

/// Extra EXR layers beside RGBA, named as Nuke reads them.
struct ImageAovs {
    bool depth = false;         ///< "depth.Z": Image::depth(), camera-space, world units; 0 where A = 0
    bool transmittance = false; ///< "transmittance.Y": T_total = 1 − A
};

struct ImageWriteOptions {
    Color background{0, 0, 0};                                ///< for PNG and BMP only
    BackgroundBlend background_blend = BackgroundBlend::Over; ///< for PNG and BMP only
    ImageMetadata metadata;                                   ///< ignored by BMP, which has no place for it
    /// PNG only: RGBA with straight (unassociated) alpha and no background, RGB = L/A encoded
    /// as sRGB, A linear; for sprites and compositing over anything.
    bool straight_alpha = false;
    ImageAovs aovs; ///< EXR only
    /// PNG and BMP: the display transform their 8-bit pixels go through; none: the sRGB curve.
    /// EXR: names the scene-linear colour space in its metadata, its pixels untouched.
    std::optional<DisplayTransform> display;
};

/// Writes `image` to `path`, the format from its extension: EXR as 32-bit float RGBA, linear
/// and premultiplied without the background; PNG and BMP as 8-bit RGB of the composited pixel
/// through the display transform (the sRGB curve without one). The file appears whole or not at all: it is written to a hidden temporary file in
/// the same folder, then renamed. Throws ImageError.
void write_image(const std::filesystem::path &path, const Image &image, const ImageWriteOptions &options = {});

/// An image file's pixels as float RGBA (channels it lacks: 0 for RGB, 1 for A) and its
/// string metadata. 8-bit files come back as their stored values / 255, not linearised.
struct ImageFile {
    Image image;
    ImageMetadata metadata;
};

/// Reads any image OpenImageIO reads. Throws ImageError.
ImageFile read_image(const std::filesystem::path &path);

/// The hidden temporary name that write_image uses beside `path`: `.NAME.HOST.PID.tmp`, this
/// machine's name and this process's id, so that machines sharing a folder (a render farm's)
/// tell each other's temporaries apart.
std::filesystem::path temporary_path_for(const std::filesystem::path &path);

/// A temporary file older than this, seconds, is taken for dead whoever wrote it: a writer
/// holds its temporary only while it encodes the finished image (seconds).
inline constexpr double kStaleTemporaryAge = 3600;

/// Removes the temporaries of `path` (temporary_path_for) that are provably dead: this
/// machine's whose process is no longer running, and anyone's older than kStaleTemporaryAge.
/// Another machine's recent temporary is left alone: it may be a frame being written. Returns
/// how many it removed.
size_t remove_stale_temporaries(const std::filesystem::path &path);

} // namespace pyroclast
