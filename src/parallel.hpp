// A minimal fork-join loop over index ranges, on std::thread.
#pragma once

#include <algorithm>
#include <cstddef>
#include <exception>
#include <thread>
#include <vector>

namespace warpcubes::detail {

inline unsigned resolve_threads(unsigned requested) {
    if (requested > 0) return requested;
    const unsigned hw = std::thread::hardware_concurrency();
    return hw > 0 ? hw : 1;
}

/// Splits [0, n) into `threads` contiguous chunks and runs fn(begin, end) on each, the first on the
/// calling thread. Chunk boundaries depend on the thread count, so callers must make their output
/// independent of them (write at precomputed offsets, combine in chunk order).
template <class Fn> void parallel_for(std::size_t n, unsigned threads, Fn&& fn) {
    threads =
        static_cast<unsigned>(std::min<std::size_t>(resolve_threads(threads), std::max<std::size_t>(n, 1)));
    if (threads <= 1) {
        fn(std::size_t{0}, n);
        return;
    }
    std::vector<std::thread> workers;
    std::vector<std::exception_ptr> errors(threads);
    auto run = [&](unsigned t) {
        const std::size_t begin = n * t / threads, end = n * (t + 1) / threads;
        try {
            fn(begin, end);
        } catch (...) {
            errors[t] = std::current_exception();
        }
    };
    workers.reserve(threads - 1);
    for (unsigned t = 1; t < threads; ++t) workers.emplace_back(run, t);
    run(0);
    for (auto& w : workers) w.join();
    for (auto& e : errors)
        if (e) std::rethrow_exception(e);
}

/// Splits [0, n) into `workers` contiguous ranges (workers >= 1; some may be empty) and runs
/// fn(w, begin, end) for range w, all at once: for per-worker results that are then combined in
/// range order, so the outcome does not depend on the worker count when fn's results combine in order.
template <class Fn> void parallel_ranges(std::size_t n, unsigned workers, Fn&& fn) {
    parallel_for(workers, workers, [&](std::size_t w0, std::size_t w1) {
        for (std::size_t w = w0; w < w1; ++w) fn(w, n * w / workers, n * (w + 1) / workers);
    });
}

} // namespace warpcubes::detail
