#include "cube_loops.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>

#include "cube_geometry.hpp"

namespace warpcubes::cube {
namespace {

using Vec3 = std::array<double, 3>;

Vec3 sub(const Vec3& a, const Vec3& b) {
    return {a[0] - b[0], a[1] - b[1], a[2] - b[2]};
}
Vec3 cross(const Vec3& a, const Vec3& b) {
    return {a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]};
}
double dot(const Vec3& a, const Vec3& b) {
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
}

Vec3 edge_midpoint(int edge) {
    const Vec3 a = corner_position(edge_lower_corner(edge));
    const Vec3 b = corner_position(edge_upper_corner(edge));
    return {(a[0] + b[0]) / 2, (a[1] + b[1]) / 2, (a[2] + b[2]) / 2};
}

Vec3 face_outward_normal(int face) {
    Vec3 n{0, 0, 0};
    n[face_axis(face)] = face_side(face) ? 1.0 : -1.0;
    return n;
}

bool inside(unsigned mask, int corner) {
    return (mask >> corner) & 1u;
}

// The smallest angle of a triangle, in radians.
double min_angle(const Vec3& a, const Vec3& b, const Vec3& c) {
    const Vec3 pts[3] = {a, b, c};
    double smallest = std::numeric_limits<double>::infinity();
    for (int i = 0; i < 3; ++i) {
        const Vec3 u = sub(pts[(i + 1) % 3], pts[i]);
        const Vec3 v = sub(pts[(i + 2) % 3], pts[i]);
        const Vec3 w = cross(u, v);
        smallest = std::min(smallest, std::atan2(std::sqrt(dot(w, w)), dot(u, v)));
    }
    return smallest;
}

} // namespace

bool face_is_ambiguous(unsigned inside_mask, int face) {
    const auto c = face_corners_uv(face);
    const bool a = inside(inside_mask, c[0]), b = inside(inside_mask, c[1]);
    const bool d = inside(inside_mask, c[2]), e = inside(inside_mask, c[3]);
    return a == e && b == d && a != b;
}

bool edges_share_face(int a, int b) {
    for (int f = 0; f < face_count; ++f) {
        const auto cyc = face_corners_cyclic(f);
        bool has_a = false, has_b = false;
        for (int i = 0; i < 4; ++i) {
            const int e = edge_between(cyc[i], cyc[(i + 1) % 4]);
            has_a |= e == a;
            has_b |= e == b;
        }
        if (has_a && has_b) return true;
    }
    return false;
}

std::vector<Loop> build_loops(unsigned inside_mask, unsigned join_mask) {
    std::array<int, edge_count> next;
    next.fill(-1);
    for (int f = 0; f < face_count; ++f) {
        const auto cyc = face_corners_cyclic(f);
        const Vec3 n = face_outward_normal(f);
        // Segments on this face, each with the point it turns away from (u points to the outside).
        struct Segment {
            int a, b;
            Vec3 toward_outside;
        };
        Segment segments[2];
        int segment_count = 0;
        if (face_is_ambiguous(inside_mask, f)) {
            const bool join = (join_mask >> f) & 1u;
            // Each segment cuts off one corner: the outside ones when joining, the inside ones otherwise.
            for (int i = 0; i < 4; ++i) {
                const int corner = cyc[i];
                if (inside(inside_mask, corner) == join) continue;
                const int e0 = edge_between(cyc[(i + 3) % 4], corner);
                const int e1 = edge_between(corner, cyc[(i + 1) % 4]);
                const Vec3 p = corner_position(corner);
                const Vec3 m0 = edge_midpoint(e0), m1 = edge_midpoint(e1);
                const Vec3 mid{(m0[0] + m1[0]) / 2, (m0[1] + m1[1]) / 2, (m0[2] + m1[2]) / 2};
                segments[segment_count++] = {e0, e1, join ? sub(p, mid) : sub(mid, p)};
            }
        } else {
            int crossed[4], crossed_count = 0;
            for (int i = 0; i < 4; ++i)
                if (inside(inside_mask, cyc[i]) != inside(inside_mask, cyc[(i + 1) % 4]))
                    crossed[crossed_count++] = edge_between(cyc[i], cyc[(i + 1) % 4]);
            if (crossed_count == 2) {
                Vec3 in{0, 0, 0}, out{0, 0, 0};
                int n_in = 0, n_out = 0;
                for (int i = 0; i < 4; ++i) {
                    const Vec3 p = corner_position(cyc[i]);
                    Vec3& acc = inside(inside_mask, cyc[i]) ? in : out;
                    (inside(inside_mask, cyc[i]) ? n_in : n_out) += 1;
                    for (int k = 0; k < 3; ++k) acc[k] += p[k];
                }
                Vec3 u;
                for (int k = 0; k < 3; ++k) u[k] = out[k] / n_out - in[k] / n_in;
                segments[segment_count++] = {crossed[0], crossed[1], u};
            }
        }
        for (int s = 0; s < segment_count; ++s) {
            const Segment& seg = segments[s];
            const Vec3 dir = sub(edge_midpoint(seg.b), edge_midpoint(seg.a));
            if (dot(dir, cross(seg.toward_outside, n)) > 0)
                next[seg.a] = seg.b;
            else
                next[seg.b] = seg.a;
        }
    }
    std::vector<Loop> loops;
    std::array<bool, edge_count> used{};
    for (int start = 0; start < edge_count; ++start) {
        if (next[start] < 0 || used[start]) continue;
        Loop loop;
        for (int e = start; !used[e]; e = next[e]) {
            used[e] = true;
            loop.push_back(e);
        }
        loops.push_back(std::move(loop));
    }
    return loops;
}

bool triangulate_loop(const Loop& loop, std::vector<int>& triangles) {
    const int n = static_cast<int>(loop.size());
    if (n < 3) return false;
    std::vector<Vec3> p(n);
    for (int i = 0; i < n; ++i) p[i] = edge_midpoint(loop[i]);
    auto chord_ok = [&](int i, int j) {
        const int d = (j - i + n) % n;
        if (d == 1 || d == n - 1) return true;
        return !edges_share_face(loop[i], loop[j]);
    };
    // best[i][j]: the best smallest angle triangulating the sub-polygon i..j (j > i).
    const double none = -1.0;
    std::vector<double> best(n * n, none);
    std::vector<int> split(n * n, -1);
    for (int i = 0; i + 1 < n; ++i) best[i * n + i + 1] = std::numeric_limits<double>::infinity();
    for (int len = 2; len < n; ++len) {
        for (int i = 0; i + len < n; ++i) {
            const int j = i + len;
            if (!chord_ok(i, j)) continue;
            for (int k = i + 1; k < j; ++k) {
                const double left = best[i * n + k], right = best[k * n + j];
                if (left < 0 || right < 0) continue;
                const double q = std::min({left, right, min_angle(p[i], p[k], p[j])});
                if (q > best[i * n + j] + 1e-12) {
                    best[i * n + j] = q;
                    split[i * n + j] = k;
                }
            }
        }
    }
    if (best[n - 1] < 0) return false;
    std::vector<std::array<int, 2>> stack{{0, n - 1}};
    while (!stack.empty()) {
        const auto [i, j] = stack.back();
        stack.pop_back();
        if (j - i < 2) continue;
        const int k = split[i * n + j];
        triangles.insert(triangles.end(), {loop[i], loop[k], loop[j]});
        stack.push_back({i, k});
        stack.push_back({k, j});
    }
    return true;
}

} // namespace warpcubes::cube
