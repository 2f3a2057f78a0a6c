#include "progress.h"

#include <cmath>
#include <cstdio>
#include <unistd.h>

namespace pyroclast::cmd {

std::string si(double v) {
    const char *prefix[] = {"", "k", "M", "G", "T"};
    int i = 0;
    while (std::abs(v) >= 1000 && i < 4) {
        v /= 1000;
        ++i;
    }
    char buf[32];
    std::snprintf(buf, sizeof buf, i == 0 ? "%.0f%s" : "%.3g%s", v, prefix[i]);
    return buf;
}

std::string number(double value) {
    char buf[32];
    std::snprintf(buf, sizeof buf, "%g", value);
    return buf;
}

std::string duration(double s) {
    char buf[32];
    if (s < 60)
        std::snprintf(buf, sizeof buf, "%.1f s", s);
    else if (s < 3600)
        std::snprintf(buf, sizeof buf, "%d:%02d", int(s) / 60, int(s) % 60);
    else
        std::snprintf(buf, sizeof buf, "%d:%02d:%02d", int(s) / 3600, int(s) / 60 % 60, int(s) % 60);
    return buf;
}

ProgressBar::ProgressBar(bool enabled, std::string label)
    : enabled_(enabled), tty_(::isatty(STDERR_FILENO)), label_(std::move(label)),
      start_(std::chrono::steady_clock::now()), last_draw_(start_) {}

void ProgressBar::update(const RenderProgress &p) {
    if (!enabled_ || p.pixels_total == 0)
        return;
    const auto now = std::chrono::steady_clock::now();
    const double elapsed = std::chrono::duration<double>(now - start_).count();
    // The fraction of the estimated work (tiles weighted by their samples), not of the tiles:
    // the background's tiles are done in no time.
    const double fraction = p.pixels_done == p.pixels_total ? 1.0
                            : p.work_total > 0            ? p.work_done / p.work_total
                                                          : double(p.pixels_done) / double(p.pixels_total);
    // The summary's rate: camera, shadow and light-cache samples over the time since the start.
    const double samples = double(p.stats.camera_samples + p.stats.shadow_samples + p.light_cache_samples);
    const std::string rate = samples > 0 && elapsed > 0 ? si(samples / elapsed) + " samples/s" : "starting";
    const std::string eta = fraction > 0 ? duration(elapsed * (1 - fraction) / fraction) + " left" : "time left unknown";
    if (tty_) {
        // At most 10 redraws a second, and always the last one.
        if (p.pixels_done != p.pixels_total && now - last_draw_ < std::chrono::milliseconds(100))
            return;
        last_draw_ = now;
        constexpr int kWidth = 30;
        const int filled = int(fraction * kWidth);
        std::string bar(size_t(filled), '#');
        bar.append(size_t(kWidth - filled), '-');
        std::fprintf(stderr, "\r%s [%s] %3d%%  %s elapsed  %s  %s \x1b[K", label_.c_str(), bar.c_str(),
                     int(fraction * 100), duration(elapsed).c_str(), eta.c_str(), rate.c_str());
        std::fflush(stderr);
        drawn_ = true;
    } else {
        const int decile = int(fraction * 10);
        if (decile <= last_decile_)
            return;
        last_decile_ = decile;
        std::fprintf(stderr, "%s: %d%%, %s elapsed, %s, %s\n", label_.c_str(), decile * 10,
                     duration(elapsed).c_str(), eta.c_str(), rate.c_str());
    }
}

void ProgressBar::finish() {
    if (enabled_ && tty_ && drawn_)
        std::fprintf(stderr, "\n");
    drawn_ = false;
}

} // namespace pyroclast::cmd
