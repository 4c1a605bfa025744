// A one-line progress bar on stderr, redrawn in place with '\r' and cleared at the end. Nothing is
// drawn during the first second, so short runs print nothing.
#pragma once

#include <cstdio>
#include <cstring>
#include <string>

#include "warpcubes/pipeline.hpp"

class ProgressBar {
public:
    /// `start`: seconds_now() when the job started.
    explicit ProgressBar(double start) : start_(start) {}
    ~ProgressBar() { clear(); }
    ProgressBar(const ProgressBar&) = delete;
    ProgressBar& operator=(const ProgressBar&) = delete;

    void update(const char* stage, double fraction) {
        const double now = warpcubes::seconds_now();
        if (now - start_ < delay_s) return;
        const bool same_stage = stage_ == stage;
        if (same_stage && now - last_draw_ < redraw_s) return;
        stage_ = stage;
        last_draw_ = now;
        if (fraction < 0) fraction = 0;
        if (fraction > 1) fraction = 1;
        constexpr int bar_width = 30;
        const int filled = static_cast<int>(fraction * bar_width + 0.5);
        char bar[bar_width + 1];
        std::memset(bar, '#', static_cast<std::size_t>(filled));
        std::memset(bar + filled, '.', static_cast<std::size_t>(bar_width - filled));
        bar[bar_width] = '\0';
        char line[128];
        const int n = std::snprintf(line, sizeof line, "\rwarpcubes: %-8s [%s] %3d%%  %.1f s", stage, bar,
                                    static_cast<int>(fraction * 100), now - start_);
        if (n <= 0) return;
        std::fputs(line, stderr);
        std::fflush(stderr);
        width_ = static_cast<std::size_t>(n - 1);
    }

    /// Erases the line (when one was drawn).
    void clear() {
        if (width_ == 0) return;
        std::fprintf(stderr, "\r%*s\r", static_cast<int>(width_), "");
        std::fflush(stderr);
        width_ = 0;
    }

private:
    static constexpr double delay_s = 1.0;
    static constexpr double redraw_s = 0.1;
    double start_;
    double last_draw_ = -1e300;
    std::string stage_;
    std::size_t width_ = 0;
};
