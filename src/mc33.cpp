#include "mc33.hpp"

#include <algorithm>
#include <atomic>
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
/// is `interior_free`. Empty if there is none.
std::vector<std::vector<int>> tubes(const MidpointAngles& angles, const std::vector<Loop>& loops, int i,
                                    int j, const bool segment[12][12], bool interior_free) {
    TubeSearch::Found found;
    for (int chords = 0; chords <= 2 && found.empty(); ++chords)
        for (int interior = 0; interior <= int(interior_free); ++interior)
            TubeSearch(angles, loops[i], loops[j], segment, interior == 1, chords).run(found);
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
    // The tube's triangles, each distinct one once, and per option the indices of its own.
    unsigned tube_vertices = 0; // edge vertices of the tube's loops (bit e)
    std::vector<std::array<std::int8_t, 3>> tube_triangles;
    std::vector<std::uint16_t> option_triangles;
    std::vector<std::uint32_t> option_first; // option k: option_triangles[option_first[k], option_first[k+1])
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
                        const std::array<std::int8_t, 4>& component) {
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
            std::vector<std::vector<int>> found = tubes(angles, loops, g[0], g[1], segment, !interior_used);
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
    if (tube_choice.empty()) tube_choice.emplace_back();
    for (int i : tube_loops)
        for (int e : loops[i]) slot.tube_vertices |= 1u << e;
    for (const auto& t : tube_choice) {
        if (common.size() + t.size() > 3 * std::size_t(max_cube_triangles)) continue;
        std::vector<int> all = common;
        all.insert(all.end(), t.begin(), t.end());
        slot.options.push_back(to_triangulation(all));
        slot.option_first.push_back(static_cast<std::uint32_t>(slot.option_triangles.size()));
        for (std::size_t n = 0; n < t.size(); n += 3) {
            const std::array<std::int8_t, 3> tri{std::int8_t(t[n]), std::int8_t(t[n + 1]),
                                                 std::int8_t(t[n + 2])};
            auto it = std::find(slot.tube_triangles.begin(), slot.tube_triangles.end(), tri);
            if (it == slot.tube_triangles.end()) it = slot.tube_triangles.insert(it, tri);
            slot.option_triangles.push_back(static_cast<std::uint16_t>(it - slot.tube_triangles.begin()));
        }
    }
    slot.option_first.push_back(static_cast<std::uint32_t>(slot.option_triangles.size()));
    if (slot.options.empty()) throw std::logic_error("mc33 table: too many triangles in a cube");
    return slot;
}

