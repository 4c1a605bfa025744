// The unit cube's corners, edges and faces, as every stage numbers them.
//
// Corner c sits at (c & 1, (c >> 1) & 1, (c >> 2) & 1).
// Edges 0-3 run along x, 4-7 along y, 8-11 along z; within an axis group the edge's lower corner
// steps through the other two axes in increasing order (e.g. edge 1 runs along x at y = 1, z = 0).
// Faces: 0 is x = 0, 1 is x = 1, 2 is y = 0, 3 is y = 1, 4 is z = 0, 5 is z = 1.
#pragma once

#include <array>
#include <cstdint>

namespace warpcubes::cube {

inline constexpr int corner_count = 8;
inline constexpr int edge_count = 12;
inline constexpr int face_count = 6;

constexpr int corner_bit(int corner, int axis) {
    return (corner >> axis) & 1;
}
constexpr int edge_axis(int edge) {
    return edge / 4;
}

/// The lower corner of an edge (the one with the smaller coordinate along the edge's axis).
constexpr int edge_lower_corner(int edge) {
    const int axis = edge / 4, slot = edge % 4;
    const int u = (axis + 1) % 3 < (axis + 2) % 3 ? (axis + 1) % 3 : (axis + 2) % 3;
    const int v = 3 - axis - u;
    return ((slot & 1) << u) | (((slot >> 1) & 1) << v);
}
constexpr int edge_upper_corner(int edge) {
    return edge_lower_corner(edge) | (1 << edge_axis(edge));
}

/// The edge joining two corners that differ in exactly one axis.
constexpr int edge_between(int a, int b) {
    const int lower = a < b ? a : b, diff = a ^ b;
    const int axis = diff == 1 ? 0 : diff == 2 ? 1 : 2;
    for (int e = axis * 4; e < axis * 4 + 4; ++e)
        if (edge_lower_corner(e) == lower) return e;
    return -1;
}

constexpr int face_axis(int face) {
    return face / 2;
}
constexpr int face_side(int face) {
    return face % 2;
}

/// The face's corners in its own (u, v) frame, u and v the other two axes in increasing order:
/// (0,0), (1,0), (0,1), (1,1). Two cubes sharing a face list its corners at the same positions.
constexpr std::array<int, 4> face_corners_uv(int face) {
    const int axis = face_axis(face);
    const int u = axis == 0 ? 1 : 0, v = axis == 2 ? 1 : 2;
    const int base = face_side(face) << axis;
    return {base, base | (1 << u), base | (1 << v), base | (1 << u) | (1 << v)};
}

/// The face's corners in cyclic order around it.
constexpr std::array<int, 4> face_corners_cyclic(int face) {
    const auto c = face_corners_uv(face);
    return {c[0], c[1], c[3], c[2]};
}

/// Corner position as doubles.
constexpr std::array<double, 3> corner_position(int corner) {
    return {double(corner & 1), double((corner >> 1) & 1), double((corner >> 2) & 1)};
}

} // namespace warpcubes::cube
