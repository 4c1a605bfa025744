// Marching Cubes over z layers, in two passes:
//   count    - per z layer: classify the samples, note for each sample row the stretch between its
//              first and last crossed x edge (outside it the row is uniform), count the crossed grid
//              edges the layer owns and the triangles and interior vertices of its cubes;
//   generate - per slab of layers: vertex ids in scan order from the counted offsets, positions by
//              linear interpolation on each crossed edge, triangles from the per-cube triangulation.
//              Only the rows' mixed stretches are read again, and grid edges and cubes are visited
//              only where the stretches of the rows around them reach (most of a sparse volume is not).
// Every output lands at an offset fixed by the counts, so the mesh does not depend on the threads.
#include <algorithm>
#include <array>
#include <atomic>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>
#include <vector>

#include "classify.hpp"
#include "cube_geometry.hpp"
#include "cube_tables.hpp"
#include "mc33.hpp"
#include "page_release.hpp"
#include "parallel.hpp"
#include "warpcubes/error.hpp"
#include "warpcubes/extract.hpp"

namespace warpcubes {
namespace {

using cube::CubeTriangulation;

/// Where a cube's local edge finds its vertex id: in the lower or upper z layer's x, y or z array,
/// offset by (di, dj) from the cube's (i, j).
struct EdgeSlot {
    int upper_layer, axis, di, dj;
};

constexpr std::array<EdgeSlot, 12> make_edge_slots() {
    std::array<EdgeSlot, 12> slots{};
    for (int e = 0; e < 12; ++e) {
        const int c = cube::edge_lower_corner(e);
        slots[e] = {cube::corner_bit(c, 2), cube::edge_axis(e), cube::corner_bit(c, 0),
                    cube::corner_bit(c, 1)};
    }
    return slots;
}
constexpr std::array<EdgeSlot, 12> edge_slots = make_edge_slots();

/// Interpolation parameter along an edge from value a (at t = 0) to b (t = 1); robust to
/// infinities and NaN (which is outside): the result is always in [0, 1].
inline double crossing(double a, double b, double iso) {
    const double t = (iso - a) / (b - a);
    if (!(t >= 0.0)) return t < 0.0 ? 0.0 : 0.5;
    return t > 1.0 ? 1.0 : t;
}

struct LayerCounts {
    std::size_t edge_vertices = 0, interior_vertices = 0, triangles = 0;
};

template <class T> class Extractor {
public:
    Extractor(const T* samples, const Volume& volume, const ExtractOptions& options)
        : s_(samples), nx_(volume.dims()[0]), ny_(volume.dims()[1]), nz_(volume.dims()[2]), iso_(options.iso),
          topology_(options.topology), flip_(options.normals_toward_increasing),
          grid_edges_(options.record_grid_edges), threads_(options.threads), progress_(options.progress),
          counted_(options.counted), inside_(options.iso),
          release_(options.release_samples && !options.compute_normals ? &volume : nullptr) {
        for (int c = 0; c < 8; ++c)
            corner_offset_[c] =
                cube::corner_bit(c, 0) + nx_ * (cube::corner_bit(c, 1) + ny_ * cube::corner_bit(c, 2));
    }

    Mesh run() {
        Mesh mesh;
        if (nx_ < 2 || ny_ < 2 || nz_ < 2) return mesh;
        if (nx_ >= std::numeric_limits<std::uint32_t>::max())
            throw RuntimeError("volume rows longer than 2^32 - 2 samples are not supported");
        std::vector<LayerCounts> counts(nz_);
        row_spans_.resize(ny_ * nz_);
        detail::parallel_for(nz_, threads_, [&](std::size_t k0, std::size_t k1) {
            // Each thread records the rows of its own layers; those of the layer above its last one
            // (the next thread's first) go to a buffer of its own.
            Flags here(nx_ * ny_), above(nx_ * ny_);
            std::vector<RowSpan> beyond(ny_);
            auto rows_of = [&](std::size_t k) {
                return k < k1 ? row_spans_.data() + ny_ * k : beyond.data();
            };
            classify_layer(k0, here, rows_of(k0));
            for (std::size_t k = k0; k < k1; ++k) {
                if (k + 1 < nz_) classify_layer(k + 1, above, rows_of(k + 1));
                counts[k] = count_layer(k, here, above, rows_of(k), rows_of(k + 1));
                std::swap(here, above);
                layer_done(k0);
            }
        });
        vertex_offset_.assign(nz_ + 1, 0);
        triangle_offset_.assign(nz_ + 1, 0);
        for (std::size_t k = 0; k < nz_; ++k) {
            vertex_offset_[k + 1] = vertex_offset_[k] + counts[k].edge_vertices + counts[k].interior_vertices;
            triangle_offset_[k + 1] = triangle_offset_[k] + counts[k].triangles;
        }
        edge_vertex_count_.resize(nz_);
        for (std::size_t k = 0; k < nz_; ++k) edge_vertex_count_[k] = counts[k].edge_vertices;
        const std::size_t vertices = vertex_offset_[nz_];
        if (vertices >= std::numeric_limits<std::uint32_t>::max())
            throw RuntimeError("mesh too large: more than 2^32 - 1 vertices");
        if (counted_) counted_(MeshSize{vertices, triangle_offset_[nz_]});
        mesh.positions.reserve(3 * vertices);
        if (grid_edges_) mesh.vertex_grid_edge.reserve(vertices);
        // With grid edges the mesh is to be warped, which appends a few triangles (the new fans of
        // the repair pass's vertex removals; flips and flattenings reuse the ids they replace):
        // reserving room now saves the warp a copy. Pages never touched cost nothing.
        const std::size_t triangles = triangle_offset_[nz_];
        mesh.triangles.reserve(3 * (grid_edges_ ? triangles + triangles / 64 + 65536 : triangles));
        mesh.positions.resize(3 * vertices);
        if (grid_edges_) mesh.vertex_grid_edge.resize(vertices);
        mesh.triangles.resize(3 * triangle_offset_[nz_]);
        mesh_ = &mesh;
        // The generate pass's work is in its mixed rows and its triangles, which a sparse volume holds in
        // a few layers: each thread gets an equal share of that, not of the layers.
        const std::vector<std::size_t> slabs = balanced_slabs(counts);
        detail::parallel_for(slabs.size() - 1, static_cast<unsigned>(slabs.size() - 1),
                             [&](std::size_t s0, std::size_t s1) {
                                 for (std::size_t s = s0; s < s1; ++s) generate(slabs[s], slabs[s + 1]);
                             });
        return mesh;
    }

private:
    /// One z layer of samples classified: 1 where inside (value >= iso), 0 elsewhere (NaN included).
    using Flags = std::vector<std::uint8_t>;

    /// A classified sample row (fixed j, k) in short: samples 0..lo all have the flag `left` and
    /// samples hi..nx - 1 all have the flag `right`, so every crossed x edge lies between lo and hi.
    /// A uniform row has lo = nx and hi = 0 (both sides are the whole row).
    struct RowSpan {
        std::uint32_t lo, hi;
        std::uint8_t left, right;
    };
    /// Samples begin..end of some neighbouring rows, outside which all of them hold one flag on the
    /// left and one on the right: no grid edge between those rows, and no cube on them, is crossed
    /// outside it. Empty (begin > end) when every row is uniform with the same flag.
    struct SampleRange {
        std::size_t begin, end;
        bool empty() const { return begin > end; }
    };
    SampleRange mixed_range(std::initializer_list<RowSpan> rows) const {
        const RowSpan& first = *rows.begin();
        std::size_t begin = first.lo, end = first.hi;
        bool same_left = true, same_right = true;
        for (const RowSpan& r : rows) {
            begin = std::min<std::size_t>(begin, r.lo);
            end = std::max<std::size_t>(end, r.hi);
            same_left &= r.left == first.left;
            same_right &= r.right == first.right;
        }
        return {same_left ? begin : 0, same_right ? end : nx_ - 1};
    }
    /// The rows of layer k (the counting pass records them; the top layer stands in for one above it).
    const RowSpan* layer_rows(std::size_t k) const { return row_spans_.data() + ny_ * std::min(k, nz_ - 1); }
    /// The mixed range of the grid edges owned by the samples of row j of layer k (x, y and z edges),
    /// from the rows of layers k and k + 1.
    SampleRange edge_range(const RowSpan* here, const RowSpan* above, std::size_t k, std::size_t j) const {
        const bool next_row = j + 1 < ny_, next_layer = k + 1 < nz_;
        if (next_row && next_layer) return mixed_range({here[j], here[j + 1], above[j]});
        if (next_row) return mixed_range({here[j], here[j + 1]});
        if (next_layer) return mixed_range({here[j], above[j]});
        return mixed_range({here[j]});
    }
    /// The mixed range of the cube row j between layers k and k + 1, from their rows.
    SampleRange cube_range(const RowSpan* here, const RowSpan* above, std::size_t j) const {
        return mixed_range({here[j], here[j + 1], above[j], above[j + 1]});
    }

    static std::uint64_t word(const std::uint8_t* p) {
        std::uint64_t w;
        std::memcpy(&w, p, sizeof w);
        return w;
    }

    /// Classifies layer k into `flags` and each of its rows' RowSpan into `spans`.
    void classify_layer(std::size_t k, Flags& flags, RowSpan* spans) const {
        const T* s = s_ + nx_ * ny_ * k;
        for (std::size_t j = 0; j < ny_; ++j) {
            const std::uint8_t* f = flags.data() + nx_ * j;
            inside_.classify(s + nx_ * j, flags.data() + nx_ * j, nx_);
            const std::uint8_t left = f[0], right = f[nx_ - 1];
            // The last sample of the leading run and the first of the trailing one, eight at a time.
            const std::uint64_t lefts = left * 0x0101010101010101ull, rights = right * 0x0101010101010101ull;
            std::size_t lo = 0;
            while (lo + 9 <= nx_ && word(f + lo + 1) == lefts) lo += 8;
            while (lo + 1 < nx_ && f[lo + 1] == left) ++lo;
            if (lo + 1 == nx_) {
                spans[j] = {static_cast<std::uint32_t>(nx_), 0, left, left};
                continue;
            }
            std::size_t hi = nx_ - 1;
            while (hi >= lo + 9 && word(f + hi - 8) == rights) hi -= 8;
            while (f[hi - 1] == right) --hi;
            spans[j] = {static_cast<std::uint32_t>(lo), static_cast<std::uint32_t>(hi), left, right};
        }
    }

    /// Classifies layer k again (the generate pass): only the samples between a row's runs are read.
    void reclassify_layer(std::size_t k, Flags& flags) const {
        const T* s = s_ + nx_ * ny_ * k;
        const RowSpan* rows = layer_rows(k);
        // The stretches are short and scattered, which the hardware does not foresee: each row's is
        // fetched two rows ahead.
        auto prefetch = [&](std::size_t j) {
            if (j < ny_ && rows[j].lo < nx_)
                for (std::size_t i = rows[j].lo; i <= rows[j].hi; i += 64 / sizeof(T))
                    __builtin_prefetch(s + nx_ * j + i);
        };
        prefetch(0);
        prefetch(1);
        for (std::size_t j = 0; j < ny_; ++j) {
            prefetch(j + 2);
            std::uint8_t* f = flags.data() + nx_ * j;
            const RowSpan& r = rows[j];
            if (r.lo >= nx_) {
                std::memset(f, r.left, nx_);
                continue;
            }
            std::memset(f, r.left, std::size_t(r.lo) + 1);
            inside_.classify(s + nx_ * j + r.lo + 1, f + r.lo + 1, r.hi - r.lo - 1);
            std::memset(f + r.hi, r.right, nx_ - r.hi);
        }
    }

    /// The eight corner bits of the cube at (i, j) between the classified layers `lo` and `hi`.
    unsigned cube_mask(const std::uint8_t* lo, const std::uint8_t* hi, std::size_t i, std::size_t j) const {
        const std::uint8_t* l0 = lo + nx_ * j + i;
        const std::uint8_t* l1 = l0 + nx_;
        const std::uint8_t* h0 = hi + nx_ * j + i;
        const std::uint8_t* h1 = h0 + nx_;
        return unsigned(l0[0]) | unsigned(l0[1]) << 1 | unsigned(l1[0]) << 2 | unsigned(l1[1]) << 3 |
               unsigned(h0[0]) << 4 | unsigned(h0[1]) << 5 | unsigned(h1[0]) << 6 | unsigned(h1[1]) << 7;
    }

    /// Calls fn(i, mask) for each cube i of cube row j within `range` whose corners are not all alike,
    /// in order of i. The masks are made eight cubes at a time: a flag is 0 or 1 in its byte, so a word
    /// of flags shifted by up to 7 bits keeps each flag in its own byte.
    template <class Fn>
    void for_each_mixed_cube(const std::uint8_t* lo, const std::uint8_t* hi, std::size_t j, SampleRange range,
                             Fn&& fn) const {
        const std::uint8_t* l0 = lo + nx_ * j;
        const std::uint8_t* l1 = l0 + nx_;
        const std::uint8_t* h0 = hi + nx_ * j;
        const std::uint8_t* h1 = h0 + nx_;
        std::size_t i = range.begin;
        for (; i < range.end && i + 9 <= nx_; i += 8) {
            const std::uint64_t m = word(l0 + i) | word(l0 + i + 1) << 1 | word(l1 + i) << 2 |
                                    word(l1 + i + 1) << 3 | word(h0 + i) << 4 | word(h0 + i + 1) << 5 |
                                    word(h1 + i) << 6 | word(h1 + i + 1) << 7;
            if (m == 0 || m == ~std::uint64_t{0}) continue;
            std::uint8_t masks[8];
            std::memcpy(masks, &m, sizeof masks);
            for (std::size_t c = 0; c < 8; ++c)
                if (masks[c] != 0 && masks[c] != 255) fn(i + c, unsigned(masks[c]));
        }
        for (; i < range.end; ++i) {
            const unsigned mask = cube_mask(lo, hi, i, j);
            if (mask != 0 && mask != 255) fn(i, mask);
        }
    }

    /// How many of a[begin..end) differ from b[begin..end), for arrays of 0/1 flags: eight at a time,
    /// the bytes of a word's xor summed by a multiplication.
    static std::size_t count_different(const std::uint8_t* a, const std::uint8_t* b, std::size_t begin,
                                       std::size_t end) {
        std::size_t n = 0, i = begin;
        for (; i + 8 <= end; i += 8) n += ((word(a + i) ^ word(b + i)) * 0x0101010101010101ull) >> 56;
        for (; i < end; ++i) n += a[i] != b[i];
        return n;
    }

    const CubeTriangulation* cube_triangulation(std::size_t base, unsigned mask) const {
        if (mask == 0 || mask == 255) return nullptr;
        if (topology_ == Topology::classic) return classic_ + mask;
        double values[8];
        for (int c = 0; c < 8; ++c) values[c] = static_cast<double>(s_[base + corner_offset_[c]]);
        return &cube::mc33_triangulation(values, iso_, mask);
    }

    /// Crossed edges owned by the samples of layer k (flags `here`; `above` is layer k + 1 when there is
    /// one), and the triangles and interior vertices of the cubes between the two layers.
    LayerCounts count_layer(std::size_t k, const Flags& here, const Flags& above, const RowSpan* here_rows,
                            const RowSpan* above_rows) const {
        LayerCounts counts;
        const std::uint8_t* f = here.data();
        const std::uint8_t* g = above.data();
        const bool top = k + 1 >= nz_;
        std::size_t crossed = 0;
        for (std::size_t j = 0; j < ny_; ++j) {
            const SampleRange r = edge_range(here_rows, above_rows, k, j);
            if (r.empty()) continue;
            const std::uint8_t* row = f + nx_ * j;
            crossed += count_different(row, row + 1, r.begin, r.end);
            if (j + 1 < ny_) crossed += count_different(row, row + nx_, r.begin, r.end + 1);
            if (!top) crossed += count_different(row, g + nx_ * j, r.begin, r.end + 1);
        }
        counts.edge_vertices = crossed;
        if (top) return counts;
        for (std::size_t j = 0; j + 1 < ny_; ++j) {
            const SampleRange r = cube_range(here_rows, above_rows, j);
            if (r.empty()) continue;
            for_each_mixed_cube(f, g, j, r, [&](std::size_t i, unsigned mask) {
                const CubeTriangulation* t = cube_triangulation(i + nx_ * (j + ny_ * k), mask);
                counts.triangles += t->triangle_count;
                counts.interior_vertices += t->uses_interior_vertex;
            });
        }
        return counts;
    }

    /// Boundaries of one run of layers per thread, cut where the estimated generate work (samples
    /// between the rows' runs, triangles, and a little per row) is shared equally; no run is empty.
    std::vector<std::size_t> balanced_slabs(const std::vector<LayerCounts>& counts) const {
        std::vector<double> work(nz_ + 1, 0.0);
        for (std::size_t k = 0; k < nz_; ++k) {
            std::size_t mixed = 0;
            for (std::size_t j = 0; j < ny_; ++j) {
                const RowSpan& r = layer_rows(k)[j];
                if (r.lo < nx_) mixed += r.hi - r.lo + 1;
            }
            work[k + 1] = work[k] + double(mixed) + 8.0 * double(counts[k].triangles) + double(ny_);
        }
        const std::size_t threads = std::min<std::size_t>(detail::resolve_threads(threads_), nz_);
        std::vector<std::size_t> slabs{0};
        for (std::size_t t = 1; t < threads; ++t) {
            const double goal = work[nz_] * double(t) / double(threads);
            std::size_t k = std::lower_bound(work.begin(), work.end(), goal) - work.begin();
            k = std::min(std::max(k, slabs.back() + 1), nz_);
            if (k < nz_) slabs.push_back(k);
        }
        slabs.push_back(nz_);
        return slabs;
    }

    /// Vertex ids of one z layer's crossed edges, per axis, at index i + nx * j.
    struct LayerIds {
        std::vector<std::uint32_t> ids[3];
    };

    /// Numbers layer k's crossed edges in scan order (flags `here`, and `above` for layer k + 1 when
    /// there is one); writes their vertices when `write`.
    void emit_layer(std::size_t k, bool write, const Flags& here, const Flags& above, LayerIds& layer) const {
        const std::size_t slice = nx_ * ny_;
        // Only crossed edges get an id, and triangles use only those: the stale ids of an earlier layer
        // elsewhere in the arrays are never read.
        for (auto& a : layer.ids) a.resize(slice);
        std::size_t id = vertex_offset_[k];
        const std::size_t step[3] = {1, nx_, slice};
        const bool top = k + 1 >= nz_;
        auto emit = [&](std::size_t i, std::size_t j, int axis) {
            const std::size_t n = i + nx_ * j;
            layer.ids[axis][n] = static_cast<std::uint32_t>(id);
            if (write) {
                const std::size_t idx = n + slice * k;
                const double t =
                    crossing(static_cast<double>(s_[idx]), static_cast<double>(s_[idx + step[axis]]), iso_);
                float* p = &mesh_->positions[3 * id];
                p[0] = static_cast<float>(double(i) + (axis == 0 ? t : 0.0));
                p[1] = static_cast<float>(double(j) + (axis == 1 ? t : 0.0));
                p[2] = static_cast<float>(double(k) + (axis == 2 ? t : 0.0));
                if (grid_edges_) mesh_->vertex_grid_edge[id] = grid_edge_key(i, j, k, axis, nx_, ny_);
            }
            ++id;
        };
        for (std::size_t j = 0; j < ny_; ++j) {
            const SampleRange r = edge_range(layer_rows(k), layer_rows(k + 1), k, j);
            if (r.empty()) continue;
            const std::uint8_t* row = here.data() + nx_ * j;
            const std::uint8_t* next_row = j + 1 < ny_ ? row + nx_ : nullptr;
            const std::uint8_t* row_above = top ? nullptr : above.data() + nx_ * j;
            std::size_t i = r.begin;
            // Eight samples at a time: the xor of two words of flags has a 1 in each byte whose edge
            // is crossed.
            for (; i <= r.end && i + 9 <= nx_; i += 8) {
                const std::uint64_t w = word(row + i);
                std::uint64_t crossed[3] = {w ^ word(row + i + 1), next_row ? w ^ word(next_row + i) : 0,
                                            row_above ? w ^ word(row_above + i) : 0};
                if ((crossed[0] | crossed[1] | crossed[2]) == 0) continue;
                std::uint8_t bytes[3][8];
                for (int axis = 0; axis < 3; ++axis) std::memcpy(bytes[axis], &crossed[axis], 8);
                for (std::size_t c = 0; c < 8; ++c)
                    for (int axis = 0; axis < 3; ++axis)
                        if (bytes[axis][c]) emit(i + c, j, axis);
            }
            for (; i <= r.end; ++i) {
                const std::uint8_t in = row[i];
                if (i + 1 < nx_ && in != row[i + 1]) emit(i, j, 0);
                if (next_row && in != next_row[i]) emit(i, j, 1);
                if (row_above && in != row_above[i]) emit(i, j, 2);
            }
        }
    }

    void generate(std::size_t k0, std::size_t k1) {
        // Classified layers k, k + 1 and k + 2 (those that exist), rolled along as k advances.
        Flags flags[3] = {Flags(nx_ * ny_), Flags(nx_ * ny_), Flags(nx_ * ny_)};
        reclassify_layer(k0, flags[0]);
        if (k0 + 1 < nz_) reclassify_layer(k0 + 1, flags[1]);
        LayerIds lower, upper;
        emit_layer(k0, true, flags[0], flags[1], lower);
        // Layers below this one are read no more here; they go back in batches of at least 64 MiB
        // (each release costs a TLB flush on every thread). A thread on the slab below may still read
        // the first of them, from the file again.
        std::size_t kept_from = k0;
        const std::size_t layer_bytes = nx_ * ny_ * sizeof(T),
                          batch = std::max<std::size_t>(1, (64u << 20) / layer_bytes);
        for (std::size_t k = k0; k < k1 && k + 1 < nz_; ++k) {
            if (k + 2 < nz_) reclassify_layer(k + 2, flags[2]);
            emit_layer(k + 1, k + 1 < k1, flags[1], flags[2], upper);
            triangulate_layer(k, flags[0], flags[1], lower, upper);
            std::swap(lower, upper);
            std::swap(flags[0], flags[1]);
            std::swap(flags[1], flags[2]);
            if (release_ && k + 1 - kept_from >= batch) {
                release_->release_resident_pages(kept_from, k + 1);
                kept_from = k + 1;
            }
            layer_done(k0);
        }
        if (release_) release_->release_resident_pages(kept_from, k1); // the top slab: to the last layer
    }

    void triangulate_layer(std::size_t k, const Flags& here, const Flags& above, const LayerIds& lower,
                           const LayerIds& upper) {
        std::size_t tri = triangle_offset_[k];
        std::size_t interior_id = vertex_offset_[k] + edge_vertex_count_[k];
        const LayerIds* layers[2] = {&lower, &upper};
        for (std::size_t j = 0; j + 1 < ny_; ++j) {
            const SampleRange r = cube_range(layer_rows(k), layer_rows(k + 1), j);
            if (r.empty()) continue;
            for_each_mixed_cube(here.data(), above.data(), j, r, [&](std::size_t i, unsigned mask) {
                const std::size_t base = i + nx_ * (j + ny_ * k);
                const CubeTriangulation* t = cube_triangulation(base, mask);
                std::uint32_t local[13];
                for (int e = 0; e < 12; ++e) {
                    const EdgeSlot& slot = edge_slots[e];
                    local[e] = layers[slot.upper_layer]->ids[slot.axis][(i + slot.di) + nx_ * (j + slot.dj)];
                }
                if (t->uses_interior_vertex) {
                    local[cube::interior_vertex] = static_cast<std::uint32_t>(interior_id);
                    write_interior_vertex(*t, base, i, j, k, interior_id++);
                }
                std::uint32_t* out = &mesh_->triangles[3 * tri];
                for (int n = 0; n < t->triangle_count; ++n) {
                    const std::int8_t* v = &t->vertices[3 * n];
                    out[3 * n] = local[v[0]];
                    out[3 * n + 1] = local[flip_ ? v[2] : v[1]];
                    out[3 * n + 2] = local[flip_ ? v[1] : v[2]];
                }
                tri += t->triangle_count;
            });
        }
    }

    void write_interior_vertex(const CubeTriangulation& t, std::size_t base, std::size_t i, std::size_t j,
                               std::size_t k, std::size_t id) {
        std::array<std::array<double, 3>, 12> points{};
        for (int e = 0; e < 12; ++e) {
            const int a = cube::edge_lower_corner(e), b = cube::edge_upper_corner(e);
            const double va = static_cast<double>(s_[base + corner_offset_[a]]);
            const double vb = static_cast<double>(s_[base + corner_offset_[b]]);
            points[e] = cube::corner_position(a);
            if ((va >= iso_) != (vb >= iso_)) points[e][cube::edge_axis(e)] += crossing(va, vb, iso_);
        }
        const std::array<double, 3> p = cube::mc33_interior_vertex(t, points);
        float* out = &mesh_->positions[3 * id];
        out[0] = static_cast<float>(double(i) + p[0]);
        out[1] = static_cast<float>(double(j) + p[1]);
        out[2] = static_cast<float>(double(k) + p[2]);
        if (grid_edges_) mesh_->vertex_grid_edge[id] = no_grid_edge;
    }

    const T* s_;
    std::size_t nx_, ny_, nz_;
    double iso_;
    Topology topology_;
    bool flip_, grid_edges_;
    unsigned threads_;
    /// Progress: counts a finished layer of either pass; only the calling thread's chunk (k0 == 0)
    /// reports, about once per 1% of the work.
    void layer_done(std::size_t k0) {
        if (!progress_) return;
        const std::size_t done = layers_done_.fetch_add(1, std::memory_order_relaxed) + 1;
        if (k0 != 0 || done < next_report_) return;
        next_report_ = done + std::max<std::size_t>(1, nz_ / 50);
        progress_("extract", std::min(1.0, static_cast<double>(done) / static_cast<double>(2 * nz_)));
    }

    const ProgressCallback& progress_;
    const std::function<void(const MeshSize&)>& counted_;
    /// value >= iso, in T's arithmetic.
    detail::InsideTest<T> inside_;
    /// The volume whose layers' pages go back as generate passes them (ExtractOptions::release_samples).
    const Volume* release_;
    /// Per sample row, ny * k + j: its RowSpan, from the counting pass.
    std::vector<RowSpan> row_spans_;
    std::atomic<std::size_t> layers_done_{0};
    std::size_t next_report_ = 0;
    std::size_t corner_offset_[8];
    /// The classic table, indexed by corner mask.
    const CubeTriangulation* classic_ = cube::classic_table();
    std::vector<std::size_t> vertex_offset_, triangle_offset_, edge_vertex_count_;
    Mesh* mesh_ = nullptr;
};

} // namespace

Mesh marching_cubes(const Volume& volume, const ExtractOptions& options) {
    Mesh mesh = visit_samples(volume, [&](const auto* samples) {
        using T = std::remove_cv_t<std::remove_pointer_t<decltype(samples)>>;
        return Extractor<T>(samples, volume, options).run();
    });
    if (options.compute_normals)
        mesh.normals =
            gradient_normals(volume, mesh.positions, options.normals_toward_increasing, options.threads);
    return mesh;
}

void to_world(Mesh& mesh, const GridToWorld& map, unsigned threads) {
    const std::size_t n = mesh.vertex_count();
    float* p = mesh.positions.data();
    const bool aligned = map.axis_aligned();
    const auto& o = map.origin;
    const auto& h = map.spacing;
    detail::parallel_for(n, n >= (1u << 16) ? threads : 1, [&](std::size_t v0, std::size_t v1) {
        for (std::size_t v = v0; v < v1; ++v) {
            if (aligned) {
                for (int a = 0; a < 3; ++a)
                    p[3 * v + a] = static_cast<float>(o[a] + double(p[3 * v + a]) * h[a]);
            } else {
                const std::array<double, 3> w = map({p[3 * v], p[3 * v + 1], p[3 * v + 2]});
                for (int a = 0; a < 3; ++a) p[3 * v + a] = static_cast<float>(w[a]);
            }
        }
    });
    // A mirroring map (an odd number of flipped axes) would turn the triangles inside out.
    if (map.mirrors())
        for (std::size_t t = 0; t < mesh.triangle_count(); ++t)
            std::swap(mesh.triangles[3 * t + 1], mesh.triangles[3 * t + 2]);
}

void to_world(Mesh& mesh, const Volume& volume, unsigned threads) {
    to_world(mesh, volume.grid_to_world(), threads);
}

std::size_t count_crossed_edges(const Volume& volume, double iso) {
    const auto& d = volume.dims();
    return visit_samples(volume, [&](const auto* s) {
        std::size_t crossed = 0;
        for (std::size_t k = 0; k < d[2]; ++k)
            for (std::size_t j = 0; j < d[1]; ++j)
                for (std::size_t i = 0; i < d[0]; ++i) {
                    const std::size_t idx = i + d[0] * (j + d[1] * k);
                    const bool in = double(s[idx]) >= iso;
                    if (i + 1 < d[0]) crossed += in != (double(s[idx + 1]) >= iso);
                    if (j + 1 < d[1]) crossed += in != (double(s[idx + d[0]]) >= iso);
                    if (k + 1 < d[2]) crossed += in != (double(s[idx + d[0] * d[1]]) >= iso);
                }
        return crossed;
    });
}

MeshArray<float> gradient_normals(const Volume& volume, const MeshArray<float>& index_positions,
                                  bool toward_increasing, unsigned threads) {
    const auto& d = volume.dims();
    const std::size_t n = index_positions.size() / 3;
    MeshArray<float> normals(3 * n, 0.0f);
    if (d[0] < 2 || d[1] < 2 || d[2] < 2) return normals;
    visit_samples(volume, [&](const auto* s) {
        auto sample = [&](std::size_t i, std::size_t j, std::size_t k) {
            return static_cast<double>(s[i + d[0] * (j + d[1] * k)]);
        };
        // Central-difference gradient at a sample, one-sided at the border, in world units.
        auto corner_gradient = [&](std::size_t i, std::size_t j, std::size_t k, int axis) {
            std::size_t idx[3] = {i, j, k};
            const std::size_t lo = idx[axis] > 0 ? idx[axis] - 1 : 0;
            const std::size_t hi = idx[axis] + 1 < d[axis] ? idx[axis] + 1 : d[axis] - 1;
            std::size_t a[3] = {i, j, k}, b[3] = {i, j, k};
            a[axis] = lo;
            b[axis] = hi;
            const double diff = sample(b[0], b[1], b[2]) - sample(a[0], a[1], a[2]);
            return diff / (double(hi - lo) * volume.spacing[axis]);
        };
        const GridToWorld map = volume.grid_to_world();
        const bool aligned = map.axis_aligned();
        detail::parallel_for(n, threads, [&](std::size_t v0, std::size_t v1) {
            for (std::size_t v = v0; v < v1; ++v) {
                std::size_t cell[3];
                double frac[3];
                for (int a = 0; a < 3; ++a) {
                    const double p = std::clamp<double>(index_positions[3 * v + a], 0.0, double(d[a] - 1));
                    cell[a] = std::min<std::size_t>(static_cast<std::size_t>(p), d[a] - 2);
                    frac[a] = p - double(cell[a]);
                }
                double g[3] = {0, 0, 0};
                for (int c = 0; c < 8; ++c) {
                    double w = 1.0;
                    for (int a = 0; a < 3; ++a) w *= cube::corner_bit(c, a) ? frac[a] : 1.0 - frac[a];
                    if (w == 0.0) continue;
                    for (int a = 0; a < 3; ++a)
                        g[a] += w * corner_gradient(cell[0] + cube::corner_bit(c, 0),
                                                    cell[1] + cube::corner_bit(c, 1),
                                                    cell[2] + cube::corner_bit(c, 2), a);
                }
                if (!aligned) {
                    const std::array<double, 3> w = map.gradient_to_world({g[0], g[1], g[2]});
                    for (int a = 0; a < 3; ++a) g[a] = w[a];
                }
                const double len = std::sqrt(g[0] * g[0] + g[1] * g[1] + g[2] * g[2]);
                if (!(len > 0.0) || !std::isfinite(len)) continue;
                const double sign = toward_increasing ? 1.0 : -1.0;
                for (int a = 0; a < 3; ++a) normals[3 * v + a] = static_cast<float>(sign * g[a] / len);
            }
        });
    });
    return normals;
}

} // namespace warpcubes
