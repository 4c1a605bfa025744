// A triangle mesh that the warping passes edit in place: vertices merge, triangles die, split and
// flip. Flat arrays throughout: the initial vertex->triangle incidence is CSR, triangles created
// later are chained from a per-vertex head into one pool, and merged vertices form rings.
#pragma once

#include <algorithm>
#include <array>
#include <bit>
#include <cmath>
#include <cstdint>
#include <limits>
#include <optional>
#include <vector>

#include "warpcubes/mesh.hpp"
#include "warpcubes/self_intersection.hpp"

namespace warpcubes::detail {

using Vec3 = std::array<double, 3>;

inline Vec3 operator-(const Vec3& a, const Vec3& b) {
    return {a[0] - b[0], a[1] - b[1], a[2] - b[2]};
}
inline Vec3 operator+(const Vec3& a, const Vec3& b) {
    return {a[0] + b[0], a[1] + b[1], a[2] + b[2]};
}
inline Vec3 operator*(double s, const Vec3& a) {
    return {s * a[0], s * a[1], s * a[2]};
}
inline double dot(const Vec3& a, const Vec3& b) {
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
}
inline Vec3 cross(const Vec3& a, const Vec3& b) {
    return {a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]};
}
inline double norm(const Vec3& a) {
    return std::sqrt(dot(a, a));
}
/// Rounds to the float positions the mesh is written with, so every check sees the output geometry.
/// The empty asm keeps each float in a register: g++ 12 at -O3 otherwise vectorises the first two
/// lanes of this double -> float -> double round trip into a plain copy, and the checks would judge
/// positions that differ from the ones written (seen as B up to 1.5000016 after warping).
inline double round_to_float(double x) {
    float f = static_cast<float>(x);
#if defined(__GNUC__) && (defined(__x86_64__) || defined(__i386__))
    asm("" : "+x"(f));
#elif defined(__GNUC__)
    asm("" : "+r"(f));
#endif
    return static_cast<double>(f);
}
/// Positions as stored: the floats the mesh is written with.
using Float3 = std::array<float, 3>;
inline Vec3 widen(const Float3& p) {
    return {p[0], p[1], p[2]};
}
inline Float3 narrow(const Vec3& p) {
    return {static_cast<float>(p[0]), static_cast<float>(p[1]), static_cast<float>(p[2])};
}
inline Vec3 to_float_grid(const Vec3& p) {
    return {round_to_float(p[0]), round_to_float(p[1]), round_to_float(p[2])};
}

/// How far a triangle is from the bound: max(B, 1.5 * epsilon / shortest edge), with B =
/// circumradius / shortest edge (infinity when degenerate). Above 1.5 exactly when B > 1.5 or an
/// edge is shorter than epsilon.
double triangle_badness(const Vec3& a, const Vec3& b, const Vec3& c, double epsilon);

/// A filter for triangle_badness(a, b, c, epsilon) > 1.5 without square roots, for sweeps over every
/// triangle: false only when the triangle is certainly within the bound (B <= 1.5 and every edge at
/// least epsilon, with a margin for rounding); true means "check exactly".
inline bool may_exceed_bound(const Vec3& a, const Vec3& b, const Vec3& c, double epsilon) {
    const Vec3 ab = b - a, bc = c - b, ca = a - c;
    const double la = dot(bc, bc), lb = dot(ca, ca), lc = dot(ab, ab);
    const double shortest = std::min(la, std::min(lb, lc));
    if (!(shortest >= epsilon * epsilon * (1 + 1e-9))) return true;
    const Vec3 n = cross(ab, ca);
    // B = la lb lc / (4 area shortest) with 2 area = |n|, in squares: B^2 = la lb lc / (4 |n|^2 shortest).
    return la * lb * lc > 9.0 * dot(n, n) * shortest * (1 - 1e-9);
}

inline constexpr std::uint32_t no_vertex = ~std::uint32_t{0};

