#include "pyroclast/image_io.h"

#include <OpenImageIO/imageio.h>

#include <algorithm>
#include <cctype>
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

fs::path temporary_path_for(const fs::path &path) {
    // Same folder, so that the final rename is atomic; hidden, so that tools watching the folder
    // (and a farm's skip-existing check) do not take it for a finished frame.
    return path.parent_path() / ("." + path.filename().string() + "." + std::to_string(::getpid()) + ".tmp");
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
    const bool exr = format == ImageFormat::Exr;
    OIIO::ImageSpec spec(w, h, exr ? 4 : 3, exr ? OIIO::TypeDesc::FLOAT : OIIO::TypeDesc::UINT8);
    if (exr) {
        spec.alpha_channel = 3;
        spec.attribute("oiio:ColorSpace", "Linear");
        spec.attribute("compression", "zip");
        // OpenImageIO stamps EXR files with the time of writing unless DateTime is set; empty
        // leaves it out, so that identical renders stay identical files.
        spec.attribute("DateTime", "");
    } else {
        spec.attribute("oiio:ColorSpace", "sRGB");
    }
    if (format != ImageFormat::Bmp)
        for (const auto &[name, value] : options.metadata)
            spec.attribute(name, value);

    bool ok = out->open(file.string(), spec);
    if (ok && exr) {
        ok = out->write_image(OIIO::TypeDesc::FLOAT, image.data().data());
    } else if (ok) {
        std::vector<unsigned char> rgb(size_t(w) * size_t(h) * 3);
        for (int y = 0; y < h; ++y)
            for (int x = 0; x < w; ++x) {
                const Color c = composite(image.pixel(x, y), options.background, options.background_blend);
                unsigned char *px = &rgb[(size_t(y) * size_t(w) + size_t(x)) * 3];
                px[0] = srgb_quantize(c.x);
                px[1] = srgb_quantize(c.y);
                px[2] = srgb_quantize(c.z);
            }
        ok = out->write_image(OIIO::TypeDesc::UINT8, rgb.data());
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
    auto in = OIIO::ImageInput::open(path.string());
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
