#include "mc33.hpp"

#include <algorithm>
#include <atomic>
#include <bit>
#include <cmath>
#include <cstdint>
#include <limits>
#include <memory>
#include <stdexcept>
#include <vector>

#include "cube_geometry.hpp"
#include "cube_loops.hpp"

namespace warpcubes::cube {
namespace {

// A cube has at most 4 loops (each has at least 3 of the 12 edges).
constexpr int max_loops = 4;

using Vec3 = std::array<double, 3>;

// ---------------------------------------------------------------------------------------------------------
// Face decisions.

/// The asymptotic decider on one face, values in face_corners_uv order: (0,0) a, (1,0) b, (0,1) c, (1,1) d.
/// True when the bilinear saddle value (ad - bc) / (a + d - b - c) is >= iso.
bool saddle_at_least_iso(double a, double b, double c, double d, double iso) {
    const double num = a * d - b * c;
    const double den = a + d - b - c;
    if (den > 0) return num >= iso * den;
    if (den < 0) return num <= iso * den;
    return false; // no saddle (or NaN): keep the inside corners apart, as the classic table does
}

unsigned faces_ambiguous(unsigned mask) {
    unsigned faces = 0;
    for (int f = 0; f < face_count; ++f) faces |= unsigned(face_is_ambiguous(mask, f)) << f;
    return faces;
}

unsigned join_mask_for(const double values[8], double iso, unsigned ambiguous) {
    unsigned join = 0;
    for (int f = 0; f < face_count; ++f) {
        if (!((ambiguous >> f) & 1u)) continue;
        const auto c = face_corners_uv(f);
        join |= unsigned(saddle_at_least_iso(values[c[0]], values[c[1]], values[c[2]], values[c[3]], iso))
                << f;
    }
    return join;
}

// ---------------------------------------------------------------------------------------------------------
// Interior connectivity, by sweeping slices z = t.
//
// Vertical edge k (0-3) joins corner k (z = 0) to corner k + 4 (z = 1); k = x + 2y. On it the trilinear
// function minus iso is g_k(t) = (1 - t) a_k + t b_k. Every component of a slice's inside (outside) region
// contains a slice corner, i.e. a point of a vertical edge, so the 3D components are unions of the edges'
// inside (outside) intervals: two edges are in one component exactly when, at some t, both are inside
// (outside) and their points lie in one component of the slice. Adjacent slice corners share a slice edge,
// on which the function is linear: they are connected when both are inside. Diagonal ones, with the other
// two corners on the other side, are connected when the slice's saddle is on their side, i.e. the sign of
// q(t) = g_k g_l - g_m g_n, a quadratic in t, checked at its extremes over the t range of that sign pattern.

struct Interval {
    double lo = 1, hi = 0; // empty unless lo <= hi
};

Interval inside_interval(double a, double b) {
    if (a >= 0 && b >= 0) return {0, 1};
    if (a >= 0 && b < 0) return {0, a / (a - b)};
    if (a < 0 && b >= 0) return {a / (a - b), 1};
    return {};
}

Interval outside_interval(double a, double b) {
    if (a < 0 && b < 0) return {0, 1};
    if (a < 0 && b >= 0) return {0, a / (a - b)};
    if (a >= 0 && b < 0) return {a / (a - b), 1};
    return {};
}

struct UnionFind4 {
    int parent[4] = {0, 1, 2, 3};
    int find(int x) const {
        while (parent[x] != x) x = parent[x];
        return x;
    }
    void unite(int x, int y) {
        x = find(x);
        y = find(y);
        if (x != y) parent[std::max(x, y)] = std::min(x, y);
    }
};

struct Sweep {
    double a[4], b[4];
    Interval in[4], out[4];

    Sweep(const double values[8], double iso) {
        for (int k = 0; k < 4; ++k) {
            a[k] = values[k] - iso;
            b[k] = values[k + 4] - iso;
            in[k] = inside_interval(a[k], b[k]);
            out[k] = outside_interval(a[k], b[k]);
        }
    }

    double g(int k, double t) const { return (1 - t) * a[k] + t * b[k]; }

    /// The extreme (largest when `want_max`, else smallest) of g_k g_l - g_m g_n over [lo, hi].
    double extreme(int k, int l, int m, int n, double lo, double hi, bool want_max) const {
        auto q = [&](double t) { return g(k, t) * g(l, t) - g(m, t) * g(n, t); };
        double best = want_max ? std::max(q(lo), q(hi)) : std::min(q(lo), q(hi));
        const double sk = b[k] - a[k], sl = b[l] - a[l], sm = b[m] - a[m], sn = b[n] - a[n];
        const double quad = sk * sl - sm * sn;
        const double lin = a[k] * sl + a[l] * sk - a[m] * sn - a[n] * sm;
        // An interior extreme of the wanted kind: a maximum when the parabola opens downward.
        if (want_max ? quad < 0 : quad > 0) {
            const double t = -lin / (2 * quad);
            if (t > lo && t < hi) best = want_max ? std::max(best, q(t)) : std::min(best, q(t));
        }
        return best;
    }