/// Where the triangles and incidence entries one slab of a pass creates go: a range of triangle ids
/// (for a vertex removal's new fan: flips and flattenings keep the ids of the two triangles they
/// replace) and of incidence entries (two for each pair replace_pair makes, three per triangle of a
/// removal), made for it before the pass, so that slabs working at once never append to one array and
/// the ids do not depend on the thread count. One cache line each: the slabs working at once write
/// theirs all the time.
struct alignas(64) TriangleRoom {
    std::uint32_t next_tri = 0, end_tri = 0;
    std::uint32_t next_entry = 0, end_entry = 0;
};

/// Use counts of up to 128 distinct 64-bit keys (never ~0), in an open-addressing table that is
/// left empty after each count.
class EdgeTable {
public:
    static constexpr std::size_t slots = 256;
    EdgeTable() { key_.fill(empty); }
    /// Calls report(key, uses) once per distinct key of keys[0, n), n <= slots / 2.
    template <class Report> void count(const std::uint64_t* keys, std::size_t n, Report&& report) {
        std::size_t filled = 0;
        for (std::size_t i = 0; i < n; ++i) {
            std::size_t h = static_cast<std::size_t>((keys[i] * 0x9E3779B97F4A7C15ull) >> 56);
            while (key_[h] != empty && key_[h] != keys[i]) h = (h + 1) % slots;
            if (key_[h] == empty) key_[h] = keys[i], uses_[h] = 0, used_[filled++] = std::uint8_t(h);
            ++uses_[h];
        }
        for (std::size_t i = 0; i < filled; ++i) {
            report(key_[used_[i]], std::size_t(uses_[used_[i]]));
            key_[used_[i]] = empty;
        }
    }

private:
    static constexpr std::uint64_t empty = ~std::uint64_t{0};
    std::array<std::uint64_t, slots> key_;
    std::array<std::uint32_t, slots> uses_{};
    std::array<std::uint8_t, slots> used_{};
};

/// A small set of triangle ids, emptied by clear() (which forgets only what was inserted since the
/// last one): open addressing, for at most slots / 2 ids.
class TriangleSet {
public:
    static constexpr std::size_t slots = 256;
    TriangleSet() { id_.fill(empty); }
    void clear() {
        for (std::size_t i = 0; i < filled_; ++i) id_[used_[i]] = empty;
        filled_ = 0;
    }
    /// Adds t; false when it was there already.
    bool insert(std::uint32_t t) {
        std::size_t h = static_cast<std::size_t>((t * 0x9E3779B1u) >> 24);
        while (id_[h] != empty) {
            if (id_[h] == t) return false;
            h = (h + 1) % slots;
        }
        id_[h] = t;
        used_[filled_++] = std::uint8_t(h);
        return true;
    }

private:
    static constexpr std::uint32_t empty = ~std::uint32_t{0};
    std::array<std::uint32_t, slots> id_;
    std::array<std::uint8_t, slots> used_{};
    std::size_t filled_ = 0;
};

/// The most vertices a removed vertex's link may have (WarpMesh::plan_removal tries every
/// triangulation of it: Catalan(7) = 429 at most).
inline constexpr int removal_link_max = 9;

/// The most triangles a fan may have in the checks that hold it in fixed arrays (a collapse's new
/// triangles, a moved vertex's fan, the triangles crosses_neighbours tests); a larger one is refused.
inline constexpr std::size_t max_fan_triangles = 64;

