// Per-cube triangulations, generated once from the rules in cube_loops.hpp.
#pragma once

#include <cstdint>

namespace warpcubes::cube {

/// Local vertex id of a vertex inside the cube (not on an edge); ids 0-11 are edge vertices.
inline constexpr int interior_vertex = 12;
inline constexpr int max_cube_triangles = 16;

struct CubeTriangulation {
    std::uint8_t triangle_count = 0;
    bool uses_interior_vertex = false;
    /// Three local vertex ids per triangle, oriented so the normal points from inside to outside.
    std::int8_t vertices[3 * max_cube_triangles] = {};
};

/// The crack-free 256-case table: ambiguous faces always separate the inside corners, no
/// vertex other than edge vertices. `inside_mask` bit c: corner c has value >= iso.
const CubeTriangulation& classic_triangulation(unsigned inside_mask);
/// The same table as one array of 256 entries, indexed by the inside mask (for per-cube loops).
const CubeTriangulation* classic_table();

} // namespace warpcubes::cube
