#include "warp_mesh.hpp"
#include "page_release.hpp"
#include "parallel.hpp"
#include "triangle_intersection.hpp"

#include <algorithm>
#include <atomic>
#include <bit>
#include <limits>
#include <optional>
#include <stdexcept>

namespace warpcubes::detail {
namespace {

[[gnu::always_inline]] inline Vec3 normal_of(const Vec3& a, const Vec3& b, const Vec3& c) {
    return cross(b - a, c - a);
}

// Whether a triangle's normal after a move is degenerate or turned against the normal before it.
[[gnu::always_inline]] inline bool turned(const Vec3& before, const Vec3& after, const Vec3& p0,
                                          const Vec3& p1, const Vec3& p2) {
    const double longest2 = std::max({dot(p1 - p0, p1 - p0), dot(p2 - p1, p2 - p1), dot(p0 - p2, p0 - p2)});
    const double area2 = norm(after);
    if (!(area2 > 1e-9 * longest2)) return true;
    return dot(before, after) <= 0.0;
}

// Whether the fan of triangles (centre, a, b) over `link` is embedded when seen along `normal` (the
// area-weighted normal of the fan before the change, used when the fan then faced along it): every triangle
// faces the same side, within 80 degrees, a closed fan winds around the centre exactly once and an open one
// less than once. A fan that passes this cannot overlap itself, which the per-triangle check alone does not
// ensure.
bool fan_embedded(const Vec3& centre, const std::array<std::uint32_t, 2>* link, std::size_t count,
                  const WarpMesh& m, const Vec3& normal, bool closed) {
    const double n_len = norm(normal);
    if (!(n_len > 0)) return false;
    const Vec3 n = (1.0 / n_len) * normal;
    const double min_cos = 0.17364817766693; // cos 80 degrees
    // Every wedge must turn the same way, by less than a half turn. A closed fan then winds around
    // the centre a whole number of times, once exactly when no wedge but the two beside it reaches
    // the direction of its first link vertex (touching counts as reaching). One pass over the
    // wedges tests both.
    const std::uint32_t first = link[0][0];
    const Vec3 d = m.pos(first) - centre;
    double winding = 0;
    for (std::size_t i = 0; i < count; ++i) {
        const Vec3 u = m.pos(link[i][0]) - centre, w = m.pos(link[i][1]) - centre;
        const Vec3 c = cross(u, w);
        const double c_len = norm(c);
        if (!(c_len > 0) || dot(c, n) <= min_cos * c_len) return false;
        if (closed) {
            if (link[i][0] != first && link[i][1] != first && dot(cross(u, d), n) >= 0 &&
                dot(cross(d, w), n) >= 0)
                return false;
        } else {
            winding += std::atan2(dot(n, c), dot(u, w) - dot(u, n) * dot(w, n));
        }
    }
    // An open fan (at the volume border) must not wrap around onto itself either.
    return closed || winding < 2.0 * 3.14159265358979323846 - 0.3;
}

// Whether every triangle of `tris` faces within 80 degrees of `normal`: then the fan can be judged
// by its projection, and a change must keep it embedded.
bool faces_along(const std::vector<std::uint32_t>& tris, std::uint32_t skip, const WarpMesh& m,
                 const Vec3& normal, const Vec3* normals = nullptr) {
    const double n_len = norm(normal);
    if (!(n_len > 0)) return false;
    for (std::size_t i = 0; i < tris.size(); ++i) {
        const std::uint32_t t = tris[i];
        if (t == skip) continue;
        const auto tv = m.tri(t);
        const Vec3 c = normals ? normals[i] : normal_of(m.pos(tv[0]), m.pos(tv[1]), m.pos(tv[2]));
        if (dot(c, normal) <= 0.17364817766693 * norm(c) * n_len) return false;
    }
    return true;
}

double orient(const Vec3& a, const Vec3& b, const Vec3& c, const Vec3& d) {
    return dot(cross(b - a, c - a), d - a);
}

/// A triangle's plane as orient() works it out for the triangle (a, b, c): side(d) is
/// orient(a, b, c, d) to the bit, with the cross product made once for all the points tested.
struct Plane {
    Vec3 normal, a;
    explicit Plane(const Vec3* p) : normal(cross(p[1] - p[0], p[2] - p[0])), a(p[0]) {}
    double side(const Vec3& d) const { return dot(normal, d - a); }
};

// Whether two triangles on one edge, of normals na and nb, lie folded flat onto each other (normals
// within 2.6 degrees of opposite).
bool folded_flat(const Vec3& na, const Vec3& nb) {
    return dot(na, nb) < -0.999 * norm(na) * norm(nb);
}

// Whether segment pq, whose ends lie on sides dp and dq of triangle abc's plane, crosses the
// triangle (touching counts; a segment in the triangle's plane does not).
bool segment_crosses(const Vec3& p, const Vec3& q, double dp, double dq, const Vec3* abc) {
    if ((dp > 0 && dq > 0) || (dp < 0 && dq < 0) || (dp == 0 && dq == 0)) return false;
    const Vec3 &a = abc[0], &b = abc[1], &c = abc[2];
    const double s1 = orient(p, q, a, b), s2 = orient(p, q, b, c), s3 = orient(p, q, c, a);
    return (s1 >= 0 && s2 >= 0 && s3 >= 0) || (s1 <= 0 && s2 <= 0 && s3 <= 0);
}

/// An axis-aligned bounding box.
struct Box {
    Vec3 lo, hi;
    void add(const Box& b) {
        for (int a = 0; a < 3; ++a) lo[a] = std::min(lo[a], b.lo[a]), hi[a] = std::max(hi[a], b.hi[a]);
    }
    bool meets(const Box& b) const {
        return lo[0] <= b.hi[0] && b.lo[0] <= hi[0] && lo[1] <= b.hi[1] && b.lo[1] <= hi[1] &&
               lo[2] <= b.hi[2] && b.lo[2] <= hi[2];
    }
};

Box box_of(const Vec3* p) {
    Box b{p[0], p[0]};
    b.add({p[1], p[1]});
    b.add({p[2], p[2]});
    return b;
}

// Whether two triangles (positions, vertex ids, planes) meet anywhere but in the vertices they
// share (by id).
bool triangles_cross(const Vec3* pa, const std::uint32_t* ia, const Plane& plane_a, const Vec3* pb,
                     const std::uint32_t* ib, const Plane& plane_b) {
    const SharedVertices shared(ia, ib);
    const int(&sa)[3] = shared.in_a;
    const int(&sb)[3] = shared.in_b;
    if (shared.count == 3) return false;
    if (shared.count == 2) {
        // Two triangles on one edge cross only when folded flat onto each other.
        return folded_flat(plane_a.normal, plane_b.normal);
    }
    // Every edge of one that is not incident to a shared vertex, against the other.
    double side_a[3], side_b[3]; // A's corners against B's plane, and B's against A's
    for (int i = 0; i < 3; ++i) side_a[i] = plane_b.side(pa[i]), side_b[i] = plane_a.side(pb[i]);
    for (int i = 0; i < 3; ++i) {
        const int j = (i + 1) % 3;
        if (!sa[i] && !sa[j] && segment_crosses(pa[i], pa[j], side_a[i], side_a[j], pb)) return true;
        if (!sb[i] && !sb[j] && segment_crosses(pb[i], pb[j], side_b[i], side_b[j], pa)) return true;
    }
    return false;
}

} // namespace

double triangle_badness(const Vec3& a, const Vec3& b, const Vec3& c, double epsilon) {
    constexpr double inf = std::numeric_limits<double>::infinity();
    const double la = norm(b - c), lb = norm(c - a), lc = norm(a - b);
    const double shortest = std::min({la, lb, lc});
    const double edge_term = shortest > 0 ? 1.5 * epsilon / shortest : inf;
    const double area = 0.5 * norm(cross(b - a, c - a));
    const double B = !(area > 0.0) || !(shortest > 0.0) ? inf : la * lb * lc / (4.0 * area) / shortest;
    return std::max(B, edge_term);
}

namespace {

/// Capacity for n elements in an empty vector.
template <class T, class A> void reserve_empty(std::vector<T, A>& v, std::size_t n) {
    if (v.empty() && v.capacity() < n) v.reserve(n);
}

} // namespace

WarpMesh::WarpMesh(Mesh& mesh, const std::array<std::size_t, 3>& grid_dims, unsigned threads)
    : dims_(grid_dims) {
    const std::size_t nv = mesh.vertex_count(), nt = mesh.triangle_count();
    const unsigned workers = resolve_threads(threads);
    // The arrays the mesh already has move here; the new ones are sized without a fill and
    // written first on all threads, so that their pages fault in on all of them. (In ordinary
    // pages: see page_release.hpp.)
    auto for_ranges = [&](std::size_t n, auto&& fn) { parallel_ranges(n, workers, fn); };
    pos_ = std::move(mesh.positions);
    pos_.resize(3 * nv);
    mesh.normals = {};
    grid_edge_ = std::move(mesh.vertex_grid_edge);
    grid_edge_.resize(nv, no_grid_edge);
    tri_ = std::move(mesh.triangles);
    tri_.resize(3 * nt);
    // Room for the triangles the passes make (Marching Cubes leaves it when it records grid edges).
    if (tri_.capacity() < 3 * (nt + nt / 64 + 65536)) {
        MeshArray<std::uint32_t> larger;
        reserve_empty(larger, 3 * (nt + nt / 64 + 65536));
        larger.assign(tri_.begin(), tri_.end());
        tri_ = std::move(larger);
    }
    if (nt + 1 >= no_vertex) throw std::length_error("warp: too many triangles for 32-bit ids");
    unlisted_ = static_cast<std::uint32_t>(nt);
    tri_.resize(3 * (nt + 1), no_vertex);
    mesh = Mesh{};
    // Where each vertex starts: its grid edge, and the float coordinate along it. A vertex that
    // does not lie on the grid edge it names (or names none) is taken as off grid edges, and its
    // whole position is kept in original_extra_. The start words go above the keys when the keys
    // leave room for them (packed_), unless some coordinate does not pack (one outside its edge).
    const std::size_t samples = dims_[0] * dims_[1] * dims_[2];
    const auto key_bits = static_cast<unsigned>(std::bit_width(3 * samples));
    packed_ = key_bits + 30 <= 63;
    if (packed_) key_bits_ = key_bits, key_mask_ = (std::uint64_t{1} << key_bits) - 1;
    // Whether v lies on the grid edge it names; then its coordinate along it, and the edge's first.
    auto along_edge = [&](std::size_t v, float& along, float& first) {
        const std::uint64_t key = grid_edge_[v];
        if (key >= left_bit || key / 3 >= samples) return false;
        const Float3 start = edge_start(key);
        const int axis = static_cast<int>(key % 3);
        for (int a = 0; a < 3; ++a)
            if (a != axis && pos_[3 * v + std::size_t(a)] != start[a]) return false;
        along = pos_[3 * v + std::size_t(axis)];
        first = start[axis];
        return true;
    };
    // The part of an along-edge coordinate past the edge's first sample, if it packs exactly.
    auto packs = [&](float along, float first, std::uint64_t& word) {
        const float past = along - first;
        const auto bits = std::bit_cast<std::uint32_t>(past);
        word = std::uint64_t{bits} << key_bits;
        return past >= 0 && bits <= start_mask && first + past == along;
    };
    // The bounding box: per range, then together (an empty range leaves +inf / -inf).
    constexpr double inf = std::numeric_limits<double>::infinity();
    std::vector<std::array<Vec3, 2>> box(workers, {Vec3{inf, inf, inf}, Vec3{-inf, -inf, -inf}});
    std::vector<std::size_t> off_edges(workers, 0), unpacked(workers, 0);
    for_ranges(nv, [&](std::size_t w, std::size_t v0, std::size_t v1) {
        auto& [lo, hi] = box[w];
        std::size_t off = 0, loose = 0;
        for (std::size_t v = v0; v < v1; ++v) {
            const Vec3 p = pos(std::uint32_t(v));
            float along = 0, first = 0;
            std::uint64_t word = 0;
            if (!along_edge(v, along, first)) {
                grid_edge_[v] = no_grid_edge;
                ++off;
            } else if (packed_ && packs(along, first, word)) {
                grid_edge_[v] |= word;
            } else {
                ++loose;
            }
            for (int a = 0; a < 3; ++a) lo[a] = std::min(lo[a], p[a]), hi[a] = std::max(hi[a], p[a]);
        }
        off_edges[w] = off, unpacked[w] = loose;
    });
    std::vector<std::size_t> off_base(workers, 0);
    for (unsigned w = 1; w < workers; ++w) off_base[w] = off_base[w - 1] + off_edges[w - 1];
    const std::size_t off_total = off_base.back() + off_edges.back();
    std::size_t loose_total = 0;
    for (std::size_t n : unpacked) loose_total += n;
    if (!packed_ || loose_total > 0 || off_total > start_mask) {
        // The keys alone (what was packed above them cleared), with the start words in original_.
        const std::uint64_t keys = packed_ ? key_mask_ : ~std::uint64_t{0};
        packed_ = false;
        key_bits_ = 63, key_mask_ = ~left_bit;
        reserve_empty(original_, nv);
        original_.resize(nv);
        for_ranges(nv, [&](std::size_t, std::size_t v0, std::size_t v1) {
            float along = 0, first = 0;
            for (std::size_t v = v0; v < v1; ++v) {
                if (grid_edge_[v] == no_grid_edge) continue;
                grid_edge_[v] &= keys;
                along_edge(v, along, first);
                original_[v] = std::bit_cast<std::uint32_t>(along);
            }
        });
    }
    original_extra_.resize(off_total);
    if (!original_extra_.empty()) {
        for_ranges(nv, [&](std::size_t w, std::size_t v0, std::size_t v1) {
            std::size_t next = off_base[w];
            for (std::size_t v = v0; v < v1; ++v) {
                if (grid_edge_[v] != no_grid_edge) continue;
                if (packed_)
                    grid_edge_[v] = left_bit | std::uint64_t(next) << key_bits_ | key_mask_;
                else
                    original_[v] = static_cast<std::uint32_t>(next);
                original_extra_[next++] = narrow(pos(std::uint32_t(v)));
            }
        });
    }
    if (nv > 0) {
        lo_ = box[0][0], hi_ = box[0][1];
        for (const auto& [lo, hi] : box)
            for (int a = 0; a < 3; ++a) lo_[a] = std::min(lo_[a], lo[a]), hi_[a] = std::max(hi_[a], hi[a]);
    }
    // Vertex -> triangles (CSR): each worker owns a range of vertices and sweeps the triangles, in
    // order, so that every list is in triangle order whatever the thread count. It skips the blocks
    // of triangles that use none of its vertices (Marching Cubes writes triangles and vertices layer
    // by layer, so each worker sweeps about its share).
    constexpr std::size_t block = 4096;
    const std::size_t blocks = (nt + block - 1) / block;
    std::vector<std::array<std::uint32_t, 2>> block_span(blocks);
    parallel_for(blocks, workers, [&](std::size_t b0, std::size_t b1) {
        for (std::size_t b = b0; b < b1; ++b) {
            std::uint32_t lo = no_vertex, hi = 0;
            for (std::size_t i = 3 * b * block; i < 3 * std::min(nt, (b + 1) * block); ++i)
                lo = std::min(lo, tri_[i]), hi = std::max(hi, tri_[i]);
            block_span[b] = {lo, hi};
        }
    });
    auto sweep = [&](std::size_t v0, std::size_t v1, auto&& visit) {
        for (std::size_t b = 0; b < blocks; ++b) {
            if (block_span[b][1] < v0 || block_span[b][0] >= v1) continue;
            for (std::size_t i = 3 * b * block; i < 3 * std::min(nt, (b + 1) * block); ++i) {
                const std::size_t v = tri_[i];
                if (v - v0 < v1 - v0) visit(v, i / 3);
            }
        }
    };
    reserve_empty(csr_start_, nv + 1);
    csr_start_.resize(nv + 1);
    std::vector<std::size_t> range_total(workers, 0);
    for_ranges(nv, [&](std::size_t w, std::size_t v0, std::size_t v1) {
        std::fill(csr_start_.begin() + std::ptrdiff_t(v0 + 1), csr_start_.begin() + std::ptrdiff_t(v1 + 1),
                  0u);
        sweep(v0, v1, [&](std::size_t v, std::size_t) { ++csr_start_[v + 1]; });
        std::size_t sum = 0;
        for (std::size_t v = v0; v < v1; ++v)
            sum += csr_start_[v + 1], csr_start_[v + 1] = std::uint32_t(sum);
        range_total[w] = sum;
    });
    csr_start_[0] = 0;
    std::vector<std::size_t> range_base(workers, 0);
    for (unsigned w = 1; w < workers; ++w) range_base[w] = range_base[w - 1] + range_total[w - 1];
    reserve_empty(csr_tri_, 3 * nt);
    csr_tri_.resize(3 * nt);
    for_ranges(nv, [&](std::size_t w, std::size_t v0, std::size_t v1) {
        const auto base = static_cast<std::uint32_t>(range_base[w]);
        for (std::size_t v = v0; v < v1; ++v) csr_start_[v + 1] += base;
        MeshArray<std::uint32_t> fill(v1 - v0); // every entry written next
        // The range's first list starts at the base (csr_start_[v0] belongs to the worker before).
        for (std::size_t v = v0; v < v1; ++v) fill[v - v0] = v == v0 ? base : csr_start_[v];
        sweep(v0, v1, [&](std::size_t v, std::size_t t) {
            csr_tri_[fill[v - v0]++] = static_cast<std::uint32_t>(t);
        });
    });
    reserve_empty(extra_head_, nv);
    extra_head_.resize(nv);
    reserve_empty(ring_next_, nv);
    ring_next_.resize(nv);
    for_ranges(nv, [&](std::size_t, std::size_t v0, std::size_t v1) {
        for (std::size_t v = v0; v < v1; ++v) {
            extra_head_[v] = no_vertex;
            ring_next_[v] = static_cast<std::uint32_t>(v);
        }
    });
    const std::size_t pool_room = nt / 4 + 16; // about an entry per triangle the passes make
    reserve_empty(pool_tri_, pool_room);
    reserve_empty(pool_next_, pool_room);
}

template <class F> std::uint32_t WarpMesh::first_incident(std::uint32_t v, F&& f) const {
    // v's lists and those of the vertices merged into it (its ring); a triangle there that no longer
    // names v (moved on by a collapse, or dead: a dead triangle names no vertex) is passed over.
    std::uint32_t m = v;
    do {
        for (std::uint32_t n = csr_start_[m]; n < csr_start_[m + 1]; ++n) {
            const std::uint32_t t = csr_tri_[n];
            const std::uint32_t* tv = tri_.data() + 3 * std::size_t(t);
            if ((tv[0] == v || tv[1] == v || tv[2] == v) && f(t, tv)) return t;
        }
        for (std::uint32_t n = extra_head_[m]; n != no_vertex; n = pool_next_[n]) {
            const std::uint32_t t = pool_tri_[n];
            const std::uint32_t* tv = tri_.data() + 3 * std::size_t(t);
            if ((tv[0] == v || tv[1] == v || tv[2] == v) && f(t, tv)) return t;
        }
        m = ring_next_[m];
    } while (m != v);
    return no_vertex;
}

template <class F> void WarpMesh::for_each_incident(std::uint32_t v, F&& f) const {
    first_incident(v, [&](std::uint32_t t, const std::uint32_t*) {
        f(t);
        return false;
    });
}

void WarpMesh::star(std::uint32_t v, std::vector<std::uint32_t>& out) const {
    out.clear();
    for_each_incident(v, [&](std::uint32_t t) { out.push_back(t); });
}

void WarpMesh::cluster_star(const std::uint32_t* k, int count, std::vector<std::uint32_t>& out) const {
    out.clear();
    for (int i = 0; i < count; ++i)
        for_each_incident(k[i], [&](std::uint32_t t) { add_to_cluster_star(k, i, t, out); });
}

namespace {

/// Whether the neighbours listed in `ends` (each as x << 1 when reached as "next" around a vertex,
/// x << 1 | 1 when reached as "previous") leave the vertex on the boundary; sorts `ends`.
bool boundary_ends(std::vector<std::uint32_t>& scratch) {
    std::sort(scratch.begin(), scratch.end());
    for (std::size_t i = 0; i < scratch.size(); i += 2)
        if (i + 1 >= scratch.size() || (scratch[i] >> 1) != (scratch[i + 1] >> 1) ||
            scratch[i] == scratch[i + 1])
            return true;
    return false;
}

} // namespace

bool WarpMesh::is_boundary_vertex(std::uint32_t v, std::vector<std::uint32_t>& scratch) const {
    // Each neighbour x of an interior vertex is reached once as "next" and once as "previous".
    scratch.clear();
    for_each_incident(v, [&](std::uint32_t t) { add_link_ends(v, t, scratch); });
    return boundary_ends(scratch);
}

bool WarpMesh::is_boundary_vertex(std::uint32_t v, const std::vector<std::uint32_t>& star,
                                  std::vector<std::uint32_t>& scratch) const {
    link_ends(v, star, scratch);
    return boundary_ends(scratch);
}

namespace {

/// Whether the triangle with vertex ids tv holds the directed edge a->b.
bool holds_edge(const std::uint32_t* tv, std::uint32_t a, std::uint32_t b) {
    return (tv[0] == a && tv[1] == b) || (tv[1] == a && tv[2] == b) || (tv[2] == a && tv[0] == b);
}

} // namespace

std::uint32_t WarpMesh::triangle_with_edge(std::uint32_t a, std::uint32_t b) const {
    return first_incident(a, [&](std::uint32_t, const std::uint32_t* tv) { return holds_edge(tv, a, b); });
}

std::uint32_t WarpMesh::triangle_with_edge(std::uint32_t a, std::uint32_t b,
                                           const std::vector<std::uint32_t>* star) const {
    if (!star) return triangle_with_edge(a, b);
    for (std::uint32_t u : *star)
        if (holds_edge(tri_.data() + 3 * std::size_t(u), a, b)) return u;
    return no_vertex;
}

bool WarpMesh::folds_flat_beyond(std::uint32_t from, std::uint32_t to, const Vec3& normal,
                                 const std::vector<std::uint32_t>* star, std::uint32_t skip_a,
                                 std::uint32_t skip_b) const {
    const std::uint32_t w = triangle_with_edge(from, to, star);
    if (w == no_vertex || w == skip_a || w == skip_b) return false;
    const auto wv = tri(w);
    return folded_flat(normal, normal_of(pos(wv[0]), pos(wv[1]), pos(wv[2])));
}

bool WarpMesh::adjacent(std::uint32_t a, std::uint32_t b) const {
    return first_incident(a, [&](std::uint32_t, const std::uint32_t* tv) {
               return tv[0] == b || tv[1] == b || tv[2] == b;
           }) != no_vertex;
}

namespace {

/// Whether a vertex is one of the (at most a few) vertices of a cluster. Most vertices asked about
/// are not: a 64-bit mask of the members' low bits turns most of them away with one test.
class ClusterMembers {
public:
    ClusterMembers(const std::uint32_t* k, int count) : k_(k), count_(count) {
        for (int i = 0; i < count; ++i) mask_ |= std::uint64_t{1} << (k[i] & 63);
    }
    bool operator()(std::uint32_t x) const {
        if (!((mask_ >> (x & 63)) & 1)) return false;
        bool found = false;
        for (int i = 0; i < count_; ++i) found |= k_[i] == x;
        return found;
    }

private:
    const std::uint32_t* k_;
    int count_;
    std::uint64_t mask_ = 0;
};

/// One stretch of a merged link: the entries around cluster member `side`, from `from` to `to`.
struct LinkRun {
    std::uint8_t side;
    std::uint32_t from, to;
};

/// Whether the link of a small cluster (entry i the edge opposite a triangle around member side[i]
/// alone) is exactly `runs`, one after another around one simple cycle: each run follows its member's
/// entries from `from` to `to` (at least one), together the runs use every entry once, and they pass
/// no vertex twice. The caller names the runs from the triangles holding two members (and, for three,
/// the one holding all three); then every member's fan was a closed disk, every edge at the cluster is
/// used twice, the Euler characteristic does not change, and every test of the general check passes
/// (docs/warping.md, "Clusters of two and three vertices"). False only means not shown.
bool link_is_runs(const std::array<std::uint32_t, 2>* link, const std::uint8_t* side, std::size_t n,
                  const LinkRun* runs, int run_count) {
    if (n < 3 || n > 64) return false;
    std::uint32_t passed[64]; // the vertex each entry leads to, in the cycle's order
    std::size_t passed_count = 0;
    std::uint64_t used = 0;
    for (int r = 0; r < run_count; ++r) {
        std::uint32_t at = runs[r].from;
        do {
            // The first entry of this side leaving `at`: a run that came back to a vertex would take
            // the same entry again.
            std::size_t i = 0;
            while (i < n && !(side[i] == runs[r].side && link[i][0] == at)) ++i;
            if (i == n || ((used >> i) & 1)) return false;
            used |= std::uint64_t{1} << i;
            at = link[i][1];
            passed[passed_count++] = at;
        } while (at != runs[r].to);
    }
    if (used != (n == 64 ? ~std::uint64_t{0} : (std::uint64_t{1} << n) - 1)) return false;
    for (std::size_t i = 0; i < passed_count; ++i)
        for (std::size_t j = i + 1; j < passed_count; ++j)
            if (passed[i] == passed[j]) return false;
    return true;
}

} // namespace

WarpMesh::CollapseCheck WarpMesh::check_collapse(const std::uint32_t* k, int count, const Vec3& wanted,
                                                 WarpScratch& s, bool star_gathered) const {
    const Vec3 target = to_float_grid(wanted);
    const ClusterMembers in_k(k, count);
    if (!star_gathered) cluster_star(k, count, s.tris);
    // The link of the result, and (for the general test) the edges touching the cluster as
    // (min, max) pairs.
    s.link.clear();
    std::vector<std::uint64_t>& edges = s.edges;
    edges.clear();
    std::size_t remaining = 0;
    bool whole = true;
    // Per star triangle, for the fold checks below and apply_collapse: its vertices, how many are
    // in the cluster, and the slot of its one cluster vertex (-1 unless exactly one is).
    s.roles.resize(s.tris.size());
    // A cluster of two or three vertices (most collapses) first tries link_is_runs, which needs only
    // the link, the member each entry is around, and the triangles holding two or three members; its
    // edges are listed only if the general test must decide.
    auto add_edges = [&](const std::array<std::uint32_t, 3>& tv, const bool* member) {
        for (int i = 0; i < 3; ++i) {
            const std::uint32_t a = tv[i], b = tv[(i + 1) % 3];
            if (member[i] || member[(i + 1) % 3])
                edges.push_back(std::uint64_t(std::min(a, b)) << 32 | std::max(a, b));
        }
    };
    const bool small = (count == 2 || count == 3) && s.link_shortcut;
    auto member_index = [&](std::uint32_t v) { return std::uint8_t(v == k[0] ? 0 : v == k[1] ? 1 : 2); };
    std::uint8_t side[64]; // the member each link entry is around
    struct Shared { // a triangle holding two members: its directed edge between them, and its third vertex
        std::uint32_t from, to, third;
    };
    Shared shared[4];
    int shared_count = 0, whole_count = 0;
    std::array<std::uint32_t, 3> whole_tri{};
    for (std::size_t n = 0; n < s.tris.size(); ++n) {
        const auto tv = tri(s.tris[n]);
        int inside = 0, slot = 0;
        bool member[3];
        for (int i = 0; i < 3; ++i) {
            member[i] = in_k(tv[i]);
            if (member[i]) ++inside, slot = i;
        }
        s.roles[n] = {tv, inside, inside == 1 ? slot : -1};
        whole &= inside == 3;
        if (!small) {
            add_edges(tv, member);
        } else if (inside == 2) {
            const int o = !member[0] ? 0 : !member[1] ? 1 : 2; // the third vertex's slot
            if (shared_count < 4) shared[shared_count] = {tv[(o + 1) % 3], tv[(o + 2) % 3], tv[o]};
            ++shared_count;
        } else if (inside == 3) {
            whole_tri = tv;
            ++whole_count;
        }
        if (inside == 1) {
            if (small && s.link.size() < 64) side[s.link.size()] = member_index(tv[slot]);
            ++remaining;
            s.link.push_back({tv[(slot + 1) % 3], tv[(slot + 2) % 3]});
        }
    }
    if (remaining == 0) return whole ? CollapseCheck::bubble : CollapseCheck::topology;
    auto& link = s.link;
    bool was_boundary = false, path = false;
    // The general test: edge uses, the merged link as one simple cycle or path, and the Euler
    // characteristic.
    auto general_topology = [&]() -> CollapseCheck {
        // Each edge's uses: an edge used once is on the border, one used more than twice is not
        // manifold.
        bool manifold = true;
        std::size_t unique_edges = 0;
        s.tmp.clear(); // boundary vertices of the cluster
        auto count_uses = [&](std::uint64_t edge, std::size_t uses) {
            ++unique_edges;
            if (uses == 1) {
                was_boundary = true;
                const std::uint32_t a = std::uint32_t(edge >> 32), b = std::uint32_t(edge);
                if (in_k(a)) s.tmp.push_back(a);
                if (in_k(b)) s.tmp.push_back(b);
            }
            manifold &= uses <= 2;
        };
        if (edges.size() <= EdgeTable::slots / 2) {
            s.edge_table.count(edges.data(), edges.size(), count_uses);
        } else {
            std::sort(edges.begin(), edges.end());
            for (std::size_t i = 0; i < edges.size();) {
                std::size_t j = i;
                while (j < edges.size() && edges[j] == edges[i]) ++j;
                count_uses(edges[i], j - i);
                i = j;
            }
        }
        if (!manifold) return CollapseCheck::topology;
        // The link of the merged vertex: a simple cycle (interior) or a simple path (boundary).
        std::sort(link.begin(), link.end());
        for (std::size_t i = 0; i + 1 < link.size(); ++i)
            if (link[i][0] == link[i + 1][0]) return CollapseCheck::topology;
        s.verts.clear();
        for (const auto& e : link) s.verts.push_back(e[1]);
        std::sort(s.verts.begin(), s.verts.end());
        for (std::size_t i = 0; i + 1 < s.verts.size(); ++i)
            if (s.verts[i] == s.verts[i + 1]) return CollapseCheck::topology;
        std::uint32_t start = link[0][0];
        for (const auto& e : link) {
            if (!std::binary_search(s.verts.begin(), s.verts.end(), e[0])) {
                start = e[0];
                path = true;
                break;
            }
        }
        if (path != was_boundary) return CollapseCheck::topology;
        if (!path && link.size() < 3) return CollapseCheck::topology;
        std::size_t walked = 0;
        std::uint32_t at = start;
        while (walked <= link.size()) {
            auto it = std::lower_bound(link.begin(), link.end(), std::array<std::uint32_t, 2>{at, 0});
            if (it == link.end() || (*it)[0] != at) break;
            at = (*it)[1];
            ++walked;
            if (at == start) break;
        }
        if (walked != link.size()) return CollapseCheck::topology;
        // Link vertices: those of the cycle, plus the path's last vertex.
        const std::size_t link_vertices = link.size() + (path ? 1 : 0);
        using ll = long long;
        const ll delta_chi =
            (1 - ll(count)) - (ll(link_vertices) - ll(unique_edges)) + (ll(remaining) - ll(s.tris.size()));
        if (delta_chi != 0) return CollapseCheck::topology;
        return CollapseCheck::ok;
    };
    // The runs of the merged link, from the shared triangles: for a pair a, b, the triangles a->b
    // (third vertex c) and b->a (third d) make the runs c..d around a and d..c around b; for three
    // members p0 p1 p2 holding a triangle, the triangles across its edges p1->p0, p2->p1 and p0->p2
    // (third vertices d01, d12, d20) make the runs d20..d01 around p0, d01..d12 around p1 and
    // d12..d20 around p2.
    auto third_across = [&](std::uint32_t from, std::uint32_t to) {
        for (int i = 0; i < shared_count; ++i)
            if (shared[i].from == from && shared[i].to == to) return shared[i].third;
        return no_vertex;
    };
    LinkRun runs[3];
    int run_count = 0;
    if (small && count == 2 && shared_count == 2 && whole_count == 0) {
        const std::uint32_t c = third_across(k[0], k[1]), d = third_across(k[1], k[0]);
        if (c != no_vertex && d != no_vertex) runs[0] = {0, c, d}, runs[1] = {1, d, c}, run_count = 2;
    } else if (small && count == 3 && shared_count == 3 && whole_count == 1) {
        const auto& p = whole_tri;
        const std::uint32_t d01 = third_across(p[1], p[0]), d12 = third_across(p[2], p[1]),
                            d20 = third_across(p[0], p[2]);
        if (d01 != no_vertex && d12 != no_vertex && d20 != no_vertex) {
            runs[0] = {member_index(p[0]), d20, d01};
            runs[1] = {member_index(p[1]), d01, d12};
            runs[2] = {member_index(p[2]), d12, d20};
            run_count = 3;
        }
    }
    if (run_count > 0 && link_is_runs(link.data(), side, link.size(), runs, run_count)) {
        ++s.link_shortcuts;
        // The fold test below reads the link from its least first vertex, as the general test
        // leaves it sorted.
        std::size_t least = 0;
        for (std::size_t i = 1; i < link.size(); ++i)
            if (link[i][0] < link[least][0]) least = i;
        std::swap(link[0], link[least]);
    } else {
        if (small) {
            for (const auto& r : s.roles) {
                const bool member[3] = {in_k(r.tri[0]), in_k(r.tri[1]), in_k(r.tri[2])};
                add_edges(r.tri, member);
            }
        }
        if (const CollapseCheck c = general_topology(); c != CollapseCheck::ok) return c;
    }
    for (const auto& e : link)
        if (too_long(target, pos(e[0])) || too_long(target, pos(e[1]))) return CollapseCheck::fold;
    // A boundary cluster stays on the volume's border: on every face that all its boundary vertices
    // share, and there must be one.
    if (was_boundary) {
        unsigned shared = 7;
        for (std::uint32_t b : s.tmp) shared &= border_axes(pos(b));
        if (shared == 0) return CollapseCheck::boundary;
        for (int axis = 0; axis < 3; ++axis) {
            if (!((shared >> axis) & 1)) continue;
            const double plane = pos(s.tmp[0])[axis];
            for (std::uint32_t b : s.tmp)
                if (pos(b)[axis] != plane) return CollapseCheck::boundary;
            if (target[axis] != plane) return CollapseCheck::boundary;
        }
    }
    // The merged vertex's fan is embedded, and no remaining triangle folds over or degenerates.
    // (Each triangle's normal is worked out once, for the sum and both checks.)
    s.normals.resize(s.tris.size());
    s.corners.resize(s.tris.size());
    Vec3 fan_normal{0, 0, 0};
    for (std::size_t i = 0; i < s.tris.size(); ++i) {
        const auto& tv = s.roles[i].tri;
        auto& p = s.corners[i];
        p = {pos(tv[0]), pos(tv[1]), pos(tv[2])};
        s.normals[i] = normal_of(p[0], p[1], p[2]);
        fan_normal = fan_normal + s.normals[i];
    }
    const bool flat = faces_along(s.tris, no_vertex, *this, fan_normal, s.normals.data());
    if (flat && !fan_embedded(target, link.data(), link.size(), *this, fan_normal, !path))
        return CollapseCheck::fold;
    // No remaining triangle folds over or degenerates (before the tests below, which cost far more:
    // a fan bent around a corner whose sample is at iso often holds a triangle with no area, which
    // this refuses anyway).
    for (std::size_t n = 0; n < s.tris.size(); ++n) {
        const int slot = s.roles[n].slot;
        if (slot < 0) continue;
        std::array<Vec3, 3> p = s.corners[n];
        const Vec3& before = s.normals[n];
        p[slot] = target;
        if (turned(before, normal_of(p[0], p[1], p[2]), p[0], p[1], p[2])) return CollapseCheck::fold;
    }
    if (!flat || guarded()) {
        // The merged vertex's new fan, for the tests in the mesh (a fan too bent to judge by
        // projection: the new triangles against their neighbours) and in space.
        std::array<std::uint32_t, 3> made[max_fan_triangles];
        Vec3 pts[max_fan_triangles][3];
        const std::uint32_t keep = *std::min_element(k, k + count);
        if (link.size() > max_fan_triangles) return CollapseCheck::fold;
        for (std::size_t i = 0; i < link.size(); ++i) {
            made[i] = {keep, link[i][0], link[i][1]};
            pts[i][0] = target;
            pts[i][1] = pos(link[i][0]);
            pts[i][2] = pos(link[i][1]);
        }
        if (!flat && crosses_neighbours(made, pts, link.size(), s.tris.data(), s.tris.size(), s))
            return CollapseCheck::fold;
        if (!clear_in_space(made, pts, link.size(), s.tris.data(), s.tris.size(), s))
            return CollapseCheck::fold;
    }
    return CollapseCheck::ok;
}

std::uint32_t WarpMesh::apply_collapse(const std::uint32_t* k, int count, const Vec3& wanted, WarpScratch& s,
                                       bool star_gathered) {
    const Vec3 target = to_float_grid(wanted);
    const ClusterMembers in_k(k, count);
    if (!star_gathered) cluster_star(k, count, s.tris);
    const std::uint32_t keep = *std::min_element(k, k + count);
    bool any_left = false;
    const bool roles = star_gathered && s.roles.size() == s.tris.size();
    for (std::size_t n = 0; n < s.tris.size(); ++n) {
        const std::uint32_t t = s.tris[n];
        std::uint32_t* tv = tri_.data() + 3 * std::size_t(t);
        int inside = 0;
        if (roles)
            inside = s.roles[n].inside;
        else
            for (int i = 0; i < 3; ++i) inside += in_k(tv[i]);
        if (inside >= 2) {
            kill(t);
            continue;
        }
        any_left = true;
        if (roles) {
            if (s.roles[n].slot >= 0) tv[s.roles[n].slot] = keep;
        } else
            for (int i = 0; i < 3; ++i)
                if (in_k(tv[i])) tv[i] = keep;
    }
    if (!any_left) return no_vertex;
    for (int i = 0; i < count; ++i)
        if (k[i] != keep) std::swap(ring_next_[keep], ring_next_[k[i]]);
    if (pos(keep) != target) leave_grid_edge(keep);
    set_pos(keep, target);
    return keep;
}

bool WarpMesh::folds(std::uint32_t moved, const Vec3& wanted, std::uint32_t skip, WarpScratch& s,
                     bool star_gathered, std::optional<bool> on_boundary, bool space_test,
                     bool neighbours_always) const {
    std::vector<std::uint32_t>& scratch = s.tris;
    const Vec3 to = to_float_grid(wanted);
    if (!star_gathered) star(moved, scratch);
    // The moved vertex's fan (less `skip`) stays embedded: closed when every neighbour is reached
    // once as "next" and once as "previous".
    std::array<std::uint32_t, 2> link[max_fan_triangles];
    std::size_t count = 0;
    Vec3 fan_normal{0, 0, 0};
    for (std::uint32_t t : scratch) {
        if (t == skip) continue;
        const auto tv = tri(t);
        const int i = tv[0] == moved ? 0 : tv[1] == moved ? 1 : 2;
        if (count == max_fan_triangles) return true;
        link[count++] = {tv[(i + 1) % 3], tv[(i + 2) % 3]};
        if (too_long(to, pos(tv[(i + 1) % 3])) || too_long(to, pos(tv[(i + 2) % 3]))) return true;
        fan_normal = fan_normal + normal_of(pos(tv[0]), pos(tv[1]), pos(tv[2]));
    }
    const bool closed = skip == no_vertex && !(on_boundary ? *on_boundary : is_boundary_vertex(moved, s.tmp));
    const bool flat = faces_along(scratch, skip, *this, fan_normal);
    if (flat && !fan_embedded(to, link, count, *this, fan_normal, closed)) return true;
    // No triangle folds over or degenerates (first: the tests after it cost far more).
    for (std::uint32_t t : scratch) {
        if (t == skip) continue;
        const auto tv = tri(t);
        Vec3 p[3] = {pos(tv[0]), pos(tv[1]), pos(tv[2])};
        const Vec3 before = normal_of(p[0], p[1], p[2]);
        for (int i = 0; i < 3; ++i)
            if (tv[i] == moved) p[i] = to;
        if (turned(before, normal_of(p[0], p[1], p[2]), p[0], p[1], p[2])) return true;
    }
    const bool neighbours = !flat || neighbours_always;
    if (neighbours || (space_test && guarded())) {
        // The moved triangles, for the tests in the mesh (a fan too bent to judge by projection, or
        // one the caller wants tested all the same: against their neighbours) and in space.
        std::array<std::uint32_t, 3> made[max_fan_triangles];
        Vec3 pts[max_fan_triangles][3];
        if (scratch.size() > max_fan_triangles) return true;
        std::size_t n = 0;
        for (std::uint32_t t : scratch) {
            if (t == skip) continue;
            made[n] = tri(t);
            for (int i = 0; i < 3; ++i) pts[n][i] = made[n][i] == moved ? to : pos(made[n][i]);
            ++n;
        }
        if (neighbours && crosses_neighbours(made, pts, n, scratch.data(), scratch.size(), s)) return true;
        if (space_test && !clear_in_space(made, pts, n, scratch.data(), scratch.size(), s)) return true;
    }
    // A border vertex whose fan's two ends p and n are joined by an edge of another triangle is a
    // corner of a gap in the surface on the volume face (p, moved, n). That gap must not close up:
    // with the vertex on the line p-n, its border edges would lie along the other triangle's edge.
    if (skip == no_vertex && !closed) {
        std::uint32_t p = no_vertex, n = no_vertex;
        for (std::size_t i = 0; i < count; ++i) {
            bool reached = false, left = false; // link[i][0] is some entry's second; link[i][1] some first
            for (std::size_t j = 0; j < count; ++j) {
                reached |= link[j][1] == link[i][0];
                left |= link[j][0] == link[i][1];
            }
            if (!reached) p = link[i][0];
            if (!left) n = link[i][1];
        }
        if (p != no_vertex && n != no_vertex && p != n && adjacent(p, n) &&
            turned(normal_of(pos(p), pos(moved), pos(n)), normal_of(pos(p), to, pos(n)), pos(p), to, pos(n)))
            return true;
    }
    return false;
}

bool WarpMesh::crosses_neighbours(const std::array<std::uint32_t, 3>* tris, const Vec3 (*pts)[3],
                                  std::size_t count, const std::uint32_t* removed, std::size_t removed_count,
                                  WarpScratch& s) const {
    if (count == 0) return false;
    if (count > max_fan_triangles) return true; // more than any caller makes: refused
    // The neighbourhood: live triangles around every vertex of the new triangles (each vertex once:
    // a fan's centre is in all of them), each once, less the `removed` ones.
    std::vector<std::uint32_t>& near = s.near;
    near.clear();
    std::uint32_t corners[3 * max_fan_triangles];
    std::size_t corner_count = 0;
    for (std::size_t i = 0; i < count; ++i)
        for (std::uint32_t v : tris[i]) {
            if (std::find(corners, corners + corner_count, v) != corners + corner_count) continue;
            corners[corner_count++] = v;
            for_each_incident(v, [&](std::uint32_t t) { near.push_back(t); });
        }
    if (near.size() + removed_count <= TriangleSet::slots / 2) {
        // A small open-addressed set (most calls): the removed triangles first, then each of the
        // neighbourhood's that is not in it yet. The order left does not matter: any crossing answers.
        TriangleSet& seen = s.triangle_set;
        seen.clear();
        for (std::size_t i = 0; i < removed_count; ++i) seen.insert(removed[i]);
        std::size_t kept = 0;
        for (std::uint32_t t : near)
            if (seen.insert(t)) near[kept++] = t;
        near.resize(kept);
    } else {
        std::sort(near.begin(), near.end());
        near.erase(std::unique(near.begin(), near.end()), near.end());
        std::size_t kept = 0;
        for (std::uint32_t t : near)
            if (std::find(removed, removed + removed_count, t) == removed + removed_count) near[kept++] = t;
        near.resize(kept);
    }
    // Two triangles whose bounding boxes are apart on an axis do not meet (the boxes are exact: the
    // corners' own coordinates), so only pairs whose boxes meet are tested.
    // The boxes in float, one array per side and axis, so that the tests of one neighbour against
    // every new triangle's box run together (every position is a float, so the boxes are the same).
    alignas(16) float lo[3][max_fan_triangles], hi[3][max_fan_triangles];
    Box all = box_of(pts[0]);
    for (std::size_t i = 0; i < count; ++i) {
        const Box b = box_of(pts[i]);
        all.add(b);
        for (int a = 0; a < 3; ++a) lo[a][i] = float(b.lo[a]), hi[a][i] = float(b.hi[a]);
    }
    std::optional<Plane> planes[max_fan_triangles]; // the new triangles', once needed
    auto plane = [&](std::size_t i) -> const Plane& {
        if (!planes[i]) planes[i].emplace(pts[i]);
        return *planes[i];
    };
    for (std::uint32_t t : near) {
        const auto tv = tri(t);
        const Vec3 q[3] = {pos(tv[0]), pos(tv[1]), pos(tv[2])};
        const Box around = box_of(q);
        if (!around.meets(all)) continue;
        float qlo[3], qhi[3];
        for (int a = 0; a < 3; ++a) qlo[a] = float(around.lo[a]), qhi[a] = float(around.hi[a]);
        int meets[max_fan_triangles];
        for (std::size_t i = 0; i < count; ++i)
            meets[i] = (lo[0][i] <= qhi[0]) & (qlo[0] <= hi[0][i]) & (lo[1][i] <= qhi[1]) &
                       (qlo[1] <= hi[1][i]) & (lo[2][i] <= qhi[2]) & (qlo[2] <= hi[2][i]);
        std::optional<Plane> plane_q;
        for (std::size_t i = 0; i < count; ++i) {
            if (!meets[i]) continue;
            if (!plane_q) plane_q.emplace(q);
            if (triangles_cross(pts[i], tris[i].data(), plane(i), q, tv.data(), *plane_q)) return true;
        }
    }
    for (std::size_t i = 0; i < count; ++i)
        for (std::size_t j = i + 1; j < count; ++j)
            if (triangles_cross(pts[i], tris[i].data(), plane(i), pts[j], tris[j].data(), plane(j)))
                return true;
    return false;
}

void WarpMesh::replace_pair(std::uint32_t t, std::uint32_t u, const std::array<std::uint32_t, 3>& n1,
                            const std::array<std::uint32_t, 3>& n2, WarpScratch& s) {
    TriangleRoom& room = *s.room;
    const auto tv = tri(t), uv = tri(u);
    std::uint32_t* p = tri_.data() + 3 * std::size_t(t);
    std::uint32_t* q = tri_.data() + 3 * std::size_t(u);
    p[0] = n1[0], p[1] = n1[1], p[2] = n1[2], q[0] = n2[0], q[1] = n2[1], q[2] = n2[2];
    s.made = {t, u};
    auto in = [](const std::array<std::uint32_t, 3>& tri, std::uint32_t x) {
        return tri[0] == x || tri[1] == x || tri[2] == x;
    };
    // The four vertices: t's, and the one of u not on the shared edge. Each lists t and u where it
    // was in them; it must list t where it is in n1 and u where it is in n2.
    const std::uint32_t o = !in(tv, uv[0]) ? uv[0] : !in(tv, uv[1]) ? uv[1] : uv[2];
    for (std::uint32_t x : {tv[0], tv[1], tv[2], o}) {
        std::uint32_t need[2];
        int wanted = 0, taken = 0;
        if (in(n1, x)) need[wanted++] = t;
        if (in(n2, x)) need[wanted++] = u;
        const int held = int(in(tv, x)) + int(in(uv, x));
        // x's entries for t and u, each in the list of one vertex of its ring.
        int found = 0;
        auto repoint = [&](std::uint32_t& entry) {
            if (entry != t && entry != u) return;
            entry = taken < wanted ? need[taken++] : unlisted_;
            ++found;
        };
        std::uint32_t r = x;
        do {
            for (std::uint32_t n = csr_start_[r]; n < csr_start_[r + 1] && found < held; ++n)
                repoint(csr_tri_[n]);
            for (std::uint32_t n = extra_head_[r]; n != no_vertex && found < held; n = pool_next_[n])
                repoint(pool_tri_[n]);
            r = ring_next_[r];
        } while (r != x && found < held);
        for (; taken < wanted; ++taken) add_entry(x, need[taken], room);
    }
    if (guarded()) index_triangle(t), index_triangle(u);
}

std::vector<TriangleRoom> WarpMesh::make_rooms(const std::vector<std::size_t>& triangles,
                                               const std::vector<std::size_t>& entries) {
    std::size_t total = 0, total_entries = 0;
    for (std::size_t n : triangles) total += n;
    for (std::size_t n : entries) total_entries += n;
    std::vector<TriangleRoom> rooms(triangles.size());
    if (triangle_count() + total >= no_vertex || pool_tri_.size() + total_entries >= no_vertex)
        throw std::length_error("warp: too many triangles for 32-bit ids");
    std::size_t t = triangle_count(), e = pool_tri_.size();
    for (std::size_t i = 0; i < triangles.size(); ++i) {
        rooms[i] = {std::uint32_t(t), std::uint32_t(t + triangles[i]), std::uint32_t(e),
                    std::uint32_t(e + entries[i])};
        t += triangles[i];
        e += entries[i];
    }
    // Unused room stays dead triangles (no vertex ids) that no vertex lists.
    tri_.resize(3 * t, no_vertex);
    pool_tri_.resize(e);
    pool_next_.resize(e);
    return rooms;
}

bool WarpMesh::try_flatten(std::uint32_t t, int apex_slot, const Vec3& wanted, WarpScratch& s) {
    const Vec3 foot = to_float_grid(wanted);
    const auto tv = tri(t);
    const std::uint32_t v = tv[apex_slot], a = tv[(apex_slot + 1) % 3], b = tv[(apex_slot + 2) % 3];
    const std::uint32_t across = triangle_with_edge(b, a);
    if (across == no_vertex) {
        // a-b is on the border: v joins the border, which it may only do if it is not on it yet.
        if (is_boundary_vertex(v, s.tmp) || folds(v, foot, t, s)) return false;
        kill(t);
        s.made = {no_vertex, no_vertex}; // t goes, and nothing is made in its place
        set_pos(v, foot);
        leave_grid_edge(v);
        return true;
    }
    const auto ov = tri(across);
    const std::uint32_t o = ov[0] != a && ov[0] != b ? ov[0] : ov[1] != a && ov[1] != b ? ov[1] : ov[2];
    if (o == v || too_long(foot, pos(o))) return false;
    // v's star serves both the test that o is not a neighbour yet and the fold test.
    star(v, s.tris);
    if (edge_among(s.tris, v, o) || folds(v, foot, t, s, true, std::nullopt, false)) return false;
    // A border vertex stays on the volume faces it is on.
    if (is_boundary_vertex(v, s.tris, s.tmp)) {
        const unsigned faces = border_axes(pos(v));
        for (int axis = 0; axis < 3; ++axis)
            if (((faces >> axis) & 1) && foot[axis] != pos(v)[axis]) return false;
    }
    // The triangle across (b, a, o) becomes (b, v, o) and (v, a, o).
    const Vec3 before = normal_of(pos(b), pos(a), pos(o));
    if (turned(before, normal_of(pos(b), foot, pos(o)), pos(b), foot, pos(o)) ||
        turned(before, normal_of(foot, pos(a), pos(o)), foot, pos(a), pos(o)))
        return false;
    // No triangle of v's new fan folds flat onto the triangle beyond its outer edge. The fold test
    // above sees v's fan only: on a surface that lies in a grid plane (samples at iso), v can come
    // down onto a triangle its fan covered like a tent, one ring out (docs/warping.md, Finding 6).
    for (std::uint32_t u : s.tris) {
        if (u == t) continue;
        const auto uv = tri(u);
        const int i = uv[0] == v ? 0 : uv[1] == v ? 1 : 2;
        const std::uint32_t p = uv[(i + 1) % 3], q = uv[(i + 2) % 3]; // (v, p, q): beyond holds q -> p
        if (folds_flat_beyond(q, p, normal_of(foot, pos(p), pos(q)), nullptr, t, across)) return false;
    }
    if (folds_flat_beyond(b, o, normal_of(foot, pos(o), pos(b)), nullptr, t, across) ||
        folds_flat_beyond(o, a, normal_of(foot, pos(a), pos(o)), nullptr, t, across))
        return false;
    if (guarded()) {
        // In space: v's triangles moved and the two halves of the triangle across, together.
        std::array<std::uint32_t, 3> made[max_fan_triangles];
        Vec3 pts[max_fan_triangles][3];
        std::uint32_t removed[max_fan_triangles + 1];
        if (s.tris.size() + 2 > max_fan_triangles) return false;
        std::size_t n = 0, r = 0;
        for (std::uint32_t u : s.tris) {
            removed[r++] = u;
            if (u == t) continue;
            made[n] = tri(u);
            for (int i = 0; i < 3; ++i) pts[n][i] = made[n][i] == v ? foot : pos(made[n][i]);
            ++n;
        }
        removed[r++] = across;
        made[n] = {b, v, o}, pts[n][0] = pos(b), pts[n][1] = foot, pts[n][2] = pos(o), ++n;
        made[n] = {v, a, o}, pts[n][0] = foot, pts[n][1] = pos(a), pts[n][2] = pos(o), ++n;
        if (!clear_in_space(made, pts, n, removed, r, s)) return false;
    }
    set_pos(v, foot);
    leave_grid_edge(v);
    replace_pair(t, across, {b, v, o}, {v, a, o}, s);
    return true;
}

bool WarpMesh::flip_candidate(std::uint32_t t, int slot, double min_normal_cos, double epsilon,
                              double& before, double& after, const std::vector<std::uint32_t>* stars,
                              WarpScratch* space) const {
    const auto tv = tri(t);
    const std::uint32_t a = tv[slot], b = tv[(slot + 1) % 3], v = tv[(slot + 2) % 3];
    const std::uint32_t across = triangle_with_edge(b, a, stars ? &stars[(slot + 1) % 3] : nullptr);
    if (across == no_vertex) return false;
    const auto ov = tri(across);
    const std::uint32_t o = ov[0] != a && ov[0] != b ? ov[0] : ov[1] != a && ov[1] != b ? ov[1] : ov[2];
    if (o == v || too_long(pos(v), pos(o))) return false;
    if (stars ? edge_among(stars[(slot + 2) % 3], v, o) : adjacent(v, o)) return false;
    const Vec3 n1 = normal_of(pos(a), pos(b), pos(v)), n2 = normal_of(pos(b), pos(a), pos(o));
    const double l1 = norm(n1), l2 = norm(n2);
    if (!(l1 > 0) || !(l2 > 0) || dot(n1, n2) < min_normal_cos * l1 * l2) return false;
    const Vec3 m1 = normal_of(pos(v), pos(a), pos(o)), m2 = normal_of(pos(v), pos(o), pos(b));
    const Vec3 avg = (1.0 / l1) * n1 + (1.0 / l2) * n2;
    if (dot(m1, avg) <= 0 || dot(m2, avg) <= 0) return false;
    before = std::max(triangle_badness(pos(a), pos(b), pos(v), epsilon),
                      triangle_badness(pos(b), pos(a), pos(o), epsilon));
    after = std::max(triangle_badness(pos(v), pos(a), pos(o), epsilon),
                     triangle_badness(pos(v), pos(o), pos(b), epsilon));
    if (space && guarded()) {
        const std::array<std::uint32_t, 3> made[2] = {{v, a, o}, {v, o, b}};
        const Vec3 pts[2][3] = {{pos(v), pos(a), pos(o)}, {pos(v), pos(o), pos(b)}};
        const std::uint32_t removed[2] = {t, across};
        if (!clear_in_space(made, pts, 2, removed, 2, *space)) return false;
    }
    return true;
}

bool WarpMesh::flip_folds_beyond(std::uint32_t t, int slot, const std::vector<std::uint32_t>* stars) const {
    const auto tv = tri(t);
    const std::uint32_t a = tv[slot], b = tv[(slot + 1) % 3], v = tv[(slot + 2) % 3];
    // The new triangles' outer edges are v->a, a->o, o->b and b->v; the triangles beyond hold a->v
    // and v->b (so v), b->o (so b) and o->a, and the stars of v and b are at hand when gathered.
    const std::vector<std::uint32_t>* star_v = stars ? &stars[(slot + 2) % 3] : nullptr;
    const std::vector<std::uint32_t>* star_b = stars ? &stars[(slot + 1) % 3] : nullptr;
    const std::uint32_t across = triangle_with_edge(b, a, star_b);
    if (across == no_vertex) return false;
    const auto ov = tri(across);
    const std::uint32_t o = ov[0] != a && ov[0] != b ? ov[0] : ov[1] != a && ov[1] != b ? ov[1] : ov[2];
    const Vec3 m1 = normal_of(pos(v), pos(a), pos(o)), m2 = normal_of(pos(v), pos(o), pos(b));
    return folds_flat_beyond(a, v, m1, star_v, t, across) ||
           folds_flat_beyond(o, a, m1, nullptr, t, across) ||
           folds_flat_beyond(b, o, m2, star_b, t, across) || folds_flat_beyond(v, b, m2, star_v, t, across);
}

void WarpMesh::apply_flip(std::uint32_t t, int slot, WarpScratch& s) {
    const auto tv = tri(t);
    const std::uint32_t a = tv[slot], b = tv[(slot + 1) % 3], v = tv[(slot + 2) % 3];
    const std::uint32_t across = triangle_with_edge(b, a);
    const auto ov = tri(across);
    const std::uint32_t o = ov[0] != a && ov[0] != b ? ov[0] : ov[1] != a && ov[1] != b ? ov[1] : ov[2];
    replace_pair(t, across, {v, a, o}, {v, o, b}, s);
}

double WarpMesh::plan_removal(std::uint32_t v, double epsilon, Removal& plan, WarpScratch& s) const {
    constexpr double inf = std::numeric_limits<double>::infinity();
    constexpr int most = removal_link_max;
    plan.count = plan.fan_count = 0;
    if (is_boundary_vertex(v, s.tmp)) return inf;
    std::array<std::uint32_t, 2> link[most];
    int n = 0;
    bool fits = true;
    for_each_incident(v, [&](std::uint32_t t) {
        if (n == most) {
            fits = false;
            return;
        }
        const auto tv = tri(t);
        const int i = tv[0] == v ? 0 : tv[1] == v ? 1 : 2;
        plan.fan[std::size_t(n)] = t;
        link[n++] = {tv[(i + 1) % 3], tv[(i + 2) % 3]};
    });
    if (!fits || n < 3) return inf;
    plan.fan_count = n;
    // The link polygon in order: each link edge a -> b, followed from the first.
    std::uint32_t ring[most];
    ring[0] = link[0][0];
    for (int i = 1; i < n; ++i) {
        const std::uint32_t at = ring[i - 1];
        int next = -1;
        for (int j = 0; j < n; ++j)
            if (link[j][0] == at) next = j;
        if (next < 0) return inf;
        ring[i] = link[next][1];
    }
    {
        int last = -1;
        for (int j = 0; j < n; ++j)
            if (link[j][0] == ring[n - 1]) last = j;
        if (last < 0 || link[last][1] != ring[0]) return inf;
    }
    for (int i = 0; i < n; ++i)
        for (int j = i + 1; j < n; ++j)
            if (ring[i] == ring[j]) return inf;
    Vec3 p[most];
    for (int i = 0; i < n; ++i) p[i] = pos(ring[i]);
    // Across each side ring[i] -> ring[i + 1] of the polygon, the triangle that stays: the new
    // triangle on that side may not fold over it (their normals more than 150 degrees apart; 120
    // left three times as many mc33 noise inputs over the bound).
    Vec3 outer[most];
    bool has_outer[most];
    for (int i = 0; i < n; ++i) {
        const std::uint32_t t = triangle_with_edge(ring[(i + 1) % n], ring[i]);
        has_outer[i] = t != no_vertex;
        if (!has_outer[i]) continue;
        const auto tv = tri(t);
        outer[i] = normal_of(pos(tv[0]), pos(tv[1]), pos(tv[2]));
        const double l = norm(outer[i]);
        has_outer[i] = l > 0;
        if (has_outer[i]) outer[i] = (1.0 / l) * outer[i];
    }
    auto folds_over = [&](int side, const Vec3& unit) {
        return has_outer[side] && dot(unit, outer[side]) < -0.866;
    };
    // A diagonal may not be an edge already, nor longer than the cap.
    bool usable[most][most] = {};
    for (int i = 0; i < n; ++i)
        for (int j = i + 1; j < n; ++j) {
            const bool side = j == i + 1 || (i == 0 && j == n - 1);
            usable[i][j] = side || (!adjacent(ring[i], ring[j]) && !too_long(p[i], p[j]));
        }
    // Each triangle (i, k, j) of ring indices i < k < j that a triangulation may use: its badness,
    // or infinity (a diagonal that may not be, degenerate, or folding over a triangle that stays).
    double cost[most][most][most];
    for (int a = 0; a < n; ++a)
        for (int k = a + 1; k < n; ++k)
            for (int b = k + 1; b < n; ++b) {
                double& c = cost[a][k][b];
                c = inf;
                if (!usable[a][k] || !usable[k][b] || !usable[a][b]) continue;
                const Vec3 normal = normal_of(p[a], p[k], p[b]);
                if (turned(normal, normal, p[a], p[k], p[b])) continue; // degenerate
                const Vec3 unit = (1.0 / norm(normal)) * normal;
                if ((k == a + 1 && folds_over(a, unit)) || (b == k + 1 && folds_over(k, unit)) ||
                    (a == 0 && b == n - 1 && folds_over(n - 1, unit)))
                    continue;
                c = triangle_badness(p[a], p[k], p[b], epsilon);
            }
    // Every triangulation, with its worst badness: intervals of the ring still to fill are split at
    // each possible k in turn.
    std::vector<WarpScratch::Triangulation>& found = s.triangulations;
    found.clear();
    WarpScratch::Triangulation current{};
    int pending[most][2], placed = 0;
    auto fill = [&](auto&& self, int open, double worst) -> void {
        if (open == 0) {
            current.worst = worst;
            found.push_back(current);
            return;
        }
        const int a = pending[open - 1][0], b = pending[open - 1][1];
        for (int k = a + 1; k < b; ++k) {
            const double c = cost[a][k][b];
            if (!(c < inf)) continue;
            int next = open - 1;
            if (k - a >= 2) pending[next][0] = a, pending[next][1] = k, ++next;
            if (b - k >= 2) pending[next][0] = k, pending[next][1] = b, ++next;
            current.tris[std::size_t(placed++)] = {std::uint8_t(a), std::uint8_t(k), std::uint8_t(b)};
            self(self, next, std::max(worst, c));
            --placed;
            pending[open - 1][0] = a, pending[open - 1][1] = b; // restore what the children overwrote
        }
    };
    pending[0][0] = 0, pending[0][1] = n - 1;
    fill(fill, 1, 0.0);
    std::stable_sort(found.begin(), found.end(),
                     [](const auto& x, const auto& y) { return x.worst < y.worst; });
    // The best that crosses no neighbour (a few tried at most).
    Vec3 pts[most - 2][3];
    for (std::size_t c = 0; c < found.size() && c < 16; ++c) {
        plan.count = n - 2;
        for (int t = 0; t < n - 2; ++t) {
            const auto& q = found[c].tris[std::size_t(t)];
            plan.tris[std::size_t(t)] = {ring[q[0]], ring[q[1]], ring[q[2]]};
            pts[t][0] = p[q[0]], pts[t][1] = p[q[1]], pts[t][2] = p[q[2]];
        }
        if (!crosses_neighbours(plan.tris.data(), pts, std::size_t(plan.count), plan.fan.data(),
                                std::size_t(n), s) &&
            clear_in_space(plan.tris.data(), pts, std::size_t(plan.count), plan.fan.data(), std::size_t(n),
                           s))
            return found[c].worst;
    }
    plan.count = 0;
    return inf;
}

bool WarpMesh::apply_removal(const Removal& plan, WarpScratch& s) {
    TriangleRoom& room = *s.room;
    const auto count = std::uint32_t(plan.count);
    if (count == 0 || room.end_tri - room.next_tri < count || room.end_entry - room.next_entry < 3 * count)
        return false;
    for (int i = 0; i < plan.fan_count; ++i) kill(plan.fan[std::size_t(i)]);
    for (std::size_t i = 0; i < count; ++i) {
        const std::uint32_t t = room.next_tri++;
        std::uint32_t* tv = tri_.data() + 3 * std::size_t(t);
        for (int c = 0; c < 3; ++c) tv[c] = plan.tris[i][std::size_t(c)];
        for (std::uint32_t x : plan.tris[i]) add_entry(x, t, room);
        if (guarded()) index_triangle(t);
    }
    return true;
}

double WarpMesh::cluster_badness(const std::vector<std::uint32_t>& tris, const std::uint32_t* k, int count,
                                 const Vec3& wanted, double epsilon, BadnessLimit limit) const {
    const Vec3 target = to_float_grid(wanted);
    double worst = 0;
    for (std::uint32_t t : tris) {
        const auto tv = tri(t);
        Vec3 p[3] = {pos(tv[0]), pos(tv[1]), pos(tv[2])};
        int inside = 0;
        for (int i = 0; i < 3; ++i)
            if (std::find(k, k + count, tv[i]) != k + count) ++inside, p[i] = target;
        if (inside != 1) continue;
        worst = std::max(worst, triangle_badness(p[0], p[1], p[2], epsilon));
        if (limit.reached(worst)) break;
    }
    return worst;
}

long long WarpMesh::cluster_euler(const std::uint32_t* k, int count, WarpScratch& s) const {
    cluster_star(k, count, s.tris);
    s.edges.clear();
    s.verts.clear();
    for (std::uint32_t t : s.tris) {
        const auto tv = tri(t);
        for (int i = 0; i < 3; ++i) {
            const std::uint32_t a = tv[i], b = tv[(i + 1) % 3];
            s.edges.push_back(std::uint64_t(std::min(a, b)) << 32 | std::max(a, b));
            s.verts.push_back(a);
        }
    }
    std::sort(s.edges.begin(), s.edges.end());
    std::sort(s.verts.begin(), s.verts.end());
    const auto e = std::unique(s.edges.begin(), s.edges.end()) - s.edges.begin();
    const auto v = std::unique(s.verts.begin(), s.verts.end()) - s.verts.begin();
    return static_cast<long long>(v) - static_cast<long long>(e) + static_cast<long long>(s.tris.size());
}

double WarpMesh::star_badness(const std::vector<std::uint32_t>& tris, std::uint32_t v, const Vec3& wanted,
                              double epsilon, BadnessLimit limit) const {
    const Vec3 at = to_float_grid(wanted);
    double worst = 0;
    for (std::uint32_t t : tris) {
        const auto tv = tri(t);
        Vec3 p[3] = {pos(tv[0]), pos(tv[1]), pos(tv[2])};
        for (int i = 0; i < 3; ++i)
            if (tv[i] == v) p[i] = at;
        worst = std::max(worst, triangle_badness(p[0], p[1], p[2], epsilon));
        if (limit.reached(worst)) break;
    }
    return worst;
}

// ---- The guard in space ----

template <class F> void WarpMesh::for_each_guarded_cell(const Vec3& lo, const Vec3& hi, F&& f) const {
    std::uint64_t c0[3], c1[3];
    for (int a = 0; a < 3; ++a) c0[a] = guard_cell_coordinate(lo[a]), c1[a] = guard_cell_coordinate(hi[a]);
    for (std::uint64_t z = c0[2]; z <= c1[2]; ++z)
        for (std::uint64_t y = c0[1]; y <= c1[1]; ++y)
            for (std::uint64_t x = c0[0]; x <= c1[0]; ++x) {
                const std::ptrdiff_t slot = guard_slot(z << 42 | y << 21 | x);
                if (slot >= 0) f(std::size_t(slot));
            }
}

void WarpMesh::index_triangle(std::uint32_t t) {
    const auto tv = tri(t);
    const Vec3 p[3] = {pos(tv[0]), pos(tv[1]), pos(tv[2])};
    const Box b = box_of(p);
    for_each_guarded_cell(b.lo, b.hi, [&](std::size_t slot) { guard_lists_[slot].push_back(t); });
}

void WarpMesh::index_star(std::uint32_t v) {
    for_each_incident(v, [&](std::uint32_t t) { index_triangle(t); });
}

void WarpMesh::guard(std::vector<std::uint64_t> keys, bool everywhere, unsigned threads) {
    const std::size_t n = triangle_count();
    if (everywhere) {
        // Every cell a live triangle reaches.
        const unsigned workers = resolve_threads(threads);
        std::vector<std::vector<std::uint64_t>> parts(workers);
        parallel_ranges(n, workers, [&](std::size_t w, std::size_t begin, std::size_t end) {
            std::vector<std::uint64_t> mine;
            for (auto t = std::uint32_t(begin); t < end; ++t) {
                if (!alive(t)) continue;
                const auto tv = tri(t);
                const Vec3 p[3] = {pos(tv[0]), pos(tv[1]), pos(tv[2])};
                const Box b = box_of(p);
                std::uint64_t c0[3], c1[3];
                for (int a = 0; a < 3; ++a)
                    c0[a] = guard_cell_coordinate(b.lo[a]), c1[a] = guard_cell_coordinate(b.hi[a]);
                for (std::uint64_t z = c0[2]; z <= c1[2]; ++z)
                    for (std::uint64_t y = c0[1]; y <= c1[1]; ++y)
                        for (std::uint64_t x = c0[0]; x <= c1[0]; ++x) mine.push_back(z << 42 | y << 21 | x);
            }
            std::sort(mine.begin(), mine.end());
            mine.erase(std::unique(mine.begin(), mine.end()), mine.end());
            parts[w] = std::move(mine);
        });
        for (auto& part : parts) keys.insert(keys.end(), part.begin(), part.end());
        std::sort(keys.begin(), keys.end());
        keys.erase(std::unique(keys.begin(), keys.end()), keys.end());
    }
    guard_keys_ = std::move(keys);
    guard_lists_.assign(guard_keys_.size(), {});
    if (guard_keys_.empty()) return;
    for (auto t = std::uint32_t(0); t < n; ++t)
        if (alive(t)) index_triangle(t);
}

bool WarpMesh::clear_in_space(const std::array<std::uint32_t, 3>* tris, const Vec3 (*pts)[3],
                              std::size_t count, const std::uint32_t* removed, std::size_t removed_count,
                              WarpScratch& s) const {
    if (guard_keys_.empty() || count == 0) return true;
    if (count > max_fan_triangles) return false;
    // The positions as they will be stored.
    Vec3 p[max_fan_triangles][3];
    Box boxes[max_fan_triangles];
    for (std::size_t i = 0; i < count; ++i) {
        for (int c = 0; c < 3; ++c) p[i][c] = to_float_grid(pts[i][c]);
        boxes[i] = box_of(p[i]);
    }
    std::vector<std::uint32_t>& near = s.near;
    near.clear();
    for (std::size_t i = 0; i < count; ++i)
        for_each_guarded_cell(boxes[i].lo, boxes[i].hi, [&](std::size_t slot) {
            near.insert(near.end(), guard_lists_[slot].begin(), guard_lists_[slot].end());
        });
    if (near.empty()) {
        // No guarded cell, or none with a triangle: the new ones are still tested against each other
        // when some cell is guarded.
        bool any = false;
        for (std::size_t i = 0; i < count && !any; ++i)
            for_each_guarded_cell(boxes[i].lo, boxes[i].hi, [&](std::size_t) { any = true; });
        if (!any) return true;
    }
    std::sort(near.begin(), near.end());
    near.erase(std::unique(near.begin(), near.end()), near.end());
    // Whether the triangle (ids a, positions pa) meets the one with ids b at positions q; a vertex
    // at the very position of one of a's counts as that one (Marching Cubes puts several vertices on
    // a corner whose sample is exactly at iso, and the changes that merge them must not be refused
    // for touching there).
    // Triangles with no area are not judged, as find_self_intersections does not test them (at
    // such corners Marching Cubes makes them, and the corner pass merges them away).
    // Only where both vertices are where they were before the change: one moved onto another
    // vertex's very position pinches the surface there, and is a crossing.
    auto meets = [&](const Vec3* pa, const std::uint32_t* a, const Vec3* q, const std::uint32_t* b) {
        if (projection_axis(pa[0], pa[1], pa[2]) < 0 || projection_axis(q[0], q[1], q[2]) < 0) return false;
        std::uint32_t ids[3] = {b[0], b[1], b[2]};
        for (int c = 0; c < 3; ++c)
            for (int d = 0; d < 3; ++d)
                if (q[c] == pa[d] && pos(a[d]) == pa[d] && pos(b[c]) == q[c]) ids[c] = a[d];
        return triangles_meet(pa, a, q, ids);
    };
    for (std::uint32_t t : near) {
        if (!alive(t) || std::find(removed, removed + removed_count, t) != removed + removed_count) continue;
        const auto tv = tri(t);
        const Vec3 q[3] = {pos(tv[0]), pos(tv[1]), pos(tv[2])};
        const Box around = box_of(q);
        for (std::size_t i = 0; i < count; ++i) {
            if (!around.meets(boxes[i]) || !meets(p[i], tris[i].data(), q, tv.data())) continue;
            // Refused, unless a triangle the change replaces met t already: a change may not make a
            // crossing, but need not mend one it finds (the check after the warp counts those).
            bool inherited = false;
            for (std::size_t r = 0; r < removed_count && !inherited; ++r) {
                if (!alive(removed[r])) continue;
                const auto rv = tri(removed[r]);
                const Vec3 pr[3] = {pos(rv[0]), pos(rv[1]), pos(rv[2])};
                inherited = box_of(pr).meets(around) && meets(pr, rv.data(), q, tv.data());
            }
            if (inherited) continue;
            ++s.guard_refusals;
            return false;
        }
    }
    for (std::size_t i = 0; i < count; ++i)
        for (std::size_t j = i + 1; j < count; ++j)
            if (boxes[i].meets(boxes[j]) && meets(p[i], tris[i].data(), p[j], tris[j].data())) {
                ++s.guard_refusals;
                return false;
            }
    return true;
}

SelfIntersections WarpMesh::crossings(unsigned threads, std::size_t keep) const {
    return find_crossings(pos_.data(), vertex_count(), tri_.data(), triangle_count(), threads, keep);
}

SelfIntersections WarpMesh::crossings_among(const std::vector<std::uint32_t>& among, unsigned threads,
                                            std::size_t keep) const {
    std::vector<std::uint32_t> tris(3 * among.size());
    for (std::size_t i = 0; i < among.size(); ++i)
        for (int k = 0; k < 3; ++k) tris[3 * i + k] = tri_[3 * std::size_t(among[i]) + k];
    SelfIntersections found =
        find_crossings(pos_.data(), vertex_count(), tris.data(), among.size(), threads, keep);
    // Back to this mesh's ids: the map is increasing, so the pairs stay in order.
    for (TrianglePair& p : found.listed) p.first = among[p.first], p.second = among[p.second];
    return found;
}

bool WarpMesh::move_clear_in_space(std::uint32_t v, const Vec3& to, WarpScratch& s) const {
    if (guard_keys_.empty()) return true;
    std::array<std::uint32_t, 3> made[max_fan_triangles];
    Vec3 pts[max_fan_triangles][3];
    std::uint32_t removed[max_fan_triangles];
    std::size_t n = 0;
    bool fits = true;
    for_each_incident(v, [&](std::uint32_t t) {
        if (n == max_fan_triangles) {
            fits = false;
            return;
        }
        removed[n] = t;
        made[n] = tri(t);
        for (int i = 0; i < 3; ++i) pts[n][i] = made[n][i] == v ? to : pos(made[n][i]);
        ++n;
    });
    return fits && clear_in_space(made, pts, n, removed, n, s);
}

double WarpMesh::max_displacement(unsigned threads) const {
    const unsigned workers = resolve_threads(threads);
    std::vector<double> worst(workers, 0.0);
    parallel_ranges(vertex_count(), workers, [&](std::size_t w, std::size_t v0, std::size_t v1) {
        double d = 0;
        for (std::size_t v = v0; v < v1; ++v)
            d = std::max(d, norm(pos(std::uint32_t(v)) - original_pos(std::uint32_t(v))));
        worst[w] = d;
    });
    return *std::max_element(worst.begin(), worst.end());
}

void WarpMesh::write(Mesh& mesh, unsigned threads) {
    const std::size_t nv = vertex_count(), nt = triangle_count();
    const unsigned workers = resolve_threads(threads);
    // The arrays only the passes need go first, so that compaction adds nothing to the peak.
    csr_start_ = {}, csr_tri_ = {}, extra_head_ = {}, pool_next_ = {}, pool_tri_ = {}, original_ = {};
    original_extra_ = {};
    // The new vertex ids, in the ring array (no longer needed): 0 marks a used vertex. Threads
    // marking the same vertex store the same value.
    MeshArray<std::uint32_t>& remap = ring_next_;
    parallel_ranges(nv, workers, [&](std::size_t, std::size_t v0, std::size_t v1) {
        std::fill(remap.begin() + std::ptrdiff_t(v0), remap.begin() + std::ptrdiff_t(v1), no_vertex);
    });
    parallel_ranges(nt, workers, [&](std::size_t, std::size_t t0, std::size_t t1) {
        for (std::size_t t = t0; t < t1; ++t)
            if (alive(std::uint32_t(t)))
                for (int i = 0; i < 3; ++i)
                    std::atomic_ref<std::uint32_t>(remap[tri_[3 * t + i]])
                        .store(0, std::memory_order_relaxed);
    });
    // Compacted in place in two steps, so that the result does not depend on the ranges: each
    // range moves its kept elements down to its own start (an element only ever moves down), then
    // the ranges' blocks move down after one another, in order.
    std::vector<std::size_t> kept_vertices(workers), kept_triangles(workers);
    parallel_ranges(nv, workers, [&](std::size_t w, std::size_t v0, std::size_t v1) {
        std::size_t next = v0;
        for (std::size_t v = v0; v < v1; ++v) {
            if (remap[v] == no_vertex) continue;
            remap[v] = std::uint32_t(next - v0); // relative to the range's block, for now
            for (int a = 0; a < 3; ++a) pos_[3 * next + a] = pos_[3 * v + a];
            grid_edge_[next] = grid_edge(std::uint32_t(v));
            ++next;
        }
        kept_vertices[w] = next - v0;
    });
    std::vector<std::size_t> vertex_base(workers, 0);
    for (unsigned w = 1; w < workers; ++w) vertex_base[w] = vertex_base[w - 1] + kept_vertices[w - 1];
    parallel_ranges(nv, workers, [&](std::size_t w, std::size_t v0, std::size_t v1) {
        const auto base = std::uint32_t(vertex_base[w]);
        for (std::size_t v = v0; v < v1; ++v)
            if (remap[v] != no_vertex) remap[v] += base;
    });
    parallel_ranges(nt, workers, [&](std::size_t w, std::size_t t0, std::size_t t1) {
        std::size_t next = t0;
        for (std::size_t t = t0; t < t1; ++t) {
            if (!alive(std::uint32_t(t))) continue;
            for (int i = 0; i < 3; ++i) tri_[3 * next + i] = remap[tri_[3 * t + i]];
            ++next;
        }
        kept_triangles[w] = next - t0;
    });
    std::size_t used = 0, live = 0;
    for (unsigned w = 0; w < workers; ++w) {
        const std::size_t v0 = nv * w / workers, t0 = nt * w / workers;
        if (used != v0) {
            std::copy_n(pos_.begin() + std::ptrdiff_t(3 * v0), 3 * kept_vertices[w],
                        pos_.begin() + std::ptrdiff_t(3 * used));
            std::copy_n(grid_edge_.begin() + std::ptrdiff_t(v0), kept_vertices[w],
                        grid_edge_.begin() + std::ptrdiff_t(used));
        }
        if (live != t0)
            std::copy_n(tri_.begin() + std::ptrdiff_t(3 * t0), 3 * kept_triangles[w],
                        tri_.begin() + std::ptrdiff_t(3 * live));
        used += kept_vertices[w], live += kept_triangles[w];
    }
    pos_.resize(3 * used);
    grid_edge_.resize(used);
    tri_.resize(3 * live);
    mesh.positions = std::move(pos_);
    mesh.vertex_grid_edge = std::move(grid_edge_);
    mesh.triangles = std::move(tri_);
    mesh.normals.clear();
    // The capacity a shrunk array keeps goes back to the system.
    release_unused_capacity(mesh.positions);
    release_unused_capacity(mesh.vertex_grid_edge);
    release_unused_capacity(mesh.triangles);
    *this = WarpMesh();
}

} // namespace warpcubes::detail