/// Per-thread scratch space for the checks below, and the room new triangles go to (cache-line
/// aligned, so that two threads' scratch never share a line).
struct alignas(64) WarpScratch {
    std::vector<std::uint32_t> tris, tmp, verts;
    std::vector<std::uint64_t> edges;
    std::vector<std::uint32_t> near;
    std::vector<std::array<std::uint32_t, 2>> link;
    std::vector<std::uint32_t> around; // a star kept while other checks use the vectors above
    /// Stars gathered once for several checks: of one grid corner's vertices (the corner pass), or
    /// of a triangle's three (the repair pass).
    std::vector<std::uint32_t> stars[6];
    std::vector<Vec3> normals;
    /// A star triangle's vertices, how many of them are in the cluster, and the slot of its one
    /// cluster vertex (-1 if not exactly one).
    struct Role {
        std::array<std::uint32_t, 3> tri;
        int inside, slot;
    };
    std::vector<Role> roles;
    std::vector<std::array<Vec3, 3>> corners; // a star triangle's vertex positions
    /// A triangulation of a link polygon (triangles as polygon indices) and its worst badness.
    struct Triangulation {
        double worst;
        std::array<std::array<std::uint8_t, 3>, removal_link_max - 2> tris;
    };
    std::vector<Triangulation> triangulations;
    EdgeTable edge_table;
    TriangleSet triangle_set;
    TriangleRoom* room = nullptr;
    /// The ids of the two triangles the last flip or flattening made (replace_pair; no_vertex for a
    /// flattening at the border, which makes none).
    std::array<std::uint32_t, 2> made{0, 0};
    /// Whether check_collapse may decide the topology of a cluster of two or three vertices from its
    /// link alone (link_is_runs), and how often it did; the tests turn it off to compare with the
    /// general test.
    bool link_shortcut = true;
    std::uint64_t link_shortcuts = 0;
    /// Changes the guard in space refused (WarpMesh::clear_in_space).
    std::uint64_t guard_refusals = 0;
};

/// A caller's use for a worst badness: none once it is at least `at_least` or above `above`,
/// which lets the functions below stop early, returning a value past the limit.
struct BadnessLimit {
    double at_least = std::numeric_limits<double>::infinity();
    double above = std::numeric_limits<double>::infinity();
    bool reached(double worst) const { return worst >= at_least || worst > above; }
};

class WarpMesh {
public:
    /// Takes over `mesh`'s positions, triangles and grid edges (no copies: the arrays move here and
    /// back in write()); `mesh` is left empty. `grid_dims` decode the grid edges. Builds what it
    /// adds on `threads` threads.
    WarpMesh(Mesh& mesh, const std::array<std::size_t, 3>& grid_dims, unsigned threads);
    WarpMesh() = default;

    std::size_t vertex_count() const { return pos_.size() / 3; }
    std::size_t triangle_count() const { return tri_.size() / 3; }
    Vec3 pos(std::uint32_t v) const {
        const float* p = pos_.data() + 3 * std::size_t(v);
        return {p[0], p[1], p[2]};
    }
    /// Where v was at the start: on its grid edge, at the coordinate along it that start_word gives,
    /// or (a vertex that started off grid edges) as kept in original_extra_.
    Vec3 original_pos(std::uint32_t v) const {
        const std::uint64_t word = grid_edge_[v], edge = word & key_mask_;
        const std::uint32_t start = packed_ ? std::uint32_t(word >> key_bits_) & start_mask : original_[v];
        if (edge == key_mask_) return widen(original_extra_[start]);
        Float3 p = edge_start(edge);
        const float along = std::bit_cast<float>(start);
        p[edge % 3] = packed_ ? p[edge % 3] + along : along;
        return widen(p);
    }
    void set_pos(std::uint32_t v, const Vec3& p) {
        float* q = pos_.data() + 3 * std::size_t(v);
        q[0] = static_cast<float>(p[0]), q[1] = static_cast<float>(p[1]), q[2] = static_cast<float>(p[2]);
        if (!guard_keys_.empty()) index_star(v);
    }
    std::array<std::uint32_t, 3> tri(std::uint32_t t) const {
        const std::uint32_t* p = tri_.data() + 3 * std::size_t(t);
        return {p[0], p[1], p[2]};
    }
    /// A dead triangle names no vertex (see kill).
    bool alive(std::uint32_t t) const { return tri_[3 * std::size_t(t)] != no_vertex; }
    /// Lowest and highest z of the input mesh's vertices.
    double low_z() const { return lo_[2]; }
    double high_z() const { return hi_[2]; }
    /// No change may make an edge longer than this (the slab passes rely on it); infinite unless set.
    void set_edge_cap(double cap) { edge_cap_ = cap, edge_cap2_ = cap * cap; }
    double edge_cap() const { return edge_cap_; }
    /// Makes one room per entry of `triangles` (that many new triangle ids, after the triangles there
    /// are now) and of `entries` (that many incidence entries), in order. Not to be called while a pass
    /// runs.
    std::vector<TriangleRoom> make_rooms(const std::vector<std::size_t>& triangles,
                                         const std::vector<std::size_t>& entries);
    /// Whether vertex v started off grid edges (an MC33 vertex inside a cube, or one of a mesh given
    /// without grid edges).
    bool started_off_grid_edges(std::uint32_t v) const { return (grid_edge_[v] & key_mask_) == key_mask_; }
    /// Whether vertex v still lies on the grid edge Marching Cubes put it on.
    bool on_grid_edge(std::uint32_t v) const { return (grid_edge_[v] & left_bit) == 0; }
    std::uint64_t grid_edge(std::uint32_t v) const {
        return on_grid_edge(v) ? grid_edge_[v] & key_mask_ : no_grid_edge;
    }
    /// The grid edge v started on, whether or not it is still there (no_grid_edge for one that
    /// started off grid edges).
    std::uint64_t original_grid_edge(std::uint32_t v) const {
        return started_off_grid_edges(v) ? no_grid_edge : grid_edge_[v] & key_mask_;
    }
    /// Marks v as moved off its grid edge (the edge stays known, for original_pos).
    void leave_grid_edge(std::uint32_t v) { grid_edge_[v] |= left_bit; }
    /// Bit a set when p lies on a face of the volume across axis a. The faces are the planes of the
    /// input mesh's bounding box: Marching Cubes puts the border of an open surface on them.
    unsigned border_axes(const Vec3& p) const {
        unsigned axes = 0;
        for (int a = 0; a < 3; ++a) axes |= unsigned(p[a] == lo_[a] || p[a] == hi_[a]) << a;
        return axes;
    }

