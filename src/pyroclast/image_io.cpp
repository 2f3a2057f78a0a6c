#include "pyroclast/image_io.h"

#include <OpenImageIO/imageio.h>

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <csignal>
#include <system_error>
#include <unistd.h>

namespace pyroclast {

namespace fs = std::filesystem;

std::optional<ImageFormat> image_format_for(const fs::path &path) {
    std::string ext = path.extension().string();
    std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char c) { return char(std::tolower(c)); });
    if (ext == ".png")
        return ImageFormat::Png;
    if (ext == ".bmp")
        return ImageFormat::Bmp;
    if (ext == ".exr")
        return ImageFormat::Exr;
    return std::nullopt;
}

const char *image_extensions() { return ".png, .bmp, .exr"; }

namespace {

// This machine's name as a temporary's name holds it: letters, digits and '-', anything else
// '_' (a '.' would split the name's fields).
std::string host_field() {
    char name[256] = {};
    if (::gethostname(name, sizeof name - 1) != 0 || name[0] == '\0')
        return "unknown";
    std::string host(name);
    for (char &c : host)
        if (!std::isalnum(static_cast<unsigned char>(c)) && c != '-')
            c = '_';
    return host;
}

} // namespace

fs::path temporary_path_for(const fs::path &path) {
    // Same folder, so that the final rename is atomic; hidden, so that tools watching the folder
    // (and a farm's skip-existing check) do not take it for a finished frame.
    // Appended piece by piece: GCC 12 warns falsely (-Wrestrict) on "." + std::string.
    std::string name(1, '.');
    name += path.filename().string();
    name += '.';
    name += host_field();
    name += '.';
    name += std::to_string(::getpid());
    name += ".tmp";
    return path.parent_path() / name;
}

size_t remove_stale_temporaries(const fs::path &path) {
    const fs::path dir = path.parent_path().empty() ? fs::path(".") : path.parent_path();
    const std::string prefix = std::string(1, '.').append(path.filename().string()).append(1, '.');
    const std::string host = host_field();
    const auto now = fs::file_time_type::clock::now();
    size_t removed = 0;
    std::error_code ec;
    for (const auto &entry : fs::directory_iterator(dir, ec)) {
        const std::string name = entry.path().filename().string();
        if (!name.starts_with(prefix) || !name.ends_with(".tmp"))
            continue;
        // HOST.PID between the prefix and ".tmp" (an older build's: PID alone, no host).
        const std::string fields = name.substr(prefix.size(), name.size() - prefix.size() - 4);
        const size_t dot = fields.rfind('.');
        const std::string owner = dot == std::string::npos ? "" : fields.substr(0, dot);
        const std::string pid = dot == std::string::npos ? fields : fields.substr(dot + 1);
        char *end = nullptr;
        const long id = std::strtol(pid.c_str(), &end, 10);
        const bool ours_and_dead = owner == host && end && *end == '\0' && id > 0 && ::kill(pid_t(id), 0) != 0 &&
                                   errno == ESRCH;
        std::error_code time_ec;
        const auto written = fs::last_write_time(entry.path(), time_ec);
        const bool old = !time_ec && std::chrono::duration<double>(now - written).count() > kStaleTemporaryAge;
        if ((ours_and_dead || old) && fs::remove(entry.path(), ec))
            ++removed;
    }
    return removed;
}

