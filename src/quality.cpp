// Quality: triangle-shape statistics and topology checks of a Mesh.
//
// Passes (each parallel over fixed-size chunks, so results do not depend on the thread count):
// 1. per triangle: geometry, B stored for the percentiles, a concurrent union-find over vertices for
//    the components, and the lowest and highest vertex index of each chunk of triangles;
// 2. per vertex v: the edges (v, w) with w > v, their uses and directions, and the fans around v,
//    all from v's triangle list. Where each window of vertices is reached by a few chunks of
//    triangles (a mesh numbered layer by layer), the window gathers its vertices' lists from those
//    chunks; otherwise a CSR vertex -> triangle adjacency of the whole mesh is made first (filled
//    atomically when several threads run; the order inside a list varies, and nothing computed from
//    it depends on that order).
#include "warpcubes/quality.hpp"

#include <algorithm>
#include <atomic>
#include <bit>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <exception>
#include <limits>
#include <memory>
#include <mutex>
#include <numbers>
#include <ostream>
#include <thread>
#include <type_traits>

#include "parallel.hpp"
#include "triangle_geometry.hpp"
#include "union_find.hpp"
#include "warpcubes/error.hpp"

namespace warpcubes {

namespace {

constexpr std::size_t triangle_chunk = 16384;
constexpr std::size_t vertex_chunk = 16384;
/// Chunks of vertices whose triangle lists are gathered together (pass 2).
constexpr std::size_t window_chunks = 4;
constexpr double infinity = std::numeric_limits<double>::infinity();
constexpr double rad_to_deg = 180.0 / std::numbers::pi;

/// Runs f(chunk) for chunk in [0, n_chunks) on up to `threads` threads; rethrows the first exception.
template <class F> void for_each_chunk(std::size_t n_chunks, unsigned threads, F&& f) {
    std::size_t workers = std::min<std::size_t>(threads, n_chunks);
    if (workers <= 1) {
        for (std::size_t c = 0; c < n_chunks; ++c) f(c);
        return;
    }
    std::atomic<std::size_t> next{0};
    std::exception_ptr error;
    std::mutex error_mutex;
    auto work = [&] {
        try {
            for (std::size_t c = next.fetch_add(1); c < n_chunks; c = next.fetch_add(1)) f(c);
        } catch (...) {
            std::lock_guard<std::mutex> lock(error_mutex);
            if (!error) error = std::current_exception();
            next.store(n_chunks);
        }
    };
    std::vector<std::thread> pool;
    pool.reserve(workers - 1);
    for (std::size_t i = 1; i < workers; ++i) pool.emplace_back(work);
    work();
    for (auto& t : pool) t.join();
    if (error) std::rethrow_exception(error);
}

/// Adds 1 to `counter` and returns the old value; atomically when `concurrent`.
template <class T> inline T increment(T& counter, bool concurrent) {
    if (!concurrent) return counter++;
    return std::atomic_ref<T>(counter).fetch_add(1, std::memory_order_relaxed);
}

/// A value increasing with the angle atan2(y, x) for y >= 0 (not both 0), in [0, 2]; cheaper than
/// atan2 for finding the largest angle.
inline double pseudo_angle(double y, double x) {
    return 1.0 - x / (std::abs(x) + y);
}

/// The smallest angle of a triangle, atan2(y, x) for y = twice its area and x the dot product of the
/// edges at that corner, in radians: a quarter of the whole measurement went to atan2. The angle is
/// at most 60 degrees, so y / x lies in [0, tan 60]. It is split into the nearest multiple of 5
/// degrees, k * 5, and a rest of at most 2.5 degrees, whose tangent u = (t - tan k5) / (1 + t tan k5)
/// = (y - x tan k5) / (x + y tan k5) is at most 0.0437; atan(u) by its series to u^11 (the next term is below
/// 1e-17 of it). Agrees with atan2 to a few units in the last place; any other case goes to atan2 itself.
double smallest_angle(double y, double x) {
    constexpr double step = std::numbers::pi / 36;
    struct Table {
        double tan_step[13];    // tan(k * 5 deg)
        double tan_between[12]; // tan((k + 0.5) * 5 deg): the bounds between steps
        Table() {
            for (int k = 0; k < 13; ++k) tan_step[k] = std::tan(k * step);
            for (int k = 0; k < 12; ++k) tan_between[k] = std::tan((k + 0.5) * step);
        }
    };
    static const Table table;
    if (!(x > 0) || !(y >= 0)) return std::atan2(y, x);
    // t = y / x is compared as y against x * bound (x > 0), and u = (y - c x) / (x + c y).
    if (!(y <= x * (table.tan_between[11] * 1.0001))) return std::atan2(y, x); // over 62.5 degrees, or inf
    int k = 0;
    for (int i = 0; i < 12; ++i) k += y > x * table.tan_between[i];
    const double c = table.tan_step[k];
    const double u = (y - c * x) / (x + c * y), u2 = u * u, u4 = u2 * u2;
    // 1 - u^2/3 + u^4/5 - ... - u^10/11, in three pairs (a shorter chain of dependent operations).
    const double series =
        u * ((1 - u2 * (1.0 / 3)) + u4 * ((1.0 / 5 - u2 * (1.0 / 7)) + u4 * (1.0 / 9 - u2 * (1.0 / 11))));
    return k * step + series;
}

/// Per-chunk geometry accumulators, merged in chunk order.
struct GeometryPart {
    double min_angle = infinity;
    /// The (y, x) the smallest min_angle came from: the report takes atan2 of it at the end.
    double min_angle_y = 0.0;
    double min_angle_x = -1.0;
    /// Largest angle as pseudo_angle() and the (y, x) it came from; atan2 is only taken at the end.
    double max_pseudo_angle = -1.0;
    double max_angle_y = 0.0;
    double max_angle_x = 1.0;
    double sum_min_angle = 0.0;
    double sum_B = 0.0;
    std::uint64_t finite_B = 0;
    double B_max = -infinity;
    std::int64_t worst = -1;
    std::uint64_t below_10 = 0;
    std::uint64_t below_30 = 0;
    std::uint64_t zero_area = 0;
    std::uint64_t degenerate_index = 0;
    /// Shortest and longest edge, squared.
    double shortest_squared = infinity;
    double longest_squared = -infinity;
    double min_altitude = infinity;
    std::array<std::uint64_t, 10> angle_histogram{};
    std::array<std::uint64_t, 5> B_histogram{};
    /// First triangle with an out-of-range index, or -1.
    std::int64_t bad_triangle = -1;
};

/// Per-chunk topology accumulators.
struct TopologyPart {
    std::uint64_t vertices = 0;
    std::uint64_t topology_vertices = 0;
    std::uint64_t edges = 0;
    std::uint64_t boundary = 0;
    std::uint64_t non_manifold_edges = 0;
    std::uint64_t non_manifold_vertices = 0;
    std::uint64_t inconsistent = 0;
    std::uint64_t components = 0;
};

/// One end of an edge incident to the vertex being examined, as one sortable key: the other vertex w
/// (high 32 bits), then 0 when the triangle runs v -> w and 1 when it runs w -> v (bit 31), then the
/// index of the triangle among the vertex's non-degenerate triangles (low 31 bits).
using StarEntry = std::uint64_t;
inline StarEntry star_entry(std::uint32_t other, std::uint32_t local, std::uint32_t inward) {
    return std::uint64_t{other} << 32 | std::uint64_t{inward} << 31 | local;
}
inline std::uint32_t entry_other(StarEntry e) {
    return static_cast<std::uint32_t>(e >> 32);
}
inline std::uint32_t entry_inward(StarEntry e) {
    return static_cast<std::uint32_t>(e >> 31) & 1u;
}
inline std::uint32_t entry_local(StarEntry e) {
    return static_cast<std::uint32_t>(e) & 0x7fffffffu;
}

std::size_t nearest_rank(std::size_t n, double percent) {
    double x = percent / 100.0 * static_cast<double>(n);
    // Guard against x landing just above an integer through rounding (99.9% of 1000 -> 999.0000001).
    double rank = std::ceil(x - 1e-12 * x);
    if (!(rank >= 1.0)) return 1;
    if (rank >= static_cast<double>(n)) return n;
    return static_cast<std::size_t>(rank);
}

/// The values of the given 1-based ranks (ascending) among values[0, n), all >= 0 or +inf, into out;
/// reorders values. Above a million values: the values are counted by the top 16 bits of their
/// pattern (which order non-negative doubles as their values), and only the buckets holding a rank
/// are gathered and selected in. Fewer values, or a bucket too full to gather cheaply: successive
/// selections on the growing upper part of the whole array.
void select_ranks(double* values, std::size_t n, const std::size_t* ranks, int count, double* out,
                  unsigned threads) {
    auto serial = [&] {
        std::size_t done = 0; // values[0, done) holds the `done` smallest values.
        for (int i = 0; i < count; ++i) {
            if (ranks[i] > done) {
                std::nth_element(values + done, values + (ranks[i] - 1), values + n);
                done = ranks[i];
            }
            out[i] = values[ranks[i] - 1];
        }
    };
    const unsigned workers = std::clamp<unsigned>(threads, 1, 64);
    if (n < (std::size_t{1} << 20) || count > 8) return serial();
    constexpr std::size_t buckets = std::size_t{1} << 16;
    auto bucket_of = [](double x) { return static_cast<std::size_t>(std::bit_cast<std::uint64_t>(x) >> 48); };
    std::vector<std::vector<std::size_t>> histograms(workers);
    detail::parallel_ranges(n, workers, [&](std::size_t w, std::size_t begin, std::size_t end) {
        std::vector<std::size_t> h(buckets, 0);
        for (std::size_t i = begin; i < end; ++i) ++h[bucket_of(values[i])];
        histograms[w] = std::move(h);
    });
    // For each rank: its bucket and its rank among that bucket's values.
    std::vector<std::size_t> below(buckets + 1, 0); // values in buckets before b
    for (std::size_t b = 0; b < buckets; ++b) {
        std::size_t in = 0;
        for (const auto& h : histograms) in += h[b];
        below[b + 1] = below[b] + in;
    }
    std::size_t bucket[8], within[8];
    for (int i = 0; i < count; ++i) {
        bucket[i] =
            std::size_t(std::upper_bound(below.begin(), below.end(), ranks[i] - 1) - below.begin()) - 1;
        within[i] = ranks[i] - below[bucket[i]];
        if (below[bucket[i] + 1] - below[bucket[i]] > n / 8) return serial();
    }
    std::vector<double> gathered;
    std::size_t gathered_bucket = buckets; // none yet
    for (int i = 0; i < count; ++i) {
        if (bucket[i] != gathered_bucket) {
            gathered_bucket = bucket[i];
            std::vector<std::vector<double>> parts(workers);
            detail::parallel_ranges(n, workers, [&](std::size_t w, std::size_t begin, std::size_t end) {
                std::vector<double> part;
                part.reserve(histograms[w][gathered_bucket]);
                for (std::size_t k = begin; k < end; ++k)
                    if (bucket_of(values[k]) == gathered_bucket) part.push_back(values[k]);
                parts[w] = std::move(part);
            });
            gathered.clear();
            for (const auto& part : parts) gathered.insert(gathered.end(), part.begin(), part.end());
        }
        std::nth_element(gathered.begin(), gathered.begin() + std::ptrdiff_t(within[i] - 1), gathered.end());
        out[i] = gathered[within[i] - 1];
    }
}

/// Adds triangle t to `part`; returns its B.
double analyze_triangle(const Mesh& mesh, std::size_t t, GeometryPart& part) {
    const std::uint32_t* tri = &mesh.triangles[3 * t];
    const float* pos = mesh.positions.data();
    const detail::TriangleGeometry g = detail::triangle_geometry(
        pos + 3 * std::size_t{tri[0]}, pos + 3 * std::size_t{tri[1]}, pos + 3 * std::size_t{tri[2]});
    const double twice_area = g.twice_area, cross_squared = g.cross_squared;
    const double s_min = g.squared[g.shortest], s_max = g.squared[g.longest];
    const double B = g.B;
    double min_angle, min_y, min_x, max_y, max_x, max_pseudo;
    if (g.zero_area) {
        min_angle = 0.0;
        min_y = 0.0, min_x = 1.0;                    // 0 degrees
        max_y = 0.0, max_x = -1.0, max_pseudo = 2.0; // 180 degrees
        ++part.zero_area;
    } else {
        min_y = twice_area;
        min_x = g.corner_dot(g.shortest);
        min_angle = smallest_angle(min_y, min_x) * rad_to_deg;
        max_y = twice_area;
        max_x = g.corner_dot(g.longest);
        max_pseudo = pseudo_angle(max_y, max_x);
        part.sum_B += B;
        ++part.finite_B;
    }
    if (min_angle < part.min_angle) {
        part.min_angle = min_angle;
        part.min_angle_y = min_y;
        part.min_angle_x = min_x;
    }
    if (max_pseudo > part.max_pseudo_angle) {
        part.max_pseudo_angle = max_pseudo;
        part.max_angle_y = max_y;
        part.max_angle_x = max_x;
    }
    part.sum_min_angle += min_angle;
    if (B > part.B_max) {
        part.B_max = B;
        part.worst = static_cast<std::int64_t>(t);
    }
    part.below_10 += min_angle < 10.0;
    part.below_30 += min_angle < 30.0;
    part.shortest_squared = std::min(part.shortest_squared, s_min);
    part.longest_squared = std::max(part.longest_squared, s_max);
    // The altitude 2A / L is worked out only where it may be the smallest yet: (2A)^2 / L^2 against
    // the smallest squared, with room for rounding, so the minimum is the one dividing every time.
    if (!(s_max > 0.0) || cross_squared <= part.min_altitude * part.min_altitude * s_max * (1 + 1e-9))
        part.min_altitude = std::min(part.min_altitude, s_max > 0.0 ? twice_area / std::sqrt(s_max) : 0.0);
    part.angle_histogram[std::min(9, static_cast<int>(min_angle / 6.0))]++;
    const int bucket = B < 1.0 ? 0 : B <= 1.5 ? 1 : B <= 2.0 ? 2 : B <= 5.0 ? 3 : 4;
    part.B_histogram[bucket]++;
    return B;
}

void merge(GeometryPart& into, const GeometryPart& from) {
    if (from.min_angle < into.min_angle) {
        into.min_angle = from.min_angle;
        into.min_angle_y = from.min_angle_y;
        into.min_angle_x = from.min_angle_x;
    }
    if (from.max_pseudo_angle > into.max_pseudo_angle) {
        into.max_pseudo_angle = from.max_pseudo_angle;
        into.max_angle_y = from.max_angle_y;
        into.max_angle_x = from.max_angle_x;
    }
    into.sum_min_angle += from.sum_min_angle;
    into.sum_B += from.sum_B;
    into.finite_B += from.finite_B;
    if (from.B_max > into.B_max) {
        into.B_max = from.B_max;
        into.worst = from.worst;
    }
    into.below_10 += from.below_10;
    into.below_30 += from.below_30;
    into.zero_area += from.zero_area;
    into.degenerate_index += from.degenerate_index;
    into.shortest_squared = std::min(into.shortest_squared, from.shortest_squared);
    into.longest_squared = std::max(into.longest_squared, from.longest_squared);
    into.min_altitude = std::min(into.min_altitude, from.min_altitude);
    for (std::size_t i = 0; i < into.angle_histogram.size(); ++i)
        into.angle_histogram[i] += from.angle_histogram[i];
    for (std::size_t i = 0; i < into.B_histogram.size(); ++i) into.B_histogram[i] += from.B_histogram[i];
    if (into.bad_triangle < 0) into.bad_triangle = from.bad_triangle;
}

/// The usual vertex, told apart without sorting: no triangle around it repeats an index, and each
/// neighbour w is reached once as "next" (v -> w) and once as "previous" (w -> v), so every edge at v
/// has two uses, consistently oriented. Its triangles then form one or more closed fans: the
/// triangle whose next is w is followed by the one whose previous is w, a permutation whose cycles
/// are the fans. Counts v into `part` and returns true in that case; false (nothing counted) in any
/// other, which analyze_vertex examines in full.
bool closed_fan(const Mesh& mesh, std::uint32_t v, const std::uint32_t* star, std::size_t count,
                TopologyPart& part) {
    std::uint32_t next[16], previous[16];
    for (std::size_t k = 0; k < count; ++k) {
        const std::uint32_t* tri = &mesh.triangles[3 * std::size_t{star[k]}];
        if (tri[0] == tri[1] || tri[1] == tri[2] || tri[0] == tri[2]) return false;
        const int corner = tri[0] == v ? 0 : tri[1] == v ? 1 : 2;
        next[k] = tri[(corner + 1) % 3];
        previous[k] = tri[(corner + 2) % 3];
    }
    // follow[i]: the one triangle whose previous is i's next.
    std::uint32_t follow[16], reached = 0;
    for (std::size_t i = 0; i < count; ++i) {
        std::uint32_t found = 0, matches = 0;
        for (std::size_t j = 0; j < count; ++j) {
            const bool same = previous[j] == next[i];
            matches += same;
            found = same ? static_cast<std::uint32_t>(j) : found;
        }
        if (matches != 1 || ((reached >> found) & 1u)) return false; // two triangles share a next
        reached |= 1u << found;
        follow[i] = found;
    }
    std::uint32_t fans = 0, seen = 0, edges = 0;
    for (std::size_t i = 0; i < count; ++i) {
        edges += next[i] > v;
        if ((seen >> i) & 1u) continue;
        ++fans;
        for (std::uint32_t j = static_cast<std::uint32_t>(i); !((seen >> j) & 1u); j = follow[j])
            seen |= 1u << j;
    }
    ++part.topology_vertices;
    part.edges += edges;
    if (fans > 1) ++part.non_manifold_vertices;
    return true;
}

/// Examines the triangles around vertex v (their indices are star[0..count)).
void analyze_vertex(const Mesh& mesh, std::uint32_t v, const std::uint32_t* star, std::size_t count,
                    std::vector<StarEntry>& entries, std::vector<std::uint32_t>& fan, TopologyPart& part) {
    if (count > 0x7fffffffu)
        throw RuntimeError("measure_quality: a vertex with more than 2^31 - 1 triangles");
    if (count <= 16 && closed_fan(mesh, v, star, count, part)) return;
    entries.clear();
    std::uint32_t local = 0;
    for (std::size_t k = 0; k < count; ++k) {
        const std::uint32_t* tri = &mesh.triangles[3 * std::size_t{star[k]}];
        if (tri[0] == tri[1] || tri[1] == tri[2] || tri[0] == tri[2]) continue;
        int corner = tri[0] == v ? 0 : tri[1] == v ? 1 : 2;
        entries.push_back(star_entry(tri[(corner + 1) % 3], local, 0));
        entries.push_back(star_entry(tri[(corner + 2) % 3], local, 1));
        ++local;
    }
    if (local == 0) return;
    ++part.topology_vertices;

    if (entries.size() <= 16) {
        for (std::size_t i = 1; i < entries.size(); ++i) {
            StarEntry x = entries[i];
            std::size_t j = i;
            for (; j > 0 && x < entries[j - 1]; --j) entries[j] = entries[j - 1];
            entries[j] = x;
        }
    } else {
        std::sort(entries.begin(), entries.end());
    }

    fan.resize(local);
    for (std::uint32_t i = 0; i < local; ++i) fan[i] = i;
    auto find = [&](std::uint32_t x) {
        while (fan[x] != x) {
            fan[x] = fan[fan[x]];
            x = fan[x];
        }
        return x;
    };

    for (std::size_t i = 0; i < entries.size();) {
        std::size_t j = i + 1;
        const std::uint32_t other = entry_other(entries[i]);
        while (j < entries.size() && entry_other(entries[j]) == other) ++j;
        std::size_t uses = j - i;
        if (other > v) {
            ++part.edges;
            if (uses == 1)
                ++part.boundary;
            else if (uses > 2)
                ++part.non_manifold_edges;
            else if (entry_inward(entries[i]) == entry_inward(entries[i + 1]))
                ++part.inconsistent;
        }
        std::uint32_t root = find(entry_local(entries[i]));
        for (std::size_t k = i + 1; k < j; ++k) {
            std::uint32_t r = find(entry_local(entries[k]));
            if (r == root) continue;
            std::uint32_t low = std::min(r, root);
            fan[std::max(r, root)] = low;
            root = low;
        }
        i = j;
    }
    std::uint32_t fans = 0;
    for (std::uint32_t i = 0; i < local; ++i) fans += fan[i] == i;
    if (fans > 1) ++part.non_manifold_vertices;
}

} // namespace

double nearest_rank_percentile(std::vector<double> values, double percent) {
    if (values.empty()) return 0.0;
    std::size_t rank = nearest_rank(values.size(), percent);
    std::nth_element(values.begin(), values.begin() + (rank - 1), values.end());
    return values[rank - 1];
}

QualityReport measure_quality(const Mesh& mesh) {
    return measure_quality(mesh, 0);
}

QualityReport measure_quality(const Mesh& mesh, unsigned threads) {
    if (threads == 0) threads = std::max(1u, std::thread::hardware_concurrency());
    if (mesh.positions.size() % 3 != 0) throw InputError("mesh positions: size is not a multiple of 3");
    if (mesh.triangles.size() % 3 != 0) throw InputError("mesh triangles: size is not a multiple of 3");
    const std::size_t n_vertices = mesh.vertex_count();
    const std::size_t n_triangles = mesh.triangle_count();
    if (n_vertices > std::numeric_limits<std::uint32_t>::max() ||
        n_triangles > std::numeric_limits<std::uint32_t>::max())
        throw RuntimeError("measure_quality: more than 2^32 - 1 vertices or triangles");

    QualityReport report;
    report.triangles = n_triangles;

    // Pass 1: geometry, components, and the range of vertex indices each chunk of triangles uses.
    // B per triangle, for the percentiles; left uninitialized (every entry is written below).
    std::unique_ptr<double[]> B(new double[n_triangles]);
    detail::advise_huge_pages(B.get(), n_triangles * sizeof(double));
    detail::UnionFind components(n_vertices, threads);
    const std::size_t n_tri_chunks = (n_triangles + triangle_chunk - 1) / triangle_chunk;
    std::vector<GeometryPart> geometry_parts(n_tri_chunks);
    std::vector<std::array<std::uint32_t, 2>> chunk_span(n_tri_chunks); // lowest, highest index
    for_each_chunk(n_tri_chunks, threads, [&](std::size_t c) {
        // Accumulated here and stored once: neighbouring chunks' parts share cache lines.
        GeometryPart part;
        std::uint32_t lowest = std::numeric_limits<std::uint32_t>::max(), highest = 0;
        std::size_t end = std::min(n_triangles, (c + 1) * triangle_chunk);
        for (std::size_t t = c * triangle_chunk; t < end; ++t) {
            const std::uint32_t* tri = &mesh.triangles[3 * t];
            if (tri[0] >= n_vertices || tri[1] >= n_vertices || tri[2] >= n_vertices) {
                if (part.bad_triangle < 0) part.bad_triangle = static_cast<std::int64_t>(t);
                B[t] = infinity;
                continue;
            }
            B[t] = analyze_triangle(mesh, t, part);
            lowest = std::min({lowest, tri[0], tri[1], tri[2]});
            highest = std::max({highest, tri[0], tri[1], tri[2]});
            if (tri[0] == tri[1] || tri[1] == tri[2] || tri[0] == tri[2]) {
                ++part.degenerate_index;
                continue;
            }
            components.unite(tri[0], tri[1]);
            components.unite(tri[0], tri[2]);
        }
        geometry_parts[c] = part;
        chunk_span[c] = {lowest, highest};
    });
    GeometryPart geometry;
    for (const GeometryPart& part : geometry_parts) merge(geometry, part);
    if (geometry.bad_triangle >= 0)
        throw InputError("mesh triangle " + std::to_string(geometry.bad_triangle) +
                         ": vertex index out of range (" + std::to_string(n_vertices) + " vertices)");

    // Pass 2: edges and fans, per chunk of vertices, each from its vertices' triangle lists. Where
    // the triangles of each chunk of vertices lie in a few chunks of triangles (a mesh numbered
    // layer by layer, as Marching Cubes numbers it), a chunk of vertices gathers its lists itself
    // from those chunks of triangles, in a buffer that stays in cache. Otherwise the lists of the
    // whole mesh are made first (a CSR array).
    const std::size_t n_vertex_chunks = (n_vertices + vertex_chunk - 1) / vertex_chunk;
    std::vector<TopologyPart> topology_parts(n_vertex_chunks);
    auto analyze_vertices = [&](std::size_t c, auto&& star_of) {
        TopologyPart part; // stored once, as in pass 1
        std::vector<StarEntry> entries;
        std::vector<std::uint32_t> fan;
        std::size_t end = std::min(n_vertices, (c + 1) * vertex_chunk);
        for (std::size_t v = c * vertex_chunk; v < end; ++v) {
            const auto [star, count] = star_of(v);
            if (count == 0) continue;
            ++part.vertices;
            std::uint64_t before = part.topology_vertices;
            analyze_vertex(mesh, static_cast<std::uint32_t>(v), star, count, entries, fan, part);
            if (part.topology_vertices != before && components.is_root(static_cast<std::uint32_t>(v)))
                ++part.components;
        }
        topology_parts[c] = part;
    };
    // The vertices in windows of a few chunks (fewer chunks of triangles visited twice), and the
    // chunks of triangles each window visits (a CSR over the windows).
    constexpr std::size_t window = window_chunks * vertex_chunk;
    const std::size_t n_windows = (n_vertices + window - 1) / window;
    std::vector<std::size_t> visit_start(n_windows + 1, 0);
    std::size_t visits = 0;
    for (const auto& [lowest, highest] : chunk_span) {
        if (lowest > highest) continue; // no valid triangle
        for (std::size_t w = lowest / window; w <= highest / window; ++w) ++visit_start[w + 1];
        visits += highest / window - lowest / window + 1;
    }
    if (visits <= 4 * n_tri_chunks + n_windows) {
        for (std::size_t w = 0; w < n_windows; ++w) visit_start[w + 1] += visit_start[w];
        std::vector<std::uint32_t> visit(visits);
        {
            std::vector<std::size_t> fill(visit_start.begin(), visit_start.end() - 1);
            for (std::size_t c = 0; c < n_tri_chunks; ++c) {
                const auto [lowest, highest] = chunk_span[c];
                if (lowest > highest) continue;
                for (std::size_t w = lowest / window; w <= highest / window; ++w)
                    visit[fill[w]++] = static_cast<std::uint32_t>(c);
            }
        }
        for_each_chunk(n_windows, threads, [&](std::size_t w) {
            const std::size_t v0 = w * window, count = std::min(n_vertices, v0 + window) - v0;
            // start[i] .. start[i + 1]: vertex v0 + i's triangles, in triangle order.
            std::vector<std::uint32_t> start(count + 1, 0), lists;
            auto sweep = [&](auto&& visit_corner) {
                for (std::size_t k = visit_start[w]; k < visit_start[w + 1]; ++k) {
                    const std::size_t c = visit[k], end = std::min(n_triangles, (c + 1) * triangle_chunk);
                    for (std::size_t t = c * triangle_chunk; t < end; ++t)
                        for (int i = 0; i < 3; ++i) {
                            const std::size_t local = mesh.triangles[3 * t + std::size_t(i)] - v0;
                            if (local < count) visit_corner(local, t);
                        }
                }
            };
            sweep([&](std::size_t local, std::size_t) { ++start[local + 1]; });
            for (std::size_t i = 0; i < count; ++i) start[i + 1] += start[i];
            lists.resize(start[count]);
            std::vector<std::uint32_t> cursor(start.begin(), start.end() - 1);
            sweep([&](std::size_t local, std::size_t t) {
                lists[cursor[local]++] = static_cast<std::uint32_t>(t);
            });
            const std::size_t last_chunk = std::min(n_vertex_chunks, (w + 1) * window_chunks);
            for (std::size_t c = w * window_chunks; c < last_chunk; ++c)
                analyze_vertices(c, [&](std::size_t v) {
                    const std::size_t i = v - v0;
                    return std::pair<const std::uint32_t*, std::size_t>(lists.data() + start[i],
                                                                        start[i + 1] - start[i]);
                });
        });
    } else {
        // cursor[v]: first v's degree, then where v's list begins; advanced past each entry written,
        // it ends where v's list ends (where v + 1's begins).
        MeshArray<std::uint64_t> cursor(n_vertices, 0);
        const bool concurrent = threads > 1;
        for_each_chunk(n_tri_chunks, threads, [&](std::size_t c) {
            std::size_t end = std::min(n_triangles, (c + 1) * triangle_chunk);
            for (std::size_t t = c * triangle_chunk; t < end; ++t)
                for (int i = 0; i < 3; ++i)
                    increment(cursor[mesh.triangles[3 * t + std::size_t(i)]], concurrent);
        });
        for (std::uint64_t v = 0, at = 0; v < n_vertices; ++v) {
            const std::uint64_t degree = cursor[v];
            cursor[v] = at;
            at += degree;
        }
        std::unique_ptr<std::uint32_t[]> star(new std::uint32_t[3 * n_triangles]);
        detail::advise_huge_pages(star.get(), 3 * n_triangles * sizeof(std::uint32_t));
        for_each_chunk(n_tri_chunks, threads, [&](std::size_t c) {
            std::size_t end = std::min(n_triangles, (c + 1) * triangle_chunk);
            for (std::size_t t = c * triangle_chunk; t < end; ++t) {
                const std::uint32_t* tri = &mesh.triangles[3 * t];
                for (int i = 0; i < 3; ++i)
                    star[increment(cursor[tri[i]], concurrent)] = static_cast<std::uint32_t>(t);
            }
        });
        for_each_chunk(n_vertex_chunks, threads, [&](std::size_t c) {
            analyze_vertices(c, [&](std::size_t v) {
                const std::uint64_t begin = v == 0 ? 0 : cursor[v - 1];
                return std::pair<const std::uint32_t*, std::size_t>(star.get() + begin, cursor[v] - begin);
            });
        });
    }
    TopologyPart topology;
    for (const TopologyPart& part : topology_parts) {
        topology.vertices += part.vertices;
        topology.topology_vertices += part.topology_vertices;
        topology.edges += part.edges;
        topology.boundary += part.boundary;
        topology.non_manifold_edges += part.non_manifold_edges;
        topology.non_manifold_vertices += part.non_manifold_vertices;
        topology.inconsistent += part.inconsistent;
        topology.components += part.components;
    }
    // Percentiles of B.
    if (n_triangles > 0) {
        const double percents[4] = {50.0, 90.0, 99.0, 99.9};
        std::size_t ranks[4];
        for (int i = 0; i < 4; ++i) ranks[i] = nearest_rank(n_triangles, percents[i]);
        double values[4];
        select_ranks(B.get(), n_triangles, ranks, 4, values, threads);
        report.B_p50 = values[0];
        report.B_p90 = values[1];
        report.B_p99 = values[2];
        report.B_p999 = values[3];
    }

    report.vertices = topology.vertices;
    report.unreferenced_vertices = n_vertices - topology.vertices;
    report.edges = topology.edges;
    if (n_triangles > 0) {
        report.min_angle_deg = std::atan2(geometry.min_angle_y, geometry.min_angle_x) * rad_to_deg;
        report.max_angle_deg = std::atan2(geometry.max_angle_y, geometry.max_angle_x) * rad_to_deg;
        report.mean_min_angle_deg = geometry.sum_min_angle / static_cast<double>(n_triangles);
        report.B_max = geometry.B_max;
        report.B_mean = geometry.finite_B > 0 ? geometry.sum_B / static_cast<double>(geometry.finite_B) : 0.0;
        report.shortest_edge = std::sqrt(geometry.shortest_squared);
        report.longest_edge = std::sqrt(geometry.longest_squared);
        report.min_altitude = geometry.min_altitude;
        report.worst_triangle = geometry.worst;
        const std::uint32_t* tri = &mesh.triangles[3 * static_cast<std::size_t>(geometry.worst)];
        for (int k = 0; k < 3; ++k) {
            double sum = 0.0;
            for (int i = 0; i < 3; ++i)
                sum += static_cast<double>(mesh.positions[3 * std::size_t{tri[i]} + k]);
            report.worst_centroid[k] = sum / 3.0;
        }
    }
    report.min_angle_below_10 = geometry.below_10;
    report.B_over_1_5 = geometry.B_histogram[2] + geometry.B_histogram[3] + geometry.B_histogram[4];
    report.min_angle_below_19_47 = report.B_over_1_5;
    report.min_angle_below_30 = geometry.below_30;
    report.zero_area = geometry.zero_area;
    report.min_angle_histogram = geometry.angle_histogram;
    report.B_histogram = geometry.B_histogram;

    report.boundary_edges = topology.boundary;
    report.non_manifold_edges = topology.non_manifold_edges;
    report.non_manifold_vertices = topology.non_manifold_vertices;
    report.inconsistently_oriented_edges = topology.inconsistent;
    report.degenerate_index_triangles = geometry.degenerate_index;
    report.euler_characteristic = static_cast<std::int64_t>(topology.topology_vertices) -
                                  static_cast<std::int64_t>(topology.edges) +
                                  static_cast<std::int64_t>(n_triangles - geometry.degenerate_index);
    report.components = topology.components;
    report.closed = report.boundary_edges == 0 && report.non_manifold_edges == 0;
    report.oriented = report.inconsistently_oriented_edges == 0;
    report.manifold = report.non_manifold_edges == 0 && report.non_manifold_vertices == 0;
    report.genus = report.closed && report.manifold && report.oriented
                       ? (2 * static_cast<std::int64_t>(report.components) - report.euler_characteristic) / 2
                       : -1;
    return report;
}

namespace {

void json_number(std::string& out, double x) {
    if (!std::isfinite(x)) {
        out += "null";
        return;
    }
    char buffer[32];
    std::snprintf(buffer, sizeof buffer, "%.17g", x);
    out += buffer;
}

class JsonObject {
public:
    explicit JsonObject(std::string& out) : out_(out) { out_ += '{'; }
    void key(const char* name) {
        if (!first_) out_ += ", ";
        first_ = false;
        out_ += '"';
        out_ += name;
        out_ += "\": ";
    }
    void field(const char* name, double x) { key(name), json_number(out_, x); }
    void field(const char* name, std::uint64_t x) { key(name), out_ += std::to_string(x); }
    void field(const char* name, std::int64_t x) { key(name), out_ += std::to_string(x); }
    void field(const char* name, bool x) { key(name), out_ += x ? "true" : "false"; }
    template <class T, std::size_t N> void field(const char* name, const std::array<T, N>& xs) {
        key(name);
        out_ += '[';
        for (std::size_t i = 0; i < N; ++i) {
            if (i > 0) out_ += ", ";
            if constexpr (std::is_floating_point_v<T>)
                json_number(out_, xs[i]);
            else
                out_ += std::to_string(xs[i]);
        }
        out_ += ']';
    }
    void close() { out_ += '}'; }

private:
    std::string& out_;
    bool first_ = true;
};

} // namespace

std::string quality_to_json(const QualityReport& r) {
    std::string out;
    JsonObject json(out);
    json.field("vertices", r.vertices);
    json.field("unreferenced_vertices", r.unreferenced_vertices);
    json.field("triangles", r.triangles);
    json.field("edges", r.edges);
    json.field("min_angle_deg", r.min_angle_deg);
    json.field("max_angle_deg", r.max_angle_deg);
    json.field("mean_min_angle_deg", r.mean_min_angle_deg);
    json.field("b_max", r.B_max);
    json.field("b_mean", r.B_mean);
    json.field("b_p50", r.B_p50);
    json.field("b_p90", r.B_p90);
    json.field("b_p99", r.B_p99);
    json.field("b_p999", r.B_p999);
    json.field("min_angle_below_10", r.min_angle_below_10);
    json.field("min_angle_below_19_47", r.min_angle_below_19_47);
    json.field("min_angle_below_30", r.min_angle_below_30);
    json.field("zero_area", r.zero_area);
    json.field("b_over_1_5", r.B_over_1_5);
    json.field("shortest_edge", r.shortest_edge);
    json.field("longest_edge", r.longest_edge);
    json.field("min_altitude", r.min_altitude);
    json.field("worst_triangle", r.worst_triangle);
    json.field("worst_centroid", r.worst_centroid);
    json.field("min_angle_histogram", r.min_angle_histogram);
    json.field("min_angle_histogram_bucket_deg", 6.0);
    json.field("b_histogram", r.B_histogram);
    json.field("b_histogram_edges", std::array<double, 4>{1.0, 1.5, 2.0, 5.0});
    json.field("boundary_edges", r.boundary_edges);
    json.field("non_manifold_edges", r.non_manifold_edges);
    json.field("non_manifold_vertices", r.non_manifold_vertices);
    json.field("inconsistently_oriented_edges", r.inconsistently_oriented_edges);
    json.field("degenerate_index_triangles", r.degenerate_index_triangles);
    json.field("euler_characteristic", r.euler_characteristic);
    json.field("components", r.components);
    json.field("closed", r.closed);
    json.field("oriented", r.oriented);
    json.field("manifold", r.manifold);
    json.field("genus", r.genus);
    json.close();
    return out;
}

void print_quality_summary(std::ostream& out, const QualityReport& r) {
    char line[512];
    auto yes_no = [](bool b) { return b ? "yes" : "no"; };
    auto emit = [&] { out << line << '\n'; };
    std::snprintf(line, sizeof line, "triangles %llu, vertices %llu (%llu unreferenced), edges %llu",
                  static_cast<unsigned long long>(r.triangles), static_cast<unsigned long long>(r.vertices),
                  static_cast<unsigned long long>(r.unreferenced_vertices),
                  static_cast<unsigned long long>(r.edges));
    emit();
    if (r.triangles == 0) {
        // Angles, B and the topology of no triangles would be vacuous ("closed yes", "triangle -1").
        out << "empty mesh: no triangles to measure\n";
        return;
    }
    std::snprintf(line, sizeof line, "angles: min %.4f deg, max %.4f deg, mean of min %.4f deg",
                  r.min_angle_deg, r.max_angle_deg, r.mean_min_angle_deg);
    emit();
    std::snprintf(
        line, sizeof line,
        "B = R/l: max %.6g (triangle %lld, centroid %.6g %.6g %.6g), mean %.6g, p50 %.6g, p90 %.6g, "
        "p99 %.6g, p99.9 %.6g",
        r.B_max, static_cast<long long>(r.worst_triangle), r.worst_centroid[0], r.worst_centroid[1],
        r.worst_centroid[2], r.B_mean, r.B_p50, r.B_p90, r.B_p99, r.B_p999);
    emit();
    std::snprintf(line, sizeof line,
                  "min angle < 10 deg: %llu, < 19.47 deg (B > 1.5): %llu, < 30 deg: %llu, zero-area: %llu",
                  static_cast<unsigned long long>(r.min_angle_below_10),
                  static_cast<unsigned long long>(r.min_angle_below_19_47),
                  static_cast<unsigned long long>(r.min_angle_below_30),
                  static_cast<unsigned long long>(r.zero_area));
    emit();
    std::snprintf(line, sizeof line, "edge length: shortest %.6g, longest %.6g; min altitude %.6g",
                  r.shortest_edge, r.longest_edge, r.min_altitude);
    emit();
    std::snprintf(
        line, sizeof line,
        "edges: boundary %llu, non-manifold %llu, inconsistently oriented %llu; non-manifold vertices "
        "%llu; triangles repeating an index %llu",
        static_cast<unsigned long long>(r.boundary_edges),
        static_cast<unsigned long long>(r.non_manifold_edges),
        static_cast<unsigned long long>(r.inconsistently_oriented_edges),
        static_cast<unsigned long long>(r.non_manifold_vertices),
        static_cast<unsigned long long>(r.degenerate_index_triangles));
    emit();
    std::snprintf(line, sizeof line, "closed %s, manifold %s, oriented %s", yes_no(r.closed),
                  yes_no(r.manifold), yes_no(r.oriented));
    emit();
    if (r.genus >= 0)
        std::snprintf(line, sizeof line, "euler characteristic %lld, components %llu, genus %lld",
                      static_cast<long long>(r.euler_characteristic),
                      static_cast<unsigned long long>(r.components), static_cast<long long>(r.genus));
    else
        std::snprintf(line, sizeof line, "euler characteristic %lld, components %llu, genus n/a",
                      static_cast<long long>(r.euler_characteristic),
                      static_cast<unsigned long long>(r.components));
    emit();
}

} // namespace warpcubes
