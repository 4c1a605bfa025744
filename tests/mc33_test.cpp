// Marching Cubes 33: per-cube surfaces checked for structure, against a brute-force topology of the
// trilinear interpolant, across shared faces, and assembled in small grids.
#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <limits>
#include <map>
#include <optional>
#include <random>
#include <set>
#include <string>
#include <thread>
#include <vector>

#include "cube_geometry.hpp"
#include "cube_loops.hpp"
#include "cube_tables.hpp"
#include "mc33.hpp"

using namespace warpcubes::cube;

namespace {

unsigned mask_of(const double v[8], double iso) {
    unsigned mask = 0;
    for (int c = 0; c < 8; ++c) mask |= unsigned(v[c] >= iso) << c;
    return mask;
}

double trilinear(const double v[8], double x, double y, double z) {
    double r = 0;
    for (int c = 0; c < 8; ++c)
        r += ((c & 1) ? x : 1 - x) * ((c & 2) ? y : 1 - y) * ((c & 4) ? z : 1 - z) * v[c];
    return r;
}

struct SimpleUnionFind {
    std::vector<int> parent;
    explicit SimpleUnionFind(int n) : parent(n) {
        for (int i = 0; i < n; ++i) parent[i] = i;
    }
    int find(int x) {
        while (parent[x] != x) x = parent[x] = parent[parent[x]];
        return x;
    }
    void unite(int a, int b) { parent[find(a)] = find(b); }
};

/// The rule for chords lying in a face (see face_chord_allowed in mc33.cpp), written from its statement:
/// on an ambiguous face, the cube on the lower side may join the two u-parallel edges, or the two edges
/// around the first corner (face_corners_uv order) that no segment cuts off; the cube on the upper side the
/// v-parallel edges, or the two around the other uncut corner. Segments cut off the inside corners when the
/// face separates them, the outside corners when it joins them.
bool chord_rule_allows(int x, int y, int face, unsigned mask, unsigned join) {
    if (!face_is_ambiguous(mask, face)) return false;
    const auto c = face_corners_uv(face);
    const int u0 = edge_between(c[0], c[1]), u1 = edge_between(c[2], c[3]);
    const int v0 = edge_between(c[0], c[2]), v1 = edge_between(c[1], c[3]);
    const std::set<int> pair{x, y};
    const bool joined = (join >> face) & 1u;
    std::vector<int> uncut;
    for (int k = 0; k < 4; ++k) {
        const bool inside = (mask >> c[k]) & 1u;
        if (inside == joined) uncut.push_back(k); // joined: inside corners are not cut off
    }
    if (uncut.size() != 2) return false;
    const int corner = face_side(face) == 0 ? uncut[0] : uncut[1];
    const int around[4][2] = {{u0, v0}, {u0, v1}, {u1, v0}, {u1, v1}};
    const std::set<int> cross{around[corner][0], around[corner][1]};
    if (face_side(face) == 0) return pair == std::set<int>{u0, u1} || pair == cross;
    return pair == std::set<int>{v0, v1} || pair == cross;
}

int shared_face(int a, int b) {
    for (int f = 0; f < face_count; ++f) {
        const auto c = face_corners_cyclic(f);
        bool has_a = false, has_b = false;
        for (int i = 0; i < 4; ++i) {
            const int e = edge_between(c[i], c[(i + 1) % 4]);
            has_a |= e == a;
            has_b |= e == b;
        }
        if (has_a && has_b) return f;
    }
    return -1;
}

/// What one cube's triangulation is made of.
struct PieceReport {
    std::string error; // empty when every structural check passed
    int components = 0;
    int euler = 0;
    int tubes = 0;
    int face_chords = 0;
    bool interior = false;
    /// Per face chord: (axis, face corner signs in face_corners_uv order, join bit, the chord's two face
    /// edges as u0 u1 v0 v1 = 0 1 2 3) and the face's side in this cube. Cubes on the two sides of a face see
    /// the same key; they must never both use it.
    std::vector<std::pair<std::array<int, 4>, int>> chord_keys;
};

/// Checks the triangulation mc33_triangulation gives for these values: boundary exactly the loop segments
/// of build_loops(mask, mc33_join_mask), each once and in its direction; every other edge in exactly two
/// triangles, opposite ways; every vertex's link connected (a manifold vertex); each component a disk (one
/// loop) or a tube (two loops, Euler characteristic 0), grouped as mc33_case says; no chord in a face
/// other than those the chord rule allows.
PieceReport check_piece(const double v[8], double iso) {
    PieceReport r;
    const unsigned mask = mask_of(v, iso);
    const CubeTriangulation& t = mc33_triangulation(v, iso, mask);
    const Mc33Case cs = mc33_case(v, iso, mask);
    const unsigned join = mc33_join_mask(v, iso, mask);
    if (cs.join_mask != join) return r.error = "mc33_case and mc33_join_mask disagree", r;
    const std::vector<Loop> loops = build_loops(mask, join);
    if (int(loops.size()) != cs.loop_count) return r.error = "loop count", r;

    std::map<std::pair<int, int>, int> directed;
    bool uses12 = false;
    for (int n = 0; n < t.triangle_count; ++n) {
        const std::int8_t* x = &t.vertices[3 * n];
        if (x[0] == x[1] || x[1] == x[2] || x[0] == x[2]) return r.error = "degenerate triangle", r;
        for (int i = 0; i < 3; ++i) {
            if (x[i] < 0 || x[i] > interior_vertex) return r.error = "vertex id out of range", r;
            if (x[i] < 12 && !loops.empty()) {
                const int lo = edge_lower_corner(x[i]), hi = edge_upper_corner(x[i]);
                if (((mask >> lo) & 1u) == ((mask >> hi) & 1u))
                    return r.error = "vertex on an uncrossed edge", r;
            }
            uses12 |= x[i] == interior_vertex;
            if (++directed[{x[i], x[(i + 1) % 3]}] > 1) return r.error = "directed edge twice", r;
        }
    }
    if (uses12 != t.uses_interior_vertex) return r.error = "uses_interior_vertex flag", r;
    r.interior = uses12;
    std::set<std::pair<int, int>> segments;
    for (const Loop& l : loops)
        for (std::size_t i = 0; i < l.size(); ++i) segments.insert({l[i], l[(i + 1) % l.size()]});
    for (const auto& [e, count] : directed) {
        const bool reverse = directed.count({e.second, e.first}) > 0;
        if (segments.count(e) && reverse) return r.error = "segment used on both sides", r;
        if (!segments.count(e) && !reverse) return r.error = "boundary edge that is no segment", r;
        if (segments.count({e.second, e.first})) return r.error = "segment used against its direction", r;
    }
    for (const auto& s : segments)
        if (!directed.count(s)) return r.error = "segment not covered", r;
    // Face chords.
    for (const auto& [e, count] : directed) {
        const int a = e.first, b = e.second;
        if (a >= 12 || b >= 12 || segments.count({a, b}) || segments.count({b, a})) continue;
        const int f = shared_face(a, b);
        if (f < 0) continue;
        if (!chord_rule_allows(a, b, f, mask, join)) return r.error = "chord in a face", r;
        if (a < b) {
            ++r.face_chords;
            const auto c = face_corners_uv(f);
            const int labels[4] = {edge_between(c[0], c[1]), edge_between(c[2], c[3]),
                                   edge_between(c[0], c[2]), edge_between(c[1], c[3])};
            int pattern = 0, la = -1, lb = -1;
            for (int k = 0; k < 4; ++k) {
                pattern |= int((mask >> c[k]) & 1u) << k;
                if (labels[k] == a) la = k;
                if (labels[k] == b) lb = k;
            }
            r.chord_keys.push_back(
                {{face_axis(f), pattern, int((join >> f) & 1u), (1 << la) | (1 << lb)}, face_side(f)});
        }
    }
    // Vertex links.
    std::set<int> vertices;
    for (int n = 0; n < 3 * t.triangle_count; ++n) vertices.insert(t.vertices[n]);
    for (int vtx : vertices) {
        std::map<int, int> degree;
        SimpleUnionFind uf(13);
        for (int n = 0; n < t.triangle_count; ++n) {
            const std::int8_t* x = &t.vertices[3 * n];
            for (int i = 0; i < 3; ++i) {
                if (x[i] != vtx) continue;
                const int p = x[(i + 1) % 3], q = x[(i + 2) % 3];
                ++degree[p];
                ++degree[q];
                uf.unite(p, q);
            }
        }
        int ends = 0;
        for (const auto& [w, d] : degree) {
            if (d > 2) return r.error = "singular vertex", r;
            ends += d == 1;
            if (uf.find(w) != uf.find(degree.begin()->first)) return r.error = "vertex link not connected", r;
        }
        if ((vtx == interior_vertex) != (ends == 0)) return r.error = "vertex link not a path/cycle", r;
    }
    // Components, their loops and Euler characteristics.
    SimpleUnionFind uf(13);
    for (int n = 0; n < t.triangle_count; ++n) {
        uf.unite(t.vertices[3 * n], t.vertices[3 * n + 1]);
        uf.unite(t.vertices[3 * n], t.vertices[3 * n + 2]);
    }
    std::map<int, std::array<int, 4>> per_component; // V, E, F, loops
    for (int vtx : vertices) ++per_component[uf.find(vtx)][0];
    for (const auto& [e, count] : directed)
        if (e.first < e.second || !directed.count({e.second, e.first})) ++per_component[uf.find(e.first)][1];
    for (int n = 0; n < t.triangle_count; ++n) ++per_component[uf.find(t.vertices[3 * n])][2];
    for (const Loop& l : loops) ++per_component[uf.find(l[0])][3];
    for (std::size_t i = 0; i < loops.size(); ++i)
        for (std::size_t j = 0; j < loops.size(); ++j)
            if ((uf.find(loops[i][0]) == uf.find(loops[j][0])) !=
                (cs.loop_component[i] == cs.loop_component[j]))
                return r.error = "components differ from mc33_case", r;
    for (const auto& [root, c] : per_component) {
        const int chi = c[0] - c[1] + c[2];
        if (c[3] < 1 || c[3] > 2) return r.error = "component with " + std::to_string(c[3]) + " loops", r;
        if (chi != 2 - c[3]) return r.error = "component Euler characteristic", r;
        r.euler += chi;
        r.tubes += c[3] == 2;
    }
    r.components = static_cast<int>(per_component.size());
    return r;
}

/// Brute force: the trilinear interpolant sampled on an n^3 grid over the cube; inside (>= iso) and outside
/// samples flood-filled (6-neighbours). Corner labels, component counts, and the Euler characteristic of the
/// surface piece: chi(S) = 2 chi(I) - chi(I on the cube's boundary), I the inside's cubical complex.
struct BruteForce {
    std::array<int, 8> corner_label{};
    int inside_components = 0, outside_components = 0;
    long surface_euler = 0;
};

BruteForce brute_force(const double v[8], double iso, int n) {
    std::vector<char> in(std::size_t(n) * n * n);
    std::vector<int> label(in.size(), -1);
    auto id = [n](int i, int j, int k) { return std::size_t(i) + std::size_t(n) * (j + std::size_t(n) * k); };
    for (int k = 0; k < n; ++k)
        for (int j = 0; j < n; ++j)
            for (int i = 0; i < n; ++i)
                in[id(i, j, k)] = trilinear(v, i / (n - 1.0), j / (n - 1.0), k / (n - 1.0)) >= iso;
    BruteForce b;
    int next = 0;
    std::vector<std::size_t> stack;
    for (std::size_t s = 0; s < in.size(); ++s) {
        if (label[s] >= 0) continue;
        (in[s] ? b.inside_components : b.outside_components) += 1;
        label[s] = next;
        stack.push_back(s);
        while (!stack.empty()) {
            const std::size_t x = stack.back();
            stack.pop_back();
            const int i = int(x % n), j = int((x / n) % n), k = int(x / (std::size_t(n) * n));
            const int nb[6][3] = {{i - 1, j, k}, {i + 1, j, k}, {i, j - 1, k},
                                  {i, j + 1, k}, {i, j, k - 1}, {i, j, k + 1}};
            for (const auto& p : nb) {
                if (p[0] < 0 || p[1] < 0 || p[2] < 0 || p[0] >= n || p[1] >= n || p[2] >= n) continue;
                const std::size_t y = id(p[0], p[1], p[2]);
                if (label[y] < 0 && in[y] == in[x]) {
                    label[y] = next;
                    stack.push_back(y);
                }
            }
        }
        ++next;
    }
    for (int c = 0; c < 8; ++c)
        b.corner_label[c] = label[id((c & 1) * (n - 1), ((c >> 1) & 1) * (n - 1), ((c >> 2) & 1) * (n - 1))];
    long chi = 0, chi_boundary = 0;
    auto extreme = [n](int a) { return a == 0 || a == n - 1; };
    for (int k = 0; k < n; ++k)
        for (int j = 0; j < n; ++j)
            for (int i = 0; i < n; ++i)
                for (int d = 0; d < 8; ++d) {
                    const int dx = d & 1, dy = (d >> 1) & 1, dz = (d >> 2) & 1;
                    if (i + dx >= n || j + dy >= n || k + dz >= n) continue;
                    bool all = true;
                    for (int e = 0; e < 8 && all; ++e)
                        if ((e & ~d) == 0) all = in[id(i + (e & 1), j + ((e >> 1) & 1), k + ((e >> 2) & 1))];
                    if (!all) continue;
                    const int sign = (dx + dy + dz) % 2 ? -1 : 1;
                    chi += sign;
                    if ((!dx && extreme(i)) || (!dy && extreme(j)) || (!dz && extreme(k)))
                        chi_boundary += sign;
                }
    b.surface_euler = 2 * chi - chi_boundary;
    return b;
}

bool same_partition(const std::array<int, 8>& a, const std::array<int, 8>& b) {
    for (int c = 0; c < 8; ++c)
        for (int d = 0; d < 8; ++d)
            if ((a[c] == a[d]) != (b[c] == b[d])) return false;
    return true;
}

/// Decisions stable under a small change of iso (no face or interior decision, no corner near iso).
bool stable(const double v[8], double iso, double delta) {
    for (int c = 0; c < 8; ++c)
        if (std::abs(v[c] - iso) < delta) return false;
    const unsigned mask = mask_of(v, iso);
    const Mc33Case c0 = mc33_case(v, iso, mask);
    const auto k0 = mc33_corner_components(v, iso);
    for (double d : {-delta, delta}) {
        const Mc33Case c1 = mc33_case(v, iso + d, mask);
        if (c1.join_mask != c0.join_mask || c1.loop_component != c0.loop_component) return false;
        if (!same_partition(k0, mc33_corner_components(v, iso + d))) return false;
    }
    return true;
}

int group_count(const Mc33Case& c) {
    int groups = 0;
    for (int i = 0; i < c.loop_count; ++i) groups = std::max(groups, c.loop_component[i] + 1);
    return groups;
}

bool has_tunnel(const double v[8], double iso) {
    const Mc33Case c = mc33_case(v, iso, mask_of(v, iso));
    return group_count(c) < c.loop_count;
}

// ---------------------------------------------------------------------------------------------------------
// Triangles crossing each other, decided independently of mc33.cpp (which uses separating axes with a
// margin): segments against triangles with orientation predicates, signed volumes in long double, zero only
// when exactly zero (touching counts as crossing).

using Point = std::array<double, 3>;

int orientation(const Point& a, const Point& b, const Point& c, const Point& d) {
    long double m[3][3];
    for (int k = 0; k < 3; ++k) {
        m[0][k] = static_cast<long double>(a[k]) - d[k];
        m[1][k] = static_cast<long double>(b[k]) - d[k];
        m[2][k] = static_cast<long double>(c[k]) - d[k];
    }
    const long double det = m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1]) -
                            m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0]) +
                            m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0]);
    return (det > 0) - (det < 0);
}

