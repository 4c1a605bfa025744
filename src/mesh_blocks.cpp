// Marching Cubes block by block, merged into the mesh of the dense grid.
//
// Each block is meshed on its own (marching_cubes on the block's samples, one sample of overlap with
// the next block), then its vertices and triangles are given the keys that order the dense pass:
//   vertex:   (z layer, edge vertices before interior ones, global grid edge key or cube index);
//   triangle: (global cube index, rank within the block's triangle list).
// A grid edge on a block face is found in two or more blocks; sorting by key puts the copies side by
// side and keeps the first. The per-cube triangle counts come from the same tables marching_cubes uses.
#include <algorithm>
#include <cstdint>
#include <limits>
#include <tuple>

#include "cube_geometry.hpp"
#include "cube_tables.hpp"
#include "file_util.hpp"
#include "mc33.hpp"
#include "parallel.hpp"
#include "warpcubes/error.hpp"
#include "warpcubes/mesh_blocks.hpp"

namespace warpcubes {
namespace {

using Index3 = std::array<std::size_t, 3>;

/// Same interpolation as the dense pass: the result is always in [0, 1].
double crossing(double a, double b, double iso) {
    const double t = (iso - a) / (b - a);
    if (!(t >= 0.0)) return t < 0.0 ? 0.0 : 0.5;
    return t > 1.0 ? 1.0 : t;
}

struct VertexEntry {
    std::uint64_t major; // 2 * z layer + (1 for an interior vertex)
    std::uint64_t minor; // global grid edge key, or global cube index for an interior vertex
    std::uint32_t block;
    std::uint32_t local;
};

struct TriangleEntry {
    std::uint64_t cube;
    std::uint32_t block;
    std::uint32_t local;
};

/// One block's mesh with its merge keys, positions already in global grid units.
struct BlockPart {
    Mesh mesh;
    std::vector<std::uint64_t> vertex_major, vertex_minor, triangle_cube;
};

class BlockMesher {
public:
    BlockMesher(const BlockSource& source, const ExtractOptions& options, std::size_t block_cubes)
        : source_(source), options_(options), b_(block_cubes), n_(source.dims) {
        options_.threads = 1;
        options_.compute_normals = false;
        options_.record_grid_edges = true; // the merge matches the blocks' vertices by grid edge
        options_.counted = nullptr;        // a block's size is not the mesh's
    }

    BlockPart run(const Index3& block) const {
        Index3 first{}, count{};
        for (int a = 0; a < 3; ++a) {
            first[a] = block[a] * b_;
            count[a] = std::min(b_, n_[a] - 1 - first[a]) + 1;
        }
        const Volume volume = source_.read_box(first, count);
        if (volume.dims() != count) throw RuntimeError("block source returned a box of the wrong size");
        BlockPart part;
        part.mesh = marching_cubes(volume, options_);
        key_vertices(volume, first, part);
        key_triangles(volume, first, part);
        return part;
    }

private:
    bool inside(double v) const { return v >= options_.iso; }

    const cube::CubeTriangulation* triangulation(const Volume& v, std::size_t i, std::size_t j,
                                                 std::size_t k) const {
        double values[8];
        unsigned mask = 0;
        for (int c = 0; c < 8; ++c) {
            values[c] =
                v.value(i + cube::corner_bit(c, 0), j + cube::corner_bit(c, 1), k + cube::corner_bit(c, 2));
            mask |= unsigned(inside(values[c])) << c;
        }
        if (mask == 0 || mask == 255) return nullptr;
        if (options_.topology == Topology::classic) return &cube::classic_triangulation(mask);
        return &cube::mc33_triangulation(values, options_.iso, mask);
    }

    std::uint64_t cube_key(const Index3& first, std::size_t i, std::size_t j, std::size_t k) const {
        return (first[0] + i) + n_[0] * ((first[1] + j) + n_[1] * std::uint64_t(first[2] + k));
    }