    void components(UnionFind4& inside, UnionFind4& outside) const {
        static constexpr int adjacent[4][2] = {{0, 1}, {2, 3}, {0, 2}, {1, 3}};
        for (const auto& p : adjacent) {
            const int k = p[0], l = p[1];
            if (std::max(in[k].lo, in[l].lo) <= std::min(in[k].hi, in[l].hi)) inside.unite(k, l);
            if (std::max(out[k].lo, out[l].lo) < std::min(out[k].hi, out[l].hi)) outside.unite(k, l);
        }
        static constexpr int diagonal[2][4] = {{0, 3, 1, 2}, {1, 2, 0, 3}};
        for (const auto& d : diagonal) {
            const int k = d[0], l = d[1], m = d[2], n = d[3];
            // k, l inside with m, n outside: inside joined where the saddle value >= iso, i.e. q >= 0.
            double lo = std::max({in[k].lo, in[l].lo, out[m].lo, out[n].lo});
            double hi = std::min({in[k].hi, in[l].hi, out[m].hi, out[n].hi});
            if (lo <= hi && extreme(k, l, m, n, lo, hi, true) >= 0) inside.unite(k, l);
            // k, l outside with m, n inside: outside joined where the saddle value < iso.
            lo = std::max({out[k].lo, out[l].lo, in[m].lo, in[n].lo});
            hi = std::min({out[k].hi, out[l].hi, in[m].hi, in[n].hi});
            if (lo <= hi && extreme(m, n, k, l, lo, hi, false) < 0) outside.unite(k, l);
        }
    }
};

bool all_finite(const double values[8], double iso) {
    if (!std::isfinite(iso)) return false;
    for (int c = 0; c < 8; ++c)
        if (!std::isfinite(values[c])) return false;
    return true;
}

// ---------------------------------------------------------------------------------------------------------
// Self-intersection of one cube's triangles.
//
// Two triangles of a cube may meet only in the vertices and the edge they share. Each pair is checked with
// a margin: apart means separated by more than `clearance` (cube units) along some axis of the separating
// axis theorem, so that rounding the positions (to float, in the mesh) rarely makes touching triangles
// of them. Triangles with no common vertex must be apart; triangles sharing one vertex must each be apart
// from the other's opposite edge (then they meet in the vertex only); triangles sharing an edge must not be
// folded onto each other (coplanar on the same side of the edge). Vertices closer than the clearance, or
// a triangle thinner than it, count as a crossing too.

constexpr double clearance = 1e-7;

Vec3 sub(const Vec3& a, const Vec3& b) {
    return {a[0] - b[0], a[1] - b[1], a[2] - b[2]};
}
Vec3 cross(const Vec3& a, const Vec3& b) {
    return {a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]};
}
double dot(const Vec3& a, const Vec3& b) {
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
}

/// A triangle with its points, normal (right-hand rule, not normalized) and bounding box.
struct Shape {
    std::int8_t v[3];
    Vec3 p[3];
    Vec3 normal;
    double length; // of the normal
    Vec3 lo, hi;
};

Shape make_shape(const std::int8_t* v, const Vec3* pos) {
    Shape s;
    for (int i = 0; i < 3; ++i) {
        s.v[i] = v[i];
        s.p[i] = pos[v[i]];
    }
    s.normal = cross(sub(s.p[1], s.p[0]), sub(s.p[2], s.p[0]));
    s.length = std::sqrt(dot(s.normal, s.normal));
    for (int k = 0; k < 3; ++k) {
        s.lo[k] = std::min({s.p[0][k], s.p[1][k], s.p[2][k]});
        s.hi[k] = std::max({s.p[0][k], s.p[1][k], s.p[2][k]});
    }
    return s;
}

/// True when the point sets p and q project onto `axis` as intervals more than the clearance apart.
bool separates(const Vec3& axis, const Vec3* p, int np, const Vec3* q, int nq) {
    const double length2 = dot(axis, axis);
    if (!(length2 > 1e-200)) return false; // no direction (parallel edges): another axis decides
    double p_lo = dot(axis, p[0]), p_hi = p_lo, q_lo = dot(axis, q[0]), q_hi = q_lo;
    for (int i = 1; i < np; ++i) {
        const double d = dot(axis, p[i]);
        p_lo = std::min(p_lo, d);
        p_hi = std::max(p_hi, d);
    }
    for (int i = 1; i < nq; ++i) {
        const double d = dot(axis, q[i]);
        q_lo = std::min(q_lo, d);
        q_hi = std::max(q_hi, d);
    }
    const double gap = std::max(q_lo - p_hi, p_lo - q_hi);
    return gap > 0 && gap * gap > clearance * clearance * length2;
}

/// True when the points q lie more than the clearance on one side of triangle s's plane.
bool beyond_plane(const Shape& s, const Vec3* q, int nq) {
    const double margin = clearance * s.length;
    int above = 0, below = 0;
    for (int i = 0; i < nq; ++i) {
        const double d = dot(s.normal, sub(q[i], s.p[0]));
        above += d > margin;
        below += d < -margin;
    }
    return above == nq || below == nq;
}

/// True when triangle s and the triangle (nq = 3) or segment (nq = 2) q are more than the clearance apart
/// along one of: the coordinate axes, the normals, the cross products of an edge of each, and the normals
/// within each triangle's plane of its edges (and of the segment, in s's plane). These include a
/// separating axis of any two disjoint ones. s's normal is left out when the caller has tried it
/// (beyond_plane).
bool apart(const Shape& s, const Vec3* q, int nq, bool normal_tried) {
    const Vec3* p = s.p;
    for (int k = 0; k < 3; ++k) {
        double q_lo = q[0][k], q_hi = q_lo;
        for (int i = 1; i < nq; ++i) {
            q_lo = std::min(q_lo, q[i][k]);
            q_hi = std::max(q_hi, q[i][k]);
        }
        if (s.hi[k] + clearance < q_lo || q_hi + clearance < s.lo[k]) return true;
    }
    if (!normal_tried && separates(s.normal, p, 3, q, nq)) return true;
    const Vec3 ep[3] = {sub(p[1], p[0]), sub(p[2], p[1]), sub(p[0], p[2])};
    const int nqe = nq == 3 ? 3 : 1;
    Vec3 eq[3];
    for (int j = 0; j < nqe; ++j) eq[j] = sub(q[(j + 1) % nq], q[j]);
    const Vec3 normal_q = nq == 3 ? cross(eq[0], eq[1]) : Vec3{0, 0, 0};
    if (nq == 3 && separates(normal_q, p, 3, q, nq)) return true;
    for (int i = 0; i < 3; ++i)
        for (int j = 0; j < nqe; ++j)
            if (separates(cross(ep[i], eq[j]), p, 3, q, nq)) return true;
    for (int i = 0; i < 3; ++i)
        if (separates(cross(s.normal, ep[i]), p, 3, q, nq)) return true;
    if (nq == 2) return separates(cross(s.normal, eq[0]), p, 3, q, nq);
    for (int j = 0; j < 3; ++j)
        if (separates(cross(normal_q, eq[j]), p, 3, q, nq)) return true;
    return false;
}

/// True when triangles a and b cross, overlap or come within the clearance of each other other than at
/// their common vertices and edge. Symmetric: the result does not depend on the order of a and b.
bool shapes_conflict(const Shape& a, const Shape& b) {
    const bool swap = std::lexicographical_compare(b.v, b.v + 3, a.v, a.v + 3);
    const Shape& s = swap ? b : a;
    const Shape& t = swap ? a : b;
    const unsigned in_both = ((1u << s.v[0]) | (1u << s.v[1]) | (1u << s.v[2])) &
                             ((1u << t.v[0]) | (1u << t.v[1]) | (1u << t.v[2]));
    int shared = 0, in_s[3] = {0, 0, 0}, in_t[3] = {0, 0, 0};
    for (int i = 0; i < 3; ++i)
        if ((in_both >> s.v[i]) & 1u) in_s[shared++] = i;
    if (shared == 3) return true;
    for (int i = 0, n = 0; i < 3; ++i)
        if ((in_both >> t.v[i]) & 1u) in_t[n++] = i;
    if (shared == 0) {
        for (int k = 0; k < 3; ++k)
            if (s.hi[k] + clearance < t.lo[k] || t.hi[k] + clearance < s.lo[k]) return false;
        if (beyond_plane(s, t.p, 3) || beyond_plane(t, s.p, 3)) return false;
        return !apart(s, t.p, 3, true);
    }
    if (shared == 1) {
        // They meet only in the common vertex when each one's opposite edge keeps away from the other.
        const int i = in_s[0], j = in_t[0];
        const Vec3 opposite_s[2] = {s.p[(i + 1) % 3], s.p[(i + 2) % 3]};
        const Vec3 opposite_t[2] = {t.p[(j + 1) % 3], t.p[(j + 2) % 3]};
        if (beyond_plane(s, opposite_t, 2) || beyond_plane(t, opposite_s, 2)) return false;
        return !apart(t, opposite_s, 2, true) || !apart(s, opposite_t, 2, true);
    }
    // A common edge ab: folded when the other triangle's third vertex lies (within the clearance) in this
    // one's plane, on the same side of ab.
    const Vec3& a0 = s.p[in_s[0]];
    const Vec3& b0 = s.p[in_s[1]];
    const Vec3& c = s.p[3 - in_s[0] - in_s[1]];
    const Vec3& d = t.p[3 - in_t[0] - in_t[1]];
    const Vec3 ab = sub(b0, a0), nc = cross(ab, sub(c, a0)), nd = cross(ab, sub(d, a0));
    if (dot(nc, nd) <= 0) return false; // c and d on opposite sides of ab (seen along ab)
    const double lc = std::sqrt(dot(nc, nc)), ld = std::sqrt(dot(nd, nd));
    return std::abs(dot(nc, sub(d, a0))) <= clearance * lc || std::abs(dot(nd, sub(c, a0))) <= clearance * ld;
}

/// True when the triangle is thinner than the clearance (its height over its longest edge).
bool thin(const Shape& s) {
    const double longest = std::max({dot(sub(s.p[1], s.p[0]), sub(s.p[1], s.p[0])),
                                     dot(sub(s.p[2], s.p[1]), sub(s.p[2], s.p[1])),
                                     dot(sub(s.p[0], s.p[2]), sub(s.p[0], s.p[2]))});
    return !(s.length * s.length > clearance * clearance * longest);
}

bool has_interior(const std::int8_t* t) {
    return t[0] == interior_vertex || t[1] == interior_vertex || t[2] == interior_vertex;
}

/// The conflict tests of one triangulation at given edge vertex positions, with the interior vertex at a
/// position it is given: where the interior vertex takes no part (edge vertices closer than the clearance,
/// thin triangles and pairs of triangles without it), and where it does (its distance to the edge vertices,
/// thin triangles and pairs with it). The triangles without it are built once for all positions.
class PieceCheck {
public:
    PieceCheck(const CubeTriangulation& t, const Vec3* pos) : v_(t.vertices), n_(t.triangle_count) {
        for (int k = 0; k < edge_count; ++k) pos_[k] = pos[k];
        pos_[interior_vertex] = {0.5, 0.5, 0.5};
        for (int k = 0; k < 3 * n_; ++k) present_ |= 1u << v_[k];
        for (int i = 0; i < n_; ++i) {
            interior_[i] = has_interior(v_ + 3 * i);
            if (!interior_[i]) shapes_[i] = make_shape(v_ + 3 * i, pos_);
        }
    }

    bool free_conflicts() const {
        for (int x = 0; x < edge_count; ++x)
            for (int y = x + 1; y < edge_count; ++y) {
                const Vec3 d = sub(pos_[x], pos_[y]);
                if (((present_ >> x) & 1u) && ((present_ >> y) & 1u) && !(dot(d, d) > clearance * clearance))
                    return true;
            }
        for (int i = 0; i < n_; ++i)
            if (!interior_[i] && thin(shapes_[i])) return true;
        for (int i = 0; i < n_; ++i)
            for (int j = i + 1; j < n_; ++j)
                if (!interior_[i] && !interior_[j] && shapes_conflict(shapes_[i], shapes_[j])) return true;
        return false;
    }