/// The normal of abc, in long double.
std::array<long double, 3> normal_of(const Point& a, const Point& b, const Point& c) {
    const long double u[3] = {static_cast<long double>(b[0]) - a[0], static_cast<long double>(b[1]) - a[1],
                              static_cast<long double>(b[2]) - a[2]};
    const long double w[3] = {static_cast<long double>(c[0]) - a[0], static_cast<long double>(c[1]) - a[1],
                              static_cast<long double>(c[2]) - a[2]};
    return {u[1] * w[2] - u[2] * w[1], u[2] * w[0] - u[0] * w[2], u[0] * w[1] - u[1] * w[0]};
}

/// The coordinate to drop when projecting the plane of abc.
int dominant_axis(const Point& a, const Point& b, const Point& c) {
    const auto n = normal_of(a, b, c);
    int best = 0;
    for (int k = 1; k < 3; ++k)
        if (std::fabs(n[k]) > std::fabs(n[best])) best = k;
    return best;
}

/// Orientation of c against the line ab in the plane without coordinate `drop`.
int orientation2(const Point& a, const Point& b, const Point& c, int drop) {
    const int u = drop == 0 ? 1 : 0, v = drop == 2 ? 1 : 2;
    const long double det =
        (static_cast<long double>(b[u]) - a[u]) * (static_cast<long double>(c[v]) - a[v]) -
        (static_cast<long double>(b[v]) - a[v]) * (static_cast<long double>(c[u]) - a[u]);
    return (det > 0) - (det < 0);
}

