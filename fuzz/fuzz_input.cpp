#include "fuzz_input.h"

#include <fstream>
#include <stdexcept>
#include <unistd.h>

namespace pyroclast::fuzz {

std::filesystem::path input_file(const uint8_t *data, size_t size, const std::string &ext) {
    const auto path = std::filesystem::temp_directory_path() /
                      ("pyroclast-fuzz-" + std::to_string(getpid()) + ext);
    std::ofstream out(path, std::ios::binary | std::ios::trunc);
    out.write(reinterpret_cast<const char *>(data), std::streamsize(size));
    if (!out.flush())
        throw std::runtime_error("cannot write the fuzz input to " + path.string());
    return path;
}

} // namespace pyroclast::fuzz