    void key_vertices(const Volume& v, const Index3& first, BlockPart& part) const {
        const Index3& d = v.dims();
        Mesh& m = part.mesh;
        const std::size_t count = m.vertex_count();
        part.vertex_major.resize(count);
        part.vertex_minor.resize(count);
        for (std::size_t id = 0; id < count; ++id) {
            const std::uint64_t key = m.vertex_grid_edge[id];
            if (key == no_grid_edge) continue;
            const unsigned axis = unsigned(key % 3);
            const std::uint64_t s = key / 3;
            const std::size_t li = s % d[0], lj = (s / d[0]) % d[1], lk = s / (std::uint64_t(d[0]) * d[1]);
            const std::size_t g[3] = {first[0] + li, first[1] + lj, first[2] + lk};
            const double a = v.value(li, lj, lk);
            const double b = v.value(li + (axis == 0), lj + (axis == 1), lk + (axis == 2));
            const double t = crossing(a, b, options_.iso);
            for (unsigned c = 0; c < 3; ++c)
                m.positions[3 * id + c] = static_cast<float>(double(g[c]) + (c == axis ? t : 0.0));
            m.vertex_grid_edge[id] = grid_edge_key(g[0], g[1], g[2], axis, n_[0], n_[1]);
            part.vertex_major[id] = 2 * std::uint64_t(g[2]);
            part.vertex_minor[id] = m.vertex_grid_edge[id];
        }
        if (options_.topology == Topology::classic) return; // no interior vertices
        // Interior vertices (MC33) are numbered in cube order, after the edge vertices of their layer.
        std::size_t next = 0;
        auto next_interior = [&]() {
            while (next < count && m.vertex_grid_edge[next] != no_grid_edge) ++next;
            return next < count ? next++ : count;
        };
        for (std::size_t k = 0; k + 1 < d[2]; ++k)
            for (std::size_t j = 0; j + 1 < d[1]; ++j)
                for (std::size_t i = 0; i + 1 < d[0]; ++i) {
                    const cube::CubeTriangulation* t = triangulation(v, i, j, k);
                    if (!t || !t->uses_interior_vertex) continue;
                    const std::size_t id = next_interior();
                    if (id == count) throw RuntimeError("block mesh: interior vertex count mismatch");
                    for (int c = 0; c < 3; ++c)
                        m.positions[3 * id + c] =
                            static_cast<float>(double(first[c]) + double(m.positions[3 * id + c]));
                    part.vertex_major[id] = 2 * std::uint64_t(first[2] + k) + 1;
                    part.vertex_minor[id] = cube_key(first, i, j, k);
                }
        if (next_interior() != count) throw RuntimeError("block mesh: interior vertex count mismatch");
    }

    void key_triangles(const Volume& v, const Index3& first, BlockPart& part) const {
        const Index3& d = v.dims();
        const std::size_t count = part.mesh.triangle_count();
        part.triangle_cube.resize(count);
        std::size_t tri = 0;
        for (std::size_t k = 0; k + 1 < d[2]; ++k)
            for (std::size_t j = 0; j + 1 < d[1]; ++j)
                for (std::size_t i = 0; i + 1 < d[0]; ++i) {
                    const cube::CubeTriangulation* t = triangulation(v, i, j, k);
                    if (!t) continue;
                    if (tri + t->triangle_count > count)
                        throw RuntimeError("block mesh: triangle count mismatch");
                    std::fill_n(part.triangle_cube.begin() + std::ptrdiff_t(tri), t->triangle_count,
                                cube_key(first, i, j, k));
                    tri += t->triangle_count;
                }
        if (tri != count) throw RuntimeError("block mesh: triangle count mismatch");
    }

