// How much memory a meshing job will need, estimated before it runs, and the limit it is held to.
#pragma once

#include <cstdint>
#include <string>

#include "warpcubes/extract.hpp"
#include "warpcubes/pipeline.hpp"
#include "warpcubes/volume.hpp"

namespace warpcubes {

/// The per-element costs behind the estimate, per Marching Cubes vertex and triangle, by what the
/// job does. Measured as the peak resident memory of whole jobs (`warpcubes extract`, 2 threads) on
/// 448³ gyroid and blobs fields and 200³ white noise (0.85 to 12 million Marching Cubes vertices,
/// about 2 triangles each), above the volume and a fixed cost of about 45 MiB (docs/robustness.md):
/// Marching Cubes alone 38 to 52 bytes per vertex with its triangles, with quality measurement 89 to
/// 94, warping 119 to 137 (quality or not). The constants are a quarter above those.
struct MemoryCosts {
    /// The Marching Cubes mesh (float positions, 32-bit indices) and the written output.
    static constexpr double mesh_bytes_per_vertex = 16.0;
    static constexpr double mesh_bytes_per_triangle = 16.0;
    /// Quality measurement adds its scratch (list offsets and components per vertex; B and the
    /// vertex -> triangle lists per triangle).
    static constexpr double quality_bytes_per_vertex = 16.0;
    static constexpr double quality_bytes_per_triangle = 24.0;
    /// A warped job, everything included: the Marching Cubes mesh with its grid edges, the editable
    /// mesh's incidence and new triangles, and quality measurement before and after (measured at
    /// 96-100 bytes per vertex with its ~2 triangles; these give 124).
    static constexpr double warp_bytes_per_vertex = 40.0;
    static constexpr double warp_bytes_per_triangle = 42.0;
    /// Dropping components (PipelineOptions::components): a component name and a triangle count per
    /// vertex. Less than the warp's and the quality measurement's scratch, which it runs after, so
    /// it is only counted in a job with neither.
    static constexpr double components_bytes_per_vertex = 8.0;
    /// Normals from the gradient, when asked.
    static constexpr double normals_bytes_per_vertex = 16.0;
    /// Triangles per vertex costed at the least (a closed surface has 2; the costs were measured there).
    static constexpr double min_triangles_per_vertex = 2.0;
    /// Triangles per vertex assumed before meshing, when only the crossed edges are counted (holes,
    /// handles, the volume border and noise add a few percent to a closed surface's 2).
    static constexpr double triangles_per_vertex = 2.25;
    /// Extra vertices of mc33 (one inside some ambiguous cubes), as a fraction of the crossed edges.
    static constexpr double mc33_extra_vertices = 0.15;
    /// Fixed cost: the program with its libraries, thread stacks and output buffer (a job on a
    /// 16³ field peaks at 45 MiB, as `warpcubes --help` does), and 32 MiB of margin. The margin
    /// covers the large arrays' huge pages, each resident whole once touched (up to 2 MiB more
    /// per array at its end).
    static constexpr double fixed_bytes = (48.0 + 32.0) * 1024 * 1024;
};

struct MemoryEstimate {
    std::uint64_t volume_bytes = 0;
    /// Vertex count bound: crossed grid edges (exact for classic), plus mc33's interior vertices.
    std::uint64_t vertices = 0;
    std::uint64_t triangles = 0;
    /// Everything the job needs beyond the volume.
    std::uint64_t mesh_bytes = 0;
    /// volume_bytes + mesh_bytes + fixed cost.
    std::uint64_t total_bytes = 0;
};

/// Estimates the peak memory of mesh_isosurface() on `volume` (which is already in memory) plus
/// writing the result, for what `options` ask (warping, quality measurement, normals, the padded
/// copy of close_border, counted in volume_bytes). Costs one pass over the samples
/// (count_crossed_edges; the caps' crossings are not counted).
MemoryEstimate estimate_memory(const Volume& volume, const PipelineOptions& options);

/// The same estimate from the mesh size Marching Cubes counted (ExtractOptions::counted): no pass of
/// its own, so the command line checks its limit there, before the mesh is allocated. The default
/// options are the costliest job: warping and quality measurement on.
MemoryEstimate estimate_memory(const Volume& volume, const MeshSize& size,
                               const PipelineOptions& options = {});

/// The estimate when every grid edge is crossed: an upper bound on estimate_memory() that needs no
/// pass over the samples.
std::uint64_t worst_case_memory(const Volume& volume, const PipelineOptions& options);

/// Estimate for a volume of `samples` samples of `sample_size` bytes before it exists (only its
/// own bytes and the fixed cost: the mesh is not known yet).
std::uint64_t estimate_volume_memory(std::uint64_t samples, std::size_t sample_size);

/// MemAvailable from /proc/meminfo in bytes; 0 when it cannot be read.
std::uint64_t available_memory();

/// Parses a size: a non-negative integer or decimal with an optional suffix K, M, G, T (powers of
/// 1024; "B", "iB" tails accepted: 512M, 8G, 1.5GiB, 100000). Returns false when malformed or too large.
bool parse_memory_size(const std::string& text, std::uint64_t& bytes);

/// "3.2 GiB", "512 MiB", "900 KiB", "12 bytes".
std::string format_memory_size(std::uint64_t bytes);

} // namespace warpcubes
