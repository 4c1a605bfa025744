// Whether two triangles of one mesh meet anywhere but where they share vertices: the predicate the
// self-intersection check (find_self_intersections) and the warp's guard in space agree on.
//
// Orientations are worked out in doubles from the mesh's float positions. One whose value is within
// a rounding bound of zero counts as zero, so nearly coplanar pieces are judged in their common
// plane, and touching counts as meeting: the predicate errs towards "they meet".
#pragma once

#include <array>
#include <cmath>
#include <cstddef>
#include <cstdint>

#include "warpcubes/self_intersection.hpp"

namespace warpcubes::detail {

using Point3 = std::array<double, 3>;

/// Sign of the orientation of d against the plane a, b, c (0 when within the rounding bound).
inline int orientation_sign(const Point3& a, const Point3& b, const Point3& c, const Point3& d) {
    const double ax = a[0] - d[0], ay = a[1] - d[1], az = a[2] - d[2];
    const double bx = b[0] - d[0], by = b[1] - d[1], bz = b[2] - d[2];
    const double cx = c[0] - d[0], cy = c[1] - d[1], cz = c[2] - d[2];
    const double m1 = by * cz, m2 = bz * cy, m3 = bz * cx, m4 = bx * cz, m5 = bx * cy, m6 = by * cx;
    const double det = ax * (m1 - m2) + ay * (m3 - m4) + az * (m5 - m6);
    const double permanent = std::abs(ax) * (std::abs(m1) + std::abs(m2)) +
                             std::abs(ay) * (std::abs(m3) + std::abs(m4)) +
                             std::abs(az) * (std::abs(m5) + std::abs(m6));
    // Several times the bound on the rounding error of this evaluation (about 7.8e-16 of the
    // permanent): a sign the doubles may have wrong is taken as zero.
    const double bound = 1e-14 * permanent;
    return det > bound ? 1 : det < -bound ? -1 : 0;
}

/// The axis along which a triangle with normal n is best projected onto a plane (its largest
/// normal component); -1 for a degenerate triangle.
inline int projection_axis(const Point3& a, const Point3& b, const Point3& c) {
    const Point3 u{b[0] - a[0], b[1] - a[1], b[2] - a[2]}, v{c[0] - a[0], c[1] - a[1], c[2] - a[2]};
    const double n[3] = {std::abs(u[1] * v[2] - u[2] * v[1]), std::abs(u[2] * v[0] - u[0] * v[2]),
                         std::abs(u[0] * v[1] - u[1] * v[0])};
    if (!(n[0] > 0 || n[1] > 0 || n[2] > 0)) return -1;
    return n[0] >= n[1] && n[0] >= n[2] ? 0 : n[1] >= n[2] ? 1 : 2;
}

/// Sign of the 2D orientation of (a, b, c) in the plane across `axis` (0 within the rounding bound).
inline int orientation_sign_2d(const Point3& a, const Point3& b, const Point3& c, int axis) {
    const int i = axis == 0 ? 1 : 0, j = axis == 2 ? 1 : 2;
    const double l = (a[i] - c[i]) * (b[j] - c[j]), r = (a[j] - c[j]) * (b[i] - c[i]);
    const double det = l - r, bound = 1e-15 * (std::abs(l) + std::abs(r));
    return det > bound ? 1 : det < -bound ? -1 : 0;
}

/// Whether segment pq meets triangle abc, all four in one plane, projected across `axis`.
inline bool coplanar_segment_meets_triangle(const Point3& p, const Point3& q, const Point3& a,
                                            const Point3& b, const Point3& c, int axis) {
    const int turn = orientation_sign_2d(a, b, c, axis);
    if (turn == 0) return false; // degenerate in projection: not judged
    auto inside = [&](const Point3& x) {
        return orientation_sign_2d(a, b, x, axis) * turn >= 0 &&
               orientation_sign_2d(b, c, x, axis) * turn >= 0 &&
               orientation_sign_2d(c, a, x, axis) * turn >= 0;
    };
    if (inside(p) || inside(q)) return true;
    // Otherwise pq meets the triangle only by crossing (or touching) one of its sides.
    const Point3* corner[3] = {&a, &b, &c};
    for (int e = 0; e < 3; ++e) {
        const Point3& u = *corner[e];
        const Point3& v = *corner[(e + 1) % 3];
        const int s1 = orientation_sign_2d(p, q, u, axis), s2 = orientation_sign_2d(p, q, v, axis);
        const int s3 = orientation_sign_2d(u, v, p, axis), s4 = orientation_sign_2d(u, v, q, axis);
        if (s1 * s2 > 0 || s3 * s4 > 0) continue;
        if (s1 == 0 && s2 == 0) {
            // Collinear: they meet when their ranges along the line overlap.
            const int k = std::abs(p[axis == 0 ? 1 : 0] - q[axis == 0 ? 1 : 0]) >=
                                  std::abs(p[axis == 2 ? 1 : 2] - q[axis == 2 ? 1 : 2])
                              ? (axis == 0 ? 1 : 0)
                              : (axis == 2 ? 1 : 2);
            const double lo1 = std::min(p[k], q[k]), hi1 = std::max(p[k], q[k]);
            const double lo2 = std::min(u[k], v[k]), hi2 = std::max(u[k], v[k]);
            if (lo1 <= hi2 && lo2 <= hi1) return true;
            continue;
        }
        return true;
    }
    return false;
}

/// Whether segment pq meets triangle abc (touching counts).
inline bool segment_meets_triangle(const Point3& p, const Point3& q, const Point3& a, const Point3& b,
                                   const Point3& c) {
    const int d1 = orientation_sign(a, b, c, p), d2 = orientation_sign(a, b, c, q);
    if (d1 * d2 > 0) return false;
    if (d1 == 0 && d2 == 0) {
        const int axis = projection_axis(a, b, c);
        return axis >= 0 && coplanar_segment_meets_triangle(p, q, a, b, c, axis);
    }
    const int s1 = orientation_sign(p, q, a, b), s2 = orientation_sign(p, q, b, c),
              s3 = orientation_sign(p, q, c, a);
    return (s1 >= 0 && s2 >= 0 && s3 >= 0) || (s1 <= 0 && s2 <= 0 && s3 <= 0);
}

/// The vertices two triangles share by id: how many, and which corners of each.
struct SharedVertices {
    int count = 0, in_a[3] = {0, 0, 0}, in_b[3] = {0, 0, 0};
    SharedVertices(const std::uint32_t* ia, const std::uint32_t* ib) {
        for (int i = 0; i < 3; ++i)
            for (int j = 0; j < 3; ++j)
                if (ia[i] == ib[j]) ++count, in_a[i] = 1, in_b[j] = 1;
    }
};

/// Whether triangles A (positions pa, vertex ids ia) and B meet anywhere but in the vertices they
/// share by id: through each other, touching, or, across a shared edge, folded flat onto each other.
inline bool triangles_meet(const Point3* pa, const std::uint32_t* ia, const Point3* pb,
                           const std::uint32_t* ib) {
    const SharedVertices shared(ia, ib);
    const int(&sa)[3] = shared.in_a;
    const int(&sb)[3] = shared.in_b;
    if (shared.count == 3) return false;
    if (shared.count == 2) {
        // Across a shared edge u-w they meet only folded flat: B's third vertex d in A's plane, on
        // the side of u-w where A's third vertex c is.
        const int c = !sa[0] ? 0 : !sa[1] ? 1 : 2, d = !sb[0] ? 0 : !sb[1] ? 1 : 2;
        const Point3 &u = pa[(c + 1) % 3], &w = pa[(c + 2) % 3];
        if (orientation_sign(pa[0], pa[1], pa[2], pb[d]) != 0) return false;
        const int axis = projection_axis(pa[0], pa[1], pa[2]);
        if (axis < 0) return false;
        const int side_c = orientation_sign_2d(u, w, pa[c], axis),
                  side_d = orientation_sign_2d(u, w, pb[d], axis);
        return side_c * side_d > 0 || side_d == 0;
    }
    // Every side of one that does not end at a shared vertex, against the other. (With one vertex
    // shared, the two meet elsewhere only if a side opposite it meets the other triangle.)
    for (int i = 0; i < 3; ++i) {
        const int j = (i + 1) % 3;
        if (!sa[i] && !sa[j] && segment_meets_triangle(pa[i], pa[j], pb[0], pb[1], pb[2])) return true;
        if (!sb[i] && !sb[j] && segment_meets_triangle(pb[i], pb[j], pa[0], pa[1], pa[2])) return true;
    }
    return false;
}

/// find_self_intersections over flat arrays: `nv` vertices (x, y, z floats), `n` triangles (three
/// ids each), a triangle whose first id is all ones being dead (not tested): the warp's editable mesh.
SelfIntersections find_crossings(const float* positions, std::size_t nv, const std::uint32_t* triangles,
                                 std::size_t n, unsigned threads, std::size_t keep);

} // namespace warpcubes::detail