    const BlockSource& source_;
    ExtractOptions options_;
    std::size_t b_;
    Index3 n_;
};

Mesh merge_parts(std::vector<BlockPart>& parts) {
    std::vector<VertexEntry> vertices;
    std::vector<TriangleEntry> triangles;
    std::size_t vertex_total = 0, triangle_total = 0;
    for (const BlockPart& p : parts) {
        vertex_total += p.mesh.vertex_count();
        triangle_total += p.mesh.triangle_count();
    }
    vertices.reserve(vertex_total);
    triangles.reserve(triangle_total);
    for (std::uint32_t b = 0; b < parts.size(); ++b) {
        const BlockPart& p = parts[b];
        for (std::uint32_t v = 0; v < p.mesh.vertex_count(); ++v)
            vertices.push_back({p.vertex_major[v], p.vertex_minor[v], b, v});
        for (std::uint32_t t = 0; t < p.mesh.triangle_count(); ++t)
            triangles.push_back({p.triangle_cube[t], b, t});
    }
    std::sort(vertices.begin(), vertices.end(), [](const VertexEntry& x, const VertexEntry& y) {
        return std::tie(x.major, x.minor, x.block) < std::tie(y.major, y.minor, y.block);
    });
    std::sort(triangles.begin(), triangles.end(), [](const TriangleEntry& x, const TriangleEntry& y) {
        return std::tie(x.cube, x.local) < std::tie(y.cube, y.local);
    });

    // Global ids: copies of one grid edge share the id of the first (lowest block).
    std::vector<std::vector<std::uint32_t>> remap(parts.size());
    for (std::size_t b = 0; b < parts.size(); ++b) remap[b].resize(parts[b].mesh.vertex_count());
    Mesh mesh;
    std::size_t unique = 0;
    for (std::size_t n = 0; n < vertices.size(); ++n)
        unique += n == 0 || vertices[n].major != vertices[n - 1].major ||
                  vertices[n].minor != vertices[n - 1].minor;
    if (unique >= std::numeric_limits<std::uint32_t>::max())
        throw RuntimeError("mesh too large: more than 2^32 - 1 vertices");
    mesh.positions.resize(3 * unique);
    mesh.vertex_grid_edge.resize(unique);
    std::uint32_t id = 0;
    for (std::size_t n = 0; n < vertices.size(); ++n) {
        const VertexEntry& e = vertices[n];
        const bool copy = n > 0 && e.major == vertices[n - 1].major && e.minor == vertices[n - 1].minor;
        if (!copy) {
            id = static_cast<std::uint32_t>(n == 0 ? 0 : id + 1);
            const Mesh& src = parts[e.block].mesh;
            std::copy_n(&src.positions[3 * std::size_t(e.local)], 3, &mesh.positions[3 * std::size_t(id)]);
            mesh.vertex_grid_edge[id] = src.vertex_grid_edge[e.local];
        }
        remap[e.block][e.local] = id;
    }
    std::vector<VertexEntry>().swap(vertices);
    mesh.triangles.resize(3 * triangles.size());
    for (std::size_t n = 0; n < triangles.size(); ++n) {
        const TriangleEntry& e = triangles[n];
        const std::uint32_t* t = &parts[e.block].mesh.triangles[3 * std::size_t(e.local)];
        for (int c = 0; c < 3; ++c) mesh.triangles[3 * n + c] = remap[e.block][t[c]];
    }
    return mesh;
}

} // namespace

Mesh marching_cubes_blocks(const BlockSource& source, const ExtractOptions& options, std::size_t block_cubes,
                           BlockStats* stats) {
    if (options.compute_normals)
        throw InputError("block-wise extraction cannot compute normals from the field (--normals)");
    if (block_cubes < 1) throw RuntimeError("marching_cubes_blocks: block_cubes must be at least 1");
    if (!source.read_box) throw RuntimeError("marching_cubes_blocks: the source has no read_box");
    const Index3& n = source.dims;
    if (n[0] < 2 || n[1] < 2 || n[2] < 2) return {};
    Index3 nb{};
    std::size_t total = 1;
    for (int a = 0; a < 3; ++a) {
        nb[a] = (n[a] - 2) / block_cubes + 1;
        if (!detail::checked_mul(total, nb[a], total))
            throw RuntimeError("marching_cubes_blocks: too many blocks");
    }
    std::vector<Index3> blocks;
    if (source.candidate_blocks) {
        blocks = source.candidate_blocks(block_cubes, options.iso);
        for (const Index3& b : blocks)
            if (b[0] >= nb[0] || b[1] >= nb[1] || b[2] >= nb[2])
                throw RuntimeError("marching_cubes_blocks: candidate block outside the grid");
        std::sort(blocks.begin(), blocks.end(), [](const Index3& x, const Index3& y) {
            return std::tie(x[2], x[1], x[0]) < std::tie(y[2], y[1], y[0]);
        });
        blocks.erase(std::unique(blocks.begin(), blocks.end()), blocks.end());
    } else {
        blocks.reserve(total);
        for (std::size_t z = 0; z < nb[2]; ++z)
            for (std::size_t y = 0; y < nb[1]; ++y)
                for (std::size_t x = 0; x < nb[0]; ++x) blocks.push_back({x, y, z});
    }
    if (blocks.size() >= std::numeric_limits<std::uint32_t>::max())
        throw RuntimeError("marching_cubes_blocks: too many blocks");
    if (stats) {
        stats->blocks_total = total;
        stats->blocks_meshed = blocks.size();
    }

    const BlockMesher mesher(source, options, block_cubes);
    std::vector<BlockPart> parts(blocks.size());
    // Small chunks so that threads stay busy where the surface is unevenly spread over the blocks.
    const unsigned threads = detail::resolve_threads(options.threads);
    const std::size_t chunk = 4;
    const std::size_t chunks = (blocks.size() + chunk - 1) / chunk;
    detail::parallel_for(threads, threads, [&](std::size_t t0, std::size_t t1) {
        for (std::size_t t = t0; t < t1; ++t)
            for (std::size_t c = t; c < chunks; c += threads)
                for (std::size_t b = c * chunk; b < std::min(blocks.size(), (c + 1) * chunk); ++b)
                    parts[b] = mesher.run(blocks[b]);
    });
    return merge_parts(parts);
}

} // namespace warpcubes