/// Closed segments pq and ab of one plane meet.
bool segments_meet(const Point& p, const Point& q, const Point& a, const Point& b, int drop) {
    const int s1 = orientation2(p, q, a, drop), s2 = orientation2(p, q, b, drop);
    const int s3 = orientation2(a, b, p, drop), s4 = orientation2(a, b, q, drop);
    if (s1 * s2 > 0 || s3 * s4 > 0) return false;
    if (s1 != 0 || s2 != 0) return true;
    for (int k = 0; k < 3; ++k) // collinear: their extents overlap
        if (std::max(p[k], q[k]) < std::min(a[k], b[k]) || std::max(a[k], b[k]) < std::min(p[k], q[k]))
            return false;
    return true;
}

/// Point p of the plane of abc lies in the closed triangle.
bool in_triangle(const Point& p, const Point& a, const Point& b, const Point& c, int drop) {
    const int s1 = orientation2(a, b, p, drop), s2 = orientation2(b, c, p, drop),
              s3 = orientation2(c, a, p, drop);
    return !((s1 > 0 || s2 > 0 || s3 > 0) && (s1 < 0 || s2 < 0 || s3 < 0));
}

/// The closed segment pq meets the closed triangle abc.
bool segment_meets_triangle(const Point& p, const Point& q, const Point& a, const Point& b, const Point& c) {
    const int sp = orientation(a, b, c, p), sq = orientation(a, b, c, q);
    if (sp * sq > 0) return false;
    if (sp == 0 && sq == 0) {
        const int drop = dominant_axis(a, b, c);
        return in_triangle(p, a, b, c, drop) || in_triangle(q, a, b, c, drop) ||
               segments_meet(p, q, a, b, drop) || segments_meet(p, q, b, c, drop) ||
               segments_meet(p, q, c, a, drop);
    }
    // pq reaches the plane: it meets the triangle where its line does.
    const int s1 = orientation(p, q, a, b), s2 = orientation(p, q, b, c), s3 = orientation(p, q, c, a);
    return !((s1 > 0 || s2 > 0 || s3 > 0) && (s1 < 0 || s2 < 0 || s3 < 0));
}

/// Triangles s and t (vertex ids into `pos`) meet other than in the vertices and the edge they share.
bool triangles_cross(const int s[3], const int t[3], const Point* pos) {
    int shared = 0, is[3], it[3];
    for (int i = 0; i < 3; ++i)
        for (int j = 0; j < 3; ++j)
            if (s[i] == t[j]) {
                is[shared] = i;
                it[shared] = j;
                ++shared;
            }
    if (shared == 3) return true;
    const Point &s0 = pos[s[0]], &s1 = pos[s[1]], &s2 = pos[s[2]];
    const Point &t0 = pos[t[0]], &t1 = pos[t[1]], &t2 = pos[t[2]];
    if (shared == 0) {
        // Two triangles meet exactly when an edge of one meets the other.
        for (int i = 0; i < 3; ++i) {
            if (segment_meets_triangle(pos[s[i]], pos[s[(i + 1) % 3]], t0, t1, t2)) return true;
            if (segment_meets_triangle(pos[t[i]], pos[t[(i + 1) % 3]], s0, s1, s2)) return true;
        }
        return false;
    }
    if (shared == 1) {
        // Beyond the common vertex they meet exactly when the edge of one opposite it meets the other.
        const int i = is[0], j = it[0];
        return segment_meets_triangle(pos[s[(i + 1) % 3]], pos[s[(i + 2) % 3]], t0, t1, t2) ||
               segment_meets_triangle(pos[t[(j + 1) % 3]], pos[t[(j + 2) % 3]], s0, s1, s2);
    }
    // A common edge ab: beyond it only when both lie in one plane on the same side of it.
    const Point& a = pos[s[is[0]]];
    const Point& b = pos[s[is[1]]];
    const Point& c = pos[s[3 - is[0] - is[1]]];
    const Point& d = pos[t[3 - it[0] - it[1]]];
    if (orientation(a, b, c, d) != 0) return false;
    const int drop = dominant_axis(a, b, c);
    return orientation2(a, b, c, drop) * orientation2(a, b, d, drop) > 0;
}

/// The cube's edge vertices where the extraction puts them (crossed edges; the lower corner elsewhere).
std::array<std::array<double, 3>, 12> edge_points_of(const double v[8], double iso) {
    std::array<std::array<double, 3>, 12> points{};
    for (int e = 0; e < 12; ++e) {
        const int a = edge_lower_corner(e), b = edge_upper_corner(e);
        points[e] = corner_position(a);
        if ((v[a] >= iso) != (v[b] >= iso)) points[e][edge_axis(e)] += (iso - v[a]) / (v[b] - v[a]);
    }
    return points;
}

/// The pairs of triangles of a cube that cross, edge vertices where the extraction puts them and the
/// interior vertex where mc33_interior_vertex does; degenerate triangles count too.
int crossing_pairs(const CubeTriangulation& t, const double v[8], double iso) {
    const auto edge_points = edge_points_of(v, iso);
    Point pos[13];
    for (int e = 0; e < 12; ++e) pos[e] = edge_points[e];
    pos[interior_vertex] = mc33_interior_vertex(t, edge_points);
    int count = 0;
    for (int i = 0; i < t.triangle_count; ++i) {
        const int a[3] = {t.vertices[3 * i], t.vertices[3 * i + 1], t.vertices[3 * i + 2]};
        const auto n = normal_of(pos[a[0]], pos[a[1]], pos[a[2]]);
        count += n[0] == 0 && n[1] == 0 && n[2] == 0;
        for (int j = i + 1; j < t.triangle_count; ++j) {
            const int b[3] = {t.vertices[3 * j], t.vertices[3 * j + 1], t.vertices[3 * j + 2]};
            count += triangles_cross(a, b, pos);
        }
    }
    return count;
}

