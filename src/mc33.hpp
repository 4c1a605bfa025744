// Marching Cubes 33 per-cube triangulations.
#pragma once

#include <array>

#include "cube_tables.hpp"

namespace warpcubes::cube {

/// Triangulation of one cube with MC33 topology. values: the 8 corner values in this project's corner order.
/// inside_mask: bit c set when values[c] >= iso. May use local vertex id interior_vertex (12).
const CubeTriangulation& mc33_triangulation(const double values[8], double iso, unsigned inside_mask);

/// Position (cube-local, in [0,1]^3) of the interior vertex of a triangulation that uses it, given the
/// positions of the cube's edge vertices (edge_points[e] valid for every intersected edge e).
std::array<double, 3> mc33_interior_vertex(const CubeTriangulation& t,
                                           const std::array<std::array<double, 3>, 12>& edge_points);

} // namespace warpcubes::cube