    /// The pair that conflicted last is tried first (the answer does not depend on the order).
    bool interior_conflicts(const Vec3& c) {
        if (!((present_ >> interior_vertex) & 1u)) return false;
        for (int x = 0; x < edge_count; ++x) {
            const Vec3 d = sub(pos_[x], c);
            if (((present_ >> x) & 1u) && !(dot(d, d) > clearance * clearance)) return true;
        }
        pos_[interior_vertex] = c;
        for (int i = 0; i < n_; ++i)
            if (interior_[i]) shapes_[i] = make_shape(v_ + 3 * i, pos_);
        if (last_i_ != last_j_ && shapes_conflict(shapes_[last_i_], shapes_[last_j_])) return true;
        for (int i = 0; i < n_; ++i)
            for (int j = i + 1; j < n_; ++j)
                if ((interior_[i] || interior_[j]) && shapes_conflict(shapes_[i], shapes_[j])) {
                    last_i_ = i;
                    last_j_ = j;
                    return true;
                }
        for (int i = 0; i < n_; ++i)
            if (interior_[i] && thin(shapes_[i])) return true;
        return false;
    }

private:
    const std::int8_t* v_;
    int n_;
    Vec3 pos_[13];
    unsigned present_ = 0;
    bool interior_[max_cube_triangles];
    Shape shapes_[max_cube_triangles];
    int last_i_ = 0, last_j_ = 0;
};

/// The centroid of the points of the edge vertices in `set` (bit e), summed in increasing edge order.
Vec3 centroid(unsigned set, const Vec3* pos) {
    Vec3 sum{0, 0, 0};
    int count = 0;
    for (int e = 0; e < edge_count; ++e) {
        if (!((set >> e) & 1u)) continue;
        for (int k = 0; k < 3; ++k) sum[k] += pos[e][k];
        ++count;
    }
    if (count == 0) return {0.5, 0.5, 0.5};
    return {sum[0] / count, sum[1] / count, sum[2] / count};
}

/// The interior vertex's surface component in a triangulation: the edge vertices sharing a triangle with it
/// (bit e), all edge vertices of its component, and whether the component is a tube (two loops: n + 2
/// triangles for n edge vertices) rather than a fan (one loop, n triangles).
struct InteriorNeighbourhood {
    unsigned link = 0, component = 0;
    bool tube = false;
    bool operator==(const InteriorNeighbourhood&) const = default;
};

InteriorNeighbourhood interior_neighbourhood(const CubeTriangulation& t) {
    InteriorNeighbourhood r;
    for (int n = 0; n < t.triangle_count; ++n)
        if (has_interior(t.vertices + 3 * n))
            for (int i = 0; i < 3; ++i) r.link |= 1u << t.vertices[3 * n + i];
    if (!r.link) return r;
    unsigned reached = r.link;
    int triangles = 0;
    for (bool grew = true; grew;) {
        grew = false;
        triangles = 0;
        for (int n = 0; n < t.triangle_count; ++n) {
            const std::int8_t* x = t.vertices + 3 * n;
            const unsigned tri = (1u << x[0]) | (1u << x[1]) | (1u << x[2]);
            if (!(tri & reached)) continue;
            ++triangles;
            if (tri & ~reached) {
                reached |= tri;
                grew = true;
            }
        }
    }
    r.link &= ~(1u << interior_vertex);
    r.component = reached & ~(1u << interior_vertex);
    r.tube = triangles > std::popcount(r.component);
    return r;
}

/// The positions the interior vertex may take, in order: first a few from its neighbours (`preferred`),
/// then the centroid of its component's edge vertices, then the points of a 7^3 and of a 15^3 lattice in
/// the cube, each nearest that centroid first. A fan's preferred position is the centroid of its loop. A
/// tube's wall bulges away from its tunnel, which runs through the cube, so a tube's are its neighbours'
/// centroid pushed away from the cube centre by 1/2, 1 and 3/2 of its offset from it (kept inside the
/// cube), then that centroid. The fine lattice is for the rare tubes so flat that only a thin sheet of
/// positions is free of conflicts.
class InteriorPositions {
public:
    static constexpr int coarse = 7, fine = 15;

    InteriorPositions(const InteriorNeighbourhood& near, const Vec3* pos)
        : centroid_(centroid(near.component, pos)) {
        const Vec3 c = centroid(near.link, pos);
        if (near.tube) {
            for (double push : {0.5, 1.0, 1.5}) {
                Vec3& p = preferred_[preferred_count_++];
                for (int k = 0; k < 3; ++k) p[k] = std::clamp(c[k] + push * (c[k] - 0.5), 0.01, 0.99);
            }
        }
        preferred_[preferred_count_++] = c;
    }

    /// The preferred positions are 0 to preferred() - 1; all of them, 0 to count() - 1.
    int preferred() const { return preferred_count_; }
    int count() const { return preferred_count_ + 1 + coarse * coarse * coarse + fine * fine * fine; }

    Vec3 at(int k) {
        if (k < preferred_count_) return preferred_[k];
        k -= preferred_count_ + 1;
        if (k < 0) return centroid_;
        if (k < coarse * coarse * coarse) return lattice(coarse, coarse_order_, k);
        return lattice(fine, fine_order_, k - coarse * coarse * coarse);
    }

private:
    /// The k-th point of the n^3 lattice (points at (i + 1/2) / n), nearest the centroid first.
    Vec3 lattice(int n, std::vector<std::int16_t>& order, int k) {
        auto point = [n](int m) -> Vec3 {
            return {(m % n + 0.5) / n, ((m / n) % n + 0.5) / n, (m / (n * n) + 0.5) / n};
        };
        if (order.empty()) {
            std::vector<double> distance(n * n * n);
            for (int m = 0; m < n * n * n; ++m) {
                const Vec3 d = sub(point(m), centroid_);
                distance[m] = dot(d, d);
                order.push_back(static_cast<std::int16_t>(m));
            }
            std::sort(order.begin(), order.end(), [&](int x, int y) {
                return distance[x] < distance[y] || (distance[x] == distance[y] && x < y);
            });
        }
        return point(order[k]);
    }

    Vec3 preferred_[4];
    int preferred_count_ = 0;
    Vec3 centroid_;
    std::vector<std::int16_t> coarse_order_, fine_order_;
};

/// Where mc33_interior_vertex puts the interior vertex: the first of its positions where the triangles
/// do not conflict, else (or when they conflict wherever it is) the first.
Vec3 place_interior(const CubeTriangulation& t, const InteriorNeighbourhood& near, const Vec3* point) {
    InteriorPositions positions(near, point);
    PieceCheck check(t, point);
    if (check.free_conflicts()) return positions.at(0); // no position of the interior vertex helps
    for (int k = 0; k < positions.count(); ++k) {
        const Vec3 c = positions.at(k);
        if (!check.interior_conflicts(c)) return c;
    }
    return positions.at(0);
}

// ---------------------------------------------------------------------------------------------------------
// Triangulating a group of loops.

Vec3 edge_midpoint(int edge) {
    Vec3 p = corner_position(edge_lower_corner(edge));
    p[edge_axis(edge)] = 0.5;
    return p;
}

double min_angle(const Vec3& a, const Vec3& b, const Vec3& c) {
    const Vec3 pts[3] = {a, b, c};
    double smallest = std::numeric_limits<double>::infinity();
    for (int i = 0; i < 3; ++i) {
        const Vec3& o = pts[i];
        const Vec3& p = pts[(i + 1) % 3];
        const Vec3& r = pts[(i + 2) % 3];
        const Vec3 u{p[0] - o[0], p[1] - o[1], p[2] - o[2]};
        const Vec3 v{r[0] - o[0], r[1] - o[1], r[2] - o[2]};
        const Vec3 w{u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0]};
        const double d = u[0] * v[0] + u[1] * v[1] + u[2] * v[2];
        smallest = std::min(smallest, std::atan2(std::sqrt(w[0] * w[0] + w[1] * w[1] + w[2] * w[2]), d));
    }
    return smallest;
}

/// A fan around the interior vertex; each loop segment a -> b becomes triangle (a, b, 12).
void fan(const Loop& loop, std::vector<int>& triangles) {
    const std::size_t n = loop.size();
    for (std::size_t i = 0; i < n; ++i)
        triangles.insert(triangles.end(), {loop[i], loop[(i + 1) % n], interior_vertex});
}

/// Smallest angles of triangles of edge midpoints, for the searches below.
struct MidpointAngles {
    double angle[12][12][12];
    MidpointAngles() {
        for (int a = 0; a < 12; ++a)
            for (int b = 0; b < 12; ++b)
                for (int c = 0; c < 12; ++c)
                    angle[a][b][c] = a == b || b == c || a == c
                                         ? 0.0
                                         : min_angle(edge_midpoint(a), edge_midpoint(b), edge_midpoint(c));
    }
};

