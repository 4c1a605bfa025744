#include "warpcubes/self_intersection.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>

#include "parallel.hpp"
#include "triangle_intersection.hpp"

namespace warpcubes {
namespace {

using detail::Point3;

struct TriangleBox {
    std::array<float, 3> lo, hi;
};

/// Cell coordinates of a position along one axis.
struct CellGrid {
    std::array<double, 3> origin{0, 0, 0};
    double inverse = 1;
    std::array<std::uint32_t, 3> count{1, 1, 1};
    std::uint32_t cell(double x, int axis) const {
        const double c = std::floor((x - origin[axis]) * inverse);
        return static_cast<std::uint32_t>(std::clamp(c, 0.0, double(count[axis] - 1)));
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
        return d > bound ? 1 : d < -bound ? -1 : 0;
    }
};

/// What a layer's pass holds of a triangle in one cell.
struct Held {
    std::uint32_t t;
    std::uint32_t id[3];
    std::uint32_t cell[3];
    TriangleBox box;
    Point3 p[3];
    Plane plane;
};

/// True when a's vertices that b does not share all lie strictly on one side of b's plane: then a
/// meets b's plane, so b, only in the shared vertices.
bool apart(const Held& a, const Held& b) {
    int sides = 0, counted = 0;
    for (int k = 0; k < 3; ++k) {
        if (a.id[k] == b.id[0] || a.id[k] == b.id[1] || a.id[k] == b.id[2]) continue;
        const int s = b.plane.side(a.p[k]);
        if (s == 0) return false;
        sides += s, ++counted;
    }
    return counted > 0 && (sides == counted || sides == -counted);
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
    SelfIntersections result;
    const std::size_t n = mesh.triangle_count();
    if (n < 2) return result;
    const unsigned workers = detail::resolve_threads(threads);
    const float* pos = mesh.positions.data();
    const std::uint32_t* tri = mesh.triangles.data();
    auto point = [&](std::uint32_t v) -> Point3 {
        const float* p = pos + 3 * std::size_t(v);
        return {p[0], p[1], p[2]};
    };

    // Boxes, their mean size and the whole mesh's box; triangles with no area get an empty box.
    std::vector<TriangleBox> boxes(n);
    struct Part {
        std::array<double, 3> lo{std::numeric_limits<double>::infinity(),
                                 std::numeric_limits<double>::infinity(),
                                 std::numeric_limits<double>::infinity()};
        std::array<double, 3> hi{-std::numeric_limits<double>::infinity(),
                                 -std::numeric_limits<double>::infinity(),
                                 -std::numeric_limits<double>::infinity()};
        double extent = 0;
        std::size_t counted = 0;
    };
    std::vector<Part> parts(workers);
    detail::parallel_ranges(n, workers, [&](std::size_t w, std::size_t begin, std::size_t end) {
        Part part;
        for (std::size_t t = begin; t < end; ++t) {
            const Point3 p[3] = {point(tri[3 * t]), point(tri[3 * t + 1]), point(tri[3 * t + 2])};
            TriangleBox& b = boxes[t];
            if (detail::projection_axis(p[0], p[1], p[2]) < 0) {
                b.lo = {1, 1, 1}, b.hi = {0, 0, 0}; // never meets
                continue;
            }
            double size = 0;
            for (int a = 0; a < 3; ++a) {
                const double lo = std::min({p[0][a], p[1][a], p[2][a]}),
                             hi = std::max({p[0][a], p[1][a], p[2][a]});
                b.lo[a] = float(lo), b.hi[a] = float(hi);
                part.lo[a] = std::min(part.lo[a], lo), part.hi[a] = std::max(part.hi[a], hi);
                size = std::max(size, hi - lo);
            }
            part.extent += size;
            ++part.counted;
        }
        parts[w] = part;
    });
    Part all;
    for (const Part& p : parts) {
        for (int a = 0; a < 3; ++a)
            all.lo[a] = std::min(all.lo[a], p.lo[a]), all.hi[a] = std::max(all.hi[a], p.hi[a]);
        all.extent += p.extent;
        all.counted += p.counted;
    }
    if (all.counted < 2) return result;
    CellGrid grid;
    const double mean = all.extent / double(all.counted);
    double cell = mean > 0 ? 2 * mean : 1.0;
    // At most about 2^20 cells along an axis, whatever the triangles' sizes.
    for (int a = 0; a < 3; ++a) cell = std::max(cell, (all.hi[a] - all.lo[a]) / double(1 << 20));
    grid.origin = all.lo;
    grid.inverse = 1 / cell;
    for (int a = 0; a < 3; ++a)
        grid.count[a] = static_cast<std::uint32_t>(std::floor((all.hi[a] - all.lo[a]) * grid.inverse)) + 1;
    auto empty = [&](std::size_t t) { return boxes[t].lo[0] > boxes[t].hi[0]; };

    // Each triangle listed in every z layer of cells its box reaches (a counting sort by layer).
    const std::size_t layers = grid.count[2];
    std::vector<std::size_t> start(layers + 1, 0);
    for (std::size_t t = 0; t < n; ++t) {
        if (empty(t)) continue;
        const std::uint32_t z0 = grid.cell(boxes[t].lo[2], 2), z1 = grid.cell(boxes[t].hi[2], 2);
        for (std::uint32_t z = z0; z <= z1; ++z) ++start[z + 1];
    }
    for (std::size_t z = 0; z < layers; ++z) start[z + 1] += start[z];
    std::vector<std::uint32_t> by_layer(start[layers]);
    {
        std::vector<std::size_t> next(start.begin(), start.end() - 1);
        for (std::size_t t = 0; t < n; ++t) {
            if (empty(t)) continue;
            const std::uint32_t z0 = grid.cell(boxes[t].lo[2], 2), z1 = grid.cell(boxes[t].hi[2], 2);
            for (std::uint32_t z = z0; z <= z1; ++z) by_layer[next[z]++] = static_cast<std::uint32_t>(t);
        }
    }

    // Per layer: every triangle's entries in the cells (x, y) of the layer its box reaches, sorted by
    // cell; each pair of one cell whose boxes meet is tested in the cell holding the low corner of
    // their boxes' overlap only, so once in all.
    struct Found {
        std::uint64_t pairs = 0;
        std::vector<TrianglePair> listed;
    };
    std::vector<Found> found(workers);
    detail::parallel_ranges(layers, workers, [&](std::size_t w, std::size_t z_begin, std::size_t z_end) {
        Found mine;
        std::vector<std::uint64_t> entries;
        std::vector<Held> held;
        std::vector<float> lo[3], hi[3];
        std::vector<std::uint32_t> cell_lo[3], overlapping;
        for (std::size_t z = z_begin; z < z_end; ++z) {
            entries.clear();
            for (std::size_t i = start[z]; i < start[z + 1]; ++i) {
                const std::uint32_t t = by_layer[i];
                const TriangleBox& b = boxes[t];
                const std::uint32_t x0 = grid.cell(b.lo[0], 0), x1 = grid.cell(b.hi[0], 0);
                const std::uint32_t y0 = grid.cell(b.lo[1], 1), y1 = grid.cell(b.hi[1], 1);
                for (std::uint32_t y = y0; y <= y1; ++y)
                    for (std::uint32_t x = x0; x <= x1; ++x)
                        entries.push_back((std::uint64_t{y} * grid.count[0] + x) << 32 | t);
            }
            std::sort(entries.begin(), entries.end());
            for (std::size_t i = 0; i < entries.size();) {
                std::size_t j = i;
                const std::uint64_t key = entries[i] >> 32;
                while (j < entries.size() && entries[j] >> 32 == key) ++j;
                const auto cx = std::uint32_t(key % grid.count[0]), cy = std::uint32_t(key / grid.count[0]);
                held.resize(j - i);
                for (std::size_t a = i; a < j; ++a) {
                    const auto t = std::uint32_t(entries[a]);
                    Held& h = held[a - i];
                    h.t = t;
                    h.box = boxes[t];
                    for (int k = 0; k < 3; ++k) h.cell[k] = grid.cell(h.box.lo[k], k);
                    const std::uint32_t* ids = tri + 3 * std::size_t(t);
                    for (int k = 0; k < 3; ++k) h.id[k] = ids[k], h.p[k] = point(ids[k]);
                    h.plane = Plane(h.p);
                }
                // The boxes side by side, so that the overlap test runs without branches.
                const std::size_t m = held.size();
                for (int k = 0; k < 3; ++k) {
                    lo[k].resize(m), hi[k].resize(m), cell_lo[k].resize(m);
                    for (std::size_t a = 0; a < m; ++a)
                        lo[k][a] = held[a].box.lo[k], hi[k][a] = held[a].box.hi[k],
                        cell_lo[k][a] = held[a].cell[k];
                }
                overlapping.resize(m);
                for (std::size_t a = 0; a < m; ++a) {
                    std::size_t count = 0;
                    for (std::size_t b = a + 1; b < m; ++b) {
                        const bool meets = (lo[0][a] <= hi[0][b]) & (lo[0][b] <= hi[0][a]) &
                                           (lo[1][a] <= hi[1][b]) & (lo[1][b] <= hi[1][a]) &
                                           (lo[2][a] <= hi[2][b]) & (lo[2][b] <= hi[2][a]) &
                                           (std::max(cell_lo[0][a], cell_lo[0][b]) == cx) &
                                           (std::max(cell_lo[1][a], cell_lo[1][b]) == cy) &
                                           (std::max(cell_lo[2][a], cell_lo[2][b]) == z);
                        overlapping[count] = std::uint32_t(b);
                        count += meets;
                    }
                    const Held& ha = held[a];
                    for (std::size_t c = 0; c < count; ++c) {
                        const Held& hb = held[overlapping[c]];
                        if (apart(ha, hb) || apart(hb, ha)) continue;
                        if (!detail::triangles_meet(ha.p, ha.id, hb.p, hb.id)) continue;
                        ++mine.pairs;
                        mine.listed.push_back({std::min(ha.t, hb.t), std::max(ha.t, hb.t)});
                        if (mine.listed.size() >= 2 * keep + 64) keep_first(mine.listed, keep);
                    }
                }
                i = j;
            }
        }
        found[w] = std::move(mine);
    });
    for (Found& f : found) {
        result.pairs += f.pairs;
        result.listed.insert(result.listed.end(), f.listed.begin(), f.listed.end());
    }
    keep_first(result.listed, keep);
    return result;
}

} // namespace warpcubes
