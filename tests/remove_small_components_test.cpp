// Dropping components (remove_small_components, PipelineOptions::components): the result against a
// plain breadth-first search over the triangles written here, on noise meshes of many pieces, and
// what the pipeline promises of the pieces it keeps.
#include <gtest/gtest.h>

#include <algorithm>
#include <cstdint>
#include <numeric>
#include <stdexcept>
#include <string>
#include <vector>

#include "test_volumes.hpp"
#include "warpcubes/extract.hpp"
#include "warpcubes/pipeline.hpp"
#include "warpcubes/quality.hpp"
#include "warpcubes/remove_small_components.hpp"

namespace warpcubes {
namespace {

using testing::float_volume;
using testing::white_noise;

constexpr std::uint32_t none = ~std::uint32_t{0};

// The components by breadth-first search from each unvisited triangle, through the triangles
// around each vertex; a component's number is the order in which the search met it.
struct Pieces {
    std::vector<std::uint32_t> of_triangle;
    std::vector<std::size_t> size;     // triangles per component
    std::vector<std::uint32_t> lowest; // lowest vertex per component
};

Pieces search(const Mesh& m) {
    const std::size_t nv = m.vertex_count(), nt = m.triangle_count();
    std::vector<std::vector<std::uint32_t>> around(nv);
    for (std::size_t t = 0; t < nt; ++t)
        for (int c = 0; c < 3; ++c) around[m.triangles[3 * t + std::size_t(c)]].push_back(std::uint32_t(t));
    Pieces p;
    p.of_triangle.assign(nt, none);
    for (std::size_t start = 0; start < nt; ++start) {
        if (p.of_triangle[start] != none) continue;
        const auto id = static_cast<std::uint32_t>(p.size.size());
        std::vector<std::uint32_t> queue{std::uint32_t(start)};
        p.of_triangle[start] = id;
        std::uint32_t lowest = none;
        for (std::size_t q = 0; q < queue.size(); ++q) {
            for (int c = 0; c < 3; ++c) {
                const std::uint32_t v = m.triangles[3 * std::size_t{queue[q]} + std::size_t(c)];
                lowest = std::min(lowest, v);
                for (std::uint32_t t : around[v])
                    if (p.of_triangle[t] == none) p.of_triangle[t] = id, queue.push_back(t);
            }
        }
        p.size.push_back(queue.size());
        p.lowest.push_back(lowest);
    }
    return p;
}

// What the filter must leave: the kept pieces' triangles in order, over the vertices they use in
// order.
Mesh expected_after(const Mesh& m, const ComponentFilter& f, ComponentCounts& counts) {
    const Pieces p = search(m);
    std::vector<bool> keep(p.size.size(), true);
    std::size_t largest = 0;
    for (std::size_t c = 1; c < p.size.size(); ++c)
        if (p.size[c] > p.size[largest] || (p.size[c] == p.size[largest] && p.lowest[c] < p.lowest[largest]))
            largest = c;
    counts = {};
    counts.components = p.size.size();
    counts.largest_triangles = p.size.empty() ? 0 : p.size[largest];
    for (std::size_t c = 0; c < p.size.size(); ++c) {
        keep[c] = p.size[c] >= f.min_triangles && (!f.largest_only || c == largest);
        counts.kept += keep[c];
    }
    std::vector<bool> used(m.vertex_count(), false);
    for (std::size_t t = 0; t < m.triangle_count(); ++t)
        if (keep[p.of_triangle[t]])
            for (int c = 0; c < 3; ++c) used[m.triangles[3 * t + std::size_t(c)]] = true;
    std::vector<std::uint32_t> renumber(m.vertex_count(), none);
    Mesh out;
    for (std::size_t v = 0; v < m.vertex_count(); ++v) {
        if (!used[v]) continue;
        renumber[v] = static_cast<std::uint32_t>(out.vertex_count());
        for (int c = 0; c < 3; ++c) out.positions.push_back(m.positions[3 * v + std::size_t(c)]);
        if (!m.normals.empty())
            for (int c = 0; c < 3; ++c) out.normals.push_back(m.normals[3 * v + std::size_t(c)]);
    }
    for (std::size_t t = 0; t < m.triangle_count(); ++t)
        if (keep[p.of_triangle[t]])
            for (int c = 0; c < 3; ++c)
                out.triangles.push_back(renumber[m.triangles[3 * t + std::size_t(c)]]);
    counts.triangles_removed = m.triangle_count() - out.triangle_count();
    counts.vertices_removed = m.vertex_count() - out.vertex_count();
    return out;
}

void expect_counts(const ComponentCounts& got, const ComponentCounts& want, const std::string& what) {
    EXPECT_EQ(got.components, want.components) << what;
    EXPECT_EQ(got.kept, want.kept) << what;
    EXPECT_EQ(got.largest_triangles, want.largest_triangles) << what;
    EXPECT_EQ(got.triangles_removed, want.triangles_removed) << what;
    EXPECT_EQ(got.vertices_removed, want.vertices_removed) << what;
}

Mesh noise_mesh(std::uint64_t seed, bool warp, bool normals) {
    const Volume v = white_noise(seed, {13, 11, 12});
    PipelineOptions o;
    o.extract.iso = 0.3; // noise at 0.3: many small pieces and a few larger ones
    o.extract.compute_normals = normals;
    o.extract.threads = 1;
    o.warp = warp;
    o.measure = false;
    return mesh_isosurface(v, o).mesh;
}

TEST(RemoveSmallComponents, LeavesWhatAPlainSearchLeavesOnNoise) {
    const ComponentFilter filters[] = {{true, 0}, {false, 2}, {false, 9}, {false, 60}, {true, 100000}};
    std::size_t pieces_seen = 0;
    for (std::uint64_t seed = 1; seed <= 24; ++seed) {
        const Mesh original = noise_mesh(seed, seed % 2 == 0, seed % 3 == 0);
        ASSERT_GT(original.triangle_count(), 0u);
        for (const ComponentFilter& f : filters) {
            const std::string what = "seed " + std::to_string(seed) + " largest " +
                                     std::to_string(f.largest_only) + " min " +
                                     std::to_string(f.min_triangles);
            ComponentCounts want;
            const Mesh expected = expected_after(original, f, want);
            Mesh m = original;
            const ComponentCounts got = remove_small_components(m, f, 2);
            expect_counts(got, want, what);
            EXPECT_EQ(m.positions, expected.positions) << what;
            EXPECT_EQ(m.triangles, expected.triangles) << what;
            EXPECT_EQ(m.normals, expected.normals) << what;
            pieces_seen += want.components;
        }
        // The filter must have had pieces to choose among.
    }
    EXPECT_GT(pieces_seen, 24u * 5u * 4u);
}

TEST(RemoveSmallComponents, GivesTheSameMeshForAnyThreadCount) {
    const Mesh original = noise_mesh(7, true, false);
    for (const ComponentFilter f : {ComponentFilter{true, 0}, ComponentFilter{false, 12}}) {
        Mesh one = original;
        const ComponentCounts c1 = remove_small_components(one, f, 1);
        for (unsigned threads : {2u, 3u, 5u}) {
            Mesh m = original;
            expect_counts(remove_small_components(m, f, threads), c1, std::to_string(threads) + " threads");
            EXPECT_EQ(m.positions, one.positions);
            EXPECT_EQ(m.triangles, one.triangles);
        }
    }
}

TEST(RemoveSmallComponents, KeepsTheFirstOfEquallyLargePieces) {
    // Two balls of the same shape, one at lower z: Marching Cubes numbers its vertices first.
    auto ball = [](double x, double y, double z, double cz) {
        return 3.2 - std::sqrt((x - 8) * (x - 8) + (y - 8) * (y - 8) + (z - cz) * (z - cz));
    };
    const Volume v = float_volume({17, 17, 30}, [&](double x, double y, double z) {
        return std::max(ball(x, y, z, 7.3), ball(x, y, z, 21.3));
    });
    PipelineOptions o;
    o.extract.iso = 0.0;
    o.measure = false;
    const Mesh both = mesh_isosurface(v, o).mesh;
    for (unsigned threads : {1u, 2u, 3u}) {
        Mesh m = both;
        const ComponentCounts c = remove_small_components(m, {true, 0}, threads);
        ASSERT_EQ(c.components, 2u);
        EXPECT_EQ(c.kept, 1u);
        EXPECT_EQ(c.triangles_removed * 2, both.triangle_count()) << "the two balls are alike";
        float highest = 0;
        for (std::size_t v = 0; v < m.vertex_count(); ++v)
            highest = std::max(highest, m.positions[3 * v + 2]);
        EXPECT_LT(highest, 14.0f) << threads << " threads: the ball at lower z is kept";
    }
}

TEST(RemoveSmallComponents, DropsUnusedVerticesAndCarriesGridEdges) {
    Mesh m;
    // Vertex 0 unused; triangles (1 2 3) and (4 5 6) (7 5 4): a piece of one and of two triangles.
    for (int v = 0; v < 8; ++v) {
        m.positions.insert(m.positions.end(), {float(v), float(v % 3), float(v % 2)});
        m.normals.insert(m.normals.end(), {0.0f, 0.0f, float(v)});
        m.vertex_grid_edge.push_back(std::uint64_t(100 + v));
    }
    m.triangles = {1, 2, 3, 4, 5, 6, 7, 5, 4};
    Mesh same = m;
    ComponentCounts c = remove_small_components(same, {false, 1}, 1);
    EXPECT_EQ(c.components, 2u);
    EXPECT_EQ(c.kept, 2u);
    EXPECT_EQ(same.positions, m.positions) << "an inactive filter leaves the mesh as it is";
    c = remove_small_components(m, {false, 2}, 3);
    EXPECT_EQ(c.kept, 1u);
    EXPECT_EQ(c.triangles_removed, 1u);
    EXPECT_EQ(c.vertices_removed, 4u) << "the one-triangle piece's three and the unused vertex";
    EXPECT_EQ(m.triangles, (MeshArray<std::uint32_t>{0, 1, 2, 3, 1, 0}));
    EXPECT_EQ(m.vertex_grid_edge, (MeshArray<std::uint64_t>{104, 105, 106, 107}));
    EXPECT_EQ(m.normals[2], 4.0f);
    EXPECT_EQ(m.positions.size(), 12u);
    Mesh empty;
    EXPECT_EQ(remove_small_components(empty, {true, 0}, 2).components, 0u);
    Mesh bad;
    bad.positions = {0, 0, 0, 1, 0, 0};
    bad.triangles = {0, 1, 2};
    EXPECT_THROW(remove_small_components(bad, {true, 0}, 1), std::invalid_argument);
}

TEST(RemoveSmallComponents, ThePipelineKeepsOnePieceClosedAndWithinTheBound) {
    for (std::uint64_t seed : {3u, 4u, 5u}) {
        Volume v = white_noise(seed, {16, 16, 16});
        testing::blur_7_point(v, 1);
        PipelineOptions o;
        o.extract.iso = 0.05;
        o.extract.threads = 2;
        o.close_border = true;
        const PipelineResult all = mesh_isosurface(v, o);
        ASSERT_GT(all.quality.components, 1u) << "seed " << seed;
        o.components.largest_only = true;
        const PipelineResult one = mesh_isosurface(v, o);
        EXPECT_EQ(one.components.components, all.quality.components) << "seed " << seed;
        EXPECT_EQ(one.quality.components, 1u);
        EXPECT_EQ(one.quality.triangles, one.components.largest_triangles);
        EXPECT_EQ(one.quality.triangles + one.components.triangles_removed, all.quality.triangles);
        EXPECT_EQ(one.quality.boundary_edges, 0u);
        EXPECT_EQ(one.quality.non_manifold_edges, 0u);
        EXPECT_EQ(one.quality.inconsistently_oriented_edges, 0u);
        EXPECT_LE(one.quality.B_max, 1.5);
        bool timed = false;
        for (const auto& [stage, s] : one.timings) timed |= stage == "components";
        EXPECT_TRUE(timed);
    }
}

} // namespace
} // namespace warpcubes