    /// Appends the live triangles around v to `out` (cleared first).
    void star(std::uint32_t v, std::vector<std::uint32_t>& out) const;
    /// The live triangles around any vertex of k, each once.
    void cluster_star(const std::uint32_t* k, int count, std::vector<std::uint32_t>& out) const;
    /// One step of cluster_star, for a caller holding the stars already: appends t, a triangle at
    /// k[i], unless it is at an earlier vertex of k (a triangle at several is taken at the first).
    void add_to_cluster_star(const std::uint32_t* k, int i, std::uint32_t t,
                             std::vector<std::uint32_t>& out) const {
        const auto tv = tri(t);
        for (int j = 0; j < i; ++j)
            if (tv[0] == k[j] || tv[1] == k[j] || tv[2] == k[j]) return;
        out.push_back(t);
    }
    /// The unit area-weighted normal of the live triangles `star` (zero when they have no area).
    Vec3 star_normal(const std::vector<std::uint32_t>& star) const {
        Vec3 normal{0, 0, 0};
        for (std::uint32_t t : star) {
            const auto tv = tri(t);
            normal = normal + cross(pos(tv[1]) - pos(tv[0]), pos(tv[2]) - pos(tv[0]));
        }
        const double len = norm(normal);
        return len > 0 ? (1.0 / len) * normal : normal;
    }
    /// True when some edge at v is used by one triangle only.
    bool is_boundary_vertex(std::uint32_t v, std::vector<std::uint32_t>& scratch) const;
    /// The same, for the `star` that star(v) gathered (the mesh unchanged since).
    bool is_boundary_vertex(std::uint32_t v, const std::vector<std::uint32_t>& star,
                            std::vector<std::uint32_t>& scratch) const;
    /// v's neighbours as its `star` reaches them, into `ends` (cleared first): x << 1 for each
    /// triangle's next vertex after v, x << 1 | 1 for its previous one. Around an interior vertex
    /// every neighbour is there exactly twice, once each way.
    void link_ends(std::uint32_t v, const std::vector<std::uint32_t>& star,
                   std::vector<std::uint32_t>& ends) const {
        ends.clear();
        for (std::uint32_t t : star) add_link_ends(v, t, ends);
    }
    /// Triangle t's two entries of link_ends (t names v).
    void add_link_ends(std::uint32_t v, std::uint32_t t, std::vector<std::uint32_t>& ends) const {
        const std::uint32_t* tv = tri_.data() + 3 * std::size_t(t);
        const int i = tv[0] == v ? 0 : tv[1] == v ? 1 : 2;
        ends.push_back(tv[(i + 1) % 3] << 1);
        ends.push_back(tv[(i + 2) % 3] << 1 | 1);
    }
    /// The live triangle holding the directed edge a->b, or no_vertex.
    std::uint32_t triangle_with_edge(std::uint32_t a, std::uint32_t b) const;
    /// The same, looked up in `star` (a's or b's star() as the mesh is now) when it is not null.
    std::uint32_t triangle_with_edge(std::uint32_t a, std::uint32_t b,
                                     const std::vector<std::uint32_t>* star) const;
    /// Whether the live triangle holding from -> to (looked up in `star` when not null), unless it is
    /// skip_a or skip_b, lies folded flat onto a triangle of normal `normal` on that edge: the test a
    /// change makes for the triangles beyond the outer edges of the ones it makes (docs/warping.md,
    /// Finding 6).
    bool folds_flat_beyond(std::uint32_t from, std::uint32_t to, const Vec3& normal,
                           const std::vector<std::uint32_t>* star, std::uint32_t skip_a,
                           std::uint32_t skip_b) const;
    /// True when a and b share a live triangle.
    bool adjacent(std::uint32_t a, std::uint32_t b) const;
    /// True when one of `tris` has both a and b: adjacent(a, b) for `tris` gathered around a (a
    /// star or a cluster star), without walking the mesh again.
    bool edge_among(const std::vector<std::uint32_t>& tris, std::uint32_t a, std::uint32_t b) const {
        for (std::uint32_t t : tris) {
            const std::uint32_t* tv = tri_.data() + 3 * std::size_t(t);
            if ((tv[0] == a || tv[1] == a || tv[2] == a) && (tv[0] == b || tv[1] == b || tv[2] == b))
                return true;
        }
        return false;
    }

