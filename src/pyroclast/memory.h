// What a piece of work will allocate, and what this process may still allocate: checked
// before the work, so that a render that cannot fit says so instead of dying in the middle.
#pragma once

#include <stdexcept>
#include <string>

namespace pyroclast {

struct Scene;

/// Work that would need more memory than this process may use: the estimate and the limit.
class MemoryLimitError : public std::runtime_error {
  public:
    using std::runtime_error::runtime_error;
};

/// What this process may still allocate, bytes, and the limit that sets it.
struct MemoryLimit {
    double bytes = 0;
    std::string reason; ///< "available memory (MemAvailable)", "the cgroup's memory.max", "the address-space limit (ulimit -v)"
};

/// The smallest of: the machine's available memory (MemAvailable, not its total); a cgroup
/// (v2) limit less what the cgroup uses; the address-space limit (RLIMIT_AS) less the
/// address space in use and what `threads` more threads reserve (their stacks and glibc's
/// per-thread malloc arenas: an address-space limit counts reservations, not use).
MemoryLimit memory_limit(int threads);

/// "1.2 GB", "340 MB": bytes as messages write them.
std::string bytes_text(double bytes);

/// What a render of the scene allocates at most besides its light cache, bytes: its image (RGBA
/// and depth per pixel, and the file's pixels while it is written), its puffs (Puff and
/// PuffDensity each) and its volumes' grids (twice their files' size). The light cache is
/// planned within what is left (RayMarcher): it marches more rather than pass the limit.
double render_memory(const Scene &scene);

/// Throws MemoryLimitError when `bytes` exceed what `threads` threads may allocate
/// (memory_limit): "WHAT needs 21.5 GB of memory; the address-space limit (ulimit -v) leaves
/// 2.0 GB: make it smaller". `hint` ends the message.
void require_memory(double bytes, const std::string &what, int threads, const std::string &hint = "make it smaller");

} // namespace pyroclast
