#include "pyroclast/memory.h"

#include "pyroclast/points.h"
#include "pyroclast/scene.h"

#include <tbb/info.h>

#include <sys/resource.h>
#include <unistd.h>

#include <algorithm>
#include <charconv>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>

namespace pyroclast {

namespace {

// A number read from a one-line file of the kernel's ("max" and unreadable: none).
double read_number(const char *path) {
    std::ifstream in(path);
    std::string text;
    if (!(in >> text))
        return -1;
    double v = -1;
    if (std::from_chars(text.data(), text.data() + text.size(), v).ec != std::errc())
        return -1;
    return v;
}

// /proc/meminfo's MemAvailable, bytes: what the kernel can give without swapping (-1 if unknown).
double mem_available() {
    std::ifstream in("/proc/meminfo");
    std::string line;
    while (std::getline(in, line))
        if (line.starts_with("MemAvailable:")) {
            std::istringstream fields(line.substr(13));
            double kb = -1;
            fields >> kb;
            return kb * 1024;
        }
    return -1;
}

// The address space this process has mapped, bytes (/proc/self/statm's first field).
double address_space_in_use() {
    std::ifstream in("/proc/self/statm");
    double pages = 0;
    in >> pages;
    return pages * double(::sysconf(_SC_PAGESIZE));
}

// What a new thread reserves of the address space: glibc's malloc arena (64 MiB on 64-bit) and
// its stack (8 MiB by default).
constexpr double kThreadReserve = 72.0 * 1024 * 1024;

} // namespace

MemoryLimit memory_limit(int threads) {
    MemoryLimit limit;
    limit.bytes = mem_available();
    limit.reason = "available memory (MemAvailable)";
    if (limit.bytes < 0) {
        limit.bytes = double(::sysconf(_SC_PHYS_PAGES)) * double(::sysconf(_SC_PAGESIZE));
        limit.reason = "the machine's memory";
    }
    // A cgroup (v2) limit, as a container or a farm's job slot sets it.
    if (const double max = read_number("/sys/fs/cgroup/memory.max"); max > 0) {
        const double left = max - std::max(0.0, read_number("/sys/fs/cgroup/memory.current"));
        if (left < limit.bytes) {
            limit.bytes = std::max(0.0, left);
            limit.reason = "the cgroup's memory.max";
        }
    }
    rlimit as{};
    if (::getrlimit(RLIMIT_AS, &as) == 0 && as.rlim_cur != RLIM_INFINITY) {
        const int n = threads > 0 ? threads : tbb::info::default_concurrency();
        const double left = double(as.rlim_cur) - address_space_in_use() - n * kThreadReserve;
        if (left < limit.bytes) {
            limit.bytes = std::max(0.0, left);
            limit.reason = "the address-space limit (ulimit -v)";
        }
    }
    return limit;
}

std::string bytes_text(double bytes) {
    char buf[32];
    if (bytes >= 1e9)
        std::snprintf(buf, sizeof buf, "%.1f GB", bytes / 1e9);
    else
        std::snprintf(buf, sizeof buf, "%.0f MB", bytes / 1e6);
    return buf;
}

double render_memory(const Scene &scene) {
    // RGBA and depth per pixel, and while the file is written its pixels again (at most six
    // floats: an EXR with both AOV layers).
    double bytes = double(scene.image.width) * double(scene.image.height) * (5 + 6) * sizeof(float);
    bytes += double(scene.puffs.size()) * double(bytes_per_puff());
    for (const Volume &v : scene.volumes) {
        std::error_code ec;
        const auto size = std::filesystem::file_size(v.path, ec);
        if (!ec)
            bytes += 2.0 * double(size); // its grids, and the mask of their leaves
    }
    return bytes;
}

void require_memory(double bytes, const std::string &what, int threads, const std::string &hint) {
    const MemoryLimit limit = memory_limit(threads);
    if (bytes > limit.bytes)
        throw MemoryLimitError(what + " needs " + bytes_text(bytes) + " of memory; " + limit.reason + " leaves " +
                               bytes_text(limit.bytes) + ": " + hint);
}

} // namespace pyroclast
