// Marching Cubes 33 per-cube triangulations.
//
// Chernyaev's MC33 gives each cube the isosurface topology of the trilinear interpolant of its corner
// values. Two things decide it:
//  - on every ambiguous face, the asymptotic decider (the bilinear saddle value against iso) says whether
//    the face's inside corners are joined; the face's segments then follow build_loops (cube_loops.hpp);
//  - inside the cube, the trilinear function may connect two boundary loops by a tunnel. This is decided
//    exactly by sweeping horizontal slices z = t: each slice is bilinear with corner values linear in t,
//    so the slice's inside (and outside) connectivity changes only at the roots of linear and quadratic
//    polynomials in t. The sweep yields the 3D components of inside and outside that the corners lie in;
//    the surface components are then the groups of loops that separate the same inside component from
//    the same outside component (the components of the cube minus the surface form a tree).
// A loop alone in its group becomes a disk; two loops in a group become a tube (annulus). A disk whose
// loop has 7 or more vertices is a fan around the interior vertex (id 12), as MC33 does for its long,
// non-planar polygons (cases 6.2, 7.3, 10.2, 12.2, 12.3, 13.3, 13.4). Tubes use it too: always in 7.4.2,
// 10.1.2, 12.1.2 and 13.5.2 (no tube without it exists there), in 4.1.2 and 6.1.2 where the cube's
// geometry favours such a tube. No triangle joins two edge vertices on a common face unless they are a loop
// segment, except in the tubes of 7.4.2 and 13.5.2, which cannot be built otherwise with one interior
// vertex: there a chord lies in an ambiguous face, chosen so that the cube across that face never uses the
// same chord (see face_chord_allowed in mc33.cpp). A tube can be triangulated in many ways; the tables
// keep the candidates and each cube takes, among those whose triangles keep apart from each other at its
// own vertex positions, one whose triangles best face along the function's descent. Keeping apart: no two
// triangles of the cube meet other than in their common vertices and edge, nor come closer than a small
// margin (1e-7 of the cube) elsewhere, edge vertices at their interpolated positions and the interior
// vertex where mc33_interior_vertex puts it. Only cubes with a tube pay for this test; the others are
// table lookups (a fan's interior vertex is placed by the same test, in mc33_interior_vertex). In the rare
// flat tunnels (of case 10.1.2) where no candidate keeps apart, reserve tubes with one or two chords in
// faces (as face_chord_allowed permits) are tried; should none keep apart either (not seen in millions of
// random tunnels), the best-facing candidate is taken as it is.
// Tables are generated from these rules: per configuration at first use, safely for concurrent callers.
#pragma once

#include <array>

#include "cube_tables.hpp"

namespace warpcubes::cube {

/// Triangulation of one cube with MC33 topology. values: the 8 corner values in this project's corner order.
/// inside_mask: bit c set when values[c] >= iso. May use local vertex id interior_vertex (12).
const CubeTriangulation& mc33_triangulation(const double values[8], double iso, unsigned inside_mask);

/// Position (cube-local, in [0,1]^3) of the interior vertex of a triangulation that uses it, given the
/// positions of the cube's edge vertices (edge_points[e] valid for every intersected edge e), a function
/// of these alone: the first of the following where the cube's triangles keep apart (see above), else the
/// first. For a fan, the centroid of its loop; for a tube, the centroid c of its neighbours (the edge
/// vertices sharing a triangle with it) pushed away from the cube centre m to c + s (c - m) for s = 1/2, 1
/// and 3/2 (each coordinate clamped to [0.01, 0.99]), then c itself. Then the centroid of the edge vertices
/// of its surface component (a fan's loop, or a tube's two loops), then the points ((i, j, k) + 1/2) / n of
/// the lattices n = 7 and n = 15, each nearest that centroid first (ties in index order, i fastest). The
/// cube centre for a triangulation without it.
std::array<double, 3> mc33_interior_vertex(const CubeTriangulation& t,
                                           const std::array<std::array<double, 3>, 12>& edge_points);

/// The face decisions mc33_triangulation uses: bit f set when face f is ambiguous and its inside corners
/// are joined, i.e. the face's bilinear saddle value is >= iso. Computed from the face's values in
/// face_corners_uv order only, so the two cubes sharing a face decide it identically.
unsigned mc33_join_mask(const double values[8], double iso, unsigned inside_mask);

/// The connected components of the trilinear interpolant's inside (value >= iso) and outside (value < iso)
/// regions within the closed cube, as they contain the corners: corners c and d get the same label when
/// they lie in the same component (a label never mixes inside and outside corners).
std::array<int, 8> mc33_corner_components(const double values[8], double iso);

/// The interior case mc33_triangulation chose: the number of loops (build_loops(inside_mask, join)) and
/// for each loop the index of its surface component (components numbered in order of first loop).
struct Mc33Case {
    unsigned join_mask = 0;
    int loop_count = 0;
    std::array<int, 4> loop_component{};
};
Mc33Case mc33_case(const double values[8], double iso, unsigned inside_mask);

} // namespace warpcubes::cube
