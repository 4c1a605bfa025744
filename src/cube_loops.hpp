// Rules that turn a cube's corner signs into closed, oriented polygons of edge vertices.
//
// On each face, the isocurve joins the intersected face edges in pairs. A face with two
// intersected edges has one segment. A face with four (an ambiguous face: inside corners
// diagonal) has two, and a per-face choice says whether the inside corners are joined
// (segments cut off the outside corners) or separated (segments cut off the inside corners).
// Every intersected edge ends one segment on each of its two faces, so the segments form
// closed loops. Segments are oriented so that the surface normal, by the right-hand rule,
// points from inside (value >= iso) to outside.
#pragma once

#include <cstdint>
#include <vector>

namespace warpcubes::cube {

/// A loop of edge ids (0-11), oriented.
using Loop = std::vector<int>;

/// `inside_mask` bit c: corner c is inside. `join_mask` bit f: on ambiguous face f, join the inside corners.
std::vector<Loop> build_loops(unsigned inside_mask, unsigned join_mask);

/// True when face f's sign pattern is ambiguous (inside corners diagonal).
bool face_is_ambiguous(unsigned inside_mask, int face);

/// Triangulates one loop with no new vertex, avoiding diagonals between two vertices that lie on a
/// common cube face (such a diagonal would lie in the face and could be repeated by the neighbour),
/// and maximizing the smallest angle at edge midpoints. Appends triangles (local loop positions
/// mapped back to edge ids) to `triangles`. Returns false if no such triangulation exists.
bool triangulate_loop(const Loop& loop, std::vector<int>& triangles);

/// True when two edges of the cube lie on a common face.
bool edges_share_face(int a, int b);

} // namespace warpcubes::cube