namespace {

const char *oiio_format_name(ImageFormat f) {
    switch (f) {
    case ImageFormat::Png:
        return "png";
    case ImageFormat::Bmp:
        return "bmp";
    case ImageFormat::Exr:
        return "openexr";
    }
    return "";
}

void write_file(const fs::path &file, ImageFormat format, const Image &image, const ImageWriteOptions &options) {
    auto out = OIIO::ImageOutput::create(oiio_format_name(format));
    if (!out)
        throw ImageError("no OpenImageIO writer for " + std::string(oiio_format_name(format)) + ": " + OIIO::geterror());
    const int w = image.width(), h = image.height();
    const size_t n = size_t(w) * size_t(h);
    const bool exr = format == ImageFormat::Exr;
    const bool straight = options.straight_alpha && format == ImageFormat::Png;
    std::vector<std::string> channels = {"R", "G", "B"};
    if (exr || straight)
        channels.push_back("A");
    if (exr && options.aovs.depth) {
        if (image.depth().size() != n)
            throw ImageError("the depth layer was asked for, but the image has no depth");
        channels.push_back("depth.Z");
    }
    if (exr && options.aovs.transmittance)
        channels.push_back("transmittance.Y");
    const int nc = int(channels.size());
    OIIO::ImageSpec spec(w, h, nc, exr ? OIIO::TypeDesc::FLOAT : OIIO::TypeDesc::UINT8);
    spec.channelnames = channels;
    const DisplayTransform *display = options.display ? &*options.display : nullptr;
    if (exr) {
        spec.alpha_channel = 3;
        spec.z_channel = options.aovs.depth ? 4 : -1;
        spec.attribute("oiio:ColorSpace", display ? display->linear_space() : std::string("Linear"));
        spec.attribute("compression", "zip");
        // OpenImageIO stamps EXR files with the time of writing unless DateTime is set; empty
        // leaves it out, so that identical renders stay identical files.
        spec.attribute("DateTime", "");
    } else {
        spec.attribute("oiio:ColorSpace", display ? display->color_space() : std::string("sRGB"));
    }
    if (!exr && display && display->uses_config()) {
        spec.attribute("pyroclast:ocio_config", display->config());
        spec.attribute("pyroclast:display", display->display());
        spec.attribute("pyroclast:view", display->view());
    }
    if (straight) {
        spec.alpha_channel = 3;
        // The values below are already straight: OpenImageIO must not un-premultiply them.
        spec.attribute("oiio:UnassociatedAlpha", 1);
    }
    if (format != ImageFormat::Bmp)
        for (const auto &[name, value] : options.metadata)
            spec.attribute(name, value);

    bool ok = out->open(file.string(), spec);
    if (ok && exr) {
        std::vector<float> pixels(n * size_t(nc));
        for (size_t i = 0; i < n; ++i) {
            const float *px = &image.data()[i * 4];
            float *o = &pixels[i * size_t(nc)];
            std::copy(px, px + 4, o);
            int c = 4;
            if (options.aovs.depth)
                o[c++] = image.depth()[i];
            if (options.aovs.transmittance)
                o[c++] = 1.0f - px[3];
        }
        ok = out->write_image(OIIO::TypeDesc::FLOAT, pixels.data());
    } else if (ok && display) {
        // Through the display transform: the pixels' colour (composited, or straight L/A) as
        // floats, the transform over all of them, then the 8-bit codes.
        std::vector<float> rgb(n * 3);
        std::vector<unsigned char> alpha(straight ? n : 0);
        for (size_t i = 0; i < n; ++i) {
            const float *rgba = &image.data()[i * 4];
            if (straight) {
                const float A = std::clamp(rgba[3], 0.0f, 1.0f);
                const float inv = A > 0 ? 1.0f / A : 0.0f;
                for (int c = 0; c < 3; ++c)
                    rgb[i * 3 + size_t(c)] = rgba[c] * inv;
                alpha[i] = static_cast<unsigned char>(std::floor(255.0f * A + 0.5f));
            } else {
                const Color c = composite(rgba, options.background, options.background_blend);
                rgb[i * 3] = c.x;
                rgb[i * 3 + 1] = c.y;
                rgb[i * 3 + 2] = c.z;
            }
        }
        display->apply(rgb.data(), n);
        std::vector<unsigned char> bytes(n * size_t(nc));
        for (size_t i = 0; i < n; ++i) {
            for (int c = 0; c < 3; ++c)
                bytes[i * size_t(nc) + size_t(c)] = display->display_code(rgb[i * 3 + size_t(c)]);
            if (straight)
                bytes[i * size_t(nc) + 3] = alpha[i];
        }
        ok = out->write_image(OIIO::TypeDesc::UINT8, bytes.data());
    } else if (ok) {
        std::vector<unsigned char> bytes(n * size_t(nc));
        for (int y = 0; y < h; ++y)
            for (int x = 0; x < w; ++x) {
                const float *rgba = image.pixel(x, y);
                unsigned char *px = &bytes[(size_t(y) * size_t(w) + size_t(x)) * size_t(nc)];
                if (straight) {
                    // Straight colour L/A; where A = 0 there is no colour to keep.
                    const float A = std::clamp(rgba[3], 0.0f, 1.0f);
                    const float inv = A > 0 ? 1.0f / A : 0.0f;
                    for (int c = 0; c < 3; ++c)
                        px[c] = srgb_quantize(rgba[c] * inv);
                    px[3] = static_cast<unsigned char>(std::floor(255.0f * A + 0.5f));
                    continue;
                }
                const Color c = composite(rgba, options.background, options.background_blend);
                px[0] = srgb_quantize(c.x);
                px[1] = srgb_quantize(c.y);
                px[2] = srgb_quantize(c.z);
            }
        ok = out->write_image(OIIO::TypeDesc::UINT8, bytes.data());
    }
    if (!ok) {
        const std::string err = out->geterror();
        out->close();
        throw ImageError(err.empty() ? "write failed" : err);
    }
    if (!out->close())
        throw ImageError(out->geterror());
}

} // namespace

void write_image(const fs::path &path, const Image &image, const ImageWriteOptions &options) {
    const auto format = image_format_for(path);
    if (!format)
        throw ImageError(path.string() + ": unknown image extension '" + path.extension().string() + "' (expected " +
                         image_extensions() + ")");
    const fs::path tmp = temporary_path_for(path);
    try {
        write_file(tmp, *format, image, options);
        fs::rename(tmp, path);
    } catch (const ImageError &e) {
        std::error_code ignored;
        fs::remove(tmp, ignored);
        throw ImageError(path.string() + ": " + e.what());
    } catch (const fs::filesystem_error &e) {
        std::error_code ignored;
        fs::remove(tmp, ignored);
        throw ImageError(path.string() + ": " + e.code().message());
    }
}

ImageFile read_image(const fs::path &path) {
    // Straight-alpha 8-bit files as stored, not premultiplied on the way in.
    OIIO::ImageSpec config;
    config.attribute("oiio:UnassociatedAlpha", 1);
    auto in = OIIO::ImageInput::open(path.string(), &config);
    if (!in)
        throw ImageError(path.string() + ": " + OIIO::geterror());
    const OIIO::ImageSpec &spec = in->spec();
    ImageFile file{Image(spec.width, spec.height), {}};
    const int nc = std::min(spec.nchannels, 4);
    std::vector<float> pixels(size_t(spec.width) * size_t(spec.height) * size_t(nc));
    if (!in->read_image(0, 0, 0, nc, OIIO::TypeDesc::FLOAT, pixels.data()))
        throw ImageError(path.string() + ": " + in->geterror());
    for (size_t i = 0, n = size_t(spec.width) * size_t(spec.height); i < n; ++i) {
        float *px = &file.image.data()[i * 4];
        px[3] = 1.0f;
        for (int c = 0; c < nc; ++c)
            px[c] = pixels[i * size_t(nc) + size_t(c)];
    }
    for (const auto &attr : spec.extra_attribs)
        if (attr.type() == OIIO::TypeDesc::STRING)
            file.metadata.emplace_back(attr.name().string(), attr.get_string());
    in->close();
    return file;
}

} // namespace pyroclast
