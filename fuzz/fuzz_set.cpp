// libFuzzer target: `--set` overrides, one per line of the input, on a scene with puffs,
// lights, keyframes and every table, the way the command line applies them.
#include "pyroclast/error.h"
#include "pyroclast/scene_file.h"

#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

namespace {

constexpr std::string_view kBase = R"(format = 3
[image]
width = 16
height = 9
[camera]
position = [0, 0.5, 6]
look_at = [0, 0, 0]
[march]
step = 0.05
[animation]
start = 1
end = 12
[[light]]
position = [3, 4, 5]
color = [1, 0.9, 0.8]
[[light]]
position = [-3, 2, 1]
[[puff]]
center = [0, 0, 0]
radius = 1
[[puff]]
center = { keys = [[1, [0, 0, 0]], [12, [1, 0, 0]]] }
radius = 0.5
evolve = 0.5
)";

} // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size) {
    std::vector<std::string> overrides;
    std::string line;
    for (size_t i = 0; i < size; ++i) {
        if (data[i] == '\n') {
            overrides.push_back(line);
            line.clear();
        } else {
            line.push_back(char(data[i]));
        }
    }
    overrides.push_back(line);
    try {
        (void)pyroclast::to_toml(pyroclast::parse_scene(kBase, "base.toml", overrides));
    } catch (const pyroclast::SceneError &) {
    }
    return 0;
}