    enum class CollapseCheck { ok, bubble, topology, fold, boundary };
    /// Checks merging the vertices `k` (connected through mesh edges) into one at `target`: the
    /// result must be a manifold vertex (its link one simple cycle, or one path when the cluster was
    /// on the boundary) with the Euler characteristic unchanged, and no remaining triangle may fold
    /// over or degenerate. A closed component lying wholly in `k` is reported as a bubble.
    /// `star_gathered`: s.tris already holds cluster_star(k) (it is left as it is).
    CollapseCheck check_collapse(const std::uint32_t* k, int count, const Vec3& target, WarpScratch& s,
                                 bool star_gathered = false) const;
    /// Merges `k` into its smallest vertex at `target` (after check_collapse said ok), or deletes the
    /// component (after it said bubble). Returns the surviving vertex (no_vertex for a bubble).
    /// `star_gathered`: s.tris still holds the triangles around k, as check_collapse left them (and
    /// s.roles what it worked out for them).
    std::uint32_t apply_collapse(const std::uint32_t* k, int count, const Vec3& target, WarpScratch& s,
                                 bool star_gathered = false);

    /// Flattens triangle t (apex v over its longest edge a-b) by moving v to `foot` on a-b and
    /// splitting the triangle across a-b. Returns false (and changes nothing) when that would
    /// break the manifold or fold a triangle. On success s.tris holds the triangles that were
    /// around the apex, and s.made the two it made (t and the triangle across; none at the border).
    bool try_flatten(std::uint32_t t, int apex_slot, const Vec3& foot, WarpScratch& s);
    /// Whether the edge of triangle t at `slot` can be flipped (interior, new edge absent, the two
    /// triangles within the normal cosine, no fold); gives the worst badness before and after.
    /// `stars`: null, or star() of t's three vertices, in t's order, gathered with the mesh as it is.
    /// `space`: scratch for the guard in space (clear_in_space), which is skipped without it.
    /// It does not look beyond the two triangles: flip_folds_beyond does, for a flip the caller would
    /// take (it costs more than the tests here).
    bool flip_candidate(std::uint32_t t, int slot, double min_normal_cos, double epsilon, double& before,
                        double& after, const std::vector<std::uint32_t>* stars = nullptr,
                        WarpScratch* space = nullptr) const;
    /// Whether flipping the edge of t at `slot` would fold one of the two new triangles flat onto the
    /// triangle beyond one of its outer edges (folds_flat_beyond). `stars` as for flip_candidate.
    bool flip_folds_beyond(std::uint32_t t, int slot,
                           const std::vector<std::uint32_t>* stars = nullptr) const;
    void apply_flip(std::uint32_t t, int slot, WarpScratch& s);
    /// Removing vertex v and filling the polygon of its link with triangles, as planned by
    /// plan_removal: the triangles around v, and the new ones (vertex ids).
    struct Removal {
        std::array<std::uint32_t, removal_link_max> fan;
        std::array<std::array<std::uint32_t, 3>, removal_link_max - 2> tris;
        int fan_count = 0, count = 0;
    };
    /// The triangulation of v's link polygon with the lowest worst badness (max B or short edges, as
    /// triangle_badness) that keeps the mesh a manifold with its Euler characteristic: v inside the
    /// surface, its link a simple cycle of at most removal_link_max vertices, no new edge there
    /// already or longer than the cap, no new triangle degenerate or meeting a triangle that stays
    /// at more than 150 degrees, none crossing a neighbour (of the 16 best, the first that does not).
    /// Returns that worst badness (infinity when there is none).
    double plan_removal(std::uint32_t v, double epsilon, Removal& plan, WarpScratch& s) const;
    /// Makes a removal plan_removal gave (the mesh unchanged since), with new ids from s.room; false
    /// (and nothing changed) when the room is too small.
    bool apply_removal(const Removal& plan, WarpScratch& s);
    /// Worst badness of the triangles left after merging the cluster `k` at `target` (call after
    /// check_collapse said ok); `tris` are the triangles cluster_star(k) gathered, the mesh unchanged
    /// since. Exact unless past `limit`. (The worst around it now is star_badness at each vertex.)
    double cluster_badness(const std::vector<std::uint32_t>& tris, const std::uint32_t* k, int count,
                           const Vec3& target, double epsilon, BadnessLimit limit = {}) const;
    /// Euler characteristic V - E + F of the triangles around the cluster `k` (for a bubble: the
    /// whole component).
    long long cluster_euler(const std::uint32_t* k, int count, WarpScratch& s) const;
    /// Worst badness of the triangles around v, with v at `at`; `tris` are the triangles star(v)
    /// gathered, the mesh unchanged since. Exact unless past `limit`.
    double star_badness(const std::vector<std::uint32_t>& tris, std::uint32_t v, const Vec3& at,
                        double epsilon, BadnessLimit limit = {}) const;
    /// Whether moving `moved` to `to` folds or degenerates one of its triangles (other than `skip`).
    /// `star_gathered`: s.tris holds star(moved) already; `on_boundary`: whether `moved` is a boundary
    /// vertex, when the caller knows.
    /// `space_test`: also clear_in_space for the moved triangles (a caller testing them together
    /// with others turns it off). `neighbours_always`: the moved triangles are tested against their
    /// neighbours (crosses_neighbours) even when the fan is flat enough to be judged by projection,
    /// which sees no other sheet near it (the repair pass's moves: docs/warping.md, Finding 8).
    bool folds(std::uint32_t moved, const Vec3& to, std::uint32_t skip, WarpScratch& s,
               bool star_gathered = false, std::optional<bool> on_boundary = std::nullopt,
               bool space_test = true, bool neighbours_always = false) const;

