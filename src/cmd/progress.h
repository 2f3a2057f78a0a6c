// The render progress display: a redrawn bar on a terminal, a plain line per ~10% otherwise.
#pragma once

#include "pyroclast/render.h"

#include <chrono>
#include <string>

namespace pyroclast::cmd {

class ProgressBar {
  public:
    /// Draws on stderr when `enabled`; `label` begins each line ("render").
    ProgressBar(bool enabled, std::string label);

    /// Called by the renderer after each tile (never concurrently).
    void update(const RenderProgress &p);

    /// Ends the bar's line on a terminal.
    void finish();

  private:
    bool enabled_, tty_;
    std::string label_;
    std::chrono::steady_clock::time_point start_, last_draw_;
    int last_decile_ = 0;
    bool drawn_ = false;
};

/// "1.23 M" style count with SI prefix.
std::string si(double value);

/// A number as %g writes it ("99", "2.5").
std::string number(double value);

/// "1:02" or "12.3 s" style duration.
std::string duration(double seconds);

} // namespace pyroclast::cmd
