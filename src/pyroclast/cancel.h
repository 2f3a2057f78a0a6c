// Cancellation of long work: a flag that another thread (a signal handler, Python's interrupt
// poll, a live view's newer request) raises, polled by the loops that do the work.
#pragma once

#include <atomic>
#include <exception>

namespace pyroclast {

/// Thrown out of work whose Cancel was raised; the call that owns the work (render, bake,
/// estimate_work) catches it and reports a cancelled result. oneTBB carries it out of its
/// parallel loops to their caller.
struct Cancelled : std::exception {
    const char *what() const noexcept override { return "cancelled"; }
};

/// A flag to poll, or none (never raised). Cheap to copy and to poll: one relaxed load.
class Cancel {
  public:
    Cancel() = default;
    /// Polls `flag` (may be null: never raised); the flag must outlive every copy.
    explicit Cancel(const std::atomic<bool> *flag) : flag_(flag) {}

    /// Whether the flag is raised.
    bool raised() const { return flag_ && flag_->load(std::memory_order_relaxed); }
    /// Throws Cancelled if the flag is raised.
    void check() const {
        if (raised())
            throw Cancelled();
    }

  private:
    const std::atomic<bool> *flag_ = nullptr;
};

} // namespace pyroclast