    /// Guards the cells (guard_cell_key) `keys` (sorted, each once): from now on every change whose
    /// new triangles reach one is also tested against the live triangles there (clear_in_space),
    /// wherever they are in the mesh. `everywhere`: every cell that a triangle reaches instead.
    void guard(std::vector<std::uint64_t> keys, bool everywhere, unsigned threads);
    bool guarded() const { return !guard_keys_.empty(); }
    /// The side of a guard cell, grid units.
    static constexpr double guard_cell = 2.0;
    /// The key of the guard cell holding p.
    static std::uint64_t guard_cell_key(const Vec3& p) {
        std::uint64_t key = 0;
        for (int a = 2; a >= 0; --a) key = key << 21 | guard_cell_coordinate(p[a]);
        return key;
    }
    static std::uint64_t guard_cell_coordinate(double x) {
        const double c = std::floor(x / guard_cell) + 1;
        if (!(c > 0)) return 0; // NaN too
        return static_cast<std::uint64_t>(std::min(c, double((1 << 21) - 1)));
    }
    /// Whether the `count` new triangles (ids, positions) keep clear of each other and of every
    /// live triangle listed in the guarded cells their boxes reach, other than the `removed` ones
    /// they replace (detail::triangles_meet). True when no cell they reach is guarded. A crossing
    /// that one of the `removed` triangles had already is let through; triangles with no area are
    /// not judged; a vertex at the very position of one of a new triangle's counts as that one where
    /// neither moved in the change. Counts a refusal in s.guard_refusals.
    bool clear_in_space(const std::array<std::uint32_t, 3>* tris, const Vec3 (*pts)[3], std::size_t count,
                        const std::uint32_t* removed, std::size_t removed_count, WarpScratch& s) const;
    /// The pairs of live triangles that meet (find_self_intersections over the mesh as it is; ids
    /// are this mesh's).
    SelfIntersections crossings(unsigned threads, std::size_t keep) const;
    /// The same among the live triangles `among` only (ids in increasing order).
    SelfIntersections crossings_among(const std::vector<std::uint32_t>& among, unsigned threads,
                                      std::size_t keep) const;
    /// clear_in_space for moving v to `to` (its star as it is now).
    bool move_clear_in_space(std::uint32_t v, const Vec3& to, WarpScratch& s) const;