/// True when `triangles` form one connected, consistently oriented surface without singular edges or
/// vertices whose boundary is exactly the segments of `loops`.
bool is_surface_with_boundary(const std::vector<int>& triangles, const std::vector<const Loop*>& loops) {
    int directed[13][13] = {};
    for (std::size_t t = 0; t < triangles.size(); t += 3)
        for (int i = 0; i < 3; ++i) {
            const int u = triangles[t + i], v = triangles[t + (i + 1) % 3];
            if (u == v || ++directed[u][v] > 1) return false;
        }
    bool segment[13][13] = {};
    for (const Loop* loop : loops)
        for (std::size_t i = 0; i < loop->size(); ++i)
            segment[(*loop)[i]][(*loop)[(i + 1) % loop->size()]] = true;
    for (int u = 0; u < 13; ++u) {
        for (int v = 0; v < 13; ++v) {
            if (directed[u][v] && !directed[v][u] && !segment[u][v]) return false; // an open edge
            if (segment[u][v] && (!directed[u][v] || directed[v][u]))
                return false; // a segment not on the rim
        }
    }
    // Connected.
    {
        int parent[13];
        for (int k = 0; k < 13; ++k) parent[k] = k;
        auto find = [&](int x) {
            while (parent[x] != x) x = parent[x];
            return x;
        };
        for (std::size_t t = 0; t < triangles.size(); t += 3)
            for (int i = 1; i < 3; ++i) parent[find(triangles[t + i])] = find(triangles[t]);
        for (std::size_t t = 0; t < triangles.size(); ++t)
            if (find(triangles[t]) != find(triangles[0])) return false;
    }
    // Each vertex's link (the edges opposite it) must be connected: a path, or a cycle for the interior
    // vertex.
    for (int v = 0; v < 13; ++v) {
        int parent[13];
        for (int k = 0; k < 13; ++k) parent[k] = k;
        auto find = [&](int x) {
            while (parent[x] != x) x = parent[x];
            return x;
        };
        int vertices = 0, pieces = 0;
        bool seen[13] = {};
        for (std::size_t t = 0; t < triangles.size(); t += 3)
            for (int i = 0; i < 3; ++i) {
                if (triangles[t + i] != v) continue;
                const int x = triangles[t + (i + 1) % 3], y = triangles[t + (i + 2) % 3];
                for (int w : {x, y})
                    if (!seen[w]) {
                        seen[w] = true;
                        ++vertices;
                        ++pieces;
                    }
                if (find(x) != find(y)) {
                    parent[find(x)] = find(y);
                    --pieces;
                }
            }
        if (vertices > 0 && pieces != 1) return false;
    }
    return true;
}

/// Whether a triangle edge may join edge vertices x and y (0-11) of a cube whose loop segments are
/// `segment` (either direction). Edges on no common face may always be joined, as may a segment's two
/// ends. A chord lying in a face (necessarily an ambiguous one, all four of its edges crossed) is allowed
/// only where the cube on the other side of that face can never use the same chord: the cube on the
/// face's lower side (faces 0, 2, 4) may use the chord joining the face's two u-parallel edges and the one
/// across the first corner (in face_corners_uv order) that no segment cuts off; the cube on the upper side
/// the chord joining the v-parallel edges and the one across the other corner no segment cuts off. Both
/// cubes see the same segments on the face, so they split its four chords between them.
bool face_chord_allowed(int x, int y, const bool segment[12][12]) {
    if (segment[x][y] || segment[y][x]) return true;
    for (int f = 0; f < face_count; ++f) {
        const auto c = face_corners_uv(f);
        const int u0 = edge_between(c[0], c[1]), u1 = edge_between(c[2], c[3]);
        const int v0 = edge_between(c[0], c[2]), v1 = edge_between(c[1], c[3]);
        const int around[4][2] = {{u0, v0}, {u0, v1}, {u1, v0}, {u1, v1}};
        auto on_face = [&](int e) { return e == u0 || e == u1 || e == v0 || e == v1; };
        if (!on_face(x) || !on_face(y)) continue;
        auto is_pair = [&](int p, int q) { return (x == p && y == q) || (x == q && y == p); };
        int uncut[2], uncut_count = 0;
        for (int k = 0; k < 4; ++k)
            if (!segment[around[k][0]][around[k][1]] && !segment[around[k][1]][around[k][0]] &&
                uncut_count < 2)
                uncut[uncut_count++] = k;
        if (uncut_count != 2) return false;
        const int mine = face_side(f) == 0 ? uncut[0] : uncut[1];
        return face_side(f) == 0 ? is_pair(u0, u1) || is_pair(around[mine][0], around[mine][1])
                                 : is_pair(v0, v1) || is_pair(around[mine][0], around[mine][1]);
    }
    return true;
}

/// Every tube between loops `a` and `b` with or without the interior vertex and with at most `max_chords`
/// chords in faces (as face_chord_allowed permits): built triangle by triangle from the boundary, always
/// extending the open edge with the fewest ways to go on, each way tried once, so each tube is found once.
/// Each comes with its smallest angle at edge midpoints (the interior vertex at both loops' centroid).
class TubeSearch {
public:
    using Found = std::vector<std::pair<double, std::vector<int>>>;

    TubeSearch(const MidpointAngles& angles, const Loop& a, const Loop& b, const bool segment_any[12][12],
               bool interior, int max_chords)
        : angles_(angles), boundary_{&a, &b}, max_chords_(max_chords) {
        for (int e : a) vertices_.push_back(e);
        for (int e : b) vertices_.push_back(e);
        triangle_target_ = static_cast<int>(vertices_.size()) + (interior ? 2 : 0); // F = n + 2 (interior)
        for (int v : vertices_)
            for (int k = 0; k < 3; ++k) centre_[k] += edge_midpoint(v)[k] / double(vertices_.size());
        if (interior) vertices_.push_back(interior_vertex);
        for (const Loop* loop : boundary_)
            for (std::size_t i = 0; i < loop->size(); ++i) {
                const int u = (*loop)[i], v = (*loop)[(i + 1) % loop->size()];
                segment_[u][v] = true;
                set_need(u, v, true);
            }
        for (int x : vertices_)
            for (int y : vertices_) {
                if (x == y) continue;
                if (x == interior_vertex || y == interior_vertex || !edges_share_face(x, y) ||
                    segment_any[x][y] || segment_any[y][x]) {
                    ok_[x][y] = true;
                } else if (max_chords > 0 && face_chord_allowed(x, y, segment_any)) {
                    ok_[x][y] = true;
                    chord_[x][y] = true;
                }
            }
    }

    void run(Found& found) {
        found_ = &found;
        search(0, std::numeric_limits<double>::infinity());
    }

private:
    static constexpr std::size_t max_found = 512;
    static constexpr long max_steps = 4000000;

    void set_need(int x, int y, bool on) {
        need_[x][y] = on;
        const int d = on ? 1 : -1;
        need_count_ += d;
        open_[x] += d;
        open_[y] += d;
    }

    /// A vertex whose triangles already close around it (no open edge left at it) takes no more.
    bool closed(int w) const { return touched_[w] > 0 && open_[w] == 0; }

    bool can_add(int x, int y) const {
        if (!ok_[x][y] || used_[x][y] || segment_[y][x]) return false;
        return !segment_[x][y] || need_[x][y];
    }

    double quality(int x, int y, int z) const {
        if (x != interior_vertex && y != interior_vertex && z != interior_vertex)
            return angles_.angle[x][y][z];
        auto point = [&](int v) { return v == interior_vertex ? centre_ : edge_midpoint(v); };
        return min_angle(point(x), point(y), point(z));
    }

    void search(int chords, double partial) {
        if (found_->size() >= max_found || ++steps_ > max_steps) return;
        if (need_count_ == 0) {
            if (static_cast<int>(triangles_.size()) / 3 == triangle_target_ &&
                is_surface_with_boundary(triangles_, boundary_))
                found_->push_back({partial, triangles_});
            return;
        }
        if (static_cast<int>(triangles_.size()) / 3 >= triangle_target_) return;
        // The open edge u -> v with the fewest triangles (u, v, w) that could cover it.
        int u = -1, v = -1, fewest = 1 << 30;
        for (int x : vertices_)
            for (int y : vertices_) {
                if (!need_[x][y]) continue;
                int options = 0;
                for (int w : vertices_)
                    if (w != x && w != y && !closed(w) && can_add(y, w) && can_add(w, x)) ++options;
                if (options < fewest) {
                    fewest = options;
                    u = x;
                    v = y;
                }
            }
        if (fewest == 0) return;
        // Best triangles first, so that the better tubes come first should the search stop early.
        std::array<std::pair<double, int>, 13> order;
        int options = 0;
        for (int w : vertices_)
            if (w != u && w != v && !closed(w) && can_add(v, w) && can_add(w, u) &&
                chords + chord_[v][w] + chord_[w][u] <= max_chords_)
                order[options++] = {-quality(u, v, w), w};
        std::stable_sort(order.begin(), order.begin() + options);
        for (int option = 0; option < options; ++option) {
            const int w = order[option].second;
            const int edges[3][2] = {{u, v}, {v, w}, {w, u}};
            bool opened[3] = {false, false, false};
            for (int k = 0; k < 3; ++k) {
                const int x = edges[k][0], y = edges[k][1];
                used_[x][y] = true;
                opened[k] = !need_[x][y];
                if (opened[k])
                    set_need(y, x, true);
                else
                    set_need(x, y, false);
            }
            for (int x : {u, v, w}) ++touched_[x];
            triangles_.insert(triangles_.end(), {u, v, w});
            search(chords + chord_[v][w] + chord_[w][u], std::min(partial, -order[option].first));
            triangles_.resize(triangles_.size() - 3);
            for (int x : {u, v, w}) --touched_[x];
            for (int k = 0; k < 3; ++k) {
                const int x = edges[k][0], y = edges[k][1];
                used_[x][y] = false;
                if (opened[k])
                    set_need(y, x, false);
                else
                    set_need(x, y, true);
            }
        }
    }

