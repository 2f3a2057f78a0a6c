// libFuzzer target: a [[volume]]'s OpenVDB file of any bytes, read as the density grid (and
// once more with a colour grid), then sampled and intersected as a render would.
#include "fuzz_input.h"
#include "pyroclast/error.h"
#include "pyroclast/volume_grid.h"

#include <cstdint>
#include <vector>

extern "C" int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size) {
    using namespace pyroclast;
    Volume volume;
    volume.file = "fuzz.vdb";
    volume.path = fuzz::input_file(data, size, ".vdb").string();
    volume.source = "fuzz.toml";
    for (const char *color_grid : {"", "Cd"}) {
        volume.color_grid = color_grid;
        try {
            const VolumeGrid grid(volume);
            const V3d lo = grid.ws_min(), hi = grid.ws_max();
            std::vector<V3d> ws_p;
            for (int i = 0; i <= 8; ++i)
                ws_p.push_back(lo + (hi - lo) * (i / 8.0));
            std::vector<MediumSample> out(ws_p.size());
            grid.add_sample_batch(ws_p.data(), ws_p.size(), out.data());
            std::vector<Interval> hits;
            const V3d dir = (hi - lo).length() > 0 ? (hi - lo).normalized() : V3d(1, 0, 0);
            grid.intersect(Ray{lo - dir, dir}, 0, 1e30, hits);
        } catch (const SceneError &) {
        }
    }
    return 0;
}
