#include "cube_tables.hpp"

#include <array>
#include <stdexcept>
#include <vector>

#include "cube_loops.hpp"

namespace warpcubes::cube {
namespace {

std::array<CubeTriangulation, 256> make_classic_table() {
    std::array<CubeTriangulation, 256> table{};
    for (unsigned mask = 0; mask < 256; ++mask) {
        std::vector<int> triangles;
        for (const Loop& loop : build_loops(mask, 0)) {
            if (!triangulate_loop(loop, triangles))
                throw std::logic_error("classic cube table: loop cannot be triangulated");
        }
        CubeTriangulation& entry = table[mask];
        entry.triangle_count = static_cast<std::uint8_t>(triangles.size() / 3);
        for (std::size_t i = 0; i < triangles.size(); ++i)
            entry.vertices[i] = static_cast<std::int8_t>(triangles[i]);
    }
    return table;
}

} // namespace

const CubeTriangulation* classic_table() {
    static const std::array<CubeTriangulation, 256> table = make_classic_table();
    return table.data();
}

const CubeTriangulation& classic_triangulation(unsigned inside_mask) {
    return classic_table()[inside_mask & 255u];
}

} // namespace warpcubes::cube