int crossing_pairs(const double v[8], double iso) {
    return crossing_pairs(mc33_triangulation(v, iso, mask_of(v, iso)), v, iso);
}

std::string values_text(const double v[8], double iso) {
    char buffer[64];
    std::string s = "values";
    for (int c = 0; c < 8; ++c) {
        std::snprintf(buffer, sizeof buffer, " %.17g", v[c]);
        s += buffer;
    }
    std::snprintf(buffer, sizeof buffer, ", iso %.17g", iso);
    return s + buffer;
}

/// An iso value at which the cube has a tunnel, found by trying random ones between its corner values
/// (none when no try finds one), with no corner value very near it.
std::optional<double> tunnel_iso(const double v[8], std::mt19937_64& rng) {
    const double lo = *std::min_element(v, v + 8), hi = *std::max_element(v, v + 8);
    std::uniform_real_distribution<double> between(lo, hi);
    for (int k = 0; k < 24; ++k) {
        const double iso = between(rng);
        bool near = false;
        for (int c = 0; c < 8; ++c) near |= std::abs(v[c] - iso) < 1e-6 * (hi - lo);
        if (!near && has_tunnel(v, iso)) return iso;
    }
    return std::nullopt;
}

} // namespace

TEST(Mc33, FaceDecisionIsTheAsymptoticDecider) {
    std::mt19937_64 rng(7);
    std::uniform_real_distribution<double> u(-1.0, 1.0);
    int ambiguous = 0;
    for (int trial = 0; trial < 20000; ++trial) {
        double v[8];
        for (double& x : v) x = u(rng);
        const double iso = 0.3 * u(rng);
        const unsigned mask = mask_of(v, iso);
        const unsigned join = mc33_join_mask(v, iso, mask);
        for (int f = 0; f < face_count; ++f) {
            if (!face_is_ambiguous(mask, f)) {
                EXPECT_EQ((join >> f) & 1u, 0u);
                continue;
            }
            ++ambiguous;
            const auto c = face_corners_uv(f);
            const double a = v[c[0]], b = v[c[1]], cc = v[c[2]], d = v[c[3]];
            const double saddle = (a * d - b * cc) / (a + d - b - cc);
            if (std::abs(saddle - iso) < 1e-9) continue;
            EXPECT_EQ((join >> f) & 1u, unsigned(saddle >= iso)) << "face " << f;
        }
    }
    EXPECT_GT(ambiguous, 5000);
}

TEST(Mc33, CubesWithoutAmbiguityUseTheClassicTable) {
    std::mt19937_64 rng(11);
    std::uniform_real_distribution<double> above(0.0, 1.0), below(-1.0, -1e-6);
    int fast = 0;
    for (unsigned mask = 0; mask < 256; ++mask) {
        bool ambiguous = false;
        for (int f = 0; f < face_count; ++f) ambiguous |= face_is_ambiguous(mask, f);
        if (ambiguous || build_loops(mask, 0).size() > 1) continue;
        ++fast;
        for (int trial = 0; trial < 20; ++trial) {
            double v[8];
            for (int c = 0; c < 8; ++c) v[c] = (mask >> c) & 1u ? above(rng) : below(rng);
            EXPECT_EQ(&mc33_triangulation(v, 0.0, mask), &classic_triangulation(mask)) << "mask " << mask;
        }
    }
    // Cases 0, 1, 2, 5, 8, 9, 11, 14 and their complements.
    EXPECT_EQ(fast, 2 + 16 + 24 + 48 + 6 + 8 + 12 + 12);
}

TEST(Mc33, Case4InteriorAmbiguityIsResolved) {
    // Corners 0 and 7 inside, no ambiguous face: two corner triangles (4.1.1) or a tube (4.1.2).
    const unsigned mask = 0x81;
    double apart[8] = {0.2, -1, -1, -1, -1, -1, -1, 0.2};
    double joined[8] = {1, -0.1, -0.1, -0.1, -0.1, -0.1, -0.1, 1};
    ASSERT_EQ(mc33_join_mask(apart, 0.0, mask), 0u);
    ASSERT_EQ(mc33_join_mask(joined, 0.0, mask), 0u);
    const PieceReport a = check_piece(apart, 0.0), j = check_piece(joined, 0.0);
    ASSERT_EQ(a.error, "");
    ASSERT_EQ(j.error, "");
    EXPECT_EQ(a.components, 2);
    EXPECT_EQ(a.tubes, 0);
    // Without the tunnel, the classic triangles.
    const CubeTriangulation& t = mc33_triangulation(apart, 0.0, mask);
    const CubeTriangulation& classic = classic_triangulation(mask);
    ASSERT_EQ(t.triangle_count, classic.triangle_count);
    EXPECT_FALSE(t.uses_interior_vertex);
    EXPECT_TRUE(std::equal(t.vertices, t.vertices + 3 * t.triangle_count, classic.vertices));
    EXPECT_EQ(j.components, 1);
    EXPECT_EQ(j.tubes, 1);
    EXPECT_EQ(j.euler, 0);
    // The trilinear function at the cube centre is the mean: inside for the tube, outside for the disks.
    EXPECT_GE(trilinear(joined, 0.5, 0.5, 0.5), 0.0);
    EXPECT_LT(trilinear(apart, 0.5, 0.5, 0.5), 0.0);
    const auto k = mc33_corner_components(joined, 0.0);
    EXPECT_EQ(k[0], k[7]);
    const auto l = mc33_corner_components(apart, 0.0);
    EXPECT_NE(l[0], l[7]);
}

TEST(Mc33, EveryMaskGivesDisksAndTubesBoundedByTheLoops) {
    std::mt19937_64 rng(2024);
    std::uniform_real_distribution<double> unit(0.0, 1.0);
    std::map<std::string, int> errors;
    long cubes = 0, tubes = 0, interior = 0, chords = 0;
    std::map<std::array<int, 4>, int> chord_sides;
    for (unsigned mask = 0; mask < 256; ++mask) {
        for (int trial = 0; trial < 400; ++trial) {
            // Magnitudes spread over scales, some exactly at iso, so that every decision goes both ways.
            const double iso = trial % 3 == 0 ? 0.0 : unit(rng) - 0.5;
            const double p = 0.25 + 3.0 * unit(rng);
            double v[8];
            for (int c = 0; c < 8; ++c) {
                const double m = std::pow(unit(rng), p);
                v[c] = (mask >> c) & 1u ? iso + (trial % 17 == 0 && c % 3 == 0 ? 0.0 : m) : iso - 1e-9 - m;
            }
            ASSERT_EQ(mask_of(v, iso), mask);
            const PieceReport r = check_piece(v, iso);
            ++cubes;
            if (!r.error.empty()) {
                if (++errors[r.error] <= 3) {
                    std::string s;
                    for (double x : v) s += std::to_string(x) + " ";
                    ADD_FAILURE() << "mask " << mask << ": " << r.error << "; values " << s << " iso " << iso;
                }
                continue;
            }
            tubes += r.tubes;
            interior += r.interior;
            chords += r.face_chords;
            for (const auto& [key, side] : r.chord_keys) chord_sides[key] |= 1 << side;
            if (mask == 0 || mask == 255) {
                EXPECT_EQ(r.components, 0);
            }
        }
    }
    for (const auto& [e, count] : errors) ADD_FAILURE() << e << ": " << count << " cubes";
    // No chord in a face is used from both of its sides, so two cubes never repeat one.
    for (const auto& [key, sides] : chord_sides)
        EXPECT_NE(sides, 3) << "axis " << key[0] << " pattern " << key[1];
    EXPECT_GE(chord_sides.size(), 12u);
    // The sample reaches tunnels, fans and the face chords some tunnels need.
    EXPECT_GT(tubes, 1000);
    EXPECT_GT(interior, 1000);
    EXPECT_GT(chords, 10);
    std::printf("[ mc33     ] %ld cubes: %ld tubes, %ld with the interior vertex, %ld face chords\n", cubes,
                tubes, interior, chords);
}

