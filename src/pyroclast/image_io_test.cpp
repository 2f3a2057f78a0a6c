#include "pyroclast/image_io.h"
#include "pyroclast/test_dir.h"

#include <OpenImageIO/imageio.h>
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>

namespace pyroclast {
namespace {

namespace fs = std::filesystem;

Image gradient(int w, int h) {
    Image im(w, h);
    for (int y = 0; y < h; ++y)
        for (int x = 0; x < w; ++x) {
            float *p = im.pixel(x, y);
            p[3] = float(x) / float(w - 1);             // alpha
            p[0] = 0.8f * p[3] * float(y) / float(h);   // premultiplied: L ≤ alpha
            p[1] = 0.3f * p[3];
            p[2] = 0.05f * p[3] + 0.001f * float(x % 3);
        }
    return im;
}

fs::path temp(const std::string &name) { return test_dir() / name; }

TEST(ImageIO, SrgbCurveOfIec61966) {
    EXPECT_EQ(srgb_quantize(0.0f), 0);
    EXPECT_EQ(srgb_quantize(1.0f), 255);
    EXPECT_EQ(srgb_quantize(2.0f), 255) << "clamped";
    EXPECT_EQ(srgb_quantize(-1.0f), 0) << "clamped";
    // 0.5 linear is 0.7354 encoded: floor(255·0.7354 + 0.5) = 188.
    EXPECT_EQ(srgb_quantize(0.5f), 188);
    // Linear segment: 0.002 → 12.92·0.002 = 0.02584 → floor(6.59 + 0.5) = 7.
    EXPECT_EQ(srgb_quantize(0.002f), 7);
    EXPECT_NEAR(srgb_encode(0.0031308f), 0.040449936f, 1e-6) << "the two segments meet";
    EXPECT_NEAR(1.055f * std::pow(0.0031308f, 1 / 2.4f) - 0.055f, 0.040449936f, 1e-6);
}

TEST(ImageIO, ExrRoundTripsFloatRgbaExactly) {
    const Image im = gradient(37, 21);
    const fs::path path = temp("roundtrip.exr");
    ImageWriteOptions o;
    o.background = Color(0.5f, 0.5f, 0.5f);
    o.metadata = {{"pyroclast:scene", "format = 1\n"}};
    write_image(path, im, o);
    const ImageFile f = read_image(path);
    ASSERT_EQ(f.image.width(), 37);
    ASSERT_EQ(f.image.height(), 21);
    EXPECT_EQ(f.image.data(), im.data()) << "32-bit float, lossless, no background in it";
    bool found = false;
    for (const auto &[name, value] : f.metadata)
        found |= name == "pyroclast:scene" && value == "format = 1\n";
    EXPECT_TRUE(found);
}

void expect_8bit_roundtrip(const std::string &name, bool has_metadata) {
    const Image im = gradient(29, 17);
    const Color bg(0.1f, 0.2f, 0.4f);
    for (BackgroundBlend blend : {BackgroundBlend::Over, BackgroundBlend::Add}) {
        const fs::path path = temp(name);
        ImageWriteOptions o;
        o.background = bg;
        o.background_blend = blend;
        o.metadata = {{"Software", "Pyroclast test"}};
        write_image(path, im, o);
        const ImageFile f = read_image(path);
        ASSERT_EQ(f.image.width(), 29);
        for (int y = 0; y < 17; ++y)
            for (int x = 0; x < 29; ++x) {
                const Color c = composite(im.pixel(x, y), bg, blend);
                const float *p = f.image.pixel(x, y);
                // Stored exactly as the format's quantisation of the composited pixel.
                EXPECT_EQ(std::lround(p[0] * 255), srgb_quantize(c.x));
                EXPECT_EQ(std::lround(p[1] * 255), srgb_quantize(c.y));
                EXPECT_EQ(std::lround(p[2] * 255), srgb_quantize(c.z));
                EXPECT_EQ(p[3], 1.0f) << "opaque RGB";
            }
        bool found = false;
        for (const auto &[key, value] : f.metadata)
            found |= key == "Software" && value == "Pyroclast test";
        EXPECT_EQ(found, has_metadata) << name;
    }
}

TEST(ImageIO, PngRoundTripsTheQuantisedPixel) { expect_8bit_roundtrip("roundtrip.png", true); }

TEST(ImageIO, BmpRoundTripsTheQuantisedPixel) { expect_8bit_roundtrip("roundtrip.bmp", false); }

TEST(ImageIO, StraightAlphaPngStoresColourOverAlpha) {
    const Image im = gradient(29, 17);
    const fs::path path = temp("straight.png");
    ImageWriteOptions o;
    o.background = Color(0.9f, 0.1f, 0.1f); // ignored: the background is transparent
    o.straight_alpha = true;
    write_image(path, im, o);
    const ImageFile f = read_image(path);
    for (int y = 0; y < 17; ++y)
        for (int x = 0; x < 29; ++x) {
            const float *in = im.pixel(x, y), *p = f.image.pixel(x, y);
            const float A = in[3];
            EXPECT_EQ(std::lround(p[3] * 255), std::lround(std::floor(255 * A + 0.5f))) << "alpha, linear";
            for (int c = 0; c < 3; ++c)
                EXPECT_EQ(std::lround(p[c] * 255), srgb_quantize(A > 0 ? in[c] / A : 0.0f)) << "L/A, sRGB";
        }
}

TEST(ImageIO, ExrAovLayersAreNamedAsNukeReadsThem) {
    Image im = gradient(8, 6);
    im.depth().assign(8 * 6, 0.0f);
    for (size_t i = 0; i < im.depth().size(); ++i)
        im.depth()[i] = 3.0f + float(i);
    const fs::path path = temp("aov.exr");
    ImageWriteOptions o;
    o.aovs.depth = o.aovs.transmittance = true;
    write_image(path, im, o);
    auto in = OIIO::ImageInput::open(path.string());
    ASSERT_TRUE(in);
    const OIIO::ImageSpec &spec = in->spec();
    ASSERT_EQ(spec.nchannels, 6);
    // OpenEXR stores channels sorted by name; find each by its name.
    std::vector<float> px(size_t(8 * 6 * 6));
    ASSERT_TRUE(in->read_image(0, 0, 0, 6, OIIO::TypeDesc::FLOAT, px.data()));
    auto channel = [&](const std::string &name) {
        for (int c = 0; c < spec.nchannels; ++c)
            if (spec.channelnames[size_t(c)] == name)
                return c;
        ADD_FAILURE() << "no channel " << name;
        return 0;
    };
    const int z = channel("depth.Z"), t = channel("transmittance.Y"), a = channel("A");
    for (size_t i = 0; i < 8 * 6; ++i) {
        EXPECT_EQ(px[i * 6 + size_t(z)], im.depth()[i]);
        EXPECT_EQ(px[i * 6 + size_t(t)], 1.0f - im.data()[i * 4 + 3]);
        EXPECT_EQ(px[i * 6 + size_t(a)], im.data()[i * 4 + 3]);
    }
}

TEST(ImageIO, CompositeOverAndAdd) {
    const float px[4] = {0.2f, 0.1f, 0.0f, 0.75f};
    const Color bg(0.4f, 0.4f, 0.4f);
    EXPECT_NEAR(composite(px, bg, BackgroundBlend::Over).x, 0.2f + 0.25f * 0.4f, 1e-7);
    EXPECT_NEAR(composite(px, bg, BackgroundBlend::Add).x, 0.2f + 0.4f, 1e-7);
}

TEST(ImageIO, FormatFromExtension) {
    EXPECT_EQ(image_format_for("a.png"), ImageFormat::Png);
    EXPECT_EQ(image_format_for("dir/a.PNG"), ImageFormat::Png);
    EXPECT_EQ(image_format_for("a.bmp"), ImageFormat::Bmp);
    EXPECT_EQ(image_format_for("a.exr"), ImageFormat::Exr);
    EXPECT_FALSE(image_format_for("a.jpg"));
    EXPECT_FALSE(image_format_for("png"));
    EXPECT_THROW(write_image(temp("a.tiff"), gradient(4, 4)), ImageError);
    EXPECT_FALSE(fs::exists(temp("a.tiff")));
}

TEST(ImageIO, FailedWriteLeavesNoFile) {
    const fs::path dir = temp("no_such_folder_for_pyroclast");
    fs::remove_all(dir);
    EXPECT_THROW(write_image(dir / "x.png", gradient(4, 4)), ImageError);
    EXPECT_FALSE(fs::exists(dir));
    // A successful write leaves the file and no temporary beside it.
    const fs::path ok = temp("atomic.png");
    write_image(ok, gradient(4, 4));
    EXPECT_TRUE(fs::exists(ok));
    EXPECT_FALSE(fs::exists(temporary_path_for(ok)));
}

TEST(ImageIO, ReadingANonImageIsAnError) {
    const fs::path bad = temp("not_an_image.png");
    {
        std::FILE *f = std::fopen(bad.c_str(), "w");
        std::fputs("hello", f);
        std::fclose(f);
    }
    EXPECT_THROW(read_image(bad), ImageError);
    EXPECT_THROW(read_image(temp("missing.exr")), ImageError);
}

} // namespace
} // namespace pyroclast
