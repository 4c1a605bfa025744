// Where two pieces of the surface come close: the places where the warp can push a triangle through
// one it is not joined to (docs/warping.md, Finding 8, "Checked where sheets come close").
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <vector>

#include "warp_mesh.hpp"

namespace warpcubes::detail {

/// Side of the blocks the grid is cut into, in samples.
inline constexpr std::size_t close_sheet_block = 8;

/// Two crossings on one grid line at most this many samples apart count as close sheets. A sheet
/// crosses a line once where it is flat at that scale; twice within a few samples means a second
/// sheet, a fold or a feature a few voxels wide.
inline constexpr std::uint32_t close_sheet_samples = 4;

/// ... and the surface at both crosses the line at an angle whose cosine is at least this (about
/// 60 degrees from it): two sheets a distance d apart cross the grid line most nearly along their
/// normal so, at most sqrt(3) d apart.
inline constexpr double close_sheet_min_cos = 0.5;

/// Blocks of the grid (close_sheet_block samples a side) near a place where two crossings of the
/// surface lie on one grid line close_sheet_samples or fewer samples apart: each block holding one
/// of the two, and the blocks around it.
struct CloseSheets {
    std::array<std::size_t, 3> blocks{0, 0, 0};
    std::vector<std::uint8_t> marked; // per block, x fastest (empty where there are no places)
    /// Pairs of close crossings found.
    std::uint64_t places = 0;
    /// Whether position p (grid units) lies in a marked block.
    bool near(const Vec3& p) const;
};

/// Finds the close sheets of the surface as Marching Cubes made it (to be called before the warp
/// changes it), from its vertices' grid edges; those off grid edges are not looked at. Exact for
/// vertices in Marching Cubes' order (by grid edge within each z layer, layers in order); for
/// another order some places may be missed. On two threads where `threads` allows (the lines along
/// x and y, and those along z); the same for any count.
CloseSheets find_close_sheets(const WarpMesh& m, const std::array<std::size_t, 3>& grid_dims,
                              unsigned threads = 1);

/// The live triangles whose first vertex lies in a marked block, in id order.
std::vector<std::uint32_t> triangles_near(const WarpMesh& m, const CloseSheets& close, unsigned threads);

} // namespace warpcubes::detail
