// Mesh: an indexed triangle mesh in flat arrays.
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

namespace warpcubes {

/// Marker in Mesh::vertex_grid_edge for a vertex that does not lie on a grid edge.
inline constexpr std::uint64_t no_grid_edge = ~std::uint64_t{0};

/// Key of the grid edge that starts at sample (i, j, k) and runs along `axis` (0 = x, 1 = y, 2 = z):
/// 3 * (i + nx * (j + ny * k)) + axis.
inline std::uint64_t grid_edge_key(std::uint64_t i, std::uint64_t j, std::uint64_t k, unsigned axis,
                                   std::uint64_t nx, std::uint64_t ny) {
    return 3 * (i + nx * (j + ny * k)) + axis;
}

struct Mesh {
    /// x, y, z per vertex.
    std::vector<float> positions;
    /// Three vertex indices per triangle, counter-clockwise seen from the side the normal points to.
    std::vector<std::uint32_t> triangles;
    /// Optional: x, y, z unit normal per vertex (empty when not computed).
    std::vector<float> normals;
    /// Optional: per vertex, the grid edge it was created on (grid_edge_key) or no_grid_edge.
    /// Filled by extraction, consumed by warping; empty for meshes read from files.
    std::vector<std::uint64_t> vertex_grid_edge;

    std::size_t vertex_count() const { return positions.size() / 3; }
    std::size_t triangle_count() const { return triangles.size() / 3; }
    bool empty() const { return triangles.empty(); }
};

} // namespace warpcubes