TEST(Mc33, TopologyMatchesBruteForce) {
    // Cubes with two or more loops (where the interior may join them), chosen uniformly: those this code
    // says have a tunnel and those it says have none, so that a wrong decision either way shows.
    std::mt19937_64 rng(99);
    std::uniform_real_distribution<double> u(-1.0, 1.0);
    const int wanted[2] = {1400, 700}; // without, with a tunnel
    int compared[2] = {0, 0}, skipped = 0, refined = 0;
    std::set<std::pair<unsigned, unsigned>> tunnel_configurations; // (mask, join)
    for (int trial = 0; compared[0] < wanted[0] || compared[1] < wanted[1]; ++trial) {
        ASSERT_LT(trial, 5000000);
        double v[8];
        for (double& x : v) x = u(rng);
        const double iso = 0.0;
        const unsigned mask = mask_of(v, iso);
        const Mc33Case c = mc33_case(v, iso, mask);
        if (c.loop_count < 2) continue;
        const int tunnel = group_count(c) < c.loop_count;
        if (compared[tunnel] >= wanted[tunnel]) continue;
        if (!stable(v, iso, 0.02)) {
            ++skipped;
            continue;
        }
        const PieceReport r = check_piece(v, iso);
        ASSERT_EQ(r.error, "");
        const auto mine = mc33_corner_components(v, iso);
        auto agrees = [&](const BruteForce& b) {
            return same_partition(b.corner_label, mine) && b.surface_euler == r.euler &&
                   b.inside_components + b.outside_components - 1 == r.components;
        };
        BruteForce b = brute_force(v, iso, 24);
        if (!agrees(b)) {
            ++refined;
            b = brute_force(v, iso, 96); // thin necks need a finer grid
        }
        std::string s;
        for (double x : v) s += std::to_string(x) + " ";
        EXPECT_TRUE(same_partition(b.corner_label, mine)) << "corner components differ for " << s;
        EXPECT_EQ(b.surface_euler, r.euler) << "Euler characteristic differs for " << s;
        EXPECT_EQ(b.inside_components + b.outside_components - 1, r.components)
            << "components differ for " << s;
        ++compared[tunnel];
        if (tunnel) tunnel_configurations.insert({mask, c.join_mask});
    }
    // Tunnels of cases 4.1.2, 6.1.2, 7.4.2, 10.1.2, 12.1.2 and 13.5.2, in their many orientations.
    EXPECT_GT(tunnel_configurations.size(), 100u);
    std::printf(
        "[ mc33     ] brute force: %d cubes without and %d with a tunnel (%zu configurations) agree; %d "
        "near-degenerate skipped, %d needed a finer grid\n",
        compared[0], compared[1], tunnel_configurations.size(), skipped, refined);
}

namespace {

/// A grid edge: axis and lower sample position.
using GridEdge = std::array<int, 4>;

GridEdge grid_edge(const std::array<int, 3>& origin, int e) {
    const auto p = corner_position(edge_lower_corner(e));
    return {edge_axis(e), origin[0] + int(p[0]), origin[1] + int(p[1]), origin[2] + int(p[2])};
}

/// Corner values of the cube at `origin` in a grid of dims `d` (x fastest).
void cube_values(const std::vector<double>& grid, const std::array<int, 3>& d,
                 const std::array<int, 3>& origin, double v[8]) {
    for (int c = 0; c < 8; ++c) {
        const int x = origin[0] + (c & 1), y = origin[1] + ((c >> 1) & 1), z = origin[2] + ((c >> 2) & 1);
        v[c] = grid[x + d[0] * (y + d[1] * z)];
    }
}

} // namespace

TEST(Mc33, CubesSharingAFaceAgreeOnIt) {
    std::mt19937_64 rng(5);
    std::uniform_real_distribution<double> u(-1.0, 1.0), mag(0.01, 1.0);
    int ambiguous_faces = 0, knife_edge = 0;
    for (int trial = 0; trial < 30000; ++trial) {
        const int axis = trial % 3;
        std::array<int, 3> d{2, 2, 2};
        d[axis] = 3;
        std::vector<double> grid(12);
        for (double& x : grid) x = u(rng);
        double iso = 0.0;
        // Make the shared plane (axis coordinate 1) an ambiguous face most of the time.
        std::vector<int> shared;
        for (int i = 0; i < 12; ++i) {
            const int c[3] = {i % d[0], (i / d[0]) % d[1], i / (d[0] * d[1])};
            if (c[axis] == 1) shared.push_back(i);
        }
        if (trial % 4 != 0) {
            for (std::size_t k = 0; k < shared.size(); ++k) {
                const int i = shared[k];
                const int c[3] = {i % d[0], (i / d[0]) % d[1], i / (d[0] * d[1])};
                const int parity = (c[0] + c[1] + c[2]) % 2;
                grid[i] = (parity ? 1 : -1) * mag(rng);
            }
        }
        std::array<int, 3> oa{0, 0, 0}, ob{0, 0, 0};
        ob[axis] = 1;
        double va[8], vb[8];
        cube_values(grid, d, oa, va);
        cube_values(grid, d, ob, vb);
        const int face_a = 2 * axis + 1, face_b = 2 * axis;
        if (trial % 2 == 1) {
            // Put iso exactly at the face's saddle value, as the decider computes it.
            const auto c = face_corners_uv(face_a);
            const double a = va[c[0]], b = va[c[1]], cc = va[c[2]], dd = va[c[3]];
            const double den = a + dd - b - cc;
            if (den != 0) {
                iso = (a * dd - b * cc) / den;
                ++knife_edge;
            }
        }
        const unsigned ma = mask_of(va, iso), mb = mask_of(vb, iso);
        ambiguous_faces += face_is_ambiguous(ma, face_a);
        ASSERT_EQ(face_is_ambiguous(ma, face_a), face_is_ambiguous(mb, face_b));
        ASSERT_EQ((mc33_join_mask(va, iso, ma) >> face_a) & 1u, (mc33_join_mask(vb, iso, mb) >> face_b) & 1u);
        // Directed boundary edges and all edges each cube has in the shared face, in grid terms.
        auto on_face = [](int e, int face) {
            const auto c = face_corners_cyclic(face);
            for (int i = 0; i < 4; ++i)
                if (edge_between(c[i], c[(i + 1) % 4]) == e) return true;
            return false;
        };
        auto collect = [&](const double v[8], unsigned mask, const std::array<int, 3>& origin, int face,
                           std::set<std::pair<GridEdge, GridEdge>>& boundary,
                           std::set<std::set<GridEdge>>& inner) {
            const CubeTriangulation& t = mc33_triangulation(v, iso, mask);
            std::set<std::pair<int, int>> directed;
            for (int n = 0; n < t.triangle_count; ++n)
                for (int i = 0; i < 3; ++i)
                    directed.insert({t.vertices[3 * n + i], t.vertices[3 * n + (i + 1) % 3]});
            for (const auto& [a, b] : directed) {
                if (a >= 12 || b >= 12 || !on_face(a, face) || !on_face(b, face)) continue;
                if (directed.count({b, a}))
                    inner.insert({grid_edge(origin, a), grid_edge(origin, b)});
                else
                    boundary.insert({grid_edge(origin, a), grid_edge(origin, b)});
            }
        };
        std::set<std::pair<GridEdge, GridEdge>> ba, bb;
        std::set<std::set<GridEdge>> ia, ib;
        collect(va, ma, oa, face_a, ba, ia);
        collect(vb, mb, ob, face_b, bb, ib);
        std::set<std::pair<GridEdge, GridEdge>> bb_reversed;
        for (const auto& [x, y] : bb) bb_reversed.insert({y, x});
        ASSERT_EQ(ba, bb_reversed) << "trial " << trial;
        // A chord one cube has in the shared face is an edge of neither the other's boundary nor its chords.
        for (const auto& chord : ia) {
            EXPECT_FALSE(ib.count(chord)) << "trial " << trial;
            const GridEdge x = *chord.begin(), y = *chord.rbegin();
            EXPECT_FALSE(bb.count({x, y}) || bb.count({y, x})) << "trial " << trial;
        }
    }
    EXPECT_GT(ambiguous_faces, 15000);
    EXPECT_GT(knife_edge, 10000);
}

