// Self-intersection: pairs of triangles of one mesh that meet anywhere but in the vertices they
// share (through each other, touching, or folded flat onto each other across an edge).
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

#include "warpcubes/mesh.hpp"

namespace warpcubes {

/// Two triangles (indices into Mesh::triangles / 3, first < second) that meet.
struct TrianglePair {
    std::uint32_t first = 0, second = 0;
    bool operator==(const TrianglePair&) const = default;
};

struct SelfIntersections {
    /// Pairs of triangles that meet, in all.
    std::uint64_t pairs = 0;
    /// The first of them in (first, second) order, at most the `keep` asked for.
    std::vector<TrianglePair> listed;
};

/// Finds the pairs of triangles that meet other than in shared vertices (by index). Orientations
/// are worked out in double from the float positions; one within the rounding bound of zero counts
/// as zero, so touching and nearly coplanar overlaps count: the test errs towards reporting a pair,
/// never towards missing one. Triangles with no area are not tested. Pairs are found by sorting the
/// triangles' bounding boxes into a grid of cells (about twice the mean triangle size), one z layer
/// of cells at a time, on `threads` threads (0 = all); the result does not depend on the count.
SelfIntersections find_self_intersections(const Mesh& mesh, unsigned threads = 0, std::size_t keep = 1000);

} // namespace warpcubes