    /// The largest distance of a vertex from where it started.
    double max_displacement(unsigned threads) const;
    /// Gives the arrays back to `mesh`, compacted in place: the live triangles in id order, and the
    /// vertices they use, in their original order, on `threads` threads (the same arrays for any
    /// count). Leaves this mesh empty.
    void write(Mesh& mesh, unsigned threads);

private:
    /// Whether any of the `count` triangles (vertex ids, positions) would cross a live triangle
    /// around their vertices (other than the `removed` ones they replace), or each other.
    bool crosses_neighbours(const std::array<std::uint32_t, 3>* tris, const Vec3 (*pts)[3], std::size_t count,
                            const std::uint32_t* removed, std::size_t removed_count, WarpScratch& s) const;
    /// Replaces the live triangles t and u (which share an edge) by two new ones over the same four
    /// vertices: t becomes n1 and u becomes n2 (their ids, in s.made). A new triangle thus keeps the
    /// place in memory of the one it replaces, beside its neighbours, and the mesh does not grow. The
    /// lists around the four vertices keep their entries for t and u, pointed at the triangles each
    /// vertex is in now (or, where a vertex is in fewer of them, at the dead triangle unlisted_), and
    /// gain one from s.room where a vertex is in more: two entries in all, not six.
    void replace_pair(std::uint32_t t, std::uint32_t u, const std::array<std::uint32_t, 3>& n1,
                      const std::array<std::uint32_t, 3>& n2, WarpScratch& s);
    /// Lists triangle t around vertex x, with an entry from `room`.
    void add_entry(std::uint32_t x, std::uint32_t t, TriangleRoom& room) {
        const std::uint32_t n = room.next_entry++;
        pool_tri_[n] = t;
        pool_next_[n] = extra_head_[x];
        extra_head_[x] = n;
    }
    /// Marks t dead: its vertex ids become no_vertex, which is what alive() tests, and what lets the
    /// incidence walks, which meet dead triangles in the lists, pass it over by its ids alone.
    void kill(std::uint32_t t) {
        std::uint32_t* tv = tri_.data() + 3 * std::size_t(t);
        tv[0] = tv[1] = tv[2] = no_vertex;
    }
    /// Lists triangle t (alive) in the guarded cells its box reaches.
    void index_triangle(std::uint32_t t);
    /// index_triangle for every live triangle around v.
    void index_star(std::uint32_t v);
    /// The guarded cells' index in guard_keys_, or -1.
    std::ptrdiff_t guard_slot(std::uint64_t key) const {
        const auto it = std::lower_bound(guard_keys_.begin(), guard_keys_.end(), key);
        return it != guard_keys_.end() && *it == key ? it - guard_keys_.begin() : -1;
    }
    /// Calls f(slot) for each guarded cell that the box lo..hi reaches.
    template <class F> void for_each_guarded_cell(const Vec3& lo, const Vec3& hi, F&& f) const;
    bool too_long(const Vec3& a, const Vec3& b) const { return dot(a - b, a - b) > edge_cap2_; }
    template <class F> void for_each_incident(std::uint32_t v, F&& f) const;
    /// The first live triangle t around v, in star order, for which f(t, its vertex ids) is true
    /// (no_vertex if none); for_each_incident is this walk with an f that never stops it.
    template <class F> std::uint32_t first_incident(std::uint32_t v, F&& f) const;