TEST(Mc33, GridsAreClosedManifoldsAcrossCubes) {
    std::mt19937_64 rng(31);
    std::uniform_real_distribution<double> u(-1.0, 1.0), mag(0.02, 1.0);
    const std::array<int, 3> d{4, 4, 4};
    long tunnels = 0, chords = 0, interior = 0;
    for (int trial = 0; trial < 2000; ++trial) {
        std::vector<double> grid(64);
        for (int i = 0; i < 64; ++i) {
            const int parity = (i % 4 + (i / 4) % 4 + i / 16) % 2;
            switch (trial % 4) {
            case 0:
                grid[i] = u(rng);
                break;
            case 1:
                grid[i] = (parity ? 1 : -1) * mag(rng);
                break; // every face ambiguous
            case 2:
                grid[i] = (parity ? 0.6 : -0.6) * mag(rng) + 0.4 * u(rng);
                break;
            default:
                grid[i] = double(int(rng() % 5) - 2);
                break; // many values at iso, saddles at iso
            }
        }
        const double iso = trial % 4 == 3 ? double(int(rng() % 3) - 1) : trial % 5 == 0 ? 0.1 * u(rng) : 0.0;
        // The mesh: vertices are grid edges or a cube's interior vertex.
        std::map<GridEdge, int> ids;
        std::vector<std::array<int, 3>> triangles;
        std::vector<char> on_boundary; // per vertex: on the grid's outer faces
        for (int z = 0; z < 3; ++z)
            for (int y = 0; y < 3; ++y)
                for (int x = 0; x < 3; ++x) {
                    const std::array<int, 3> origin{x, y, z};
                    double v[8];
                    cube_values(grid, d, origin, v);
                    const unsigned mask = mask_of(v, iso);
                    const CubeTriangulation& t = mc33_triangulation(v, iso, mask);
                    tunnels += has_tunnel(v, iso);
                    const PieceReport r = check_piece(v, iso);
                    ASSERT_EQ(r.error, "");
                    chords += r.face_chords;
                    interior += r.interior;
                    int local[13];
                    for (int e = 0; e < 12; ++e) {
                        const GridEdge g = grid_edge(origin, e);
                        auto [it, fresh] = ids.try_emplace(g, int(on_boundary.size()));
                        if (fresh) {
                            bool outer = false;
                            for (int k = 0; k < 3; ++k)
                                if (k != g[0]) outer |= g[1 + k] == 0 || g[1 + k] == 3;
                            on_boundary.push_back(outer);
                        }
                        local[e] = it->second;
                    }
                    local[interior_vertex] = int(on_boundary.size());
                    on_boundary.push_back(false);
                    for (int n = 0; n < t.triangle_count; ++n)
                        triangles.push_back({local[t.vertices[3 * n]], local[t.vertices[3 * n + 1]],
                                             local[t.vertices[3 * n + 2]]});
                }
        std::map<std::pair<int, int>, int> directed;
        for (const auto& tri : triangles)
            for (int i = 0; i < 3; ++i)
                ASSERT_EQ(++directed[std::make_pair(tri[i], tri[(i + 1) % 3])], 1) << "trial " << trial;
        for (const auto& [e, count] : directed) {
            if (directed.count({e.second, e.first})) continue;
            // A boundary edge must lie in the grid's outer faces.
            EXPECT_TRUE(on_boundary[e.first] && on_boundary[e.second])
                << "open edge inside the grid, trial " << trial;
        }
        // Vertex links: one path (outer vertex) or one cycle.
        std::map<int, std::vector<std::pair<int, int>>> links;
        for (const auto& tri : triangles)
            for (int i = 0; i < 3; ++i) links[tri[i]].push_back({tri[(i + 1) % 3], tri[(i + 2) % 3]});
        for (const auto& [vtx, link] : links) {
            std::map<int, int> degree;
            SimpleUnionFind uf(int(on_boundary.size()));
            for (const auto& [p, q] : link) {
                ++degree[p];
                ++degree[q];
                uf.unite(p, q);
            }
            int ends = 0;
            for (const auto& [w, deg] : degree) {
                ASSERT_LE(deg, 2) << "singular vertex, trial " << trial;
                ends += deg == 1;
                ASSERT_EQ(uf.find(w), uf.find(degree.begin()->first)) << "pinched vertex, trial " << trial;
            }
            EXPECT_TRUE(ends == 0 || (ends == 2 && on_boundary[vtx])) << "trial " << trial;
        }
    }
    EXPECT_GT(tunnels, 200);
    EXPECT_GT(chords, 10);
    EXPECT_GT(interior, 200);
}

TEST(Mc33, InteriorVertexIsPlacedWhereTheTrianglesKeepApart) {
    // A fan's interior vertex is the centroid of its loop. A tube's is one of the positions mc33.hpp lists
    // (its neighbours' centroid pushed away from the cube centre, that centroid, its component's centroid,
    // lattice points), mostly a preferred one, and there the cube's triangles do not cross.
    std::mt19937_64 rng(3);
    std::uniform_real_distribution<double> u(-1.0, 1.0);
    int fans = 0, tubes = 0, preferred = 0;
    for (int trial = 0; trial < 3000000 && (fans < 2000 || tubes < 500); ++trial) {
        double v[8];
        for (double& x : v) x = u(rng);
        const unsigned mask = mask_of(v, 0.0);
        const CubeTriangulation& t = mc33_triangulation(v, 0.0, mask);
        const bool tunnel = has_tunnel(v, 0.0);
        if ((!tunnel && fans >= 2000) || (tunnel && tubes >= 500)) continue;
        const auto points = edge_points_of(v, 0.0);
        const auto p = mc33_interior_vertex(t, points);
        if (!t.uses_interior_vertex) {
            EXPECT_EQ(p, (std::array<double, 3>{0.5, 0.5, 0.5}));
            continue;
        }
        for (int k = 0; k < 3; ++k) {
            EXPECT_GE(p[k], 0.0);
            EXPECT_LE(p[k], 1.0);
        }
        EXPECT_EQ(crossing_pairs(t, v, 0.0), 0) << values_text(v, 0.0);
        // Its neighbours and its surface component.
        SimpleUnionFind uf(13);
        std::set<int> link;
        for (int n = 0; n < t.triangle_count; ++n) {
            const std::int8_t* x = &t.vertices[3 * n];
            uf.unite(x[0], x[1]);
            uf.unite(x[0], x[2]);
            for (int i = 0; i < 3; ++i)
                if (x[i] == interior_vertex) link.insert({x[(i + 1) % 3], x[(i + 2) % 3]});
        }
        std::set<int> component;
        int component_triangles = 0;
        for (int n = 0; n < t.triangle_count; ++n)
            if (uf.find(t.vertices[3 * n]) == uf.find(interior_vertex)) {
                ++component_triangles;
                for (int i = 0; i < 3; ++i)
                    if (t.vertices[3 * n + i] != interior_vertex) component.insert(t.vertices[3 * n + i]);
            }
        auto mean = [&](const std::set<int>& s) {
            std::array<double, 3> m{0, 0, 0};
            for (int e : s)
                for (int k = 0; k < 3; ++k) m[k] += points[e][k] / double(s.size());
            return m;
        };
        auto near = [&](const std::array<double, 3>& q) {
            return std::abs(p[0] - q[0]) < 1e-12 && std::abs(p[1] - q[1]) < 1e-12 &&
                   std::abs(p[2] - q[2]) < 1e-12;
        };
        const std::array<double, 3> centre = mean(link);
        const bool tube = component_triangles == int(component.size()) + 2; // a disk has as many as vertices
        ASSERT_EQ(tube, tunnel);
        if (!tube) {
            EXPECT_TRUE(near(centre)) << values_text(v, 0.0);
            ++fans;
            continue;
        }
        std::vector<std::array<double, 3>> listed;
        for (double push : {0.5, 1.0, 1.5}) {
            std::array<double, 3> q;
            for (int k = 0; k < 3; ++k) q[k] = std::clamp(centre[k] + push * (centre[k] - 0.5), 0.01, 0.99);
            listed.push_back(q);
        }
        listed.push_back(centre);
        const bool first_ones = std::any_of(listed.begin(), listed.end(), near);
        listed.push_back(mean(component));
        for (int n : {7, 15})
            for (int i = 0; i < n * n * n; ++i)
                listed.push_back({(i % n + 0.5) / n, ((i / n) % n + 0.5) / n, (i / (n * n) + 0.5) / n});
        EXPECT_TRUE(std::any_of(listed.begin(), listed.end(), near)) << values_text(v, 0.0);
        preferred += first_ones;
        ++tubes;
    }
    EXPECT_EQ(fans, 2000);
    EXPECT_EQ(tubes, 500);
    EXPECT_GT(preferred, tubes * 9 / 10);
    std::printf("[ mc33     ] interior vertex of %d tubes: %d at a preferred position\n", tubes, preferred);
}

