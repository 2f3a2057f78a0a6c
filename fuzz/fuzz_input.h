// What the fuzz targets share: the input as a file when the code under test reads files, and
// the rule that an input's rejection is a SceneError and nothing else.
#pragma once

#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <string>

namespace pyroclast::fuzz {

/// Writes `data` to a file of this process in the temporary folder, with extension `ext`
/// (".csv", ".vdb"), and returns its path; the same path every call, rewritten each time.
std::filesystem::path input_file(const uint8_t *data, size_t size, const std::string &ext);

} // namespace pyroclast::fuzz
