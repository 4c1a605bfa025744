#include "warpcubes/self_intersection.hpp"

#include <algorithm>
#include <array>
#include <atomic>
#include <cmath>
#include <limits>

#include "parallel.hpp"
#include "triangle_intersection.hpp"

namespace warpcubes {
namespace {

using detail::Point3;

/// Cell coordinates of a position along one axis.
struct CellGrid {
    std::array<double, 3> origin{0, 0, 0};
    double inverse = 1;
    std::array<std::uint32_t, 3> count{1, 1, 1};
    std::uint32_t cell(double x, int axis) const {
        // floor(c), clamped to [0, count - 1]: below 1 (NaN too) it is 0, and from there on the
        // conversion's truncation is the floor (without a call to std::floor, which is most of
        // this function's time where the compiler may not use a rounding instruction).
        const double c = (x - origin[axis]) * inverse;
        if (!(c >= 1)) return 0;
        return c >= double(count[axis] - 1) ? count[axis] - 1 : static_cast<std::uint32_t>(c);
    }
};

/// A triangle's plane: its normal n = (p1 - p0) x (p2 - p0), and per component the sum of the
/// two products' magnitudes, for the rounding bound of n . (x - p0).
struct Plane {
    Point3 origin{}, n{}, magnitude{};
    Plane() = default;
    explicit Plane(const Point3* p) : origin(p[0]) {
        const double u[3] = {p[1][0] - p[0][0], p[1][1] - p[0][1], p[1][2] - p[0][2]};
        const double v[3] = {p[2][0] - p[0][0], p[2][1] - p[0][1], p[2][2] - p[0][2]};
        for (int k = 0; k < 3; ++k) {
            const int i = (k + 1) % 3, j = (k + 2) % 3;
            const double l = u[i] * v[j], r = u[j] * v[i];
            n[k] = l - r;
            magnitude[k] = std::abs(l) + std::abs(r);
        }
    }
    /// The side of x: +1, -1, or 0 when within the rounding bound (as detail::orientation_sign).
    int side(const Point3& x) const {
        const double w[3] = {x[0] - origin[0], x[1] - origin[1], x[2] - origin[2]};
        const double d = n[0] * w[0] + n[1] * w[1] + n[2] * w[2];
        const double bound = 1e-14 * (magnitude[0] * std::abs(w[0]) + magnitude[1] * std::abs(w[1]) +
                                      magnitude[2] * std::abs(w[2]));
        return (d > bound) - (d < -bound);
    }
};

/// A triangle's box in one cell's pass: its corners, the cell of its low corner, and its index in
/// the layer.
struct CellBox {
    float lo[3], hi[3];
    std::uint32_t cell[3];
    std::uint32_t index;
};

/// What a layer's pass holds of a triangle in one cell.
struct Held {
    std::uint32_t t;
    std::uint32_t id[3];
    Point3 p[3];
    Plane plane;
};

/// True when a's vertices that b does not share all lie strictly on one side of b's plane: then a
/// meets b's plane, so b, only in the shared vertices.
/// (Without branches: which side a vertex lies on is not predictable.)
[[gnu::always_inline]] inline bool apart(const Held& a, const Held& b) {
    int above = 0, below = 0, counted = 0;
    for (int k = 0; k < 3; ++k) {
        const int own = (a.id[k] != b.id[0]) & (a.id[k] != b.id[1]) & (a.id[k] != b.id[2]);
        const int s = b.plane.side(a.p[k]);
        above += own & (s > 0), below += own & (s < 0), counted += own;
    }
    return (counted > 0) & ((above == counted) | (below == counted));
}

/// For a and b that share exactly one vertex v and cut through each other's planes (what is left
/// after the plane test): 1 if they meet elsewhere, 0 if not, -1 where the doubles cannot tell by
/// a clear margin (then the full test decides). Each plane meets the other triangle in a segment
/// from v along the line where the planes cross; the triangles meet elsewhere exactly when the two
/// segments leave v the same way.
int one_vertex_pair_meets(const Held& a, int ka, const Held& b, int kb) {
    const Point3& v = a.p[ka];
    const Point3 &a1 = a.p[(ka + 1) % 3], &a2 = a.p[(ka + 2) % 3];
    const Point3 &b1 = b.p[(kb + 1) % 3], &b2 = b.p[(kb + 2) % 3];
    const Point3 &na = a.plane.n, &nb = b.plane.n;
    auto sub = [](const Point3& x, const Point3& y) { return Point3{x[0] - y[0], x[1] - y[1], x[2] - y[2]}; };
    auto dot = [](const Point3& x, const Point3& y) { return x[0] * y[0] + x[1] * y[1] + x[2] * y[2]; };
    const Point3 ua1 = sub(a1, v), ua2 = sub(a2, v), ub1 = sub(b1, v), ub2 = sub(b2, v);
    const double la1 = dot(ua1, ua1), la2 = dot(ua2, ua2), lb1 = dot(ub1, ub1), lb2 = dot(ub2, ub2);
    const double lna = dot(na, na), lnb = dot(nb, nb);
    // Each triangle's far corners strictly on either side of the other's plane, by a sine of 1e-6.
    const double d1 = dot(nb, ua1), d2 = dot(nb, ua2), g1 = dot(na, ub1), g2 = dot(na, ub2);
    constexpr double side2 = 1e-12;
    if (!(d1 * d2 < 0 && g1 * g2 < 0 && d1 * d1 > side2 * lnb * la1 && d2 * d2 > side2 * lnb * la2 &&
          g1 * g1 > side2 * lna * lb1 && g2 * g2 > side2 * lna * lb2))
        return -1;
    // Along u, the line where the planes cross: where a's far side crosses b's plane lies on the side
    // sign((d1 e2 - d2 e1) / (d1 - d2)) of v, and likewise for b.
    const Point3 u{na[1] * nb[2] - na[2] * nb[1], na[2] * nb[0] - na[0] * nb[2],
                   na[0] * nb[1] - na[1] * nb[0]};
    const double e1 = dot(u, ua1), e2 = dot(u, ua2), f1 = dot(u, ub1), f2 = dot(u, ub2);
    const double p = d1 * e2 - d2 * e1, q = g1 * f2 - g2 * f1;
    // Margins over the rounding of p and q, with |u| taken at its largest (|na| |nb|), so that a
    // nearly parallel pair of planes goes to the full test.
    const double scale = std::sqrt(lna * lnb);
    const double p_bound = 1e-8 * scale * (std::abs(d1) * std::sqrt(la2) + std::abs(d2) * std::sqrt(la1));
    const double q_bound = 1e-8 * scale * (std::abs(g1) * std::sqrt(lb2) + std::abs(g2) * std::sqrt(lb1));
    if (!(std::abs(p) > p_bound && std::abs(q) > q_bound)) return -1;
    const bool p_ahead = (p > 0) == (d1 > 0), q_ahead = (q > 0) == (g1 > 0);
    return p_ahead == q_ahead ? 1 : 0;
}

bool before(const TrianglePair& a, const TrianglePair& b) {
    return a.first != b.first ? a.first < b.first : a.second < b.second;
}

/// Keeps the first `keep` pairs, in order (so what is kept does not depend on who found what).
void keep_first(std::vector<TrianglePair>& pairs, std::size_t keep) {
    std::sort(pairs.begin(), pairs.end(), before);
    if (pairs.size() > keep) pairs.resize(keep);
}

} // namespace

SelfIntersections find_self_intersections(const Mesh& mesh, unsigned threads, std::size_t keep) {
    return detail::find_crossings(mesh.positions.data(), mesh.vertex_count(), mesh.triangles.data(),
                                  mesh.triangle_count(), threads, keep);
}

namespace detail {

SelfIntersections find_crossings(const float* pos, std::size_t nv, const std::uint32_t* tri, std::size_t n,
                                 unsigned threads, std::size_t keep) {
    SelfIntersections result;
    if (n < 2) return result;
    const unsigned workers = detail::resolve_threads(threads);
    auto dead = [&](std::size_t t) { return tri[3 * t] == ~std::uint32_t{0}; };
    auto point = [&](std::uint32_t v) -> Point3 {
        const float* p = pos + 3 * std::size_t(v);
        return {p[0], p[1], p[2]};
    };

    // The grid: the vertices' box, and cells twice the mean triangle size (from a sample of them).
    std::vector<std::array<float, 6>> part_box(workers);
    detail::parallel_ranges(nv, workers, [&](std::size_t w, std::size_t begin, std::size_t end) {
        std::array<float, 6> b{
            std::numeric_limits<float>::infinity(),  std::numeric_limits<float>::infinity(),
            std::numeric_limits<float>::infinity(),  -std::numeric_limits<float>::infinity(),
            -std::numeric_limits<float>::infinity(), -std::numeric_limits<float>::infinity()};
        for (std::size_t v = begin; v < end; ++v)
            for (int a = 0; a < 3; ++a)
                b[a] = std::min(b[a], pos[3 * v + a]), b[3 + a] = std::max(b[3 + a], pos[3 * v + a]);
        part_box[w] = b;
    });
    std::array<double, 3> lo{}, hi{};
    for (int a = 0; a < 3; ++a) {
        lo[a] = std::numeric_limits<double>::infinity(), hi[a] = -std::numeric_limits<double>::infinity();
        for (const auto& b : part_box)
            lo[a] = std::min(lo[a], double(b[a])), hi[a] = std::max(hi[a], double(b[3 + a]));
        if (!(lo[a] <= hi[a])) return result; // no finite vertex
    }
    double extent = 0;
    std::size_t sampled = 0;
    for (std::size_t t = 0; t < n; t += std::max<std::size_t>(1, n / 4096)) {
        if (dead(t)) continue;
        double e = 0;
        for (int a = 0; a < 3; ++a) {
            const float x = pos[3 * std::size_t(tri[3 * t]) + a],
                        y = pos[3 * std::size_t(tri[3 * t + 1]) + a],
                        z = pos[3 * std::size_t(tri[3 * t + 2]) + a];
            e = std::max(e, double(std::max({x, y, z})) - double(std::min({x, y, z})));
        }
        if (std::isfinite(e)) extent += e, ++sampled;
    }
    double cell = sampled && extent > 0 ? 2 * extent / double(sampled) : 1.0;
    // At most 2^16 cells along an axis, whatever the triangles' sizes.
    for (int a = 0; a < 3; ++a) cell = std::max(cell, (hi[a] - lo[a]) / double(1 << 16));
    CellGrid grid;
    grid.origin = lo;
    grid.inverse = 1 / cell;
    for (int a = 0; a < 3; ++a)
        grid.count[a] = static_cast<std::uint32_t>(std::floor((hi[a] - lo[a]) * grid.inverse)) + 1;
    // False for a dead triangle (its first vertex id all ones), which is not listed.
    auto z_cells = [&](std::size_t t, std::uint32_t& z0, std::uint32_t& z1) {
        if (dead(t)) return false;
        const float a = pos[3 * std::size_t(tri[3 * t]) + 2], b = pos[3 * std::size_t(tri[3 * t + 1]) + 2],
                    c = pos[3 * std::size_t(tri[3 * t + 2]) + 2];
        z0 = grid.cell(std::min({a, b, c}), 2), z1 = grid.cell(std::max({a, b, c}), 2);
        return true;
    };

    // Each triangle listed in every z layer of cells its box reaches: counted per worker, then
    // placed, each worker's triangles after the ones before it (so in id order per layer).
    const std::size_t layers = grid.count[2];
    std::vector<std::vector<std::uint32_t>> counts(workers, std::vector<std::uint32_t>(layers + 1, 0));
    detail::parallel_ranges(n, workers, [&](std::size_t w, std::size_t begin, std::size_t end) {
        std::vector<std::uint32_t>& c = counts[w];
        for (std::size_t t = begin; t < end; ++t) {
            std::uint32_t z0, z1;
            if (!z_cells(t, z0, z1)) continue;
            for (std::uint32_t z = z0; z <= z1; ++z) ++c[z];
        }
    });
    // Each worker's entries of a layer begin where the workers before it end.
    std::vector<std::size_t> start(layers + 1, 0);
    std::vector<std::vector<std::size_t>> next(workers, std::vector<std::size_t>(layers));
    for (std::size_t z = 0; z < layers; ++z) {
        std::size_t at = start[z];
        for (unsigned w = 0; w < workers; ++w) next[w][z] = at, at += counts[w][z];
        start[z + 1] = at;
    }
    counts = {};
    std::vector<std::uint32_t> by_layer(start[layers]);
    detail::parallel_ranges(n, workers, [&](std::size_t w, std::size_t begin, std::size_t end) {
        std::vector<std::size_t>& at = next[w];
        for (std::size_t t = begin; t < end; ++t) {
            std::uint32_t z0, z1;
            if (!z_cells(t, z0, z1)) continue;
            for (std::uint32_t z = z0; z <= z1; ++z) by_layer[at[z]++] = static_cast<std::uint32_t>(t);
        }
    });
    next = {};

    // Per layer: each triangle's entries in the cells (x, y) of the layer its box reaches, sorted
    // by cell (a counting sort); each pair of one cell whose boxes meet is tested in the cell
    // holding the low corner of their boxes' overlap only, so once in all.
    struct Found {
        std::uint64_t pairs = 0;
        std::vector<TrianglePair> listed;
    };
    std::vector<Found> found(workers);
    const std::size_t row_cells = std::size_t(grid.count[0]) * grid.count[1];
    std::atomic<std::size_t> next_layer{0};
    detail::parallel_for(workers, workers, [&](std::size_t w0, std::size_t w1) {
        for (std::size_t w = w0; w < w1; ++w) {
            Found mine;
            std::vector<Held> held;
            std::vector<std::uint32_t> cell_of, owner, order, first(row_cells + 1, 0), used;
            std::vector<float> blo[3], bhi[3];
            std::vector<std::uint32_t> clo[3], overlapping;
            std::vector<CellBox> boxes;
            for (std::size_t z; (z = next_layer.fetch_add(1)) < layers;) {
                const std::size_t m = start[z + 1] - start[z];
                if (m < 2) continue;
                held.resize(m);
                for (int k = 0; k < 3; ++k) blo[k].resize(m), bhi[k].resize(m), clo[k].resize(m);
                // The layer's triangles, and their entries per cell.
                cell_of.clear();
                owner.clear();
                for (std::size_t i = 0; i < m; ++i) {
                    const std::uint32_t t = by_layer[start[z] + i];
                    Held& h = held[i];
                    h.t = t;
                    const std::uint32_t* ids = tri + 3 * std::size_t(t);
                    for (int k = 0; k < 3; ++k) h.id[k] = ids[k], h.p[k] = point(ids[k]);
                    h.plane = Plane(h.p);
                    const bool flat = !(h.plane.n[0] != 0 || h.plane.n[1] != 0 || h.plane.n[2] != 0);
                    for (int k = 0; k < 3; ++k) {
                        const float l = float(std::min({h.p[0][k], h.p[1][k], h.p[2][k]}));
                        const float u = float(std::max({h.p[0][k], h.p[1][k], h.p[2][k]}));
                        // A triangle with no area is not tested: its box meets nothing.
                        blo[k][i] = flat ? 1.0f : l, bhi[k][i] = flat ? 0.0f : u;
                        clo[k][i] = grid.cell(l, k);
                    }
                    if (flat) continue;
                    const std::uint32_t x1 = grid.cell(bhi[0][i], 0), y1 = grid.cell(bhi[1][i], 1);
                    for (std::uint32_t y = clo[1][i]; y <= y1; ++y)
                        for (std::uint32_t x = clo[0][i]; x <= x1; ++x) {
                            cell_of.push_back(y * grid.count[0] + x);
                            owner.push_back(std::uint32_t(i));
                        }
                }
                // Counting sort of the entries by cell, touching only the cells used.
                used.clear();
                for (std::uint32_t c : cell_of) {
                    if (first[c + 1]++ == 0) used.push_back(c);
                }
                std::sort(used.begin(), used.end());
                std::size_t sum = 0;
                for (std::uint32_t c : used) {
                    const std::size_t k = first[c + 1];
                    first[c + 1] = 0;
                    first[c] = std::uint32_t(sum); // start of cell c
                    sum += k;
                }
                order.resize(cell_of.size());
                // first[c] now walks through cell c's entries.
                for (std::size_t e = 0; e < cell_of.size(); ++e) order[first[cell_of[e]]++] = owner[e];
                std::size_t begin = 0;
                for (std::uint32_t c : used) {
                    const std::size_t end = first[c];
                    first[c] = 0;
                    const std::uint32_t cx = c % grid.count[0], cy = c / grid.count[0];
                    // The cell's boxes side by side, so that the overlap tests read them in order.
                    const std::size_t k_count = end - begin;
                    if (k_count < 2) {
                        begin = end;
                        continue;
                    }
                    boxes.resize(k_count);
                    for (std::size_t e = 0; e < k_count; ++e) {
                        const std::uint32_t i = order[begin + e];
                        CellBox& b = boxes[e];
                        for (int k = 0; k < 3; ++k)
                            b.lo[k] = blo[k][i], b.hi[k] = bhi[k][i], b.cell[k] = clo[k][i];
                        b.index = i;
                    }
                    overlapping.resize(k_count);
                    for (std::size_t a = 0; a + 1 < k_count; ++a) {
                        const CellBox ba = boxes[a];
                        std::size_t count = 0;
                        for (std::size_t e = a + 1; e < k_count; ++e) {
                            const CellBox& bb = boxes[e];
                            const bool meets = (ba.lo[0] <= bb.hi[0]) & (bb.lo[0] <= ba.hi[0]) &
                                               (ba.lo[1] <= bb.hi[1]) & (bb.lo[1] <= ba.hi[1]) &
                                               (ba.lo[2] <= bb.hi[2]) & (bb.lo[2] <= ba.hi[2]) &
                                               (std::max(ba.cell[0], bb.cell[0]) == cx) &
                                               (std::max(ba.cell[1], bb.cell[1]) == cy) &
                                               (std::max(ba.cell[2], bb.cell[2]) == z);
                            overlapping[count] = bb.index;
                            count += meets;
                        }
                        const Held& ha = held[ba.index];
                        for (std::size_t k = 0; k < count; ++k) {
                            const Held& hb = held[overlapping[k]];
                            if (apart(ha, hb) || apart(hb, ha)) continue;
                            // (The shared vertices are found again here, not before the plane test:
                            // SharedVertices branches, and working it out for every pair was slower.)
                            const detail::SharedVertices shared(ha.id, hb.id);
                            int meet = -1;
                            if (shared.count == 1) {
                                const int ka = shared.in_a[0] ? 0 : shared.in_a[1] ? 1 : 2;
                                const int kb = shared.in_b[0] ? 0 : shared.in_b[1] ? 1 : 2;
                                meet = one_vertex_pair_meets(ha, ka, hb, kb);
                            }
                            if (meet < 0) meet = detail::triangles_meet(ha.p, ha.id, hb.p, hb.id);
                            if (!meet) continue;
                            ++mine.pairs;
                            mine.listed.push_back({std::min(ha.t, hb.t), std::max(ha.t, hb.t)});
                            if (mine.listed.size() >= 2 * keep + 64) keep_first(mine.listed, keep);
                        }
                    }
                    begin = end;
                }
            }
            found[w] = std::move(mine);
        }
    });
    for (Found& f : found) {
        result.pairs += f.pairs;
        result.listed.insert(result.listed.end(), f.listed.begin(), f.listed.end());
    }
    keep_first(result.listed, keep);
    return result;
}

} // namespace detail
} // namespace warpcubes