    const MidpointAngles& angles_;
    std::vector<const Loop*> boundary_;
    int max_chords_;
    std::vector<int> vertices_;
    int triangle_target_ = 0;
    Vec3 centre_{0, 0, 0};
    bool ok_[13][13] = {}, chord_[13][13] = {}, segment_[13][13] = {}, used_[13][13] = {}, need_[13][13] = {};
    int need_count_ = 0, open_[13] = {}, touched_[13] = {};
    long steps_ = 0;
    std::vector<int> triangles_;
    Found* found_ = nullptr;
};

/// The tubes between loops i and j of a cube, best (largest smallest midpoint angle) first: those without
/// face chords if there are any, else those with the fewest chords; with the interior vertex only when it
/// is `interior_free`. Empty if there is none. The `reserve` ones instead: those with up to two chords
/// that are not among the former, for the rare cubes where none of the former keeps its triangles apart.
std::vector<std::vector<int>> tubes(const MidpointAngles& angles, const std::vector<Loop>& loops, int i,
                                    int j, const bool segment[12][12], bool interior_free, bool reserve) {
    TubeSearch::Found found;
    if (!reserve) {
        for (int chords = 0; chords <= 2 && found.empty(); ++chords)
            for (int interior = 0; interior <= int(interior_free); ++interior)
                TubeSearch(angles, loops[i], loops[j], segment, interior == 1, chords).run(found);
    } else {
        const std::vector<std::vector<int>> first = tubes(angles, loops, i, j, segment, interior_free, false);
        if (first.empty()) return {};
        for (int interior = int(interior_free); interior >= 0; --interior)
            TubeSearch(angles, loops[i], loops[j], segment, interior == 1, 2).run(found);
        std::erase_if(found, [&](const auto& f) {
            return std::find(first.begin(), first.end(), f.second) != first.end();
        });
    }
    std::stable_sort(found.begin(), found.end(),
                     [](const auto& x, const auto& y) { return x.first > y.first; });
    // The best few hundred leave the geometric choice little to wish for, at a bounded cost.
    constexpr std::size_t kept = 256;
    std::vector<std::vector<int>> result;
    for (auto& f : found)
        if (result.size() < kept) result.push_back(std::move(f.second));
    return result;
}

/// Last resort for a loop nothing else covers (only for groupings a trilinear function does not produce):
/// a plain fan from its first vertex, ignoring the face constraint, so the surface still closes.
void fallback_disk(const Loop& loop, std::vector<int>& triangles) {
    for (std::size_t i = 1; i + 1 < loop.size(); ++i)
        triangles.insert(triangles.end(), {loop[0], loop[i], loop[i + 1]});
}

/// The triangulations of one cube configuration: the loops of (mask, join) grouped into surface
/// components. Several when a tube can be triangulated in several ways; mc33_triangulation picks among
/// them by the cube's geometry.
struct Slot {
    std::vector<CubeTriangulation> options;
    bool tube = false; // the options differ in a tube: choose_apart picks one
    // For choose_apart.
    unsigned vertices = 0; // edge vertices the options use (bit e)
    /// The distinct neighbourhoods of the interior vertex among the options, which place it, and per option
    /// the index of its own (-1 without the interior vertex).
    std::vector<InteriorNeighbourhood> neighbourhoods;
    std::vector<std::int16_t> option_neighbourhood;
    /// The options' triangles, each distinct one (with where the interior vertex is, if it has it) once.
    struct Instance {
        std::array<std::int8_t, 3> v;
        std::int16_t neighbourhood; // index into neighbourhoods when the triangle has the interior vertex
    };
    std::vector<Instance> instances;
    /// Per option the indices of all its triangles, in its order: first the ones every option has (which
    /// the score leaves out), then the tube's.
    std::vector<std::uint16_t> option_instances;
    std::vector<std::uint32_t> option_first; // option k: option_instances[option_first[k], option_first[k+1])
    std::uint32_t common_count = 0;
    /// Per option: its edge vertices (bit e) and its triangles that have the interior vertex (bit i).
    std::vector<unsigned> option_vertices, option_interior;
};

CubeTriangulation to_triangulation(const std::vector<int>& triangles) {
    CubeTriangulation t;
    t.triangle_count = static_cast<std::uint8_t>(triangles.size() / 3);
    for (std::size_t n = 0; n < triangles.size(); ++n) {
        t.vertices[n] = static_cast<std::int8_t>(triangles[n]);
        t.uses_interior_vertex |= triangles[n] == interior_vertex;
    }
    return t;
}

/// Triangulates the loops grouped by `component` (loop i is in group component[i]): two loops in a group
/// form a tube, a loop alone a disk. There is one interior vertex per cube. A disk that cannot do without
/// it takes it; else a tube may; else the longest disk of 7 or more vertices is a fan around it.
Slot triangulate_groups(const MidpointAngles& angles, const std::vector<Loop>& loops,
                        const std::array<std::int8_t, 4>& component, bool reserve) {
    const int count = static_cast<int>(loops.size());
    bool segment[12][12] = {};
    for (const Loop& loop : loops)
        for (std::size_t k = 0; k < loop.size(); ++k) segment[loop[k]][loop[(k + 1) % loop.size()]] = true;
    std::vector<std::vector<int>> groups;
    for (int i = 0; i < count; ++i) {
        if (std::find(component.begin(), component.begin() + i, component[i]) != component.begin() + i)
            continue;
        groups.emplace_back();
        for (int j = i; j < count; ++j)
            if (component[j] == component[i]) groups.back().push_back(j);
    }
    std::vector<int> scratch;
    auto triangulable = [&](int i) {
        scratch.clear();
        return triangulate_loop(loops[i], scratch);
    };
    // Disks that need the interior vertex (loops no constrained triangulation covers).
    int forced_fan = -1;
    for (const auto& g : groups)
        if (g.size() != 2)
            for (int i : g)
                if (forced_fan < 0 && !triangulable(i)) forced_fan = i;
    bool interior_used = forced_fan >= 0;
    std::vector<int> common;                   // triangles shared by every option
    std::vector<std::vector<int>> tube_choice; // the first tube's alternatives
    std::vector<int> tube_loops;
    std::vector<int> disks;
    for (const auto& g : groups) {
        if (g.size() == 2) {
            std::vector<std::vector<int>> found =
                tubes(angles, loops, g[0], g[1], segment, !interior_used, reserve && tube_choice.empty());
            if (found.empty() && reserve && tube_choice.empty()) return Slot{}; // no reserve
            if (!found.empty()) {
                if (tube_choice.empty()) {
                    tube_choice = std::move(found);
                    tube_loops = g;
                    for (const auto& t : tube_choice)
                        interior_used |= std::find(t.begin(), t.end(), interior_vertex) != t.end();
                } else {
                    common.insert(common.end(), found[0].begin(), found[0].end());
                }
                continue;
            }
        }
        // Three or more loops in one component do not occur for a trilinear function; should rounding ask
        // for it, each loop still closes as a disk.
        disks.insert(disks.end(), g.begin(), g.end());
    }
    int fan_loop = forced_fan;
    if (fan_loop < 0 && !interior_used)
        for (int i : disks)
            if (loops[i].size() >= 7 && (fan_loop < 0 || loops[i].size() > loops[fan_loop].size()))
                fan_loop = i;
    for (int i : disks) {
        if (i == fan_loop)
            fan(loops[i], common);
        else if (!triangulate_loop(loops[i], common))
            fallback_disk(loops[i], common);
    }
    Slot slot;
    slot.tube = !tube_choice.empty();
    if (reserve && !slot.tube) return slot; // no reserve
    if (tube_choice.empty()) tube_choice.emplace_back();
    for (const auto& t : tube_choice) {
        if (common.size() + t.size() > 3 * std::size_t(max_cube_triangles)) continue;
        std::vector<int> all = common;
        all.insert(all.end(), t.begin(), t.end());
        slot.options.push_back(to_triangulation(all));
        for (int e : all)
            if (e != interior_vertex) slot.vertices |= 1u << e;
        const InteriorNeighbourhood near = interior_neighbourhood(slot.options.back());
        auto& known = slot.neighbourhoods;
        int index = -1;
        if (near.link) {
            index = static_cast<int>(std::find(known.begin(), known.end(), near) - known.begin());
            if (index == static_cast<int>(known.size())) known.push_back(near);
        }
        slot.option_neighbourhood.push_back(static_cast<std::int16_t>(index));
        slot.option_first.push_back(static_cast<std::uint32_t>(slot.option_instances.size()));
        unsigned vertices = 0, with = 0;
        for (std::size_t n = 0; n < all.size(); ++n) {
            if (all[n] == interior_vertex)
                with |= 1u << (n / 3);
            else
                vertices |= 1u << all[n];
        }
        slot.option_vertices.push_back(vertices);
        slot.option_interior.push_back(with);
        for (std::size_t n = 0; n < all.size(); n += 3) {
            Slot::Instance tri{{std::int8_t(all[n]), std::int8_t(all[n + 1]), std::int8_t(all[n + 2])}, -1};
            if (has_interior(tri.v.data())) tri.neighbourhood = static_cast<std::int16_t>(index);
            auto same = [&](const Slot::Instance& x) {
                return x.v == tri.v && x.neighbourhood == tri.neighbourhood;
            };
            auto it = std::find_if(slot.instances.begin(), slot.instances.end(), same);
            if (it == slot.instances.end()) it = slot.instances.insert(it, tri);
            slot.option_instances.push_back(static_cast<std::uint16_t>(it - slot.instances.begin()));
        }
    }
    slot.option_first.push_back(static_cast<std::uint32_t>(slot.option_instances.size()));
    slot.common_count = static_cast<std::uint32_t>(common.size() / 3);
    for (std::uint32_t i = 0; i < slot.common_count; ++i) // the common triangles are the first instances
        if (slot.option_instances[i] != i) throw std::logic_error("mc33 table: repeated triangle");
    if (slot.options.empty()) throw std::logic_error("mc33 table: too many triangles in a cube");
    return slot;
}

