#include "pyroclast/display.h"

#include "pyroclast/error.h"
#include "pyroclast/image.h"
#include "pyroclast/scene.h"

#include <OpenColorIO/OpenColorIO.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>

namespace OCIO = OCIO_NAMESPACE;

namespace pyroclast {

struct DisplayTransform::Impl {
    OCIO::ConstCPUProcessorRcPtr cpu; // null without a config
    float gain = 1;                   // 2^exposure
    std::string color_space = "sRGB", linear_space = "Linear", config, display, view;
};

namespace {

std::string names(const std::vector<std::string> &all) {
    std::string out;
    for (const std::string &n : all)
        out += (out.empty() ? "" : ", ") + n;
    return out;
}

} // namespace

DisplaySettings display_settings(const ImageSettings &image) {
    DisplaySettings s;
    s.ocio_config = image.ocio_config_path.empty() ? image.ocio_config : image.ocio_config_path;
    if (s.ocio_config.empty())
        if (const char *env = std::getenv("OCIO"); env && *env) {
            s.ocio_config = env;
            s.from_environment = true;
        }
    s.display = image.display;
    s.view = image.view;
    s.exposure = image.exposure;
    return s;
}

std::vector<std::pair<std::string, std::vector<std::string>>> display_views(const std::string &config_path) {
    OCIO::ConstConfigRcPtr config;
    try {
        config = OCIO::Config::CreateFromFile(config_path.c_str());
    } catch (const OCIO::Exception &e) {
        throw SceneError("", 0, 0, config_path + ": not a usable OpenColorIO config: " + e.what());
    }
    std::vector<std::pair<std::string, std::vector<std::string>>> out;
    // The default display first, then the others in the config's order.
    const std::string first = config->getDefaultDisplay();
    std::vector<std::string> displays = {first};
    for (int i = 0; i < config->getNumDisplays(); ++i)
        if (config->getDisplay(i) != first)
            displays.emplace_back(config->getDisplay(i));
    for (const std::string &d : displays) {
        const std::string default_view = config->getDefaultView(d.c_str());
        std::vector<std::string> views = {default_view};
        for (int i = 0; i < config->getNumViews(d.c_str()); ++i)
            if (config->getView(d.c_str(), i) != default_view)
                views.emplace_back(config->getView(d.c_str(), i));
        out.emplace_back(d, std::move(views));
    }
    return out;
}

DisplayTransform::DisplayTransform(const DisplaySettings &s) {
    auto impl = std::make_shared<Impl>();
    if (!std::isfinite(s.exposure))
        throw SceneError("", 0, 0, "[image] exposure: expected a finite number of stops");
    // Exposure in stops, on scene-referred light before the view (as OCIO's
    // ExposureContrastTransform in its linear style does).
    impl->gain = float(std::exp2(s.exposure));
    if (s.ocio_config.empty()) {
        if (!s.display.empty() || !s.view.empty())
            throw SceneError("", 0, 0, "[image] " + std::string(s.view.empty() ? "display" : "view") +
                                           ": needs an OpenColorIO config: set [image] ocio_config or $OCIO");
        impl_ = std::move(impl);
        return;
    }
    const std::string named = s.from_environment ? "$OCIO (" + s.ocio_config + ")" : s.ocio_config;
    OCIO::ConstConfigRcPtr config;
    try {
        config = OCIO::Config::CreateFromFile(s.ocio_config.c_str());
        config->validate();
    } catch (const OCIO::Exception &e) {
        throw SceneError("", 0, 0, named + ": not a usable OpenColorIO config: " + e.what());
    }
    impl->config = s.ocio_config;
    std::vector<std::string> displays;
    for (int i = 0; i < config->getNumDisplays(); ++i)
        displays.emplace_back(config->getDisplay(i));
    impl->display = s.display.empty() ? std::string(config->getDefaultDisplay()) : s.display;
    if (std::find(displays.begin(), displays.end(), impl->display) == displays.end())
        throw SceneError("", 0, 0, "[image] display: '" + impl->display + "' is not a display of " + named +
                                       " (expected one of: " + names(displays) + ")");
    std::vector<std::string> views;
    for (int i = 0; i < config->getNumViews(impl->display.c_str()); ++i)
        views.emplace_back(config->getView(impl->display.c_str(), i));
    impl->view = s.view.empty() ? std::string(config->getDefaultView(impl->display.c_str())) : s.view;
    if (std::find(views.begin(), views.end(), impl->view) == views.end())
        throw SceneError("", 0, 0, "[image] view: '" + impl->view + "' is not a view of display '" + impl->display +
                                       "' in " + named + " (expected one of: " + names(views) + ")");
    try {
        auto transform = OCIO::DisplayViewTransform::Create();
        transform->setSrc(OCIO::ROLE_SCENE_LINEAR);
        transform->setDisplay(impl->display.c_str());
        transform->setView(impl->view.c_str());
        // No lossy optimisation (LUTs stay LUTs, no fast-pow): the same bytes on every machine.
        impl->cpu = config->getProcessor(transform)->getOptimizedCPUProcessor(
            OCIO::BIT_DEPTH_F32, OCIO::BIT_DEPTH_F32, OCIO::OPTIMIZATION_NONE);
        if (OCIO::ConstColorSpaceRcPtr linear = config->getColorSpace(OCIO::ROLE_SCENE_LINEAR))
            impl->linear_space = linear->getName();
    } catch (const OCIO::Exception &e) {
        throw SceneError("", 0, 0, named + ": display '" + impl->display + "', view '" + impl->view +
                                       "': " + e.what());
    }
    const char *space = config->getDisplayViewColorSpaceName(impl->display.c_str(), impl->view.c_str());
    impl->color_space = space && *space ? std::string(space) : impl->display + "/" + impl->view;
    impl_ = std::move(impl);
}

void DisplayTransform::apply(float *rgb, size_t n) const {
    if (impl_->gain != 1.0f)
        for (size_t i = 0; i < 3 * n; ++i)
            rgb[i] *= impl_->gain;
    if (!impl_->cpu || n == 0)
        return;
    // Rows of at most 2^20 pixels: PackedImageDesc takes its size as width × height.
    constexpr size_t kRow = size_t(1) << 20;
    for (size_t start = 0; start < n; start += kRow) {
        const long width = long(std::min(kRow, n - start));
        OCIO::PackedImageDesc image(rgb + 3 * start, width, 1, 3);
        impl_->cpu->apply(image);
    }
}

unsigned char DisplayTransform::display_code(float v) const {
    if (!impl_->cpu)
        return srgb_quantize(v);
    return static_cast<unsigned char>(std::floor(255.0f * std::clamp(v, 0.0f, 1.0f) + 0.5f));
}

bool DisplayTransform::uses_config() const { return impl_->cpu != nullptr; }
const std::string &DisplayTransform::color_space() const { return impl_->color_space; }
const std::string &DisplayTransform::linear_space() const { return impl_->linear_space; }
const std::string &DisplayTransform::config() const { return impl_->config; }
const std::string &DisplayTransform::display() const { return impl_->display; }
const std::string &DisplayTransform::view() const { return impl_->view; }

} // namespace pyroclast
