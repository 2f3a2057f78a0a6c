// For the tests: a folder of files for the running test alone.
#pragma once

#include <gtest/gtest.h>

#include <filesystem>
#include <string>

namespace pyroclast {

/// The folder "pyroclast_<Suite>.<Test>" in the temporary folder, emptied the first time the
/// running test asks for it. ctest runs every test as a process of its own, many at once, so
/// two tests that wrote one shared path would race (one reads a file the other is rewriting).
inline std::filesystem::path test_dir() {
    const testing::TestInfo *info = testing::UnitTest::GetInstance()->current_test_info();
    const std::string name = std::string("pyroclast_") + info->test_suite_name() + "." + info->name();
    const std::filesystem::path dir = std::filesystem::path(testing::TempDir()) / name;
    static std::string emptied_for;
    if (emptied_for != name) {
        std::filesystem::remove_all(dir);
        emptied_for = name;
    }
    std::filesystem::create_directories(dir);
    return dir;
}

} // namespace pyroclast
