// The whole job on a volume: extract -> (warp) -> world coordinates, timed per stage, quality measured.
#pragma once

#include <string>
#include <utility>
#include <vector>

#include "warpcubes/extract.hpp"
#include "warpcubes/mesh.hpp"
#include "warpcubes/progress.hpp"
#include "warpcubes/quality.hpp"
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
    /// Quality in world coordinates, measured only when the spacing is not the same on every axis
    /// (the guarantee holds in grid units; stretched cells stretch the triangles).
    bool anisotropic = false;
    QualityReport quality_world;
    /// (stage, seconds) in execution order.
    std::vector<std::pair<std::string, double>> timings;
};

PipelineResult mesh_isosurface(const Volume& volume, const PipelineOptions& options);

/// Seconds since an arbitrary epoch, monotonic.
double seconds_now();

} // namespace warpcubes
