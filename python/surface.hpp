// The isosurface as scikit-image's marching_cubes returns it, computed without Python objects
// (callable with the GIL released).
#pragma once

#include <array>
#include <cstdint>
#include <vector>

#include "warpcubes/extract.hpp"
#include "warpcubes/remove_small_components.hpp"
#include "warpcubes/volume.hpp"

namespace warpcubes::python {

struct SurfaceOptions {
    double level = 0.0;
    /// Per volume axis.
    std::array<double, 3> spacing{1.0, 1.0, 1.0};
    bool warp = true;
    double epsilon = 0.4;
    double eta = 0.35;
    /// 'ascent': normals toward increasing values; 'descent' (false): toward decreasing values.
    bool ascent = false;
    bool allow_degenerate = false;
    Topology topology = Topology::classic;
    unsigned threads = 0;
    /// Look for triangles of the warped mesh that meet, and warp again guarded where there are some
    /// (warp_mesh_until_clear).
    bool check_intersections = false;
    /// WarpOptions::check_close_sheets.
    bool check_close_sheets = true;
    /// Mesh the volume padded with samples outside (pad_with_outside): closed where the surface
    /// met the border, capped half a sample outside the faces.
    bool close_border = false;
    /// Components of the result to keep (remove_small_components), after the warp.
    ComponentFilter components;
};

/// Flat arrays, three floats per vertex and three indices per face, in the volume's axis order.
struct Surface {
    MeshArray<float> verts;
    std::vector<std::int32_t> faces;
    MeshArray<float> normals;
    MeshArray<float> values;
    /// True when Marching Cubes found no crossing at all.
    bool no_crossing = false;
    /// With check_intersections: the pairs of triangles that still meet, and the warps run.
    std::uint64_t crossing_pairs = 0;
    unsigned rounds = 1;
};

/// Marching Cubes (then warping, when asked) on `volume`. Positions are index * spacing. Faces are wound
/// as scikit-image winds them in volume axis order: counter-clockwise seen from the side of increasing
/// values for 'descent', of decreasing values for 'ascent'. Normals are the trilinear gradient's
/// direction (negated for 'descent'); values the trilinear interpolant at each vertex. Without
/// allow_degenerate, vertices at the same position in a triangle are merged and the triangles that
/// collapse are dropped (as scikit-image does).
Surface extract_surface(const Volume& volume, const SurfaceOptions& options);

/// Merges the vertices that make a triangle degenerate (two corners at exactly the same position) and
/// drops the triangles that repeat a vertex afterwards. Vertices merged away are removed (the smallest
/// index of a merged group stays); the others keep their order.
void remove_degenerate_faces(MeshArray<float>& positions, MeshArray<std::uint32_t>& triangles);

/// The trilinear interpolant of the volume at each index-space position (clamped to the grid).
MeshArray<float> interpolate_values(const Volume& volume, const MeshArray<float>& index_positions);

/// Reverses the order of the coordinates of every vertex: (x, y, z) -> (z, y, x).
void reverse_coordinates(MeshArray<float>& xyz);

} // namespace warpcubes::python
