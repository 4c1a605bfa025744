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

} // namespace warpcubes::detail