/// How a triangle faces the trilinear function's descent: its area (twice, as the normal's length) and
/// the cosine between its normal and the negated gradient at its centroid (0 where either vanishes).
struct Facing {
    double area = 0, align = 0;
};

/// The trilinear function's gradient: each component is bilinear in the other two coordinates,
/// g_k = c[k][0] + c[k][1] u + c[k][2] w + c[k][3] u w with (u, w) those coordinates in increasing order.
class Gradient {
public:
    explicit Gradient(const double* v) {
        // Differences along each axis at the four edges parallel to it, in edge order (lower corners
        // stepping through the other two axes, the first fastest).
        for (int axis = 0; axis < 3; ++axis) {
            double d[4];
            for (int slot = 0; slot < 4; ++slot) {
                const int e = axis * 4 + slot;
                d[slot] = v[edge_upper_corner(e)] - v[edge_lower_corner(e)];
            }
            c_[axis][0] = d[0];
            c_[axis][1] = d[1] - d[0];
            c_[axis][2] = d[2] - d[0];
            c_[axis][3] = d[3] - d[2] - d[1] + d[0];
        }
    }

    Vec3 at(const Vec3& p) const {
        Vec3 g;
        for (int axis = 0; axis < 3; ++axis) {
            const double u = p[axis == 0 ? 1 : 0], w = p[axis == 2 ? 1 : 2];
            g[axis] = c_[axis][0] + c_[axis][1] * u + c_[axis][2] * w + c_[axis][3] * u * w;
        }
        return g;
    }

private:
    double c_[3][4];
};

Facing facing(const Vec3& a, const Vec3& b, const Vec3& c, const Gradient& gradient) {
    const Vec3 normal = cross(sub(b, a), sub(c, a));
    const Vec3 g =
        gradient.at({(a[0] + b[0] + c[0]) / 3, (a[1] + b[1] + c[1]) / 3, (a[2] + b[2] + c[2]) / 3});
    Facing f;
    const double n2 = dot(normal, normal), g2 = dot(g, g);
    f.area = std::sqrt(n2);
    f.align = n2 > 0 && g2 > 0 ? -dot(normal, g) / std::sqrt(n2 * g2) : 0.0; // normals point downhill
    return f;
}

/// The score of a tube (lower is better): the share of its area facing against the gradient, less a
/// little of its worst alignment.
class Score {
public:
    void add(const Facing& f) {
        total_ += f.area;
        if (f.align < 0) against_ += f.area;
        worst_ = std::min(worst_, f.align);
    }
    double value() const { return (total_ > 0 ? against_ / total_ : 0.0) - 1e-3 * worst_; }

private:
    double against_ = 0, total_ = 0, worst_ = 1;
};

/// The position of edge e's vertex, as the extraction computes it (values finite, the edge crossed).
Vec3 edge_point(const double values[8], double iso, int e) {
    const int lo = edge_lower_corner(e), hi = edge_upper_corner(e);
    Vec3 p = corner_position(lo);
    p[edge_axis(e)] += (iso - values[lo]) / (values[hi] - values[lo]);
    return p;
}

/// A hash table from keys to ints that empties at once (entries carry the generation that wrote them), for
/// choose() to remember shapes and pair results within one call. One per thread.
class Memo {
public:
    void clear() {
        if (++generation_ == 0) {
            std::fill(stamp_.begin(), stamp_.end(), 0u);
            generation_ = 1;
        }
        size_ = 0;
    }

    /// The value stored for `key`, or nullptr; `insert` adds it (value -1) unless the table is half full.
    std::int32_t* find(std::uint64_t key, bool insert) {
        std::size_t i = static_cast<std::size_t>((key * 0x9E3779B97F4A7C15ull) >> (64 - bits));
        for (;; i = (i + 1) & (capacity - 1)) {
            if (stamp_[i] != generation_) break;
            if (key_[i] == key) return &value_[i];
        }
        if (!insert || 2 * size_ >= capacity) return nullptr;
        ++size_;
        stamp_[i] = generation_;
        key_[i] = key;
        value_[i] = -1;
        return &value_[i];
    }

private:
    static constexpr int bits = 14;
    static constexpr std::size_t capacity = std::size_t(1) << bits;
    std::vector<std::uint64_t> key_ = std::vector<std::uint64_t>(capacity);
    std::vector<std::uint32_t> stamp_ = std::vector<std::uint32_t>(capacity);
    std::vector<std::int32_t> value_ = std::vector<std::int32_t>(capacity);
    std::uint32_t generation_ = 0;
    std::size_t size_ = 0;
};

/// The conflict tests of choose(), for the options of one slot at the positions of one cube: the answers
/// of PieceCheck (the same tests on the same shapes), with each triangle's shape built and each pair of
/// triangles tested once however many options share them.
class Evaluator {
public:
    Evaluator(const Slot& slot, const Vec3* point, std::vector<InteriorPositions>& positions)
        : slot_(slot), point_(point), positions_(positions), s_(scratch()),
          last_(slot.options.size(), {0, 0}) {
        s_.memo.clear();
        const std::size_t cells = slot.instances.size() * columns;
        if (s_.shapes.size() < cells) {
            s_.shapes.resize(cells);
            s_.stamps.resize(cells, 0u);
        }
        new_stamp();
        for (int x = 0; x < edge_count; ++x) {
            close_[x] = 0;
            if (!((slot.vertices >> x) & 1u)) continue;
            for (int y = 0; y < edge_count; ++y) {
                const Vec3 d = sub(point[x], point[y]);
                if (y != x && ((slot.vertices >> y) & 1u) && !(dot(d, d) > clearance * clearance))
                    close_[x] |= 1u << y;
            }
        }
    }

    /// PieceCheck(option k, the points).free_conflicts().
    bool free_conflicts(int k) {
        const unsigned present = slot_.option_vertices[k], with = slot_.option_interior[k];
        for (int x = 0; x < edge_count; ++x)
            if (((present >> x) & 1u) && (close_[x] & present)) return true;
        const std::uint16_t* ids = slot_.option_instances.data() + slot_.option_first[k];
        const int n = static_cast<int>(slot_.option_first[k + 1] - slot_.option_first[k]);
        for (int i = 0; i < n; ++i)
            for (int j = i + 1; j < n; ++j)
                if (!(((with >> i) | (with >> j)) & 1u) && pair(ids[i], ids[j], -1)) return true;
        for (int i = 0; i < n; ++i)
            if (!((with >> i) & 1u) && thin(shape(ids[i], -1))) return true;
        return false;
    }