TEST(Mc33, TubesFollowTheFunction) {
    // Among its candidate triangulations whose triangles keep apart, a tunnel's tube is one whose triangles
    // face along the function's descent: few tubes keep much area facing against the gradient.
    std::mt19937_64 rng(17);
    std::uniform_real_distribution<double> u(-1.0, 1.0);
    int cubes = 0, folded = 0;
    for (int trial = 0; trial < 20000000 && cubes < 2000; ++trial) {
        double v[8];
        for (double& x : v) x = u(rng);
        if (!has_tunnel(v, 0.0)) continue;
        const unsigned mask = mask_of(v, 0.0);
        const CubeTriangulation& t = mc33_triangulation(v, 0.0, mask);
        std::array<std::array<double, 3>, 12> points{};
        for (int e = 0; e < 12; ++e) {
            const int a = edge_lower_corner(e), b = edge_upper_corner(e);
            points[e] = corner_position(a);
            if ((v[a] >= 0) != (v[b] >= 0)) points[e][edge_axis(e)] += (0 - v[a]) / (v[b] - v[a]);
        }
        const auto centre = mc33_interior_vertex(t, points);
        double against = 0, total = 0;
        for (int n = 0; n < t.triangle_count; ++n) {
            std::array<double, 3> q[3];
            for (int i = 0; i < 3; ++i)
                q[i] = t.vertices[3 * n + i] == interior_vertex ? centre : points[t.vertices[3 * n + i]];
            const double ux = q[1][0] - q[0][0], uy = q[1][1] - q[0][1], uz = q[1][2] - q[0][2];
            const double wx = q[2][0] - q[0][0], wy = q[2][1] - q[0][1], wz = q[2][2] - q[0][2];
            const double nx = uy * wz - uz * wy, ny = uz * wx - ux * wz, nz = ux * wy - uy * wx;
            const double x = (q[0][0] + q[1][0] + q[2][0]) / 3, y = (q[0][1] + q[1][1] + q[2][1]) / 3,
                         z = (q[0][2] + q[1][2] + q[2][2]) / 3, h = 1e-6;
            const double gx = (trilinear(v, x + h, y, z) - trilinear(v, x - h, y, z)) / (2 * h);
            const double gy = (trilinear(v, x, y + h, z) - trilinear(v, x, y - h, z)) / (2 * h);
            const double gz = (trilinear(v, x, y, z + h) - trilinear(v, x, y, z - h)) / (2 * h);
            const double area = std::sqrt(nx * nx + ny * ny + nz * nz);
            total += area;
            if (nx * gx + ny * gy + nz * gz > 0) against += area;
        }
        ++cubes;
        folded += against > 0.1 * total;
    }
    EXPECT_EQ(cubes, 2000);
    // Any fixed choice per configuration leaves about 60% of these tubes folded this much.
    EXPECT_LT(folded, cubes / 10);
    std::printf(
        "[ mc33     ] %d of %d tunnel cubes have over 10%% of their area facing against the gradient\n",
        folded, cubes);
}

TEST(Mc33, CubeTrianglesDoNotCross) {
    // Every mask that is more than a lookup in the classic table, corner magnitudes spread over scales (a
    // few near iso) and iso moved around: no two triangles of a cube meet other than in their common
    // vertices and edge, edge vertices where the extraction puts them and the interior vertex where
    // mc33_interior_vertex does.
    std::mt19937_64 rng(404);
    std::uniform_real_distribution<double> unit(0.0, 1.0);
    long cubes = 0, tunnels = 0, interior = 0;
    int failures = 0;
    for (unsigned mask = 0; mask < 256; ++mask) {
        bool ambiguous = false;
        for (int f = 0; f < face_count; ++f) ambiguous |= face_is_ambiguous(mask, f);
        if (!ambiguous && build_loops(mask, 0).size() <= 1) continue;
        for (int trial = 0; trial < 1500; ++trial) {
            const double iso = trial % 4 == 0 ? 0.0 : unit(rng) - 0.5;
            const double p = 0.3 + 2.5 * unit(rng);
            double v[8];
            for (int c = 0; c < 8; ++c) {
                const double m = trial % 5 == 0 && c == trial % 8 ? 1e-4 * (0.1 + unit(rng))
                                                                  : 0.01 + std::pow(unit(rng), p);
                v[c] = (mask >> c) & 1u ? iso + m : iso - m;
            }
            ++cubes;
            tunnels += has_tunnel(v, iso);
            interior += mc33_triangulation(v, iso, mask).uses_interior_vertex;
            const int n = crossing_pairs(v, iso);
            if (n && ++failures <= 5)
                ADD_FAILURE() << n << " crossing pairs, mask " << mask << ", " << values_text(v, iso);
        }
    }
    EXPECT_EQ(failures, 0);
    EXPECT_GT(tunnels, 2000);
    EXPECT_GT(interior, 40000);
    std::printf(
        "[ mc33     ] %ld cubes (%ld tunnels, %ld with the interior vertex): %d with crossing triangles\n",
        cubes, tunnels, interior, failures);
}