/// Picks the option whose tube best follows the trilinear function: the least triangle area facing against
/// the gradient (at each triangle's centroid), then the best worst alignment of normal and gradient; edge
/// vertices where the extraction puts them and the interior vertex where mc33_interior_vertex does.
const CubeTriangulation& choose(const Slot& slot, const double values[8], double iso) {
    if (slot.options.size() == 1 || !all_finite(values, iso)) return slot.options[0];
    Vec3 point[13];
    Vec3 centre{0, 0, 0};
    int tube_count = 0;
    for (int e = 0; e < edge_count; ++e) {
        if (!((slot.tube_vertices >> e) & 1u)) continue;
        const int lo = edge_lower_corner(e), hi = edge_upper_corner(e);
        point[e] = corner_position(lo);
        point[e][edge_axis(e)] += (iso - values[lo]) / (values[hi] - values[lo]);
        for (int k = 0; k < 3; ++k) centre[k] += point[e][k];
        ++tube_count;
    }
    for (int k = 0; k < 3; ++k) centre[k] /= tube_count;
    point[interior_vertex] = centre;
    const double* v = values;
    // At most 13 * 12 * 11 / 3 distinct oriented triangles.
    std::array<double, 572> area, align;
    for (std::size_t n = 0; n < slot.tube_triangles.size(); ++n) {
        const Vec3& a = point[slot.tube_triangles[n][0]];
        const Vec3& b = point[slot.tube_triangles[n][1]];
        const Vec3& c = point[slot.tube_triangles[n][2]];
        const Vec3 u{b[0] - a[0], b[1] - a[1], b[2] - a[2]}, w{c[0] - a[0], c[1] - a[1], c[2] - a[2]};
        const Vec3 normal{u[1] * w[2] - u[2] * w[1], u[2] * w[0] - u[0] * w[2], u[0] * w[1] - u[1] * w[0]};
        const double x = (a[0] + b[0] + c[0]) / 3, y = (a[1] + b[1] + c[1]) / 3, z = (a[2] + b[2] + c[2]) / 3;
        const Vec3 gradient{(1 - y) * (1 - z) * (v[1] - v[0]) + y * (1 - z) * (v[3] - v[2]) +
                                (1 - y) * z * (v[5] - v[4]) + y * z * (v[7] - v[6]),
                            (1 - x) * (1 - z) * (v[2] - v[0]) + x * (1 - z) * (v[3] - v[1]) +
                                (1 - x) * z * (v[6] - v[4]) + x * z * (v[7] - v[5]),
                            (1 - x) * (1 - y) * (v[4] - v[0]) + x * (1 - y) * (v[5] - v[1]) +
                                (1 - x) * y * (v[6] - v[2]) + x * y * (v[7] - v[3])};
        area[n] = std::sqrt(normal[0] * normal[0] + normal[1] * normal[1] + normal[2] * normal[2]);
        const double g =
            std::sqrt(gradient[0] * gradient[0] + gradient[1] * gradient[1] + gradient[2] * gradient[2]);
        const double d = normal[0] * gradient[0] + normal[1] * gradient[1] + normal[2] * gradient[2];
        align[n] = area[n] > 0 && g > 0 ? -d / (area[n] * g) : 0.0; // normals point toward decreasing values
    }
    std::size_t best = 0;
    double best_score = std::numeric_limits<double>::infinity();
    for (std::size_t k = 0; k < slot.options.size(); ++k) {
        double against = 0, total = 0, worst = 1;
        for (std::uint32_t i = slot.option_first[k]; i < slot.option_first[k + 1]; ++i) {
            const std::uint16_t n = slot.option_triangles[i];
            total += area[n];
            if (align[n] < 0) against += area[n];
            worst = std::min(worst, align[n]);
        }
        const double score = (total > 0 ? against / total : 0.0) - 1e-3 * worst;
        if (score < best_score) {
            best_score = score;
            best = k;
        }
    }
    return slot.options[best];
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
    }

    ~Tables() {
        for (std::uint32_t i = 0; i < slot_count_; ++i) delete slots_[i].load(std::memory_order_acquire);
    }

    Tables(const Tables&) = delete;
    Tables& operator=(const Tables&) = delete;

    const Slot& slot(unsigned mask, unsigned join, int partition) const {
        std::atomic<const Slot*>& cell = slots_[entries[mask * 64 + join].first_slot + partition];
        const Slot* s = cell.load(std::memory_order_acquire);
        if (s) return *s;
        const std::vector<Loop> loops = build_loops(mask, join);
        auto fresh = std::make_unique<const Slot>(
            triangulate_groups(angles, loops, partitions.list[loops.size()][partition]));
        const Slot* expected = nullptr;
        if (cell.compare_exchange_strong(expected, fresh.get(), std::memory_order_acq_rel))
            return *fresh.release();
        return *expected; // another thread built the same slot first
    }

private:
    std::uint32_t slot_count_ = 0;
    std::unique_ptr<std::atomic<const Slot*>[]> slots_;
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
    return choose(t.slot(inside_mask, join, partition), values, iso);
}

std::array<double, 3> mc33_interior_vertex(const CubeTriangulation& t,
                                           const std::array<std::array<double, 3>, 12>& edge_points) {
    // The edge vertices of the surface component the interior vertex is in.
    int parent[13];
    for (int k = 0; k < 13; ++k) parent[k] = k;
    auto find = [&](int x) {
        while (parent[x] != x) x = parent[x];
        return x;
    };
    bool present[13] = {};
    for (int n = 0; n < 3 * t.triangle_count; ++n) present[t.vertices[n]] = true;
    for (int n = 0; n < t.triangle_count; ++n)
        for (int i = 1; i < 3; ++i) {
            const int a = find(t.vertices[3 * n]), b = find(t.vertices[3 * n + i]);
            if (a != b) parent[a] = b;
        }
    if (!present[interior_vertex]) return {0.5, 0.5, 0.5};
    std::array<double, 3> sum{0, 0, 0};
    int count = 0;
    for (int e = 0; e < edge_count; ++e) {
        if (!present[e] || find(e) != find(interior_vertex)) continue;
        for (int k = 0; k < 3; ++k) sum[k] += edge_points[e][k];
        ++count;
    }
    return {sum[0] / count, sum[1] / count, sum[2] / count};
}

} // namespace warpcubes::cube