    /// PieceCheck(option k, the points).interior_conflicts(its position `at`). The pair of triangles that
    /// conflicted last time is tried first (the answer does not depend on the order).
    bool interior_conflicts(int k, int at) {
        const int near = slot_.option_neighbourhood[k];
        if (near < 0) return false;
        const Vec3 c = positions_[near].at(at);
        const unsigned present = slot_.option_vertices[k], with = slot_.option_interior[k];
        for (int x = 0; x < edge_count; ++x) {
            const Vec3 d = sub(point_[x], c);
            if (((present >> x) & 1u) && !(dot(d, d) > clearance * clearance)) return true;
        }
        const std::uint16_t* ids = slot_.option_instances.data() + slot_.option_first[k];
        const int n = static_cast<int>(slot_.option_first[k + 1] - slot_.option_first[k]);
        auto& [li, lj] = last_[k];
        if (li != lj && pair(ids[li], ids[lj], at)) return true;
        for (int i = 0; i < n; ++i)
            for (int j = i + 1; j < n; ++j)
                if ((((with >> i) | (with >> j)) & 1u) && pair(ids[i], ids[j], at)) {
                    li = static_cast<std::uint8_t>(i);
                    lj = static_cast<std::uint8_t>(j);
                    return true;
                }
        for (int i = 0; i < n; ++i)
            if (((with >> i) & 1u) && thin(shape(ids[i], at))) return true;
        return false;
    }

    /// Forgets the shapes and pairs with the interior vertex at the positions tried so far.
    void forget() {
        s_.memo.clear();
        new_stamp();
    }

private:
    /// The shape of an instance, with the interior vertex (if it has it) at its position `at`. Kept per
    /// instance for no position and for each of the preferred ones; for the others (tried one at a time,
    /// forget() in between) in one more place.
    const Shape& shape(int instance, int at) {
        const Slot::Instance& x = slot_.instances[instance];
        const int column = x.neighbourhood < 0 ? 0 : std::min(at + 1, columns - 1);
        const std::size_t cell = static_cast<std::size_t>(instance) * columns + column;
        if (s_.stamps[cell] == s_.stamp) return s_.shapes[cell];
        Vec3 pos[13];
        for (int v : x.v) pos[v] = point_[v];
        if (x.neighbourhood >= 0) pos[interior_vertex] = positions_[x.neighbourhood].at(std::max(at, 0));
        s_.shapes[cell] = make_shape(x.v.data(), pos);
        s_.stamps[cell] = s_.stamp;
        return s_.shapes[cell];
    }

    /// Whether instances a and b conflict, the interior vertex at position `at` (-1: neither has it).
    bool pair(int a, int b, int at) {
        const std::uint64_t key =
            std::uint64_t(std::min(a, b)) | std::uint64_t(std::max(a, b)) << 16 | std::uint64_t(at + 1) << 32;
        std::int32_t* cell = s_.memo.find(key, true);
        if (cell && *cell >= 0) return *cell == 1;
        const bool result = shapes_conflict(shape(a, at), shape(b, at));
        if (cell) *cell = result;
        return result;
    }

    void new_stamp() {
        if (++s_.stamp == 0) {
            std::fill(s_.stamps.begin(), s_.stamps.end(), 0u);
            s_.stamp = 1;
        }
    }

    /// Per thread, reused from call to call: the pair results, and the shapes of the instances (valid
    /// where their stamp is the current one).
    struct Scratch {
        Memo memo;
        std::vector<Shape> shapes;
        std::vector<std::uint32_t> stamps;
        std::uint32_t stamp = 0;
    };
    static Scratch& scratch() {
        thread_local Scratch s;
        return s;
    }

    static constexpr int columns = 6; // no position, 4 preferred ones, one more
    const Slot& slot_;
    const Vec3* point_;
    std::vector<InteriorPositions>& positions_;
    Scratch& s_;
    unsigned close_[12];
    std::vector<std::array<std::uint8_t, 2>> last_; // per option: the pair that conflicted last
};

/// The score of option k's tube with the interior vertex at point[12]; `facings` holds those of its
/// triangles without it.
double option_score(const Slot& slot, int k, const Vec3* point, const std::vector<Facing>& facings,
                    const Gradient& gradient) {
    Score s;
    for (std::uint32_t i = slot.option_first[k] + slot.common_count; i < slot.option_first[k + 1]; ++i) {
        const Slot::Instance& x = slot.instances[slot.option_instances[i]];
        s.add(x.neighbourhood < 0 ? facings[slot.option_instances[i]]
                                  : facing(point[x.v[0]], point[x.v[1]], point[x.v[2]], gradient));
    }
    return s.value();
}

/// Picks an option of a tube slot whose triangles do not conflict (see PieceCheck), edge vertices where the
/// extraction puts them and the interior vertex where mc33_interior_vertex does, and among those one whose
/// tube follows the trilinear function: the least triangle area facing against the gradient (at each
/// triangle's centroid), then the best worst alignment of normal and gradient. Values finite.
///
/// mc33_interior_vertex puts the interior vertex at the first of its InteriorPositions where the triangles
/// do not conflict. The options are taken in the order of their score with it at the first position, each
/// placed at its first preferred position without conflicts, and the better of the first two that have one
/// wins. Only when no option has one are the other positions tried, each in turn for all options, the best
/// one free of conflicts at the first position where there is one winning. When no option is free of
/// conflicts anywhere, nullptr, and `best_scored` is the option with the best score.
const CubeTriangulation* choose_apart(const Slot& slot, const double values[8], double iso,
                                      int& best_scored) {
    Vec3 point[13];
    for (int e = 0; e < edge_count; ++e)
        point[e] =
            (slot.vertices >> e) & 1u ? edge_point(values, iso, e) : corner_position(edge_lower_corner(e));
    point[interior_vertex] = {0.5, 0.5, 0.5};
    std::vector<InteriorPositions> positions;
    positions.reserve(slot.neighbourhoods.size());
    for (const InteriorNeighbourhood& near : slot.neighbourhoods) positions.emplace_back(near, point);
    const Gradient gradient(values);
    std::vector<Facing> facings(slot.instances.size());
    for (std::size_t n = slot.common_count; n < slot.instances.size();
         ++n) { // the common ones are not scored
        const Slot::Instance& x = slot.instances[n];
        auto at = [&](int id) {
            return id == interior_vertex ? positions[x.neighbourhood].at(0) : point[id];
        };
        facings[n] = facing(at(x.v[0]), at(x.v[1]), at(x.v[2]), gradient);
    }
    const int options = static_cast<int>(slot.options.size());
    std::vector<std::pair<double, int>> order(options);
    for (int k = 0; k < options; ++k) {
        Score s;
        for (std::uint32_t i = slot.option_first[k] + slot.common_count; i < slot.option_first[k + 1]; ++i)
            s.add(facings[slot.option_instances[i]]);
        order[k] = {s.value(), k};
    }
    // Taken best first from a heap: usually only the first few are needed.
    auto later = [](const std::pair<double, int>& x, const std::pair<double, int>& y) { return x > y; };
    std::make_heap(order.begin(), order.end(), later);
    std::size_t taken = 0; // they gather at the end of `order`, the best last
    auto take = [&]() {
        std::pop_heap(order.begin(), order.end() - static_cast<std::ptrdiff_t>(taken), later);
        return order[order.size() - ++taken];
    };
    int best = -1, found = 0;
    double best_score = std::numeric_limits<double>::infinity();
    auto consider = [&](int k, double score) {
        ++found;
        if (score < best_score) {
            best_score = score;
            best = k;
        }
    };
    Evaluator check(slot, point, positions);
    std::vector<int> eligible; // options with the interior vertex whose other triangles do not conflict
    while (found < 2 && taken < order.size()) {
        const auto [score, k] = take();
        if (check.free_conflicts(k)) continue;
        const int near = slot.option_neighbourhood[k];
        if (near < 0) {
            consider(k, score);
            continue;
        }
        eligible.push_back(k);
        for (int j = 0; j < positions[near].preferred(); ++j) {
            if (check.interior_conflicts(k, j)) continue;
            point[interior_vertex] = positions[near].at(j);
            consider(k, j == 0 ? score : option_score(slot, k, point, facings, gradient));
            break;
        }
    }
    if (best >= 0) return &slot.options[best];
    // Every option was tried: the interior vertex at the other positions, in turn.
    for (int l = 0; !eligible.empty(); ++l) {
        check.forget();
        bool any = false;
        for (int k : eligible) {
            InteriorPositions& p = positions[slot.option_neighbourhood[k]];
            if (p.preferred() + l >= p.count()) continue;
            any = true;
            if (check.interior_conflicts(k, p.preferred() + l)) continue;
            point[interior_vertex] = p.at(p.preferred() + l);
            consider(k, option_score(slot, k, point, facings, gradient));
        }
        if (best >= 0) return &slot.options[best];
        if (!any) break;
    }
    best_scored = order.back().second;
    return nullptr;
}

// ---------------------------------------------------------------------------------------------------------
// Tables.

