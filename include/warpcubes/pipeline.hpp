// The whole job on a volume: extract -> (warp) -> world coordinates, timed per stage, quality measured.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <string>
#include <utility>
#include <vector>

#include "warpcubes/extract.hpp"
#include "warpcubes/mesh.hpp"
#include "warpcubes/mesh_blocks.hpp"
#include "warpcubes/progress.hpp"
#include "warpcubes/quality.hpp"
#include "warpcubes/remove_small_components.hpp"
#include "warpcubes/volume.hpp"
#include "warpcubes/warp.hpp"

namespace warpcubes {

struct PipelineOptions {
    ExtractOptions extract;
    /// Run the warping phase.
    bool warp = true;
    WarpOptions warp_options;
    /// Measure the quality of the result (in grid units).
    bool measure = true;
    /// Optional: progress of every stage ("extract", "warp", "quality", "finish"); passed on to the
    /// extraction and warping options unless they have their own.
    ProgressCallback progress;
    /// List up to this many triangles of the result whose B (grid units) exceeds 1.5, in index order.
    std::size_t list_over_bound = 0;
    /// Close the surface where it meets the volume's border: mesh a copy of the volume padded with
    /// samples outside (pad_with_outside), so that the mesh is closed, capped half a sample outside
    /// the volume's faces; normals (when asked for) come from the copy. The copy is f32 (f64 for
    /// 32-bit integers and f64) and costs its memory for the job's length. The quality reports'
    /// worst triangles are given in the volume's own grid. Not for block volumes (InputError).
    bool close_border = false;
    /// Drop components of the result (after the warp, before its quality is measured): every one
    /// but the largest, or those of fewer triangles than a size (remove_small_components).
    ComponentFilter components;
};

/// A triangle of the result over the bound B <= 1.5.
struct OverBoundTriangle {
    std::uint64_t triangle = 0;
    /// B in grid units, as measured for PipelineResult::quality.
    double B = 0.0;
    /// Centroid in world coordinates.
    std::array<double, 3> centroid{0.0, 0.0, 0.0};
};

struct PipelineResult {
    /// The mesh in world coordinates (normals too, when requested).
    Mesh mesh;
    /// Quality of the final mesh in grid units (index space), where the guarantee is stated.
    QualityReport quality;
    /// Quality of the plain Marching Cubes mesh (grid units), when warping ran.
    QualityReport quality_before_warp;
    bool warped = false;
    WarpStats warp;
    /// What PipelineOptions::components found and removed (all zero unless it is active).
    ComponentCounts components;
    /// Quality in world coordinates, measured only when the map to world space does not keep angles
    /// (GridToWorld::keeps_angles: unequal spacings, or axes that are not perpendicular); the
    /// guarantee holds in grid units, and stretched cells stretch the triangles.
    bool anisotropic = false;
    QualityReport quality_world;
    /// Where the mesh was checked (warp_options.check_intersections, or a warp that missed the
    /// bound: WarpStats::checked_for_bound): where the pairs of triangles that still meet are (the
    /// centre of each pair's box, world coordinates), for the first of them (WarpStats::crossings).
    std::vector<std::array<double, 3>> crossing_centres;
    /// The first PipelineOptions::list_over_bound triangles with B > 1.5 (quality.B_over_1_5 in all).
    std::vector<OverBoundTriangle> over_bound;
    /// (stage, seconds) in execution order.
    std::vector<std::pair<std::string, double>> timings;
};

PipelineResult mesh_isosurface(const Volume& volume, const PipelineOptions& options);

/// The same job on a block volume (a sparse OpenVDB grid): Marching Cubes block by block
/// (marching_cubes_blocks, the same mesh as the dense pass), then warping, quality and world
/// coordinates as above. Normals from the field are not available (compute_normals: InputError).
PipelineResult mesh_isosurface(const BlockVolume& volume, const PipelineOptions& options,
                               BlockStats* block_stats = nullptr);

/// Seconds since an arbitrary epoch, monotonic.
double seconds_now();

} // namespace warpcubes
