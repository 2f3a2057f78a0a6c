// libFuzzer target: the scene reader on any bytes. A scene it accepts must write out and read
// back as the same scene (to_toml's promise), and evaluate at its frames; anything it rejects
// must be a SceneError.
#include "pyroclast/animation.h"
#include "pyroclast/error.h"
#include "pyroclast/scene_file.h"

#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <string_view>

extern "C" int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size) {
    using namespace pyroclast;
    // Relative [[volume]] and [[points]] files resolve into a folder that holds none of them.
    static const std::filesystem::path base = std::filesystem::temp_directory_path() / "pyroclast-fuzz-none";
    Scene scene;
    try {
        scene = parse_scene(std::string_view(reinterpret_cast<const char *>(data), size), "fuzz.toml", {}, base);
    } catch (const SceneError &) {
        return 0;
    }
    const std::string text = to_toml(scene);
    std::string again;
    try {
        again = to_toml(parse_scene(text, "written.toml", {}, base));
    } catch (const SceneError &e) {
        std::fprintf(stderr, "the written scene does not read back: %s\n%s", e.what(), text.c_str());
        std::abort();
    }
    if (again != text) {
        std::fprintf(stderr, "the written scene reads back as another:\n%s\n----\n%s", text.c_str(), again.c_str());
        std::abort();
    }
    (void)to_json(scene);
    for (double frame : {double(scene.animation.start), 0.5 * (scene.animation.start + scene.animation.end)}) {
        try {
            (void)scene_at_frame(scene, frame);
        } catch (const SceneError &) {
            // a [[points]] file that is not there
        }
    }
    return 0;
}
