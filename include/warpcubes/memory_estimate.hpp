// How much memory a meshing job will need, estimated before it runs, and the limit it is held to.
#pragma once

#include <cstdint>
#include <string>

#include "warpcubes/extract.hpp"
#include "warpcubes/pipeline.hpp"
#include "warpcubes/volume.hpp"

namespace warpcubes {

/// The per-element costs behind the estimate. Measured as peak resident memory of whole jobs
/// (`warpcubes extract`, warp on, 2 threads) on gyroid, blobs and noise volumes of 40 thousand to
/// 360 thousand Marching Cubes vertices, both topologies: 178 to 185 bytes per vertex (with its
/// share of about 2 triangles) above the volume and a 4.7 MiB start-up. The constants below give
/// about 234 bytes per vertex, a quarter more, for what other thread counts and allocators add.
/// Everything an element costs through the job is in them: the Marching Cubes mesh, the warp's
/// editable copy and incidence, quality measurement and the written buffers.
struct MemoryCosts {
    /// Per vertex (positions, grid edge, warp copies and incidence heads, normals when asked).
    static constexpr double bytes_per_vertex = 110.0;
    /// Per triangle (indices, warp copy, incidence, liveness, quality scratch).
    static constexpr double bytes_per_triangle = 55.0;
    /// Triangles per vertex used for the bound (a closed surface has 2; holes, handles and the
    /// volume border add a few percent, more on noise).
    static constexpr double triangles_per_vertex = 2.25;
    /// Extra vertices of mc33 (one inside some ambiguous cubes), as a fraction of the crossed edges.
    static constexpr double mc33_extra_vertices = 0.15;
    /// Fixed cost: program, thread stacks, output buffer, and the huge pages of the large arrays (a
    /// 2 MiB page is resident whole once touched: up to one more page for each of about sixteen).
    static constexpr double fixed_bytes = (12.0 + 32.0) * 1024 * 1024;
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
/// writing the result. Costs one pass over the samples (count_crossed_edges).
MemoryEstimate estimate_memory(const Volume& volume, const PipelineOptions& options);

/// The same estimate from the mesh size Marching Cubes counted (ExtractOptions::counted): no pass of
/// its own, so the command line checks its limit there, before the mesh is allocated.
MemoryEstimate estimate_memory(const Volume& volume, const MeshSize& size);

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
