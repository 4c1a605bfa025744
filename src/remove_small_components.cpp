// Dropping components: a union-find over the vertices (a component is named by its lowest vertex,
// whatever the thread count), triangles counted per component, then the kept vertices and triangles
// moved down in order.
#include "warpcubes/remove_small_components.hpp"

#include <algorithm>
#include <atomic>
#include <limits>
#include <stdexcept>
#include <vector>

#include "parallel.hpp"
#include "union_find.hpp"

namespace warpcubes {

namespace {

constexpr std::uint32_t dropped = std::numeric_limits<std::uint32_t>::max();

/// Moves the kept entries (`width` values per vertex) down to their new indices, in order.
template <class T>
void move_down(MeshArray<T>& values, std::size_t width, const MeshArray<std::uint32_t>& new_index,
               std::size_t kept) {
    if (values.size() != width * new_index.size()) return; // absent (or not per vertex)
    for (std::size_t v = 0; v < new_index.size(); ++v) {
        const std::uint32_t to = new_index[v];
        if (to == dropped) continue;
        for (std::size_t c = 0; c < width; ++c) values[width * to + c] = values[width * v + c];
    }
    values.resize(width * kept);
}

} // namespace

ComponentCounts remove_small_components(Mesh& mesh, const ComponentFilter& filter, unsigned threads) {
    const unsigned workers = detail::resolve_threads(threads);
    const std::size_t nv = mesh.vertex_count(), nt = mesh.triangle_count();
    if (nv >= dropped || nt >= std::numeric_limits<std::uint32_t>::max())
        throw std::length_error("remove_small_components: too many vertices or triangles for 32-bit counts");
    std::uint32_t* tri = mesh.triangles.data();
    // Each vertex's component, named by its lowest vertex.
    MeshArray<std::uint32_t> component(nv);
    {
        detail::UnionFind sets(nv, workers);
        std::atomic<bool> out_of_range{false};
        detail::parallel_for(nt, workers, [&](std::size_t t0, std::size_t t1) {
            for (std::size_t t = t0; t < t1; ++t) {
                const std::uint32_t a = tri[3 * t], b = tri[3 * t + 1], c = tri[3 * t + 2];
                if (a >= nv || b >= nv || c >= nv) {
                    out_of_range.store(true, std::memory_order_relaxed);
                    return;
                }
                sets.unite(a, b);
                sets.unite(a, c);
            }
        });
        if (out_of_range.load())
            throw std::invalid_argument("remove_small_components: a triangle names a vertex the mesh lacks");
        detail::parallel_for(nv, workers, [&](std::size_t v0, std::size_t v1) {
            for (std::size_t v = v0; v < v1; ++v) component[v] = sets.find(static_cast<std::uint32_t>(v));
        });
    }
    // Triangles per component, at its name.
    MeshArray<std::uint32_t> size(nv);
    detail::parallel_for(nv, workers, [&](std::size_t v0, std::size_t v1) {
        std::fill(size.begin() + std::ptrdiff_t(v0), size.begin() + std::ptrdiff_t(v1), 0u);
    });
    const bool concurrent = workers > 1;
    detail::parallel_for(nt, workers, [&](std::size_t t0, std::size_t t1) {
        for (std::size_t t = t0; t < t1; ++t) {
            std::uint32_t& n = size[component[tri[3 * t]]];
            if (concurrent)
                std::atomic_ref<std::uint32_t>(n).fetch_add(1, std::memory_order_relaxed);
            else
                ++n;
        }
    });
    // The components, and the largest (the first, by name, of the largest size).
    struct Part {
        std::uint64_t components = 0;
        std::uint32_t largest = dropped, largest_size = 0;
    };
    std::vector<Part> parts(workers);
    detail::parallel_ranges(nv, workers, [&](std::size_t w, std::size_t v0, std::size_t v1) {
        Part p;
        for (std::size_t v = v0; v < v1; ++v) {
            if (component[v] != v || size[v] == 0) continue;
            ++p.components;
            if (size[v] > p.largest_size) p.largest_size = size[v], p.largest = std::uint32_t(v);
        }
        parts[w] = p;
    });
    ComponentCounts counts;
    std::uint32_t largest = dropped;
    for (const Part& p : parts) {
        counts.components += p.components;
        if (p.largest_size > counts.largest_triangles)
            counts.largest_triangles = p.largest_size, largest = p.largest;
    }
    if (!filter.active()) {
        counts.kept = counts.components;
        return counts;
    }
    const std::uint64_t least = std::max<std::uint64_t>(filter.min_triangles, 1);
    auto keep = [&](std::uint32_t name) {
        return size[name] >= least && (!filter.largest_only || name == largest);
    };
    // New vertex indices, in order: per range, then after the ranges before it. Each vertex reads
    // only its own entry of `component`, so the new index can take its place.
    std::vector<std::size_t> kept_in(workers, 0), kept_parts(workers, 0);
    detail::parallel_ranges(nv, workers, [&](std::size_t w, std::size_t v0, std::size_t v1) {
        std::size_t n = 0, named = 0;
        for (std::size_t v = v0; v < v1; ++v) {
            n += keep(component[v]);
            named += component[v] == v && keep(std::uint32_t(v)); // keep() asks for a triangle
        }
        kept_in[w] = n, kept_parts[w] = named;
    });
    std::vector<std::size_t> first(workers, 0);
    for (unsigned w = 1; w < workers; ++w) first[w] = first[w - 1] + kept_in[w - 1];
    const std::size_t kept_vertices = first.back() + kept_in.back();
    for (std::size_t n : kept_parts) counts.kept += n;
    if (kept_vertices == nv) return counts; // every vertex kept, so every triangle: nothing moves
    detail::parallel_ranges(nv, workers, [&](std::size_t w, std::size_t v0, std::size_t v1) {
        std::size_t next = first[w];
        for (std::size_t v = v0; v < v1; ++v)
            component[v] = keep(component[v]) ? static_cast<std::uint32_t>(next++) : dropped;
    });
    MeshArray<std::uint32_t>& new_index = component;
    // Triangles: renumbered in place on all threads, then the kept ones moved down in order.
    detail::parallel_for(nt, workers, [&](std::size_t t0, std::size_t t1) {
        for (std::size_t i = 3 * t0; i < 3 * t1; ++i) tri[i] = new_index[tri[i]];
    });
    std::size_t kept_triangles = 0;
    for (std::size_t t = 0; t < nt; ++t) {
        if (tri[3 * t] == dropped) continue;
        if (kept_triangles != t)
            for (int c = 0; c < 3; ++c)
                tri[3 * kept_triangles + std::size_t(c)] = tri[3 * t + std::size_t(c)];
        ++kept_triangles;
    }
    mesh.triangles.resize(3 * kept_triangles);
    move_down(mesh.positions, 3, new_index, kept_vertices);
    move_down(mesh.normals, 3, new_index, kept_vertices);
    move_down(mesh.vertex_grid_edge, 1, new_index, kept_vertices);
    counts.triangles_removed = nt - kept_triangles;
    counts.vertices_removed = nv - kept_vertices;
    return counts;
}

} // namespace warpcubes
