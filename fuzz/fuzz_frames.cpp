// libFuzzer target: frame lists (`--frames`) and the file names made from them. The limit is
// 10^4 frames instead of 10^6: the same paths, without most runs spent listing a million.
#include "pyroclast/animation.h"
#include "pyroclast/error.h"

#include <cstdint>
#include <string_view>

extern "C" int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size) {
    try {
        const auto frames = pyroclast::parse_frames(std::string_view(reinterpret_cast<const char *>(data), size), 1e4);
        for (size_t i = 0; i < frames.size() && i < 4; ++i)
            (void)pyroclast::frame_path("out.####.exr", frames[i]);
    } catch (const pyroclast::SceneError &) {
    }
    return 0;
}
