#include "close_sheets.hpp"

#include <algorithm>
#include <cmath>

#include "parallel.hpp"

namespace warpcubes::detail {

bool CloseSheets::near(const Vec3& p) const {
    if (marked.empty()) return false;
    std::size_t b[3];
    for (int a = 0; a < 3; ++a) {
        const double c = std::floor(p[a] / double(close_sheet_block));
        // Outside the grid (or NaN): the nearest block.
        b[a] = !(c > 0) ? 0 : c >= double(blocks[a]) ? blocks[a] - 1 : std::size_t(c);
    }
    return marked[b[0] + blocks[0] * (b[1] + blocks[1] * b[2])] != 0;
}

CloseSheets find_close_sheets(const WarpMesh& m, const std::array<std::size_t, 3>& grid_dims,
                              unsigned threads) {
    CloseSheets close;
    const std::size_t nx = grid_dims[0], ny = grid_dims[1], nz = grid_dims[2];
    for (int a = 0; a < 3; ++a)
        close.blocks[a] =
            std::max<std::size_t>(1, (grid_dims[a] + close_sheet_block - 1) / close_sheet_block);
    const std::size_t bx = close.blocks[0], by = close.blocks[1], bz = close.blocks[2];
    // The last crossing seen on each line, and its vertex: along x per row of the layer (its i), along
    // y per column of the layer (its j), each with the layer it was seen in (+1; 0 = none yet), and
    // along z per column of the grid (its k).
    struct Last {
        std::uint32_t layer = 0, at = 0, vertex = 0;
    };
    // Along z (a table of nx * ny, the largest: 8 MiB for a 1024^2 layer) the layer is `at` itself.
    struct LastZ {
        std::uint32_t at = ~std::uint32_t{0}, vertex = 0; // at: none yet
    };
    // Two sweeps over the vertices, on two threads where there are: the lines along x and y (their
    // tables are a row and a column), and those along z. Each marks its own blocks.
    struct Sweep {
        std::vector<std::uint8_t> hit;
        std::uint64_t places = 0;
    };
    Sweep sweeps[2];
    auto sweep = [&](bool along_z_lines, Sweep& out) {
        out.hit.assign(bx * by * bz, 0);
        auto mark = [&](std::size_t i, std::size_t j, std::size_t k) {
            out.hit[i / close_sheet_block + bx * (j / close_sheet_block + by * (k / close_sheet_block))] = 1;
        };
        // Along the line through both, unless the surface runs nearly along it there: a line that
        // grazes a smooth surface crosses it twice close together, a place no second sheet makes.
        std::vector<std::uint32_t> star;
        auto across = [&](std::uint32_t v, unsigned axis) {
            m.star(v, star);
            const Vec3 normal = m.star_normal(star);
            // No direction (a star of triangles without area, at samples exactly at iso, where
            // sheets do touch): counted.
            return normal == Vec3{0, 0, 0} || std::abs(normal[axis]) >= close_sheet_min_cos;
        };
        std::vector<Last> along_x(along_z_lines ? 0 : ny), along_y(along_z_lines ? 0 : nx);
        std::vector<LastZ> along_z(along_z_lines ? nx * ny : 0);
        const std::uint64_t no = no_grid_edge;
        // The row of the vertex before: in Marching Cubes' order most vertices are in the same row
        // as the one before, and their (j, k) need no division.
        std::uint64_t row_start = ~std::uint64_t{0}; // none yet
        std::size_t j = 0, k = nz;
        for (std::uint32_t v = 0, n = std::uint32_t(m.vertex_count()); v < n; ++v) {
            const std::uint64_t edge = m.original_grid_edge(v);
            if (edge == no) continue;
            const std::uint64_t sample = edge / 3;
            const unsigned axis = unsigned(edge - 3 * sample);
            if ((axis == 2) != along_z_lines) continue;
            if (!(sample >= row_start && sample - row_start < nx)) {
                const std::uint64_t row = sample / nx;
                row_start = row * nx, j = row % ny, k = row / ny;
            }
            const std::size_t i = sample - row_start;
            if (k >= nz) continue; // not of this grid
            std::uint32_t at = 0, before = 0, other = 0;
            bool same_line = false;
            if (axis < 2) {
                const std::uint32_t layer = std::uint32_t(k + 1);
                Last& last = axis == 0 ? along_x[j] : along_y[i];
                at = std::uint32_t(axis == 0 ? i : j);
                same_line = last.layer == layer, before = last.at, other = last.vertex;
                last.layer = layer, last.at = at, last.vertex = v;
            } else {
                LastZ& last = along_z[i + nx * j];
                at = std::uint32_t(k);
                same_line = last.at != ~std::uint32_t{0}, before = last.at, other = last.vertex;
                last.at = at, last.vertex = v;
            }
            if (same_line && at >= before && at - before <= close_sheet_samples && across(v, axis) &&
                across(other, axis)) {
                ++out.places;
                mark(i, j, k);
                std::size_t p[3] = {i, j, k};
                p[axis] = before;
                mark(p[0], p[1], p[2]);
            }
        }
    };
    parallel_for(2, threads, [&](std::size_t s0, std::size_t s1) {
        for (std::size_t s = s0; s < s1; ++s) sweep(s == 1, sweeps[s]);
    });
    close.places = sweeps[0].places + sweeps[1].places;
    std::vector<std::uint8_t>& hit = sweeps[0].hit;
    for (std::size_t c = 0; c < hit.size(); ++c) hit[c] |= sweeps[1].hit[c];
    sweeps[1].hit = {};
    if (close.places == 0) return close; // nothing near: no block table is kept through the warp
    // Each marked block and the 26 around it (one axis at a time).
    close.marked = hit;
    const std::size_t stride[3] = {1, bx, bx * by};
    for (int a = 0; a < 3; ++a) {
        std::vector<std::uint8_t>& from = a % 2 == 0 ? close.marked : hit;
        std::vector<std::uint8_t>& to = a % 2 == 0 ? hit : close.marked;
        for (std::size_t z = 0; z < bz; ++z)
            for (std::size_t y = 0; y < by; ++y)
                for (std::size_t x = 0; x < bx; ++x) {
                    const std::size_t c = x + bx * (y + by * z), at[3] = {x, y, z};
                    std::uint8_t f = from[c];
                    if (at[a] > 0) f |= from[c - stride[a]];
                    if (at[a] + 1 < close.blocks[a]) f |= from[c + stride[a]];
                    to[c] = f;
                }
    }
    close.marked.swap(hit); // three passes: the result is in hit
    return close;
}

std::vector<std::uint32_t> triangles_near(const WarpMesh& m, const CloseSheets& close, unsigned threads) {
    const std::size_t n = m.triangle_count();
    const unsigned workers = resolve_threads(threads);
    std::vector<std::vector<std::uint32_t>> part(workers);
    parallel_ranges(n, workers, [&](std::size_t w, std::size_t begin, std::size_t end) {
        for (std::size_t t = begin; t < end; ++t)
            if (m.alive(std::uint32_t(t)) && close.near(m.pos(m.tri(std::uint32_t(t))[0])))
                part[w].push_back(std::uint32_t(t));
    });
    std::vector<std::uint32_t> out;
    for (const auto& p : part) out.insert(out.end(), p.begin(), p.end());
    return out;
}

} // namespace warpcubes::detail
