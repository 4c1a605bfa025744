// The warping phase, as four named passes over a WarpMesh:
//   short_edges        - per grid corner, collapse the cluster of edges shorter than epsilon (paper 2.1);
//                        corners are swept in z-major order in slabs of four layers; slabs of one parity
//                        are too far apart to meet, so they run in parallel and the result is the same
//                        as a serial sweep of the even slabs, then the odd ones;
//   altitudes          - flatten triangles whose altitude to the longest edge is below eta (paper 2.2);
//   final_short_edges  - collapse the short edges the altitude pass left, shortest first (paper 2.3);
//   repair             - flip, collapse or move where a triangle is still over the bound B > 1.5;
//                        then part_crossed_diagonals sets apart sheets touching across a grid face.
// After them, unless the whole mesh is checked: the triangles where sheets come close (found before
// the passes, src/close_sheets.cpp) are checked for pairs that meet, for warp_mesh_until_clear.
// The last three run in z slabs of eight edge caps (Slabs below), the even slabs at once and then the
// odd ones, so the mesh is the same for any thread count.
#include "warpcubes/warp.hpp"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdio>
#include <functional>
#include <limits>
#include <string>
#include <tuple>
#include <vector>

#include "close_sheets.hpp"
#include "parallel.hpp"
#include "triangle_intersection.hpp"
#include "warp_mesh.hpp"
#include "warpcubes/pipeline.hpp"
#include "warpcubes/self_intersection.hpp"

