// Dropping the small pieces of a mesh: the specks of noise around a scanned body, or every piece but
// the largest.
#pragma once

#include <cstdint>

#include "warpcubes/mesh.hpp"

namespace warpcubes {

/// Which connected components (triangles joined through shared vertices) to keep.
struct ComponentFilter {
    /// Keep only the component with the most triangles; of several as large, the one holding the
    /// lowest vertex index.
    bool largest_only = false;
    /// Drop every component of fewer triangles than this (0 and 1 keep all).
    std::uint64_t min_triangles = 0;

    /// Whether the filter can drop anything.
    bool active() const { return largest_only || min_triangles > 1; }
};

struct ComponentCounts {
    /// Components of the mesh before (each with at least one triangle), and those kept.
    std::uint64_t components = 0;
    std::uint64_t kept = 0;
    /// Triangles of the largest component (0 for an empty mesh).
    std::uint64_t largest_triangles = 0;
    std::uint64_t triangles_removed = 0;
    /// Vertices removed: those of the dropped components, and any that no triangle uses.
    std::uint64_t vertices_removed = 0;
};

/// Removes the components `filter` does not keep, in place. The triangles and vertices kept stay in
/// their order (a vertex's index only falls by the vertices removed before it); per-vertex normals
/// and grid edges, when present, follow their vertices. An inactive filter leaves the mesh as it is
/// and only counts. The result does not depend on `threads` (0: all cores).
ComponentCounts remove_small_components(Mesh& mesh, const ComponentFilter& filter, unsigned threads = 0);

} // namespace warpcubes