    // Taken over from the mesh: x, y, z per vertex; three vertex ids per triangle (with room after
    // them for the triangles the passes make); the grid edge per vertex.
    MeshArray<float> pos_;
    MeshArray<std::uint32_t> tri_;
    // A dead triangle (the first after the input mesh's) that list entries no longer needed name.
    std::uint32_t unlisted_ = 0;
    // Per vertex: its grid edge in the bits of key_mask_ (all of them set: none, the vertex started
    // off grid edges), and left_bit once it has moved off the edge. Where it started is a 32-bit
    // word: when packed_, kept above the key, at bit key_bits_ (its top two bits are clear), and
    // otherwise in original_. For a vertex on a grid edge the word is the float bits of its
    // coordinate along the edge: when packed_, less the edge's first sample (exact, and in [0, 2)),
    // otherwise whole. For a vertex off grid edges it is the index of its position in
    // original_extra_.
    MeshArray<std::uint64_t> grid_edge_;
    static constexpr std::uint64_t left_bit = std::uint64_t{1} << 63;
    static constexpr std::uint32_t start_mask = (std::uint32_t{1} << 30) - 1;
    bool packed_ = false;
    unsigned key_bits_ = 63;
    std::uint64_t key_mask_ = ~left_bit;
    std::array<std::size_t, 3> dims_{0, 0, 0};
    /// The first sample of a grid edge, in grid units.
    Float3 edge_start(std::uint64_t edge) const {
        const std::uint64_t sample = edge / 3;
        return {static_cast<float>(sample % dims_[0]), static_cast<float>((sample / dims_[0]) % dims_[1]),
                static_cast<float>(sample / (dims_[0] * dims_[1]))};
    }
    // Where each vertex started, when that is not packed into grid_edge_.
    MeshArray<std::uint32_t> original_;
    std::vector<Float3> original_extra_;
    Vec3 lo_{0, 0, 0}, hi_{0, 0, 0};
    MeshArray<std::uint32_t> csr_start_, csr_tri_;
    MeshArray<std::uint32_t> extra_head_, pool_next_, pool_tri_;
    MeshArray<std::uint32_t> ring_next_;
    // The guard in space: the guarded cells' keys, sorted, and per cell the triangles listed there
    // (dead ones and ones that have moved away stay listed: the tests skip them).
    std::vector<std::uint64_t> guard_keys_;
    std::vector<std::vector<std::uint32_t>> guard_lists_;
    double edge_cap_ = std::numeric_limits<double>::infinity();
    double edge_cap2_ = std::numeric_limits<double>::infinity();
};

} // namespace warpcubes::detail
