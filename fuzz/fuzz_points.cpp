// libFuzzer target: the points reader on a CSV file of any bytes (fuzz_points_csv) or an
// OpenVDB points file of any bytes (fuzz_points_vdb), as a [[points]] entry reads it.
#include "fuzz_input.h"
#include "pyroclast/error.h"
#include "pyroclast/points.h"

#include <cstdint>

#ifndef PYROCLAST_FUZZ_EXT
#error "PYROCLAST_FUZZ_EXT names the points file's extension"
#endif

extern "C" int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size) {
    using namespace pyroclast;
    Points entry;
    entry.file = "fuzz" PYROCLAST_FUZZ_EXT;
    entry.path = fuzz::input_file(data, size, PYROCLAST_FUZZ_EXT).string();
    entry.source = "fuzz.toml";
    try {
        (void)read_points(entry, 1);
    } catch (const SceneError &) {
    }
    return 0;
}