/// Set partitions of 0-4 loops, as restricted growth strings (loop 0 in group 0, each next loop in an
/// existing group or the next new one), and a reverse index from the string's code.
struct Partitions {
    std::array<std::vector<std::array<std::int8_t, 4>>, max_loops + 1> list;
    std::array<std::array<std::int8_t, 256>, max_loops + 1> index{};

    static int code(const std::array<std::int8_t, 4>& labels, int count) {
        int c = 0;
        for (int i = 0; i < count; ++i) c |= labels[i] << (2 * i);
        return c;
    }

    Partitions() {
        for (int count = 0; count <= max_loops; ++count) {
            index[count].fill(-1);
            std::array<std::int8_t, 4> labels{};
            auto grow = [&](auto& self, int i, int groups) -> void {
                if (i == count) {
                    index[count][code(labels, count)] = static_cast<std::int8_t>(list[count].size());
                    list[count].push_back(labels);
                    return;
                }
                for (int g = 0; g <= groups && g < max_loops; ++g) {
                    labels[i] = static_cast<std::int8_t>(g);
                    self(self, i + 1, std::max(groups, g + 1));
                }
                labels[i] = 0;
            };
            grow(grow, 0, 0);
        }
    }
};

/// One (inside mask, join mask) configuration.
struct Entry {
    std::uint8_t loop_count = 0;
    /// Per loop, a corner in the inside patch next to it and one in the outside patch next to it.
    std::int8_t inside_corner[max_loops] = {};
    std::int8_t outside_corner[max_loops] = {};
    /// The slots of the partitions of its loops (Partitions::list order) start here.
    std::uint32_t first_slot = 0;
};

/// The rules' tables. Per mask and join mask (a subset of the ambiguous faces) the loops' patches, built
/// at first use; per partition of the loops a Slot, built when a cube first needs it (most partitions are
/// never realized by a trilinear function), safely for concurrent callers.
class Tables {
public:
    Partitions partitions;
    MidpointAngles angles;
    std::array<std::uint8_t, 256> ambiguous{};
    /// No ambiguous face and at most one loop: the classic triangulation is the MC33 one.
    std::array<bool, 256> classic_only{};
    std::vector<Entry> entries; // [mask * 64 + join]

    Tables() : entries(256 * 64) {
        std::uint32_t slots = 0;
        for (unsigned mask = 0; mask < 256; ++mask) {
            ambiguous[mask] = static_cast<std::uint8_t>(faces_ambiguous(mask));
            for (unsigned join = ambiguous[mask];; join = (join - 1) & ambiguous[mask]) {
                const std::vector<Loop> loops = build_loops(mask, join);
                if (loops.size() > std::size_t(max_loops))
                    throw std::logic_error("mc33 table: too many loops");
                Entry& e = entries[mask * 64 + join];
                e.loop_count = static_cast<std::uint8_t>(loops.size());
                for (std::size_t i = 0; i < loops.size(); ++i) {
                    const int edge = loops[i][0];
                    const int lower = edge_lower_corner(edge), upper = edge_upper_corner(edge);
                    const bool lower_inside = (mask >> lower) & 1u;
                    e.inside_corner[i] = static_cast<std::int8_t>(lower_inside ? lower : upper);
                    e.outside_corner[i] = static_cast<std::int8_t>(lower_inside ? upper : lower);
                }
                e.first_slot = slots;
                slots += static_cast<std::uint32_t>(partitions.list[loops.size()].size());
                if (join == 0) break;
            }
            classic_only[mask] = ambiguous[mask] == 0 && entries[mask * 64].loop_count <= 1;
        }
        slot_count_ = slots;
        slots_ = std::make_unique<std::atomic<const Slot*>[]>(slots); // all null
        reserves_ = std::make_unique<std::atomic<const Slot*>[]>(slots);
    }

    ~Tables() {
        for (std::uint32_t i = 0; i < slot_count_; ++i) {
            delete slots_[i].load(std::memory_order_acquire);
            delete reserves_[i].load(std::memory_order_acquire);
        }
    }

    Tables(const Tables&) = delete;
    Tables& operator=(const Tables&) = delete;

    /// The slot of a configuration, or its reserve (tubes with face chords; built only when a cube needs
    /// it, which is rare).
    const Slot& slot(unsigned mask, unsigned join, int partition, bool reserve = false) const {
        const std::uint32_t index = entries[mask * 64 + join].first_slot + partition;
        std::atomic<const Slot*>& cell = (reserve ? reserves_ : slots_)[index];
        const Slot* s = cell.load(std::memory_order_acquire);
        if (s) return *s;
        const std::vector<Loop> loops = build_loops(mask, join);
        auto fresh = std::make_unique<const Slot>(
            triangulate_groups(angles, loops, partitions.list[loops.size()][partition], reserve));
        const Slot* expected = nullptr;
        if (cell.compare_exchange_strong(expected, fresh.get(), std::memory_order_acq_rel))
            return *fresh.release();
        return *expected; // another thread built the same slot first
    }

private:
    std::uint32_t slot_count_ = 0;
    std::unique_ptr<std::atomic<const Slot*>[]> slots_, reserves_;
};

const Tables& tables() {
    static const Tables t;
    return t;
}

/// The partition code of the loops of `e` for these values: loops separating the same inside component
/// from the same outside component form one surface component.
int partition_code(const Entry& e, const double values[8], double iso) {
    std::array<std::int8_t, 4> labels{};
    if (e.loop_count <= 1 || !all_finite(values, iso)) {
        for (int i = 0; i < e.loop_count; ++i) labels[i] = static_cast<std::int8_t>(i);
        return Partitions::code(labels, e.loop_count);
    }
    UnionFind4 inside, outside;
    Sweep(values, iso).components(inside, outside);
    int keys[max_loops];
    int groups = 0;
    for (int i = 0; i < e.loop_count; ++i) {
        keys[i] = inside.find(e.inside_corner[i] & 3) * 4 + outside.find(e.outside_corner[i] & 3);
        int g = 0;
        while (g < i && keys[g] != keys[i]) ++g;
        labels[i] = g < i ? labels[g] : static_cast<std::int8_t>(groups++);
    }
    return Partitions::code(labels, e.loop_count);
}

} // namespace

unsigned mc33_join_mask(const double values[8], double iso, unsigned inside_mask) {
    return join_mask_for(values, iso, tables().ambiguous[inside_mask & 255u]);
}

std::array<int, 8> mc33_corner_components(const double values[8], double iso) {
    UnionFind4 inside, outside;
    Sweep(values, iso).components(inside, outside);
    std::array<int, 8> labels;
    for (int c = 0; c < 8; ++c) labels[c] = values[c] >= iso ? inside.find(c & 3) : 4 + outside.find(c & 3);
    return labels;
}

Mc33Case mc33_case(const double values[8], double iso, unsigned inside_mask) {
    const Tables& t = tables();
    inside_mask &= 255u;
    Mc33Case result;
    result.join_mask = join_mask_for(values, iso, t.ambiguous[inside_mask]);
    const Entry& e = t.entries[inside_mask * 64 + result.join_mask];
    result.loop_count = e.loop_count;
    const int code = partition_code(e, values, iso);
    for (int i = 0; i < e.loop_count; ++i) result.loop_component[i] = (code >> (2 * i)) & 3;
    return result;
}

const CubeTriangulation& mc33_triangulation(const double values[8], double iso, unsigned inside_mask) {
    const Tables& t = tables();
    inside_mask &= 255u;
    if (t.classic_only[inside_mask]) return classic_triangulation(inside_mask);
    const unsigned join = join_mask_for(values, iso, t.ambiguous[inside_mask]);
    const Entry& e = t.entries[inside_mask * 64 + join];
    const int partition =
        e.loop_count <= 1 ? 0 : t.partitions.index[e.loop_count][partition_code(e, values, iso)];
    const Slot& slot = t.slot(inside_mask, join, partition);
    if (!slot.tube || !all_finite(values, iso)) return slot.options[0];
    int best = 0;
    if (const CubeTriangulation* apart = choose_apart(slot, values, iso, best)) return *apart;
    // Rarely (some flat tunnels of case 10.1.2) no tube without a chord in a face keeps its triangles
    // apart: then one with a chord, as face_chord_allowed permits.
    const Slot& reserve = t.slot(inside_mask, join, partition, true);
    int unused = 0;
    if (!reserve.options.empty())
        if (const CubeTriangulation* apart = choose_apart(reserve, values, iso, unused)) return *apart;
    return slot.options[best];
}

std::array<double, 3> mc33_interior_vertex(const CubeTriangulation& t,
                                           const std::array<std::array<double, 3>, 12>& edge_points) {
    const InteriorNeighbourhood near = interior_neighbourhood(t);
    if (!near.link) return {0.5, 0.5, 0.5};
    Vec3 point[13];
    for (int e = 0; e < edge_count; ++e) point[e] = edge_points[e];
    return place_interior(t, near, point);
}

} // namespace warpcubes::cube
