// Marching Cubes: volume in -> classify -> edge intersections -> triangulate -> indexed mesh.
#pragma once

#include <cstddef>
#include <functional>

#include "warpcubes/mesh.hpp"
#include "warpcubes/progress.hpp"
#include "warpcubes/volume.hpp"

namespace warpcubes {

enum class Topology {
    /// A crack-free 256-case table: on an ambiguous face the inside corners are kept apart;
    /// one vertex per intersected grid edge and no other vertex.
    classic,
    /// Chernyaev's Marching Cubes 33: face and interior ambiguities resolved as the trilinear
    /// interpolant resolves them; some cases add a vertex inside the cube.
    mc33,
};

/// The size of the mesh Marching Cubes is about to write, known after its counting pass.
struct MeshSize {
    std::size_t vertices = 0, triangles = 0;
};

struct ExtractOptions {
    /// Samples with value >= iso are inside. NaN samples are outside.
    double iso = 0.0;
    Topology topology = Topology::classic;
    /// false: normals point toward decreasing values (out of the region value >= iso).
    /// true: toward increasing values (triangle winding reversed too).
    bool normals_toward_increasing = false;
    /// Compute per-vertex normals from the field's gradient (central differences, world space).
    bool compute_normals = false;
    /// Fill Mesh::vertex_grid_edge (the warping phase needs it); off, it stays empty and Marching
    /// Cubes writes 8 bytes less per vertex.
    bool record_grid_edges = true;
    /// For a volume viewing a file mapping (Volume::release_resident_pages): give the z layers'
    /// pages back as the generate pass finishes them (in batches of 64 MiB, and the rest at the end),
    /// so that the peak memory holds the volume or the mesh rather than both. Only when nothing reads
    /// the samples afterwards (ignored with compute_normals); the samples themselves do not change.
    bool release_samples = false;
    /// Worker threads; 0 = all hardware threads. The mesh does not depend on this.
    unsigned threads = 0;
    /// Optional: reports the stage "extract" as its z layers are done.
    ProgressCallback progress;
    /// Optional: called once the counting pass knows the mesh's size, before any of the mesh is
    /// allocated; it may throw to stop the job (the command line's memory limit does).
    std::function<void(const MeshSize&)> counted;
};

/// Extracts the isosurface. Positions are in grid units (index space: sample (i, j, k) at (i, j, k));
/// Mesh::vertex_grid_edge records each vertex's grid edge (unless ExtractOptions::record_grid_edges is off).
/// Vertices are ordered by z layer, then by scan order within the layer; triangles by cube. Use to_world()
/// for world coordinates.
Mesh marching_cubes(const Volume& volume, const ExtractOptions& options);

/// Maps index-space positions to world space (GridToWorld), reversing every triangle where the map
/// mirrors, so that the triangles still face out.
void to_world(Mesh& mesh, const GridToWorld& map, unsigned threads = 1);
/// The same with the volume's own map: origin + position * spacing per axis for an axis-aligned grid.
void to_world(Mesh& mesh, const Volume& volume, unsigned threads = 1);

/// Per-vertex unit normals from the trilinear gradient of the volume at each (index-space) vertex,
/// in world space (the volume's GridToWorld); pointing toward decreasing values unless `toward_increasing`.
MeshArray<float> gradient_normals(const Volume& volume, const MeshArray<float>& index_positions,
                                  bool toward_increasing, unsigned threads);

/// Number of grid edges whose two samples are on different sides of iso (value >= iso).
std::size_t count_crossed_edges(const Volume& volume, double iso);

} // namespace warpcubes