namespace warpcubes {

using detail::Vec3;
using detail::WarpMesh;
using detail::WarpScratch;

const char* cluster_kind_name(ClusterKind kind) {
    switch (kind) {
    case ClusterKind::one_edge:
        return "one_edge";
    case ClusterKind::two_edges:
        return "two_edges";
    case ClusterKind::triangle:
        return "triangle";
    case ClusterKind::two_triangles:
        return "two_triangles";
    case ClusterKind::pyramid:
        return "pyramid";
    case ClusterKind::octahedron:
        return "octahedron";
    default:
        return "other";
    }
}

std::string warp_stats_to_json(const WarpStats& st, const WarpOptions& options) {
    auto num = [](double v) {
        char buf[32];
        std::snprintf(buf, sizeof buf, "%.9g", v);
        return std::string(buf);
    };
    auto u = [](std::uint64_t v) { return std::to_string(v); };
    std::string j =
        "{\"epsilon\": " + num(options.epsilon) + ", \"eta\": " + num(options.eta) + ", \"clusters\": {";
    for (int k = 0; k < static_cast<int>(ClusterKind::count); ++k)
        j += std::string(k ? ", " : "") + "\"" + cluster_kind_name(static_cast<ClusterKind>(k)) +
             "\": " + u(st.clusters[k]);
    j += "}, \"clusters_refused\": " + u(st.clusters_refused) +
         ", \"vertices_pushed\": " + u(st.vertices_pushed);
    j += ", \"bubbles_dropped\": " + u(st.bubbles_dropped) +
         ", \"bubbles_euler\": " + std::to_string(st.bubbles_euler);
    j += ", \"altitude_collapses\": " + u(st.altitude_collapses) +
         ", \"altitude_refused\": " + u(st.altitude_refused);
    j += ", \"final_collapses\": " + u(st.final_collapses) + ", \"final_refused\": " + u(st.final_refused);
    j += ", \"repair_flips\": " + u(st.repair_flips) + ", \"repair_collapses\": " + u(st.repair_collapses);
    j += ", \"repair_moves\": " + u(st.repair_moves) + ", \"repair_removals\": " + u(st.repair_removals) +
         ", \"diagonals_parted\": " + u(st.diagonals_parted) +
         ", \"max_displacement\": " + num(st.max_displacement);
    j += ", \"guard_refusals\": " + u(st.guard_refusals) + ", \"rounds\": " + u(st.rounds);
    if (st.intersections_checked)
        j += ", \"crossing_pairs\": " + u(st.crossing_pairs) + ", \"untangled\": " + u(st.untangled) +
             ", \"checked_for_bound\": " + std::string(st.checked_for_bound ? "true" : "false");
    if (st.close_sheets_checked)
        j += ", \"close_sheet_places\": " + u(st.close_sheet_places) +
             ", \"close_sheet_triangles\": " + u(st.close_sheet_triangles) +
             ", \"close_sheet_pairs\": " + u(st.close_sheet_pairs);
    j += ", \"over_bound_left\": " + u(st.over_bound_left);
    j += ", \"timings_s\": {\"short_edges\": " + num(st.short_edges_s) +
         ", \"altitudes\": " + num(st.altitudes_s) +
         ", \"final_short_edges\": " + num(st.final_short_edges_s) + ", \"repair\": " + num(st.repair_s) +
         (st.intersections_checked || st.close_sheets_checked ? ", \"intersection_check\": " + num(st.check_s)
                                                              : std::string()) +
         "}}";
    return j;
}

namespace {

using namespace detail;

// The bound the passes work to: B <= 1.5 (and edges >= epsilon), less a relative 1e-12, so that a
// triangle they leave at the bound is within it however B is evaluated: one left at B = 1.5 by this
// code's arithmetic measured 1.5000000000000002 in measure_quality's (noise rounded to sixths).
constexpr double bound_b = 1.5 * (1 - 1e-12);

/// A vertex near a grid corner, keyed by the corner (in a slab's list; 12 bytes, the key stored as
/// two 32-bit halves rather than padded to 16).
struct CornerVertex {
    std::uint32_t corner_high, corner_low, vertex;
    CornerVertex(std::uint64_t corner, std::uint32_t v)
        : corner_high(std::uint32_t(corner >> 32)), corner_low(std::uint32_t(corner)), vertex(v) {}
    std::uint64_t corner() const { return std::uint64_t(corner_high) << 32 | corner_low; }
};

ClusterKind classify(int vertices, int edges) {
    if (vertices == 2 && edges == 1) return ClusterKind::one_edge;
    if (vertices == 3 && edges == 2) return ClusterKind::two_edges;
    if (vertices == 3 && edges == 3) return ClusterKind::triangle;
    if (vertices == 4 && edges == 5) return ClusterKind::two_triangles;
    if (vertices == 5 && edges == 8) return ClusterKind::pyramid;
    if (vertices == 6 && edges == 12) return ClusterKind::octahedron;
    return ClusterKind::other;
}

Vec3 incenter(const Vec3& a, const Vec3& b, const Vec3& c) {
    const double la = detail::norm(b - c), lb = detail::norm(c - a), lc = detail::norm(a - b);
    const double sum = la + lb + lc;
    if (!(sum > 0)) return a;
    return (1.0 / sum) * (la * a + lb * b + lc * c);
}

/// The collapse point of a cluster: its graph centre (the vertices of least eccentricity over the
/// short edges): one vertex -> that vertex, two -> their midpoint, three -> incenter, more -> centroid.
Vec3 cluster_target(const WarpMesh& m, const std::uint32_t* k, int n, const bool short_edge[6][6]) {
    int ecc[6];
    for (int s = 0; s < n; ++s) {
        int dist[6];
        std::fill(dist, dist + n, -1);
        dist[s] = 0;
        int queue[6], head = 0, tail = 0;
        queue[tail++] = s;
        while (head < tail) {
            const int u = queue[head++];
            for (int w = 0; w < n; ++w)
                if (short_edge[u][w] && dist[w] < 0) dist[w] = dist[u] + 1, queue[tail++] = w;
        }
        ecc[s] = *std::max_element(dist, dist + n);
    }
    const int best = *std::min_element(ecc, ecc + n);
    int centre[6], c = 0;
    for (int s = 0; s < n; ++s)
        if (ecc[s] == best) centre[c++] = s;
    if (c == 1) return m.pos(k[centre[0]]);
    if (c == 3) return incenter(m.pos(k[centre[0]]), m.pos(k[centre[1]]), m.pos(k[centre[2]]));
    Vec3 sum{0, 0, 0};
    for (int i = 0; i < c; ++i) sum = sum + m.pos(k[centre[i]]);
    return (1.0 / c) * sum;
}

struct alignas(64) CornerResult { // one per thread, on its own cache line
    std::array<std::uint64_t, static_cast<int>(ClusterKind::count)> clusters{};
    std::uint64_t refused = 0, pushed = 0, bubbles = 0, guard_refusals = 0;
    long long bubble_euler = 0;
    void add(const CornerResult& o) {
        guard_refusals += o.guard_refusals;
        for (std::size_t i = 0; i < clusters.size(); ++i) clusters[i] += o.clusters[i];
        refused += o.refused;
        pushed += o.pushed;
        bubbles += o.bubbles;
        bubble_euler += o.bubble_euler;
    }
};

/// Sorts the n <= 6 entries of a corner's lists (insertion sort).
template <class T> void sort_few(T* a, int n) {
    for (int i = 1; i < n; ++i)
        for (int j = i; j > 0 && a[j - 1] > a[j]; --j) std::swap(a[j - 1], a[j]);
}

/// The vertices within epsilon of one grid corner, ascending: one per grid edge at the corner, so at
/// most six.
struct CornerVerts {
    std::uint32_t v[6];
    int n = 0;
    std::size_t size() const { return static_cast<std::size_t>(n); }
    std::uint32_t operator[](int i) const { return v[i]; }
    const std::uint32_t* begin() const { return v; }
    const std::uint32_t* end() const { return v + n; }
};

/// Collapses the short-edge clusters around one grid corner. `verts` are the vertices within
/// epsilon of it; `corner` its position.
void collapse_corner(WarpMesh& m, CornerVerts verts, const Vec3& corner, double epsilon,
                     const std::array<std::size_t, 3>& dims, WarpScratch& s, CornerResult& out) {
    // Moves the corner's vertices along their grid edges to distance epsilon, as if the corner's
    // sample were further from iso. Every edge among them is then at least epsilon long.
    auto push_away = [&] {
        ++out.refused;
        for (std::uint32_t v : verts) {
            if (!m.on_grid_edge(v)) continue;
            const std::uint64_t key = m.grid_edge(v);
            const int axis = static_cast<int>(key % 3);
            const std::uint64_t sample = key / 3;
            const std::uint64_t lower = axis == 0   ? sample % dims[0]
                                        : axis == 1 ? (sample / dims[0]) % dims[1]
                                                    : sample / (dims[0] * dims[1]);
            Vec3 p = m.pos(v);
            if (std::abs(p[axis] - corner[axis]) >= epsilon) continue;
            // Along the edge, away from the corner (the edge's other end tells which way).
            p[axis] = corner[axis] + (double(lower) == corner[axis] ? epsilon : -epsilon);
            if (!m.move_clear_in_space(v, p, s)) continue;
            m.set_pos(v, p);
            ++out.pushed;
        }
    };
    while (verts.size() >= 2) {
        const int n = static_cast<int>(verts.size());
        bool short_edge[6][6] = {}, close[6][6] = {}, near_any[6] = {};
        for (int i = 0; i + 1 < n; ++i)
            for (int j = i + 1; j < n; ++j)
                if ((close[i][j] = close[j][i] = norm(m.pos(verts[i]) - m.pos(verts[j])) < epsilon))
                    near_any[i] = near_any[j] = true;
        // The stars of the vertices close to another, kept for the collapse check below.
        for (int i = 0; i < n; ++i) {
            if (!near_any[i]) continue;
            m.star(verts[i], s.stars[i]);
            for (std::uint32_t t : s.stars[i])
                for (std::uint32_t w : m.tri(t))
                    for (int j = i + 1; j < n; ++j)
                        if (close[i][j] && w == verts[j]) short_edge[i][j] = short_edge[j][i] = true;
        }
        // Two close vertices that no chain of short edges joins lie on different sheets of the surface
        // passing the corner (a thin feature): collapsing either would pinch them together.
        int label[6];
        for (int i = 0; i < n; ++i) label[i] = i;
        for (bool changed = true; changed;) {
            changed = false;
            for (int i = 0; i < n; ++i)
                for (int j = 0; j < n; ++j)
                    if (short_edge[i][j] && label[j] < label[i]) label[i] = label[j], changed = true;
        }
        bool sheets = false;
        for (int i = 0; i < n; ++i)
            for (int j = i + 1; j < n; ++j) sheets |= close[i][j] && label[i] != label[j];
        if (sheets) {
            push_away();
            return;
        }
        // The first component (in vertex order) with a short edge.
        int comp[6], size = 0, edges = 0;
        for (int seed = 0; seed < n && size == 0; ++seed) {
            bool any = false;
            for (int j = 0; j < n; ++j) any |= short_edge[seed][j];
            if (!any) continue;
            bool in[6] = {};
            in[seed] = true;
            comp[size++] = seed;
            for (int head = 0; head < size; ++head)
                for (int j = 0; j < n; ++j)
                    if (short_edge[comp[head]][j] && !in[j]) in[j] = true, comp[size++] = j;
        }
        if (size == 0) return;
        sort_few(comp, size);
        bool sub[6][6] = {};
        std::uint32_t k[6];
        for (int a = 0; a < size; ++a) {
            k[a] = verts[comp[a]];
            for (int b = 0; b < size; ++b) {
                sub[a][b] = short_edge[comp[a]][comp[b]];
                edges += a < b && sub[a][b];
            }
        }
        const Vec3 target = cluster_target(m, k, size, sub);
        // The cluster's star, from the stars of its vertices gathered above.
        s.tris.clear();
        for (int a = 0; a < size; ++a)
            for (std::uint32_t t : s.stars[comp[a]]) m.add_to_cluster_star(k, a, t, s.tris);
        auto check = m.check_collapse(k, size, target, s, true);
        Vec3 chosen = target;
        // Another point of the cluster when the preferred one folds a triangle or leaves the border.
        for (int a = 0; a < size && (check == WarpMesh::CollapseCheck::fold ||
                                     check == WarpMesh::CollapseCheck::boundary);
             ++a) {
            chosen = m.pos(k[a]);
            check = m.check_collapse(k, size, chosen, s, true);
        }
        if (check == WarpMesh::CollapseCheck::bubble) out.bubble_euler += m.cluster_euler(k, size, s);
        if (check == WarpMesh::CollapseCheck::ok || check == WarpMesh::CollapseCheck::bubble) {
            // After a bubble, cluster_euler has used the scratch star.
            const std::uint32_t kept =
                m.apply_collapse(k, size, chosen, s, check == WarpMesh::CollapseCheck::ok);
            if (kept == detail::no_vertex)
                ++out.bubbles;
            else
                ++out.clusters[static_cast<int>(classify(size, edges))];
            CornerVerts rest;
            for (int i = 0; i < n; ++i)
                if (std::find(comp, comp + size, i) == comp + size) rest.v[rest.n++] = verts[i];
            if (kept != detail::no_vertex) rest.v[rest.n++] = kept;
            sort_few(rest.v, rest.n);
            verts = rest;
            continue;
        }
        // Refused: the corner's vertices move away from it instead.
        push_away();
        return;
    }
}

CornerResult short_edge_pass(WarpMesh& m, double epsilon, const std::array<std::size_t, 3>& dims,
                             unsigned threads) {
    const unsigned workers = detail::resolve_threads(threads);
    const auto nv = static_cast<std::uint32_t>(m.vertex_count());
    // The corner key of vertex v when it lies within epsilon of a corner (about 80% of them): z, y,
    // x from the high bits down, so that sorted keys visit the corners in the order Marching Cubes
    // wrote the mesh (z layers), and neighbouring corners touch neighbouring memory.
    auto corner_key = [&](std::uint32_t v, std::uint64_t& key) {
        const std::uint64_t edge = m.grid_edge(v);
        if (edge == no_grid_edge) return false;
        const Vec3 p = m.pos(v);
        const int axis = static_cast<int>(edge % 3);
        // std::round, without the library call: positions are floats, so for one in [0, 2^31)
        // x + 0.5 is exact and truncating it rounds half away from zero.
        const double x = p[axis];
        const double c =
            x >= 0 && x < 2147483647.0 ? double(static_cast<std::int64_t>(x + 0.5)) : std::round(x);
        if (!(std::abs(x - c) < epsilon)) return false;
        key = 0;
        for (int a = 2; a >= 0; --a) key = key << 21 | static_cast<std::uint64_t>(a == axis ? c : p[a]);
        return true;
    };
    // The corners in z-major order, cut into slabs of corner_slab layers. A collapse at a corner
    // reads the mesh within two cells of it and writes within one, so corners of two even (or two
    // odd) slabs never meet: the even slabs run in parallel, then the odd ones, each slab in order,
    // and the result does not depend on the thread count.
    //
    // A slab lists its vertices near a corner when it starts, from the range of vertex ids that its
    // layers' corners hold (Marching Cubes numbers vertices layer by layer, so the ranges are short;
    // for a mesh numbered otherwise they are still right, only longer). The list is what a list of
    // the whole mesh made before the pass would hold there: a collapse or a push moves only vertices
    // of its own corner, and a vertex that moves either leaves its grid edge or ends up too far from
    // any corner to be listed.
    constexpr std::size_t corner_slab = 4;
    using IdRange = std::array<std::uint32_t, 2>; // [first, last] id; empty when first > last
    constexpr IdRange no_ids{~std::uint32_t{0}, 0};
    std::vector<std::vector<IdRange>> per_worker(workers);
    detail::parallel_ranges(nv, workers, [&](std::size_t w, std::size_t begin, std::size_t end) {
        std::vector<IdRange> ranges; // per slab; local until done (the workers' vectors share lines)
        std::uint64_t key = 0;
        for (auto v = std::uint32_t(begin); v < end; ++v) {
            if (!corner_key(v, key)) continue;
            const std::size_t slab = (key >> 42) / corner_slab;
            if (slab >= ranges.size()) ranges.resize(slab + 1, no_ids);
            ranges[slab] = {std::min(ranges[slab][0], v), std::max(ranges[slab][1], v)};
        }
        per_worker[w] = std::move(ranges);
    });
    std::size_t slabs = 0;
    for (const auto& ranges : per_worker) slabs = std::max(slabs, ranges.size());
    std::vector<IdRange> ids(slabs, no_ids);
    for (const auto& ranges : per_worker)
        for (std::size_t i = 0; i < ranges.size(); ++i)
            ids[i] = {std::min(ids[i][0], ranges[i][0]), std::max(ids[i][1], ranges[i][1])};
    // Slabs that run at once must not read each other's vertices while they move: where the id
    // ranges of two slabs of one parity meet (a mesh not numbered layer by layer), that parity's
    // slabs run one after another.
    bool apart[2] = {true, true};
    std::uint32_t last_id[2] = {0, 0};
    bool any[2] = {false, false};
    for (std::size_t i = 0; i < slabs; ++i) {
        if (ids[i][0] > ids[i][1]) continue;
        const std::size_t parity = i & 1;
        if (any[parity] && ids[i][0] <= last_id[parity]) apart[parity] = false;
        last_id[parity] = std::max(last_id[parity], ids[i][1]);
        any[parity] = true;
    }
    std::vector<CornerResult> results(workers);
    std::vector<WarpScratch> scratch(workers);
    std::vector<std::vector<CornerVertex>> lists(workers), sorted(workers);
    std::vector<std::vector<std::uint32_t>> buckets(workers);
    auto run_slab = [&](std::size_t slab, std::size_t c) {
        if (ids[slab][0] > ids[slab][1]) return;
        std::vector<CornerVertex>& list = lists[c];
        list.clear();
        std::uint64_t key = 0;
        for (std::uint32_t v = ids[slab][0];; ++v) {
            if (corner_key(v, key) && (key >> 42) / corner_slab == slab) list.emplace_back(key, v);
            if (v == ids[slab][1]) break;
        }
        // By corner, in id order at each: a stable counting sort by x, by y, then by z.
        std::vector<CornerVertex>& tmp = sorted[c];
        tmp.resize(list.size(), CornerVertex(0, 0));
        for (int shift : {0, 21, 42}) {
            auto digit = [&](const CornerVertex& e) {
                return std::size_t((e.corner() >> shift) & 0x1FFFFF) - (shift == 42 ? slab * corner_slab : 0);
            };
            std::size_t top = 0;
            for (const CornerVertex& e : list) top = std::max(top, digit(e));
            std::vector<std::uint32_t>& bucket = buckets[c];
            bucket.assign(top + 2, 0);
            for (const CornerVertex& e : list) ++bucket[digit(e) + 1];
            for (std::size_t b = 0; b + 1 < bucket.size(); ++b) bucket[b + 1] += bucket[b];
            for (const CornerVertex& e : list) tmp[bucket[digit(e)]++] = e;
            std::swap(list, tmp);
        }
        for (std::size_t i = 0; i < list.size();) {
            std::size_t j = i;
            while (j < list.size() && list[j].corner() == list[i].corner()) ++j;
            // At most six: one vertex per grid edge at the corner (a mesh handed in with repeated grid
            // edges gets no corner collapse there; the later passes still shorten its edges).
            if (j - i >= 2 && j - i <= 6) {
                CornerVerts verts;
                for (std::size_t e = i; e < j; ++e) verts.v[verts.n++] = list[e].vertex;
                const std::uint64_t at = list[i].corner();
                const Vec3 corner{double(at & 0x1FFFFF), double((at >> 21) & 0x1FFFFF), double(at >> 42)};
                collapse_corner(m, verts, corner, epsilon, dims, scratch[c], results[c]);
            }
            i = j;
        }
    };
    // Each worker takes the next slab of the parity when it is done with one (a sparse surface
    // leaves some slabs with far more corners than others); the slabs of one parity are independent
    // and the results are sums, so the mesh and the counts do not depend on who took which.
    for (std::size_t parity = 0; parity < 2; ++parity) {
        const std::size_t count = slabs > parity ? (slabs - parity + 1) / 2 : 0; // slabs of this parity
        const std::size_t chunks =
            apart[parity] ? std::min<std::size_t>(workers, count) : std::min<std::size_t>(1, count);
        std::atomic<std::size_t> next{0};
        detail::parallel_for(chunks, static_cast<unsigned>(chunks), [&](std::size_t c0, std::size_t c1) {
            for (std::size_t c = c0; c < c1; ++c)
                for (std::size_t n; (n = next.fetch_add(1)) < count;) run_slab(2 * n + parity, c);
        });
    }
    CornerResult total;
    for (const CornerResult& r : results) total.add(r);
    for (const WarpScratch& w : scratch) total.guard_refusals += w.guard_refusals;
    return total;
}

/// Index of the longest edge's opposite vertex (the apex), the altitude onto that edge, and its foot.
struct Altitude {
    int apex;
    double height;
    Vec3 foot;
};

Altitude altitude(const WarpMesh& m, std::uint32_t t) {
    const auto tv = m.tri(t);
    Altitude best{0, std::numeric_limits<double>::infinity(), {}};
    double longest = -1;
    for (int s = 0; s < 3; ++s) {
        const Vec3& a = m.pos(tv[(s + 1) % 3]);
        const Vec3& b = m.pos(tv[(s + 2) % 3]);
        const double len = detail::norm(b - a);
        if (len <= longest) continue;
        longest = len;
        const Vec3& v = m.pos(tv[s]);
        const Vec3 ab = b - a;
        const double u = len > 0 ? std::clamp(detail::dot(v - a, ab) / (len * len), 0.0, 1.0) : 0.0;
        const Vec3 foot = a + u * ab;
        best = {s, detail::norm(v - foot), foot};
    }
    return best;
}

/// A triangle's squared edge lengths and its normal (twice its area in length), for the filters
/// below, which need no square roots.
struct SquaredShape {
    double ab, bc, ca; // squared lengths of the edges
    Vec3 normal;
    double longest() const { return std::max({ab, bc, ca}); }
    /// False when the altitude onto the longest edge is certainly at least eta (the apex over the
    /// longest edge always projects inside it, so the altitude is 2 area / longest).
    bool may_be_flat(double eta) const { return dot(normal, normal) < eta * eta * longest() * (1 + 1e-9); }
    /// False when every edge is certainly at least epsilon long.
    bool may_have_short_edge(double epsilon) const {
        const double limit = epsilon * epsilon * (1 + 1e-9);
        return ab < limit || bc < limit || ca < limit;
    }
};

SquaredShape squared_shape(const WarpMesh& m, std::uint32_t t) {
    const auto tv = m.tri(t);
    const Vec3 a = m.pos(tv[0]), b = m.pos(tv[1]), c = m.pos(tv[2]);
    const Vec3 ab = b - a, bc = c - b, ca = a - c;
    return {dot(ab, ab), dot(bc, bc), dot(ca, ca), cross(ab, ca)};
}

bool may_be_flat(const WarpMesh& m, std::uint32_t t, double eta) {
    return squared_shape(m, t).may_be_flat(eta);
}

bool may_have_short_edge(const WarpMesh& m, std::uint32_t t, double epsilon) {
    return squared_shape(m, t).may_have_short_edge(epsilon);
}

/// Slabs of the mesh along z for the passes after the corner pass. Every change starts from a seed
/// (a triangle, or an edge) and reads the mesh within two edges of the seed's vertices; while a pass
/// runs no edge is longer than the cap (changes that would make one are refused), and a seed is
/// worked on only while its lowest vertex lies within `slack` of its slab. Slabs of one parity are
/// then too far apart (eight caps) to touch one vertex or triangle: the even
/// slabs run at once, then the odd ones, each in its own order, and the result does not depend on
/// the thread count.
struct Slabs {
    static constexpr double slack = 1.0;
    double z0 = 0, thickness = 1;
    std::size_t count = 1;
    std::size_t of(double z) const {
        if (!(z > z0)) return 0;
        return std::min(count - 1, static_cast<std::size_t>(std::min((z - z0) / thickness, 1e15)));
    }
    bool holds(std::size_t slab, double z) const {
        const double lower =
            slab == 0 ? -std::numeric_limits<double>::infinity() : z0 + double(slab) * thickness - slack;
        const double upper = slab + 1 == count ? std::numeric_limits<double>::infinity()
                                               : z0 + double(slab + 1) * thickness + slack;
        return z >= lower && z < upper;
    }
};

/// The slabs for the mesh's edge cap.
Slabs make_slabs(const WarpMesh& m) {
    Slabs slabs;
    slabs.z0 = m.low_z();
    slabs.thickness = 8 * m.edge_cap();
    const double span = m.high_z() - m.low_z();
    if (span > slabs.thickness)
        slabs.count = static_cast<std::size_t>(std::min(std::ceil(span / slabs.thickness), 1e6));
    return slabs;
}

double lowest_z(const WarpMesh& m, std::uint32_t a, std::uint32_t b) {
    return std::min(m.pos(a)[2], m.pos(b)[2]);
}
double lowest_z(const WarpMesh& m, std::uint32_t t) {
    const auto tv = m.tri(t);
    return std::min(lowest_z(m, tv[0], tv[1]), m.pos(tv[2])[2]);
}

/// Per slab, what emit(t, push) pushes for each live triangle t (push(slab, item)), in triangle
/// order: each worker sweeps one range of triangles, and the ranges are joined in order.
/// Items filed under slabs: visit(i, push, w) for each i in [0, n), on all threads (w is the worker,
/// for its scratch), where push(slab, item) files an item under a slab; then each slab's items are
/// appended to out[slab], the workers' parts in order (so in i order). The mesh is only read meanwhile.
template <class Item, class Visit>
void gather_by_slab(std::size_t n, std::size_t slab_count, unsigned threads,
                    std::vector<std::vector<Item>>& out, Visit&& visit) {
    const unsigned workers = resolve_threads(threads);
    std::vector<std::vector<std::vector<Item>>> parts(workers);
    parallel_ranges(n, workers, [&](std::size_t w, std::size_t begin, std::size_t end) {
        // Local until done: the workers' vectors share cache lines.
        std::vector<std::vector<Item>> mine(slab_count);
        auto push = [&](std::size_t slab, const Item& item) { mine[slab].push_back(item); };
        for (std::size_t i = begin; i < end; ++i) visit(i, push, w);
        parts[w] = std::move(mine);
    });
    parallel_for(slab_count, workers, [&](std::size_t s0, std::size_t s1) {
        for (std::size_t slab = s0; slab < s1; ++slab) {
            std::size_t total = out[slab].size();
            for (const auto& part : parts) total += part[slab].size();
            out[slab].reserve(total);
            for (auto& part : parts) {
                out[slab].insert(out[slab].end(), part[slab].begin(), part[slab].end());
                part[slab] = {};
            }
        }
    });
}

/// The items emit(t, push) files for every live triangle t, per slab in triangle order.
template <class Item, class Emit>
std::vector<std::vector<Item>> collect_by_slab(const WarpMesh& m, const Slabs& slabs, unsigned threads,
                                               Emit&& emit) {
    std::vector<std::vector<Item>> out(slabs.count);
    gather_by_slab<Item>(m.triangle_count(), slabs.count, threads, out,
                         [&](std::size_t i, auto&& push, std::size_t) {
                             const auto t = static_cast<std::uint32_t>(i);
                             if (m.alive(t)) emit(t, push);
                         });
    return out;
}

/// Runs work(slab, scratch) for every slab: the even ones at once, then the odd ones.
template <class Work>
void for_each_slab(std::size_t slabs, unsigned threads, std::vector<WarpScratch>& scratch, Work&& work) {
    const unsigned workers = resolve_threads(threads);
    if (scratch.size() < workers) scratch.resize(workers);
    for (std::size_t parity = 0; parity < 2; ++parity) {
        const std::size_t n = (slabs + 1 - parity) / 2;
        std::atomic<std::size_t> next{0};
        const auto used = static_cast<unsigned>(std::min<std::size_t>(workers, n));
        parallel_for(used, used, [&](std::size_t w0, std::size_t w1) {
            for (std::size_t w = w0; w < w1; ++w)
                for (std::size_t i; (i = next.fetch_add(1)) < n;) work(2 * i + parity, scratch[w]);
        });
    }
}

/// The triangles the altitude and final passes start from, as one sweep over the mesh finds them:
/// per worker, in id order, t << 2 | the bits below; and the longest edge.
struct Found {
    static constexpr std::uint64_t flat = 1;       // may be flat (altitude pass)
    static constexpr std::uint64_t short_edge = 2; // may have a short edge (final pass)
    double longest = 0;
    std::vector<std::vector<std::uint64_t>> items;
};

Found sweep_after_corners(const WarpMesh& m, double eta, double epsilon, unsigned threads) {
    const unsigned workers = resolve_threads(threads);
    Found found;
    found.items.resize(workers);
    std::vector<double> longest2(workers, 0.0);
    parallel_ranges(m.triangle_count(), workers, [&](std::size_t w, std::size_t t0, std::size_t t1) {
        std::vector<std::uint64_t> items; // local until done: the workers' vectors share lines
        double l2 = 0;
        for (auto t = static_cast<std::uint32_t>(t0); t < t1; ++t) {
            if (!m.alive(t)) continue;
            const SquaredShape shape = squared_shape(m, t);
            l2 = std::max(l2, shape.longest());
            const std::uint64_t bits = (shape.may_be_flat(eta) ? Found::flat : 0) |
                                       (shape.may_have_short_edge(epsilon) ? Found::short_edge : 0);
            if (bits != 0) items.push_back(std::uint64_t{t} << 2 | bits);
        }
        longest2[w] = l2;
        found.items[w] = std::move(items);
    });
    found.longest = std::sqrt(*std::max_element(longest2.begin(), longest2.end()));
    return found;
}

/// Triangles per slab that a later pass is to look at (a superset: it checks each again).
using SlabLists = std::vector<std::vector<std::uint32_t>>;

/// The altitude pass, from what the sweep found. It also lists, per slab, the triangles that may
/// have a short edge: those the sweep found, and after each flattening those around the apex (every
/// triangle a flattening changes or makes is there). A triangle with a short edge when the pass
/// ends is then listed: one the pass did not change had that edge at the sweep. So the final pass
/// need not sweep the mesh again.
void altitude_pass(WarpMesh& m, double eta, double epsilon, unsigned threads,
                   std::vector<WarpScratch>& scratch, WarpStats& st, Found& found,
                   SlabLists& short_edge_triangles) {
    const Slabs slabs = make_slabs(m);
    // One sweep over the triangles there are at the start, in id order per slab: those flat at the
    // start, and those a flattening before them (in the same slab) makes flat, as a serial sweep over
    // all of them would find. Triangles the pass makes are left to the passes after it: re-queuing
    // them lets one vertex collect an unbounded fan of flattenings. A flattening's two new triangles
    // take the ids of the two it replaces (WarpMesh::replace_pair), so the pass marks them, one bit
    // per id (each slab marks and reads only triangles no other slab working at once reaches, as for
    // the mesh itself; atomic because 64 ids share a word).
    std::vector<std::atomic<std::uint64_t>> made_bits((m.triangle_count() + 63) / 64);
    auto made = [&](std::uint32_t t) {
        return (made_bits[t >> 6].load(std::memory_order_relaxed) >> (t & 63)) & 1;
    };
    auto mark_made = [&](std::uint32_t t) {
        made_bits[t >> 6].fetch_or(std::uint64_t{1} << (t & 63), std::memory_order_relaxed);
    };
    std::vector<std::vector<std::uint64_t>> by_slab(slabs.count);
    gather_by_slab<std::uint64_t>(
        found.items.size(), slabs.count, threads, by_slab, [&](std::size_t i, auto&& push, std::size_t) {
            for (std::uint64_t item : found.items[i])
                push(slabs.of(lowest_z(m, static_cast<std::uint32_t>(item >> 2))), item);
            found.items[i] = {};
        });
    SlabLists seeds(slabs.count);
    short_edge_triangles.assign(slabs.count, {});
    parallel_for(slabs.count, resolve_threads(threads), [&](std::size_t s0, std::size_t s1) {
        for (std::size_t slab = s0; slab < s1; ++slab) {
            for (std::uint64_t item : by_slab[slab]) {
                const auto t = static_cast<std::uint32_t>(item >> 2);
                if (item & Found::flat) seeds[slab].push_back(t);
                if (item & Found::short_edge) short_edge_triangles[slab].push_back(t);
            }
            by_slab[slab] = {};
        }
    });
    // Incidence entries for half as many flattenings again as there are seeds (two each); one that
    // finds none is refused.
    std::vector<std::size_t> entries(slabs.count);
    for (std::size_t i = 0; i < slabs.count; ++i) entries[i] = 3 * seeds[i].size() + 64;
    std::vector<TriangleRoom> rooms = m.make_rooms(std::vector<std::size_t>(slabs.count, 0), entries);
    struct alignas(64) Counts { // per slab, on its own cache line
        std::uint64_t done = 0, refused = 0;
    };
    std::vector<Counts> counts(slabs.count);
    for_each_slab(slabs.count, threads, scratch, [&](std::size_t slab, WarpScratch& s) {
        s.room = &rooms[slab];
        std::vector<std::uint32_t> later; // a min-heap of triangles made flat after their seed time
        const auto& list = seeds[slab];
        std::size_t next = 0;
        std::uint32_t last = 0;
        bool first = true;
        while (next < list.size() || !later.empty()) {
            std::uint32_t t;
            if (later.empty() || (next < list.size() && list[next] < later.front())) {
                t = list[next++];
            } else {
                std::pop_heap(later.begin(), later.end(), std::greater<>());
                t = later.back();
                later.pop_back();
            }
            if (!first && t <= last) continue;
            first = false;
            last = t;
            if (!m.alive(t) || made(t)) continue;
            if (!slabs.holds(slab, lowest_z(m, t))) {
                ++counts[slab].refused;
                continue;
            }
            if (!may_be_flat(m, t, eta)) continue;
            const Altitude alt = altitude(m, t);
            if (!(alt.height < eta)) continue;
            if (s.room->end_entry - s.room->next_entry < 2 || !m.try_flatten(t, alt.apex, alt.foot, s)) {
                ++counts[slab].refused;
                continue;
            }
            ++counts[slab].done;
            const std::array<std::uint32_t, 2> pair = s.made; // none for a flattening at the border
            for (std::uint32_t u : pair)
                if (u != detail::no_vertex) mark_made(u);
            // The apex moved: its triangles after t may be flat now.
            for (std::uint32_t u : s.tris)
                if (u > t && !made(u)) {
                    later.push_back(u);
                    std::push_heap(later.begin(), later.end(), std::greater<>());
                }
            // Every triangle the flattening changed or made is around the apex now: those that were
            // (t among them, now the first it made), and the second it made, the triangle across.
            for (std::uint32_t u : s.tris)
                if (m.alive(u) && may_have_short_edge(m, u, epsilon)) short_edge_triangles[slab].push_back(u);
            if (pair[1] != detail::no_vertex && may_have_short_edge(m, pair[1], epsilon))
                short_edge_triangles[slab].push_back(pair[1]);
        }
        s.room = nullptr;
    });
    for (const Counts& c : counts) st.altitude_collapses += c.done, st.altitude_refused += c.refused;
}

struct ShortEdge {
    double length;
    std::uint32_t a, b;
    bool operator<(const ShortEdge& o) const {
        return length != o.length ? length < o.length : a != o.a ? a < o.a : b < o.b;
    }
};

/// Collapses edges shorter than epsilon, shortest first in each slab, in up to four rounds; returns
/// (collapsed, refused). The first round's short edges are those of `short_edge_triangles` (every
/// triangle with a short edge is there, as the altitude pass left them; see there). The short edges at a
/// vertex a collapse merged into join the slab's round at once (in a heap beside its sorted list,
/// while the vertex's star is in cache), so a short edge at the start of a later round is one the
/// round before refused or left.
std::pair<std::uint64_t, std::uint64_t> general_short_edge_pass(WarpMesh& m, double epsilon, unsigned threads,
                                                                std::vector<WarpScratch>& scratch,
                                                                const SlabLists& short_edge_triangles) {
    const Slabs slabs = make_slabs(m);
    auto short_edge = [&](std::uint32_t a, std::uint32_t b, ShortEdge& out) {
        const Vec3 d = m.pos(a) - m.pos(b);
        if (!(dot(d, d) < epsilon * epsilon * (1 + 1e-9))) return false;
        out = {detail::norm(d), std::min(a, b), std::max(a, b)};
        return out.length < epsilon;
    };
    std::vector<std::vector<ShortEdge>> edges(slabs.count);
    gather_by_slab<ShortEdge>(short_edge_triangles.size(), slabs.count, threads, edges,
                              [&](std::size_t i, auto&& push, std::size_t) {
                                  ShortEdge e;
                                  for (std::uint32_t t : short_edge_triangles[i]) {
                                      if (!m.alive(t)) continue;
                                      const auto tv = m.tri(t);
                                      for (int j = 0; j < 3; ++j)
                                          if (short_edge(tv[j], tv[(j + 1) % 3], e))
                                              push(slabs.of(lowest_z(m, e.a, e.b)), e);
                                  }
                              });
    std::uint64_t collapsed = 0, refused = 0;
    for (int round = 0; round < 4; ++round) {
        // Per slab, on its own cache line: collapses done, refused, left for the next round, and the
        // edges to look at again.
        struct alignas(64) Round {
            std::uint64_t done = 0, refused = 0, left = 0;
            std::vector<ShortEdge> again;
        };
        std::vector<Round> rounds(slabs.count);
        for_each_slab(slabs.count, threads, scratch, [&](std::size_t slab, WarpScratch& s) {
            auto& list = edges[slab];
            std::sort(list.begin(), list.end());
            list.erase(
                std::unique(list.begin(), list.end(),
                            [](const ShortEdge& x, const ShortEdge& y) { return x.a == y.a && x.b == y.b; }),
                list.end());
            std::vector<ShortEdge> later; // a min-heap of the short edges at merged vertices
            const auto heap_order = [](const ShortEdge& x, const ShortEdge& y) { return y < x; };
            std::size_t next = 0;
            ShortEdge last{-1, no_vertex, no_vertex};
            while (next < list.size() || !later.empty()) {
                ShortEdge e;
                if (later.empty() || (next < list.size() && list[next] < later.front())) {
                    e = list[next++];
                } else {
                    std::pop_heap(later.begin(), later.end(), heap_order);
                    e = later.back();
                    later.pop_back();
                }
                // The same edge from both streams (or twice from the heap) is looked at once.
                if (e.a == last.a && e.b == last.b && e.length == last.length) continue;
                last = e;
                if (!slabs.holds(slab, lowest_z(m, e.a, e.b))) {
                    ++rounds[slab].left;
                    rounds[slab].again.push_back(e);
                    continue;
                }
                if (!(detail::norm(m.pos(e.a) - m.pos(e.b)) < epsilon)) continue;
                const std::uint32_t k[2] = {e.a, e.b};
                // The edge's star, for the collapse checks, tells whether the edge is still there.
                m.cluster_star(k, 2, s.tris);
                if (!m.edge_among(s.tris, e.a, e.b)) continue;
                const Vec3 candidates[3] = {0.5 * (m.pos(e.a) + m.pos(e.b)), m.pos(e.a), m.pos(e.b)};
                std::uint32_t kept = no_vertex;
                for (int c = 0; c < 3; ++c) {
                    if (m.check_collapse(k, 2, candidates[c], s, true) != WarpMesh::CollapseCheck::ok)
                        continue;
                    kept = m.apply_collapse(k, 2, candidates[c], s, true);
                    break;
                }
                if (kept != no_vertex) {
                    ++rounds[slab].done;
                    // The triangles around the merged vertex are those of the edge's star left alive.
                    ShortEdge f;
                    for (std::uint32_t t : s.tris) {
                        if (!m.alive(t)) continue;
                        for (std::uint32_t w : m.tri(t)) {
                            if (w == kept || !short_edge(kept, w, f)) continue;
                            later.push_back(f);
                            std::push_heap(later.begin(), later.end(), heap_order);
                        }
                    }
                } else {
                    ++rounds[slab].refused;
                    rounds[slab].again.push_back(e);
                }
            }
            list.clear();
        });
        std::uint64_t done = 0, left = 0;
        refused = 0;
        for (const Round& r : rounds) done += r.done, refused += r.refused, left += r.left;
        collapsed += done;
        if (done == 0 && left == 0) break;
        // The next round's short edges: those this one refused or left, still short and there.
        gather_by_slab<ShortEdge>(rounds.size(), slabs.count, threads, edges,
                                  [&](std::size_t i, auto&& push, std::size_t) {
                                      ShortEdge e;
                                      for (const ShortEdge& old : rounds[i].again)
                                          if (short_edge(old.a, old.b, e) && m.adjacent(e.a, e.b))
                                              push(slabs.of(lowest_z(m, e.a, e.b)), e);
                                  });
    }
    return {collapsed, refused};
}

/// Moves a border vertex along the border: toward the midpoint of its two border neighbours, keeping
/// the coordinate of the volume face it lies on. False when it has no such face.
/// `star`: the triangles star(v) gathered.
bool border_midpoint(const WarpMesh& m, std::uint32_t v, const std::vector<std::uint32_t>& star, double step,
                     Vec3& out, WarpScratch& s) {
    // Border neighbours: reached only as "next" or only as "previous" around v.
    std::vector<std::uint32_t>& ends = s.tmp;
    m.link_ends(v, star, ends);
    std::sort(ends.begin(), ends.end());
    std::uint32_t border[2];
    int found = 0;
    for (std::size_t i = 0; i < ends.size();) {
        std::size_t j = i;
        while (j < ends.size() && (ends[j] >> 1) == (ends[i] >> 1)) ++j;
        if (j - i == 1) {
            if (found == 2) return false;
            border[found++] = ends[i] >> 1;
        }
        i = j;
    }
    if (found != 2) return false;
    const Vec3 &p = m.pos(v), &a = m.pos(border[0]), &b = m.pos(border[1]);
    const unsigned faces = m.border_axes(p);
    out = p + step * (0.5 * (a + b) - p);
    // Stay on every volume face the vertex is on: along one face, or on the line where two meet.
    for (int axis = 0; axis < 3; ++axis)
        if ((faces >> axis) & 1) out[axis] = p[axis];
    return faces != 0;
}

/// Moves v toward the centroid of its neighbours within its tangent plane (along the border for a
/// border vertex, `on_boundary`). `star`: the triangles star(v) gathered.
bool tangential_centroid(const WarpMesh& m, std::uint32_t v, const std::vector<std::uint32_t>& star,
                         bool on_boundary, double step, Vec3& out, WarpScratch& s) {
    if (on_boundary) return border_midpoint(m, v, star, step, out, s);
    if (star.empty()) return false;
    Vec3 centroid{0, 0, 0}, normal{0, 0, 0};
    double weight = 0;
    for (std::uint32_t t : star) {
        const auto tv = m.tri(t);
        normal = normal + cross(m.pos(tv[1]) - m.pos(tv[0]), m.pos(tv[2]) - m.pos(tv[0]));
        for (std::uint32_t w : tv)
            if (w != v) centroid = centroid + m.pos(w), weight += 1;
    }
    const double len = norm(normal);
    if (!(len > 0)) return false;
    normal = (1.0 / len) * normal;
    Vec3 d = (1.0 / weight) * centroid - m.pos(v);
    d = d - dot(d, normal) * normal;
    out = m.pos(v) + step * d;
    return true;
}

/// What a round of the repair pass did in one slab (on its own cache line): changes, seeds left for
/// the next round, seeds it could not change, and the vertices its changes touched.
struct alignas(64) RepairCounts {
    std::uint64_t flips = 0, collapses = 0, moves = 0, removals = 0, left = 0;
    std::vector<std::uint32_t> kept, touched;
};

/// Improves triangle t (over the bound) by flipping one of its edges, collapsing one of its edges, or
/// moving one of its vertices within its tangent plane: the first change, in that order, that brings
/// the triangles it touches within the bound, or else the one that leaves the lowest worst badness.
/// A change is made only when it lowers the worst badness of the triangles it touches, so the sorted
/// list of badness values falls at every step and the pass cannot cycle. Returns whether it changed
/// the mesh; then every triangle it changed or made is around `touched`.
bool repair_triangle(WarpMesh& m, std::uint32_t t, double epsilon, WarpScratch& s, RepairCounts& counts,
                     std::uint32_t& touched) {
    const double coplanar = std::cos(35.0 * 3.14159265358979 / 180.0);
    const auto tv = m.tri(t);
    enum class Op { none, flip, collapse, move, remove } op = Op::none;
    double best_gain = 0, best_after = 0;
    int best_slot = 0;
    Vec3 best_target{};
    // Whether consider would take a change: prefer the lowest result; break ties by the larger
    // improvement.
    auto would_take = [&](double before, double after) {
        return after < before &&
               (op == Op::none || after < best_after || (after == best_after && before - after > best_gain));
    };
    // Takes the change when it is the best so far (true then).
    auto consider = [&](Op o, double before, double after, int slot, const Vec3& target) {
        if (would_take(before, after)) {
            op = o;
            best_after = after;
            best_gain = before - after;
            best_slot = slot;
            best_target = target;
            return true;
        }
        return false;
    };
    // Cheapest first; stop looking once a change brings its region within the bound.
    auto settled = [&] { return op != Op::none && best_after <= bound_b; };
    // A candidate is considered only when its worst badness after is below the one before and not
    // above the best so far; past that, working it out may stop early.
    auto limit = [&](double before) {
        detail::BadnessLimit l;
        l.at_least = before;
        if (op != Op::none) l.above = best_after;
        return l;
    };
    // The stars of t's vertices, each gathered once for every candidate, when one first needs it
    // (a flip that settles needs two of the three): nothing changes the mesh until the chosen one is
    // made. Whether each vertex is on the boundary, worked out when first asked.
    bool gathered[3] = {false, false, false};
    auto star_of = [&](int slot) -> const std::vector<std::uint32_t>& {
        if (!gathered[slot]) m.star(tv[slot], s.stars[slot]), gathered[slot] = true;
        return s.stars[slot];
    };
    // Considers flipping the edge at `slot`, with the two stars flip_candidate reads.
    auto try_flip = [&](int slot, double min_normal_cos) {
        star_of((slot + 1) % 3), star_of((slot + 2) % 3);
        double before = 0, after = 0;
        // The test against the triangles beyond the quad only for a flip that would be taken.
        if (m.flip_candidate(t, slot, min_normal_cos, epsilon, before, after, s.stars, &s) &&
            would_take(before, after) && !m.flip_folds_beyond(t, slot, s.stars))
            consider(Op::flip, before, after, slot, {});
    };
    int boundary_known[3] = {-1, -1, -1};
    auto on_boundary = [&](int slot) {
        if (boundary_known[slot] < 0)
            boundary_known[slot] = m.is_boundary_vertex(tv[slot], star_of(slot), s.tmp);
        return boundary_known[slot] == 1;
    };
    // The worst badness around each vertex now, also worked out when first asked: it is the "before"
    // of every move of that vertex, and the worst around an edge (a collapse's "before") is the worse
    // of its two ends'.
    double worst_known[3] = {-1, -1, -1};
    auto worst_around = [&](int slot) {
        if (worst_known[slot] < 0)
            worst_known[slot] = m.star_badness(star_of(slot), tv[slot], m.pos(tv[slot]), epsilon);
        return worst_known[slot];
    };
    // Considers moving the vertex at `slot` (its star in s.tris) to the best of `count` points: the
    // one of least badness after that folds nothing, the first of them on a tie. The fold test,
    // which costs far more than the badness, runs in order of badness and stops at the first point
    // that passes it: the same point a test of every candidate in turn would take.
    struct Candidate {
        double after;
        int index;
    };
    constexpr int most_points = 2 + 32; // the tangential candidates: centroid, half-way, four rings of 8
    auto move_to_best = [&](int slot, double before, const Vec3* points, int count, bool boundary) {
        const std::uint32_t v = tv[slot];
        Candidate better[most_points];
        int kept = 0;
        const detail::BadnessLimit l = limit(before);
        for (int c = 0; c < count && kept < most_points; ++c) {
            const double after = m.star_badness(s.tris, v, points[c], epsilon, l);
            if (!(after < before) || (op != Op::none && after > best_after)) continue;
            better[kept++] = {after, c};
        }
        std::stable_sort(better, better + kept,
                         [](const Candidate& a, const Candidate& b) { return a.after < b.after; });
        for (int i = 0; i < kept; ++i) {
            const Vec3& q = points[better[i].index];
            if (m.folds(v, q, detail::no_vertex, s, true, boundary, /*space_test=*/true,
                        /*neighbours_always=*/true))
                continue;
            consider(Op::move, before, better[i].after, slot, q);
            return;
        }
    };
    // Flips first, the longest edge's first (the usual cure of a triangle with a wide angle): the
    // first that brings the two triangles within the bound is taken.
    int by_length[3] = {0, 1, 2};
    double length2[3];
    for (int slot = 0; slot < 3; ++slot) {
        const Vec3 d = m.pos(tv[(slot + 1) % 3]) - m.pos(tv[slot]);
        length2[slot] = dot(d, d);
    }
    std::stable_sort(by_length, by_length + 3, [&](int a, int b) { return length2[a] > length2[b]; });
    for (int slot : by_length) {
        try_flip(slot, coplanar);
        if (settled()) break;
    }
    bool chosen_checked = false; // the last collapse check was of the change chosen
    // Then collapses, the shortest edge's first (the usual cure of a needle), at its midpoint or
    // either end; again the first that brings its region within the bound is taken.
    for (int n = 2; n >= 0 && !settled(); --n) {
        const int slot = by_length[n];
        const std::uint32_t k[2] = {tv[slot], tv[(slot + 1) % 3]};
        // cluster_star(k, 2) from the two stars (unchanged until a change is made).
        s.around.clear();
        for (std::uint32_t u : star_of(slot)) m.add_to_cluster_star(k, 0, u, s.around);
        for (std::uint32_t u : star_of((slot + 1) % 3)) m.add_to_cluster_star(k, 1, u, s.around);
        const double before = std::max(worst_around(slot), worst_around((slot + 1) % 3));
        const Vec3 targets[3] = {0.5 * (m.pos(k[0]) + m.pos(k[1])), m.pos(k[0]), m.pos(k[1])};
        bool star_in_tris = false; // the collapse check's copy of it
        for (const Vec3& target : targets) {
            const double after = m.cluster_badness(s.around, k, 2, target, epsilon, limit(before));
            if (!(after < before) || (op != Op::none && after > best_after)) continue;
            if (!star_in_tris) s.tris = s.around, star_in_tris = true;
            if (m.check_collapse(k, 2, target, s, true) != WarpMesh::CollapseCheck::ok) continue;
            consider(Op::collapse, before, after, slot, target);
            if (settled()) {
                chosen_checked = true; // nothing below runs: s.tris and s.roles stay this check's
                break;
            }
        }
    }
    // A vertex that started off grid edges (an MC33 vertex inside a cube) may go, its link polygon
    // filled with new triangles: in a tunnel narrower than epsilon no collapse keeps the topology.
    WarpMesh::Removal removal, best_removal;
    for (int slot = 0; slot < 3 && !settled(); ++slot) {
        const std::uint32_t v = tv[slot];
        if (!m.started_off_grid_edges(v)) continue;
        const double before = worst_around(slot);
        if (consider(Op::remove, before, m.plan_removal(v, epsilon, removal, s), slot, {}))
            best_removal = removal;
    }
    for (int slot = 0; slot < 3 && !settled(); ++slot) {
        const std::uint32_t v = tv[slot];
        const std::vector<std::uint32_t>& star = star_of(slot);
        const double before = worst_around(slot);
        Vec3 centroid;
        if (!tangential_centroid(m, v, star, on_boundary(slot), 1.0, centroid, s)) continue;
        // The tangential centroid, half-way to it, and rings of points around the vertex in the
        // plane it may move in: its tangent plane, or for a border vertex the volume face.
        Vec3 basis[2] = {};
        int dims = 0;
        if (!on_boundary(slot)) {
            const Vec3 normal = m.star_normal(star);
            const Vec3 axis = std::abs(normal[0]) < 0.9 ? Vec3{1, 0, 0} : Vec3{0, 1, 0};
            basis[0] = cross(normal, axis);
            basis[0] = (1.0 / norm(basis[0])) * basis[0];
            basis[1] = cross(normal, basis[0]);
            dims = 2;
        } else {
            const unsigned faces = m.border_axes(m.pos(v));
            for (int a = 0; a < 3; ++a) {
                if ((faces >> a) & 1) continue;
                Vec3 e{0, 0, 0};
                e[a] = 1;
                basis[dims++] = e;
                if (dims == 2) break;
            }
        }
        Vec3 candidates[most_points];
        int n = 0;
        candidates[n++] = centroid;
        candidates[n++] = m.pos(v) + 0.5 * (centroid - m.pos(v));
        static constexpr double ring[8][2] = {
            {1, 0},  {0.70710678, 0.70710678},   {0, 1},  {-0.70710678, 0.70710678},
            {-1, 0}, {-0.70710678, -0.70710678}, {0, -1}, {0.70710678, -0.70710678}};
        for (double radius : {0.05, 0.1, 0.25, 0.4}) {
            for (int d = 0; d < 8 && dims > 0; ++d) {
                if (dims == 1 && d % 4 != 0) continue;
                Vec3 offset = ring[d][0] * basis[0];
                if (dims == 2) offset = offset + ring[d][1] * basis[1];
                candidates[n++] = m.pos(v) + radius * offset;
            }
        }
        s.tris = star; // for the fold tests
        // The centroid and the half-way point first (either may settle it), then the rings.
        move_to_best(slot, before, candidates, 2, on_boundary(slot));
        if (!settled()) move_to_best(slot, before, candidates + 2, n - 2, on_boundary(slot));
    }
    // Then: a vertex step along a grid axis, staying within half a voxel of where Marching Cubes
    // put it (for surfaces too rough for a tangent plane to mean much, such as noise).
    for (int slot = 0; slot < 3 && op == Op::none; ++slot) {
        const std::uint32_t v = tv[slot];
        if (on_boundary(slot)) continue;
        const std::vector<std::uint32_t>& star = star_of(slot);
        const double before = worst_around(slot);
        s.tris = star; // for the fold tests
        Vec3 steps[24];
        int n = 0;
        for (double step : {0.1, 0.2, 0.3, 0.4}) {
            for (int axis = 0; axis < 6; ++axis) {
                Vec3 q = m.pos(v);
                q[axis / 2] += axis % 2 ? -step : step;
                if (norm(q - m.original_pos(v)) <= 0.5) steps[n++] = q;
            }
        }
        move_to_best(slot, before, steps, n, false);
    }
    // Last resort: a flip between triangles up to 60 degrees apart.
    for (int slot = 0; slot < 3 && op == Op::none; ++slot) try_flip(slot, 0.5);
    switch (op) {
    case Op::none:
        return false;
    case Op::flip:
        m.apply_flip(t, best_slot, s);
        touched = tv[(best_slot + 2) % 3]; // in both new triangles
        ++counts.flips;
        break;
    case Op::collapse: {
        const std::uint32_t k[2] = {tv[best_slot], tv[(best_slot + 1) % 3]};
        touched = m.apply_collapse(k, 2, best_target, s, chosen_checked);
        ++counts.collapses;
        break;
    }
    case Op::remove: {
        if (!m.apply_removal(best_removal, s)) return false;
        // The new triangles are around the polygon's vertices: all but one go on the list here, once.
        touched = best_removal.tris[0][0];
        const auto first = std::ptrdiff_t(counts.touched.size());
        for (int i = 0; i < best_removal.count; ++i)
            for (std::uint32_t x : best_removal.tris[std::size_t(i)])
                if (x != touched && std::find(counts.touched.begin() + first, counts.touched.end(), x) ==
                                        counts.touched.end())
                    counts.touched.push_back(x);
        ++counts.removals;
        break;
    }
    case Op::move:
        m.set_pos(tv[best_slot], best_target);
        m.leave_grid_edge(tv[best_slot]);
        touched = tv[best_slot];
        ++counts.moves;
        break;
    }
    return true;
}

bool over_bound(const WarpMesh& m, std::uint32_t t, double epsilon) {
    const auto tv = m.tri(t);
    return may_exceed_bound(m.pos(tv[0]), m.pos(tv[1]), m.pos(tv[2]), epsilon) &&
           triangle_badness(m.pos(tv[0]), m.pos(tv[1]), m.pos(tv[2]), epsilon) > bound_b;
}

/// Repairs the triangles over the bound, in rounds until a round changes nothing. Each round takes
/// the triangles over the bound at its start, slab by slab in id order, and after each change the
/// triangles it left over the bound around the vertex it touched (while their stars are still in
/// cache), up to a quarter as many again as the slab had seeds. Only the first round sweeps the mesh: a
/// triangle over the bound at the start of a later round was one the round before could not change,
/// one in another slab, or one around a change past that limit.
/// Returns how many triangles it left over the bound.
std::uint64_t repair_pass(WarpMesh& m, double epsilon, unsigned threads, std::vector<WarpScratch>& scratch,
                          WarpStats& st) {
    const Slabs slabs = make_slabs(m);
    auto seeds = collect_by_slab<std::uint32_t>(m, slabs, threads, [&](std::uint32_t t, auto&& push) {
        if (over_bound(m, t, epsilon)) push(slabs.of(lowest_z(m, t)), t);
    });
    for (int round = 0; round < 16; ++round) {
        // Two incidence entries per seed for flips (about half the changes are flips, so that leaves
        // room for the follow-ups' flips too; a change that might not find room waits for the next
        // round), and room for four vertex removals more (each up to removal_link_max - 2 new
        // triangles, with three entries each). A flip's triangles keep the ids of the two it replaces.
        constexpr std::size_t removal_triangles = 4 * (detail::removal_link_max - 2);
        auto limit = [](std::size_t seed_count) { return seed_count + seed_count / 4 + 64; };
        std::vector<std::size_t> entries(slabs.count);
        for (std::size_t i = 0; i < slabs.count; ++i)
            entries[i] = 2 * seeds[i].size() + 3 * removal_triangles;
        std::vector<TriangleRoom> rooms =
            m.make_rooms(std::vector<std::size_t>(slabs.count, removal_triangles), entries);
        std::vector<RepairCounts> counts(slabs.count);
        for_each_slab(slabs.count, threads, scratch, [&](std::size_t slab, WarpScratch& s) {
            s.room = &rooms[slab];
            RepairCounts& c = counts[slab];
            std::vector<std::uint32_t>& queue = seeds[slab];
            const std::size_t most = limit(queue.size());
            for (std::size_t q = 0; q < queue.size(); ++q) {
                const std::uint32_t t = queue[q];
                if (!m.alive(t)) continue;
                if (!slabs.holds(slab, lowest_z(m, t))) {
                    ++c.left;
                    c.kept.push_back(t);
                    continue;
                }
                if (!over_bound(m, t, epsilon)) continue;
                if (s.room->end_entry - s.room->next_entry < 2) {
                    ++c.left; // no room for a flip
                    c.kept.push_back(t);
                    continue;
                }
                const std::size_t first_touched = c.touched.size();
                std::uint32_t vertex = no_vertex;
                if (!repair_triangle(m, t, epsilon, s, c, vertex)) {
                    c.kept.push_back(t);
                    continue;
                }
                c.touched.push_back(vertex);
                if (queue.size() >= most) continue; // left to the next round
                for (std::size_t i = first_touched; i < c.touched.size(); ++i) {
                    m.star(c.touched[i], s.tris);
                    for (std::uint32_t u : s.tris)
                        if (queue.size() < most && over_bound(m, u, epsilon)) queue.push_back(u);
                }
                if (queue.size() < most) c.touched.resize(first_touched);
            }
            queue.clear();
            s.room = nullptr;
        });
        std::uint64_t changes = 0;
        for (const RepairCounts& c : counts) {
            st.repair_flips += c.flips;
            st.repair_collapses += c.collapses;
            st.repair_moves += c.moves;
            st.repair_removals += c.removals;
            changes += c.flips + c.collapses + c.moves + c.removals + c.left;
        }
        if (changes == 0) {
            // What is over the bound now is what this round could not change.
            std::vector<std::uint32_t> left;
            for (const RepairCounts& c : counts)
                for (std::uint32_t t : c.kept)
                    if (m.alive(t) && over_bound(m, t, epsilon)) left.push_back(t);
            std::sort(left.begin(), left.end());
            return std::uint64_t(std::unique(left.begin(), left.end()) - left.begin());
        }
        // The next round's seeds, as a sweep would find them: per slab, in id order.
        for (auto& list : seeds) list.clear();
        gather_by_slab<std::uint32_t>(counts.size(), slabs.count, threads, seeds,
                                      [&](std::size_t i, auto&& push, std::size_t w) {
                                          WarpScratch& s = scratch[w]; // for_each_slab made one per worker
                                          auto add = [&](std::uint32_t t) {
                                              if (m.alive(t) && over_bound(m, t, epsilon))
                                                  push(slabs.of(lowest_z(m, t)), t);
                                          };
                                          for (std::uint32_t t : counts[i].kept) add(t);
                                          for (std::uint32_t v : counts[i].touched) {
                                              m.star(v, s.tris);
                                              for (std::uint32_t t : s.tris) add(t);
                                          }
                                      });
        parallel_for(seeds.size(), resolve_threads(threads), [&](std::size_t l0, std::size_t l1) {
            for (std::size_t l = l0; l < l1; ++l) {
                std::sort(seeds[l].begin(), seeds[l].end());
                seeds[l].erase(std::unique(seeds[l].begin(), seeds[l].end()), seeds[l].end());
            }
        });
    }
    // Out of rounds: the next round's seeds are what is over the bound.
    std::uint64_t left = 0;
    for (const auto& list : seeds) left += list.size();
    return left;
}

} // namespace

namespace {

/// Whether the live triangles a and b meet (detail::triangles_meet on the mesh as it is).
bool live_triangles_meet(const WarpMesh& m, std::uint32_t a, std::uint32_t b) {
    if (!m.alive(a) || !m.alive(b)) return false;
    const auto ta = m.tri(a), tb = m.tri(b);
    const Vec3 pa[3] = {m.pos(ta[0]), m.pos(ta[1]), m.pos(ta[2])};
    const Vec3 pb[3] = {m.pos(tb[0]), m.pos(tb[1]), m.pos(tb[2])};
    return detail::triangles_meet(pa, ta.data(), pb, tb.data());
}

/// Moves interior vertex v a little so that `apart()` holds: by the first step of 0.05-0.25 voxel
/// (each step along each of `directions` in turn) that keeps v's triangles within the bound (or no
/// worse than they are), folds none, passes the guard in space where it is on, and after which
/// apart() is true. False, with v where it was, when none does.
template <class Apart>
bool nudge_apart(WarpMesh& m, std::uint32_t v, const Vec3* directions, int count, double epsilon,
                 WarpScratch& s, std::vector<std::uint32_t>& star, Apart&& apart) {
    m.star(v, star);
    if (m.is_boundary_vertex(v, star, s.tmp)) return false;
    const double allowed = std::max(m.star_badness(star, v, m.pos(v), epsilon), bound_b);
    for (double step : {0.05, 0.1, 0.15, 0.25}) {
        for (int d = 0; d < count; ++d) {
            const Vec3 from = m.pos(v);
            const Vec3 to = detail::to_float_grid(from + step * directions[d]);
            if (m.star_badness(star, v, to, epsilon) > allowed) continue;
            s.tris = star;
            if (m.folds(v, to, detail::no_vertex, s, true, false)) continue;
            m.set_pos(v, to);
            if (!apart()) {
                m.set_pos(v, from);
                continue;
            }
            m.leave_grid_edge(v);
            return true;
        }
    }
    return false;
}

/// Where the guard is on, moves a vertex of each pair of triangles that meet (a crossing the guard let
/// through because the mesh had it already, such as Marching Cubes' own on samples exactly at iso) a
/// little, so that the two no longer meet: nudge_apart along a grid axis or the triangle's normal.
/// Returns the pairs mended.
std::uint64_t untangle(WarpMesh& m, const std::vector<TrianglePair>& pairs, double epsilon, WarpScratch& s) {
    std::uint64_t mended = 0;
    std::vector<std::uint32_t> star;
    for (const TrianglePair& pair : pairs) {
        if (!live_triangles_meet(m, pair.first, pair.second)) continue;
        bool done = false;
        for (std::uint32_t t : {pair.first, pair.second}) {
            const auto tv = m.tri(t);
            const Vec3 normal = cross(m.pos(tv[1]) - m.pos(tv[0]), m.pos(tv[2]) - m.pos(tv[0]));
            const double length = norm(normal);
            Vec3 directions[8] = {{1, 0, 0}, {-1, 0, 0}, {0, 1, 0}, {0, -1, 0},
                                  {0, 0, 1}, {0, 0, -1}, {0, 0, 0}, {0, 0, 0}};
            int count = 6;
            if (length > 0)
                directions[count++] = (1 / length) * normal, directions[count++] = (-1 / length) * normal;
            for (int slot = 0; slot < 3 && !done; ++slot)
                done = nudge_apart(m, tv[slot], directions, count, epsilon, s, star,
                                   [&] { return !live_triangles_meet(m, pair.first, pair.second); });
            if (done) break;
        }
        mended += done;
    }
    return mended;
}

/// An edge of triangle `tri` along a diagonal of a unit grid face, between two vertices at grid
/// corners: the face (its lowest corner and the axis it is across) and which of its two diagonals.
struct FaceDiagonal {
    std::array<double, 3> corner;
    int axis, diagonal;
    std::uint32_t tri, a, b;
    auto key() const { return std::tuple(corner[2], corner[1], corner[0], axis, diagonal, tri); }
};

/// Sets apart two sheets that touch where a grid face has both its diagonals as mesh edges. On
/// samples exactly at iso, Marching Cubes puts vertices at grid corners; where the four corners of a
/// face are on the surface, the cubes on either side of it can each lay an edge along it, along
/// opposite diagonals, with their triangles on their own side: two ridges touching at the face's
/// centre, which no change of the passes made and no check of theirs sees (docs/warping.md,
/// Finding 8). One end of one diagonal moves off the face to its triangles' side (nudge_apart).
/// Only vertices at grid corners are looked at, so a surface with none costs one sweep. Returns the
/// faces set apart.
std::uint64_t part_crossed_diagonals(WarpMesh& m, double epsilon, unsigned threads, WarpScratch& s) {
    auto at_corner = [](const Vec3& p) {
        return p[0] == std::floor(p[0]) && p[1] == std::floor(p[1]) && p[2] == std::floor(p[2]);
    };
    const unsigned workers = detail::resolve_threads(threads);
    std::vector<std::vector<std::uint32_t>> found(workers);
    detail::parallel_ranges(m.vertex_count(), workers,
                            [&](std::size_t w, std::size_t begin, std::size_t end) {
                                for (std::size_t v = begin; v < end; ++v)
                                    if (at_corner(m.pos(std::uint32_t(v))))
                                        found[w].push_back(std::uint32_t(v));
                            });
    std::vector<FaceDiagonal> diagonals;
    std::vector<std::uint32_t> star;
    for (const auto& part : found)
        for (std::uint32_t v : part) {
            m.star(v, star);
            const Vec3 p = m.pos(v);
            for (std::uint32_t t : star) {
                const auto tv = m.tri(t);
                for (std::uint32_t w : tv) {
                    if (w <= v) continue; // each edge once per triangle, from its lower end
                    const Vec3 q = m.pos(w);
                    int axis = -1, apart = 0;
                    for (int k = 0; k < 3; ++k) {
                        const double d = std::abs(p[k] - q[k]);
                        if (d == 0) axis = k;
                        apart += d == 1;
                    }
                    if (axis < 0 || apart != 2 || !at_corner(q)) continue;
                    const int k1 = (axis + 1) % 3, k2 = (axis + 2) % 3;
                    FaceDiagonal f{{std::min(p[0], q[0]), std::min(p[1], q[1]), std::min(p[2], q[2])},
                                   axis,
                                   (p[k1] < q[k1]) == (p[k2] < q[k2]) ? 0 : 1,
                                   t,
                                   v,
                                   w};
                    diagonals.push_back(f);
                }
            }
        }
    std::sort(diagonals.begin(), diagonals.end(),
              [](const FaceDiagonal& x, const FaceDiagonal& y) { return x.key() < y.key(); });
    std::uint64_t parted = 0;
    for (std::size_t i = 0; i < diagonals.size();) {
        std::size_t j = i;
        auto same_face = [&](const FaceDiagonal& x, const FaceDiagonal& y) {
            return x.corner == y.corner && x.axis == y.axis;
        };
        while (j < diagonals.size() && same_face(diagonals[j], diagonals[i])) ++j;
        std::size_t split = i;
        while (split < j && diagonals[split].diagonal == 0) ++split;
        const std::size_t face_begin = i;
        i = j;
        if (split == face_begin || split == j) continue; // one diagonal only
        auto all_apart = [&] {
            for (std::size_t x = face_begin; x < split; ++x)
                for (std::size_t y = split; y < j; ++y)
                    if (live_triangles_meet(m, diagonals[x].tri, diagonals[y].tri)) return false;
            return true;
        };
        if (all_apart()) continue;
        // The diagonal whose triangles lie all on one side of the face moves an end to that side.
        bool done = false;
        for (int which = 0; which < 2 && !done; ++which) {
            const std::size_t b0 = which == 0 ? face_begin : split, b1 = which == 0 ? split : j;
            const FaceDiagonal& d = diagonals[b0];
            const double plane = d.corner[d.axis];
            int side = 0;
            bool one_side = true;
            for (std::size_t x = b0; x < b1; ++x) {
                const auto tv = m.tri(diagonals[x].tri);
                for (std::uint32_t u : tv) {
                    const double h = m.pos(u)[d.axis] - plane;
                    if (h == 0) continue;
                    const int sign = h > 0 ? 1 : -1;
                    one_side &= side == 0 || side == sign;
                    side = sign;
                }
            }
            if (!one_side || side == 0) continue;
            Vec3 direction{0, 0, 0};
            direction[d.axis] = side;
            for (std::uint32_t v : {d.a, d.b}) {
                if (done) break;
                done = nudge_apart(m, v, &direction, 1, epsilon, s, star, all_apart);
            }
        }
        parted += done;
    }
    return parted;
}

} // namespace

void warp_mesh(Mesh& mesh, const std::array<std::size_t, 3>& grid_dims, const WarpOptions& options,
               WarpStats* stats) {
    WarpStats local;
    WarpStats& st = stats ? *stats : local;
    // The editable mesh takes the input's arrays over; write() gives them back, compacted.
    WarpMesh m(mesh, grid_dims, options.threads);
    auto progress = [&](double fraction) {
        if (options.progress) options.progress("warp", fraction);
    };

    progress(0);
    if (!options.guarded.empty() || options.guard_everywhere) {
        std::vector<std::uint64_t> keys;
        for (const GridBox& b : options.guarded) {
            const Vec3 lo{b.lo[0], b.lo[1], b.lo[2]}, hi{b.hi[0], b.hi[1], b.hi[2]};
            std::uint64_t c0[3], c1[3];
            for (int a = 0; a < 3; ++a)
                c0[a] = WarpMesh::guard_cell_coordinate(lo[a]),
                c1[a] = WarpMesh::guard_cell_coordinate(hi[a]);
            for (std::uint64_t z = c0[2]; z <= c1[2]; ++z)
                for (std::uint64_t y = c0[1]; y <= c1[1]; ++y)
                    for (std::uint64_t x = c0[0]; x <= c1[0]; ++x) keys.push_back(z << 42 | y << 21 | x);
        }
        std::sort(keys.begin(), keys.end());
        keys.erase(std::unique(keys.begin(), keys.end()), keys.end());
        m.guard(std::move(keys), options.guard_everywhere, options.threads);
    }
    double t0 = seconds_now();
    // Where sheets come close, found on the mesh as Marching Cubes made it (checked after the warp).
    CloseSheets close;
    if (options.check_close_sheets && !options.check_intersections)
        close = find_close_sheets(m, grid_dims, options.threads);
    const double close_s = seconds_now() - t0;
    t0 = seconds_now();
    const CornerResult corners = short_edge_pass(m, options.epsilon, grid_dims, options.threads);
    st.clusters = corners.clusters;
    st.clusters_refused = corners.refused;
    st.vertices_pushed = corners.pushed;
    st.bubbles_dropped = corners.bubbles;
    st.bubbles_euler = corners.bubble_euler;
    double t1 = seconds_now();
    st.short_edges_s = t1 - t0;
    progress(0.25);

    // One sweep for what the altitude and final passes start from (see altitude_pass). From here on no
    // change may make an edge longer than the cap (at least 4 voxels, and never below an edge there
    // is): the slab passes rely on it.
    Found found = sweep_after_corners(m, options.eta, options.epsilon, options.threads);
    m.set_edge_cap(std::max(4.0, found.longest * (1 + 1e-9)));
    std::vector<WarpScratch> scratch;
    SlabLists short_edge_triangles;
    altitude_pass(m, options.eta, options.epsilon, options.threads, scratch, st, found, short_edge_triangles);
    t0 = seconds_now();
    st.altitudes_s = t0 - t1;
    progress(0.5);

    const auto [collapsed, refused] =
        general_short_edge_pass(m, options.epsilon, options.threads, scratch, short_edge_triangles);
    short_edge_triangles = {};
    st.final_collapses = collapsed;
    st.final_refused = refused;
    t1 = seconds_now();
    st.final_short_edges_s = t1 - t0;
    progress(0.75);

    st.over_bound_left = options.repair ? repair_pass(m, options.epsilon, options.threads, scratch, st) : 0;
    if (options.repair) {
        if (scratch.empty()) scratch.resize(1);
        st.diagonals_parted = part_crossed_diagonals(m, options.epsilon, options.threads, scratch[0]);
    }
    st.repair_s = seconds_now() - t1;
    progress(1);
    st.guard_refusals = 0;
    for (const WarpScratch& w : scratch) st.guard_refusals += w.guard_refusals;
    st.guard_refusals += corners.guard_refusals;

    // Triangles left over the bound: in every case seen, a crossing that an early change made had
    // blocked their repair (docs/warping.md, Finding 9), so the mesh is checked for crossings, and
    // warp_mesh_until_clear warps again guarded around them.
    st.checked_for_bound =
        !options.check_intersections && options.rewarp_over_bound && st.over_bound_left > 0;
    constexpr std::size_t keep = 1000;
    auto record = [&](const SelfIntersections& found) {
        st.intersections_checked = true;
        st.crossing_pairs = found.pairs;
        st.crossings.clear();
        for (const TrianglePair& pair : found.listed) {
            GridBox b;
            b.lo = {std::numeric_limits<double>::infinity(), std::numeric_limits<double>::infinity(),
                    std::numeric_limits<double>::infinity()};
            b.hi = {-b.lo[0], -b.lo[1], -b.lo[2]};
            for (std::uint32_t t : {pair.first, pair.second})
                for (std::uint32_t v : m.tri(t)) {
                    const Vec3 p = m.pos(v);
                    for (int a = 0; a < 3; ++a)
                        b.lo[a] = std::min(b.lo[a], p[a]), b.hi[a] = std::max(b.hi[a], p[a]);
                }
            st.crossings.push_back(b);
        }
    };
    // The checks take a stage of their own on the progress bar: on a large folded scan they take
    // seconds after the warp's last pass.
    auto check_progress = [&](double fraction) {
        if (options.progress) options.progress("check", fraction);
    };
    if (options.check_intersections || st.checked_for_bound) {
        t0 = seconds_now();
        check_progress(0);
        SelfIntersections found = m.crossings(options.threads, keep);
        st.untangled = 0;
        if (found.pairs > 0 && m.guarded()) {
            if (scratch.empty()) scratch.resize(1);
            st.untangled = untangle(m, found.listed, options.epsilon, scratch[0]);
            if (st.untangled > 0) found = m.crossings(options.threads, keep);
        }
        record(found);
        st.check_s = seconds_now() - t0;
        check_progress(1);
    } else if (options.check_close_sheets) {
        // The whole mesh unchecked: the places where sheets come close are checked, and any crossing
        // found there makes warp_mesh_until_clear warp again as after the whole check.
        t0 = seconds_now();
        st.close_sheets_checked = true;
        st.close_sheet_places = close.places;
        if (close.places > 0) {
            check_progress(0);
            const std::vector<std::uint32_t> near = triangles_near(m, close, options.threads);
            st.close_sheet_triangles = near.size();
            const SelfIntersections found = m.crossings_among(near, options.threads, keep);
            st.close_sheet_pairs = found.pairs;
            if (found.pairs > 0) record(found);
            check_progress(1);
        }
        st.check_s = close_s + seconds_now() - t0;
    }
    st.max_displacement = m.max_displacement(options.threads);
    m.write(mesh, options.threads);
}

namespace {

/// Triangles of `mesh` over the bound (B > 1.5 or an edge shorter than epsilon), grid units.
std::uint64_t over_bound_count(const Mesh& mesh, double epsilon) {
    std::uint64_t count = 0;
    const float* pos = mesh.positions.data();
    const std::uint32_t* tri = mesh.triangles.data();
    for (std::size_t t = 0, n = mesh.triangle_count(); t < n; ++t) {
        auto p = [&](int c) {
            const float* q = pos + 3 * std::size_t{tri[3 * t + c]};
            return Vec3{q[0], q[1], q[2]};
        };
        count += detail::triangle_badness(p(0), p(1), p(2), epsilon) > 1.5;
    }
    return count;
}

/// Warps mesh. Where the warped mesh has triangles that meet, Marching Cubes runs again
/// (`extract_again`) and the warp with it, guarded in space around them: around all the crossings
/// found so far, 4 voxels beyond them, then 8, then everywhere. A round is kept when it leaves fewer
/// crossings and no more triangles over the bound than the one before; otherwise the one before is
/// made again (the same mesh: the warp is deterministic) and that is the result. (A crossing that
/// Marching Cubes itself made, on samples exactly at iso, is no change's doing, and stays.)
} // namespace

void warp_mesh_until_clear(Mesh& mesh, const std::array<std::size_t, 3>& grid_dims, WarpOptions warp,
                           WarpStats* stats, const std::function<Mesh()>& extract_again) {
    WarpStats local;
    WarpStats& st = stats ? *stats : local;
    const auto& dims = grid_dims;
    warp_mesh(mesh, dims, warp, &st);
    unsigned rounds = 1;
    // Each warp again starts from a new Marching Cubes mesh, and the stats are the last warp's.
    // What the first warp's check where sheets come close found stays in the stats.
    const WarpStats first = st;
    auto warp_again = [&](const WarpOptions& options) {
        const bool for_bound = st.checked_for_bound;
        st = WarpStats{};
        mesh = extract_again();
        warp_mesh(mesh, dims, options, &st);
        st.checked_for_bound = st.checked_for_bound || for_bound;
        st.close_sheets_checked = first.close_sheets_checked;
        st.close_sheet_places = first.close_sheet_places;
        st.close_sheet_triangles = first.close_sheet_triangles;
        st.close_sheet_pairs = first.close_sheet_pairs;
        st.rounds = ++rounds;
    };
    // Checked because asked to, or because the warp left triangles over the bound (warp_mesh).
    if (!extract_again || !st.intersections_checked || st.crossing_pairs == 0) return;
    // Found by the check where sheets come close, which nobody asked for, on a large mesh: the two
    // rounds guarded in boxes only, not the one guarded everywhere (about 28 times the warp; every
    // campaign volume so far was clear after the first round).
    const bool unasked = !warp.check_intersections && !st.checked_for_bound;
    const unsigned rounds_most = unasked && mesh.triangle_count() > guard_everywhere_unasked_most ? 2 : 3;
    warp.check_intersections = true; // each round counts what it leaves
    std::vector<GridBox> found;
    std::uint64_t over = over_bound_count(mesh, warp.epsilon);
    for (unsigned guarded = 0; st.crossing_pairs > 0 && guarded < rounds_most; ++guarded) {
        const WarpOptions kept = warp;
        const std::uint64_t pairs_before = st.crossing_pairs;
        found.insert(found.end(), st.crossings.begin(), st.crossings.end());
        if (guarded < 2) {
            const double margin = guarded == 0 ? 4.0 : 8.0;
            warp.guarded.clear();
            for (GridBox b : found) {
                for (int a = 0; a < 3; ++a) b.lo[a] -= margin, b.hi[a] += margin;
                warp.guarded.push_back(b);
            }
        } else {
            warp.guard_everywhere = true;
        }
        warp_again(warp);
        const std::uint64_t over_now = over_bound_count(mesh, warp.epsilon);
        if (st.crossing_pairs >= pairs_before || over_now > over) {
            // No better: the round before again, and that is the result.
            warp = kept;
            warp_again(warp);
            break;
        }
        over = over_now;
    }
}

} // namespace warpcubes
