// The warping phase: collapse short edges at grid corners, flatten short-altitude triangles onto
// their longest edge, collapse the short edges that leaves, then repair what is still over the bound.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "warpcubes/mesh.hpp"
#include "warpcubes/progress.hpp"

namespace warpcubes {

/// An axis-aligned box in grid units.
struct GridBox {
    std::array<double, 3> lo{0, 0, 0}, hi{0, 0, 0};
};

struct WarpOptions {
    /// Shortest acceptable edge, grid units.
    double epsilon = 0.4;
    /// Smallest acceptable altitude onto the longest edge, grid units.
    double eta = 0.35;
    /// Run the repair pass after the paper's three passes (without it the bound is not met: see
    /// docs/warping.md).
    bool repair = true;
    /// Worker threads for every pass; 0 = all. The mesh does not depend on it.
    unsigned threads = 0;
    /// Optional: reports the stage "warp" at pass boundaries.
    ProgressCallback progress;
    /// Look for pairs of triangles that meet in the warped mesh (find_self_intersections), into
    /// WarpStats::crossing_pairs and WarpStats::crossings.
    bool check_intersections = false;
    /// Where the warp leaves triangles over the bound, check it for pairs of triangles that meet as
    /// check_intersections does (in every case seen the cause: an early change made a crossing that
    /// then blocked the repairs; WarpStats::checked_for_bound), and warp_mesh_until_clear warps again
    /// guarded around them. It costs nothing where the bound is met.
    bool rewarp_over_bound = true;
    /// Where two pieces of the surface come close (two crossings of one grid line a few samples
    /// apart: a second sheet, a fold, a thin feature), check the warped mesh there for pairs of
    /// triangles that meet, as check_intersections does everywhere; where it finds any,
    /// warp_mesh_until_clear warps again guarded around them. It costs little on surfaces with
    /// few such places (the warp's sheets can only be pushed through each other there).
    bool check_close_sheets = true;
    /// Boxes where every change the warp makes is also tested against the triangles near it in
    /// space, whatever the mesh joins them to: there no change makes two triangles meet. (Elsewhere
    /// the checks look at the mesh around a change only: a sheet of the surface passing close by
    /// but not joined to it there goes unseen.) mesh_isosurface fills them in from the crossings a
    /// first warp left, and warps again.
    std::vector<GridBox> guarded;
    /// The guard in space everywhere (slower).
    bool guard_everywhere = false;
};

/// Kinds of short-edge clusters at one grid corner (paper section 2.1), by the shape of the
/// cluster's short edges.
enum class ClusterKind : std::uint8_t {
    one_edge,      ///< one short edge: collapsed to its midpoint
    two_edges,     ///< two sharing a vertex: collapsed into the shared vertex
    triangle,      ///< three forming a triangle: collapsed to its incenter
    two_triangles, ///< five edges, two triangles on a common edge: collapsed to that edge's midpoint
    pyramid,       ///< eight edges around a peak: collapsed into the peak
    octahedron,    ///< twelve edges: collapsed to the centroid
    other,         ///< any other connected cluster: collapsed to its graph centre
    count
};

struct WarpStats {
    // Pass 1: short edges at grid corners.
    std::array<std::uint64_t, static_cast<int>(ClusterKind::count)> clusters{};
    /// Clusters whose collapse was refused (it would change topology or fold a triangle); their
    /// vertices were moved along their grid edges to distance epsilon from the corner instead.
    std::uint64_t clusters_refused = 0;
    /// Vertices moved away from their corner in those refusals.
    std::uint64_t vertices_pushed = 0;
    /// Closed sub-voxel bubbles (a whole component inside one cluster): dropped.
    std::uint64_t bubbles_dropped = 0;
    /// Their Euler characteristic in all (2 per closed bubble): the warped mesh's is lower by this.
    std::int64_t bubbles_euler = 0;
    // Pass 2: short altitudes.
    std::uint64_t altitude_collapses = 0;
    std::uint64_t altitude_refused = 0;
    // Pass 3: short edges left by pass 2.
    std::uint64_t final_collapses = 0;
    std::uint64_t final_refused = 0;
    // Pass 4: repair of triangles still over the bound.
    std::uint64_t repair_flips = 0;
    std::uint64_t repair_collapses = 0;
    std::uint64_t repair_moves = 0;
    /// Vertices that started off grid edges (MC33's inside cubes) removed, their link filled.
    std::uint64_t repair_removals = 0;
    /// Grid faces where two sheets touched, each laying an edge along one of the face's diagonals
    /// (samples exactly at iso), set apart by a small move of one vertex (docs/warping.md, Finding 8).
    std::uint64_t diagonals_parted = 0;
    /// Triangles the repair pass left over the bound (B > 1.5 or an edge under epsilon), in the
    /// last warp run: 0 unless the guarantee was missed.
    std::uint64_t over_bound_left = 0;
    /// Seconds per pass.
    double short_edges_s = 0, altitudes_s = 0, final_short_edges_s = 0, repair_s = 0;
    /// Largest distance any vertex moved from where Marching Cubes put it, grid units.
    double max_displacement = 0;
    /// Changes that the guard in space refused (WarpOptions::guarded).
    std::uint64_t guard_refusals = 0;
    /// Pairs of triangles that met after the passes and that a small move of one of their vertices
    /// set apart (only where the guard is on; see docs/warping.md, Finding 8).
    std::uint64_t untangled = 0;
    /// Whether the warped mesh was checked for triangles that meet, the pairs found, and the box of
    /// each of the first of them (at most 1000), grid units.
    bool intersections_checked = false;
    std::uint64_t crossing_pairs = 0;
    std::vector<GridBox> crossings;
    double check_s = 0;
    /// Whether the check ran although not asked for, because the warp left triangles over the bound
    /// (WarpOptions::rewarp_over_bound).
    bool checked_for_bound = false;
    /// Where sheets come close (WarpOptions::check_close_sheets, when the whole mesh was not
    /// checked): the places found (pairs of crossings of one grid line close together), the
    /// triangles checked near them, and the pairs of those that met (then intersections_checked
    /// is set, with crossing_pairs and crossings as for the whole mesh).
    std::uint64_t close_sheet_places = 0;
    std::uint64_t close_sheet_triangles = 0;
    std::uint64_t close_sheet_pairs = 0;
    bool close_sheets_checked = false;
    /// Warps run: 1, plus the ones mesh_isosurface ran again, guarded where crossings were found.
    unsigned rounds = 1;
};

/// Warps an index-space Marching Cubes mesh (positions in grid units, Mesh::vertex_grid_edge
/// filled) in place. `grid_dims` are the sample dimensions of the volume it came from (they decode
/// Mesh::vertex_grid_edge). Keeps a closed 2-manifold closed and manifold, keeps orientation and the
/// Euler characteristic (less 2 per dropped bubble). Drops normals; vertex_grid_edge is kept for
/// vertices still on their grid edge (no_grid_edge for the others).
void warp_mesh(Mesh& mesh, const std::array<std::size_t, 3>& grid_dims, const WarpOptions& options = {},
               WarpStats* stats = nullptr);

/// The largest warped mesh (triangles) that warp_mesh_until_clear warps again guarded everywhere
/// when crossings were found by the check where sheets come close alone.
inline constexpr std::size_t guard_everywhere_unasked_most = 1'000'000;

/// warp_mesh, and with options.check_intersections the rounds that mesh_isosurface runs: where the
/// warped mesh has triangles that meet, `extract_again` gives the Marching Cubes mesh anew and it is
/// warped again, guarded in space around the crossings (WarpOptions::guarded): 4 voxels beyond them,
/// then 8, then everywhere, as long as each round leaves fewer crossings and no more triangles over
/// the bound (otherwise the round before is the result). Without the check, the same where the warp
/// leaves triangles over the bound (it is then checked: stats->checked_for_bound), unless
/// options.rewarp_over_bound is false, and where the check where sheets come close found pairs
/// (options.check_close_sheets; then, on a warped mesh of more than guard_everywhere_unasked_most
/// triangles, the rounds guarded in boxes only, not everywhere).
/// stats->rounds counts the warps; the other stats are the last warp's, but for the close-sheet
/// counts, which are the first warp's. Without `extract_again`, this is warp_mesh.
void warp_mesh_until_clear(Mesh& mesh, const std::array<std::size_t, 3>& grid_dims, WarpOptions options,
                           WarpStats* stats, const std::function<Mesh()>& extract_again);

const char* cluster_kind_name(ClusterKind kind);

/// The statistics as one JSON object (options included).
std::string warp_stats_to_json(const WarpStats& stats, const WarpOptions& options);

} // namespace warpcubes
