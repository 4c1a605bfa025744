// Union-find over vertex indices, for the components of a mesh.
#pragma once

#include <atomic>
#include <cstddef>
#include <cstdint>
#include <utility>

#include "parallel.hpp"
#include "warpcubes/mesh.hpp"

namespace warpcubes::detail {

/// Union-find over vertex indices, safe for concurrent unite() calls when built for several threads (plain
/// loads and stores otherwise). A root is only ever linked under a smaller root and paths are only
/// shortened, so parent[x] <= x always holds.
class UnionFind {
public:
    /// Concurrent when built for several threads (which also fill it).
    UnionFind(std::size_t n, unsigned threads) : parent_(n), concurrent_(threads > 1) {
        parallel_ranges(n, threads, [&](std::size_t, std::size_t begin, std::size_t end) {
            for (std::size_t i = begin; i < end; ++i) parent_[i] = static_cast<std::uint32_t>(i);
        });
    }

    std::uint32_t find(std::uint32_t x) {
        if (!concurrent_) {
            while (parent_[x] != x) {
                parent_[x] = parent_[parent_[x]];
                x = parent_[x];
            }
            return x;
        }
        for (;;) {
            std::uint32_t p = ref(x).load(std::memory_order_acquire);
            if (p == x) return x;
            std::uint32_t gp = ref(p).load(std::memory_order_acquire);
            if (gp != p) ref(x).compare_exchange_weak(p, gp, std::memory_order_acq_rel);
            x = gp;
        }
    }

    void unite(std::uint32_t a, std::uint32_t b) {
        for (;;) {
            a = find(a);
            b = find(b);
            if (a == b) return;
            if (a < b) std::swap(a, b);
            if (!concurrent_) {
                parent_[a] = b;
                return;
            }
            std::uint32_t expected = a;
            if (ref(a).compare_exchange_strong(expected, b, std::memory_order_acq_rel)) return;
        }
    }

    /// Only valid once no unite() is running.
    bool is_root(std::uint32_t x) const { return parent_[x] == x; }

private:
    std::atomic_ref<std::uint32_t> ref(std::uint32_t x) { return std::atomic_ref<std::uint32_t>(parent_[x]); }
    MeshArray<std::uint32_t> parent_;
    bool concurrent_;
};

} // namespace warpcubes::detail
