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
    const double fraction = double(p.pixels_done) / double(p.pixels_total);
    const double eta = fraction > 0 ? elapsed * (1 - fraction) / fraction : 0;
    const double rate = elapsed > 0 ? double(p.stats.camera_samples + p.stats.shadow_samples) / elapsed : 0;
    if (tty_) {
        // At most 10 redraws a second, and always the last one.
        if (p.pixels_done != p.pixels_total && now - last_draw_ < std::chrono::milliseconds(100))
            return;
        last_draw_ = now;
        constexpr int kWidth = 30;
        const int filled = int(fraction * kWidth);
        std::string bar(size_t(filled), '#');
        bar.append(size_t(kWidth - filled), '-');
        std::fprintf(stderr, "\r%s [%s] %3d%%  %s elapsed  %s left  %s samples/s \x1b[K", label_.c_str(), bar.c_str(),
                     int(fraction * 100), duration(elapsed).c_str(), duration(eta).c_str(), si(rate).c_str());
        std::fflush(stderr);
        drawn_ = true;
    } else {
        const int decile = int(fraction * 10);
        if (decile <= last_decile_)
            return;
        last_decile_ = decile;
        std::fprintf(stderr, "%s: %d%%, %s elapsed, %s left, %s samples/s\n", label_.c_str(), decile * 10,
                     duration(elapsed).c_str(), duration(eta).c_str(), si(rate).c_str());
    }
}

void ProgressBar::finish() {
    if (enabled_ && tty_ && drawn_)
        std::fprintf(stderr, "\n");
    drawn_ = false;
}

} // namespace pyroclast::cmd
