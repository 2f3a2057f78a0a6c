// Runs a fuzz target over files, as libFuzzer would run them, in a build without libFuzzer:
// `fuzz_scene fuzz/corpus/scene fuzz/crashers/scene` replays every file of those folders.
// This is how the seed corpus and every crasher found become regression tests (ctest runs it
// in every build, the sanitizer build included). `--skip-prefix oom-` leaves out the files whose
// names start so: inputs that ask for more memory than exists, which ASan reports where the
// program would throw std::bad_alloc.
#include <algorithm>
#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>
#include <vector>

extern "C" int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

int main(int argc, char **argv) {
    std::vector<std::filesystem::path> files;
    std::string skip;
    for (int i = 1; i < argc; ++i) {
        if (std::string(argv[i]) == "--skip-prefix" && i + 1 < argc) {
            skip = argv[++i];
            continue;
        }
        const std::filesystem::path arg = argv[i];
        if (std::filesystem::is_directory(arg)) {
            for (const auto &entry : std::filesystem::directory_iterator(arg))
                if (entry.is_regular_file())
                    files.push_back(entry.path());
        } else {
            files.push_back(arg);
        }
    }
    if (!skip.empty())
        std::erase_if(files, [&](const auto &f) { return f.filename().string().starts_with(skip); });
    std::sort(files.begin(), files.end());
    for (const auto &path : files) {
        std::ifstream in(path, std::ios::binary);
        if (!in) {
            std::fprintf(stderr, "replay: cannot read %s\n", path.c_str());
            return 1;
        }
        const std::vector<uint8_t> data{std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
        LLVMFuzzerTestOneInput(data.data(), data.size());
    }
    std::printf("replay: %zu inputs, none crashed\n", files.size());
    return files.empty() ? 1 : 0;
}
