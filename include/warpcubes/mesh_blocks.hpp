// Marching Cubes block by block: for volumes that are sparse (OpenVDB) or too large to hold densely.
#pragma once

#include <array>
#include <cstddef>
#include <functional>
#include <string>
#include <vector>

#include "warpcubes/extract.hpp"
#include "warpcubes/mesh.hpp"
#include "warpcubes/volume.hpp"

namespace warpcubes {

/// A sample grid read in boxes. Block (bx, by, bz) of edge `block_cubes` holds the cubes whose lowest
/// sample is (bx, by, bz) * block_cubes + [0, block_cubes) per axis, so it reads the samples
/// (bx, by, bz) * block_cubes + [0, block_cubes] (one sample of overlap with the next block), clipped to
/// the grid.
struct BlockSource {
    /// Samples per axis of the whole grid (each at least 2).
    std::array<std::size_t, 3> dims{0, 0, 0};
    /// Optional: the blocks that may hold a cube with corners on both sides of iso (value >= iso);
    /// the others are skipped. Unset: every block is read.
    std::function<std::vector<std::array<std::size_t, 3>>(std::size_t block_cubes, double iso)>
        candidate_blocks;
    /// The samples [first, first + count) per axis as a volume of those dims (any scalar type), x fastest.
    /// Called from several threads at once.
    std::function<Volume(const std::array<std::size_t, 3>& first, const std::array<std::size_t, 3>& count)>
        read_box;
};

/// A block source with the world placement of its grid: world = origin + index * spacing per axis.
struct BlockVolume {
    BlockSource source;
    std::array<double, 3> spacing{1.0, 1.0, 1.0};
    std::array<double, 3> origin{0.0, 0.0, 0.0};
    /// The iso value to use when the user gives none.
    double default_iso = 0.0;
    std::string description;
};

struct BlockStats {
    /// Blocks covering the grid, and those read and meshed.
    std::size_t blocks_total = 0, blocks_meshed = 0;
};

/// Block edge (in cubes) used when none is given.
inline constexpr std::size_t default_block_cubes = 32;

/// Marching Cubes of the whole grid, computed block by block. Each block is meshed by marching_cubes()
/// and the block meshes are merged by global grid edge (Mesh::vertex_grid_edge holds the key of the
/// whole grid) into the mesh marching_cubes() gives for the dense grid: same vertices in the same order,
/// same triangles in the same order (positions equal to float rounding; MC33 interior vertices within
/// 1e-5 grid units). Skipped blocks must hold no cube crossing iso. Positions are in grid units of the
/// whole grid. compute_normals is not supported (InputError).
Mesh marching_cubes_blocks(const BlockSource& source, const ExtractOptions& options,
                           std::size_t block_cubes = default_block_cubes, BlockStats* stats = nullptr);

} // namespace warpcubes