TEST(Mc33, TunnelTrianglesDoNotCross) {
    // A thousand cubes of each kind of tunnel (cases 4.1.2, 6.1.2, 7.4.2, 10.1.2, 12.1.2, 13.5.2), in every
    // configuration the sample reaches: random corner values at an iso where they have a tunnel, and for
    // the rare 13.5.2 random magnitudes with the signs of case 13.
    std::mt19937_64 rng(505);
    std::uniform_real_distribution<double> u(-1.0, 1.0), unit(0.0, 1.0);
    std::normal_distribution<double> normal(0.0, 1.0);
    std::map<std::string, int> kinds;
    std::set<std::tuple<unsigned, unsigned, std::array<int, 4>>> configurations;
    int failures = 0, wanted = 1000;
    auto done = [&] {
        return kinds.size() == 6 &&
               std::all_of(kinds.begin(), kinds.end(), [&](const auto& k) { return k.second >= wanted; });
    };
    for (long trial = 0; !done(); ++trial) {
        ASSERT_LT(trial, 10000000);
        double v[8];
        double iso = 0.0;
        if (trial % 2 == 0) {
            for (double& x : v) x = trial % 4 == 0 ? u(rng) : normal(rng) * std::exp(normal(rng));
            const auto found = tunnel_iso(v, rng);
            if (!found) continue;
            iso = *found;
        } else {
            const unsigned mask = trial % 4 == 1 ? 0x69 : 0x96;
            const double p = 0.3 + 2.5 * unit(rng);
            for (int c = 0; c < 8; ++c) v[c] = ((mask >> c) & 1u ? 1 : -1) * (0.01 + std::pow(unit(rng), p));
            if (!has_tunnel(v, iso)) continue;
        }
        const unsigned mask = mask_of(v, iso);
        const Mc33Case c = mc33_case(v, iso, mask);
        const std::vector<Loop> loops = build_loops(mask, c.join_mask);
        // The kind: the tube's loop sizes, and a loop beside it.
        std::vector<int> tube, other;
        for (int i = 0; i < c.loop_count; ++i) {
            int same = 0;
            for (int j = 0; j < c.loop_count; ++j) same += c.loop_component[j] == c.loop_component[i];
            (same == 2 ? tube : other).push_back(int(loops[i].size()));
        }
        ASSERT_EQ(tube.size(), 2u);
        std::sort(tube.begin(), tube.end());
        std::string kind = "tube " + std::to_string(tube[0]) + "-" + std::to_string(tube[1]);
        for (int n : other) kind += " + disk " + std::to_string(n);
        if (kinds[kind] >= wanted) continue;
        ++kinds[kind];
        configurations.insert({mask, c.join_mask, c.loop_component});
        const int n = crossing_pairs(v, iso);
        if (n && ++failures <= 5)
            ADD_FAILURE() << n << " crossing pairs, " << kind << ", " << values_text(v, iso);
        const PieceReport r = check_piece(v, iso);
        EXPECT_EQ(r.error, "") << values_text(v, iso);
        EXPECT_EQ(r.tubes, 1);
    }
    EXPECT_EQ(failures, 0);
    EXPECT_GT(configurations.size(), 140u);
    std::string list;
    for (const auto& [kind, count] : kinds) list += " [" + kind + "]";
    std::printf("[ mc33     ] %d cubes of each of%s; %zu configurations; %d with crossing triangles\n",
                wanted, list.c_str(), configurations.size(), failures);
}

TEST(Mc33, FlatTunnelsTakeATubeWithAFaceChord) {
    // Case 10.1.2 with both ambiguous faces joined, flattened so that none of its tubes without a chord in
    // a face keeps its triangles apart, wherever the interior vertex goes: the reserve tubes with a chord.
    const struct {
        double iso, v[8];
    } cubes[] = {{0.5170788318475098,
                  {0.95117516859782003, 0.34203728610068307, 0.40562225410078945, 0.95097818624968933,
                   0.60144989851970854, -0.74690697761432745, 0.51225071962180024, 0.60141159883472928}},
                 {-0.023398260874693433,
                  {0.21109298547438726, -0.64397038030407616, -0.060256932924116713, 0.20983557104178141,
                   0.18056382136290039, -0.042684698305760937, -0.45108642328916981, 0.18139927677181178}}};
    for (const auto& c : cubes) {
        ASSERT_EQ(mask_of(c.v, c.iso), 0x99u);
        ASSERT_TRUE(has_tunnel(c.v, c.iso));
        const PieceReport r = check_piece(c.v, c.iso);
        EXPECT_EQ(r.error, "");
        EXPECT_EQ(r.tubes, 1);
        EXPECT_GE(r.face_chords, 1);
        EXPECT_EQ(crossing_pairs(c.v, c.iso), 0) << values_text(c.v, c.iso);
    }
}

TEST(Mc33, GridCubesDoNotCross) {
    // 4 x 4 x 4 grids of random values, as in GridsAreClosedManifoldsAcrossCubes: each cube's triangles
    // keep apart.
    std::mt19937_64 rng(37);
    std::uniform_real_distribution<double> u(-1.0, 1.0), mag(0.02, 1.0);
    const std::array<int, 3> d{4, 4, 4};
    long cubes = 0, tunnels = 0;
    int failures = 0;
    for (int trial = 0; trial < 3000; ++trial) {
        std::vector<double> grid(64);
        for (int i = 0; i < 64; ++i) {
            const int parity = (i % 4 + (i / 4) % 4 + i / 16) % 2;
            grid[i] = trial % 3 == 0   ? u(rng)
                      : trial % 3 == 1 ? (parity ? 1 : -1) * mag(rng)
                                       : (parity ? 0.6 : -0.6) * mag(rng) + 0.4 * u(rng);
        }
        const double iso = trial % 5 == 0 ? 0.1 * u(rng) : 0.0;
        for (int z = 0; z < 3; ++z)
            for (int y = 0; y < 3; ++y)
                for (int x = 0; x < 3; ++x) {
                    double v[8];
                    cube_values(grid, d, {x, y, z}, v);
                    bool near = false;
                    for (double value : v) near |= std::abs(value - iso) < 1e-9;
                    if (near) continue;
                    ++cubes;
                    tunnels += has_tunnel(v, iso);
                    const int n = crossing_pairs(v, iso);
                    if (n && ++failures <= 5)
                        ADD_FAILURE()
                            << n << " crossing pairs, trial " << trial << ", " << values_text(v, iso);
                }
    }
    EXPECT_EQ(failures, 0);
    EXPECT_GT(tunnels, 500);
    std::printf("[ mc33     ] %ld grid cubes (%ld tunnels): %d with crossing triangles\n", cubes, tunnels,
                failures);
}

TEST(Mc33, NonFiniteValuesStillCloseTheCube) {
    const double nan = std::numeric_limits<double>::quiet_NaN(),
                 inf = std::numeric_limits<double>::infinity();
    std::mt19937_64 rng(8);
    std::uniform_real_distribution<double> u(-1.0, 1.0);
    for (int trial = 0; trial < 5000; ++trial) {
        double v[8];
        for (double& x : v) {
            const int pick = int(rng() % 10);
            x = pick == 0 ? nan : pick == 1 ? inf : pick == 2 ? -inf : u(rng);
        }
        const PieceReport r = check_piece(v, 0.0);
        EXPECT_EQ(r.error, "") << "trial " << trial;
    }
}

TEST(Mc33, ConcurrentCallersAgree) {
    // Configurations are triangulated at first use; threads racing for one must all get the same result.
    std::mt19937_64 rng(23);
    std::uniform_real_distribution<double> u(-1.0, 1.0);
    std::vector<std::array<double, 8>> cubes(20000);
    for (auto& c : cubes)
        for (double& x : c) x = u(rng);
    const int thread_count = 4;
    std::vector<std::vector<const CubeTriangulation*>> results(thread_count);
    std::vector<std::thread> threads;
    for (int k = 0; k < thread_count; ++k)
        threads.emplace_back([&, k] {
            for (const auto& c : cubes)
                results[k].push_back(&mc33_triangulation(c.data(), 0.0, mask_of(c.data(), 0.0)));
        });
    for (auto& t : threads) t.join();
    for (int k = 1; k < thread_count; ++k) EXPECT_EQ(results[k], results[0]);
}
