// find_self_intersections on hand-made pairs of triangles, on bad positions, and its independence
// of the thread count. Its agreement with CGAL's exact test on rough meshes is checked in
// tests/cgal/self_intersection_test.cpp.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>

#include "test_volumes.hpp"
#include "triangle_intersection.hpp"
#include "warpcubes/extract.hpp"
#include "warpcubes/self_intersection.hpp"
#include "warpcubes/warp.hpp"

using namespace warpcubes;
using namespace warpcubes::testing;

namespace {

// Two triangles: (0, 1, 2) and the three given ids, over the six positions given.
Mesh two_triangles(std::initializer_list<float> positions, std::array<std::uint32_t, 3> second = {3, 4, 5}) {
    Mesh m;
    m.positions = positions;
    m.triangles = {0, 1, 2, second[0], second[1], second[2]};
    return m;
}

std::uint64_t pairs(const Mesh& m) {
    return find_self_intersections(m, 1).pairs;
}

} // namespace

TEST(SelfIntersections, CrossingTouchingAndOverlappingPairsCount) {
    // Through each other.
    EXPECT_EQ(pairs(two_triangles({0, 0, 0, 2, 0, 0, 1, 2, 0, 1, 1, -1, 1, 1, 1, 1, 3, 0})), 1u);
    // A side of one touching the other at a point inside it.
    EXPECT_EQ(pairs(two_triangles({0, 0, 0, 2, 0, 0, 1, 2, 0, 1, 0.5f, 0, 1, 1, 1, 1, -1, 1})), 1u);
    // In one plane, overlapping.
    EXPECT_EQ(pairs(two_triangles({0, 0, 0, 2, 0, 0, 1, 2, 0, 1, 1, 0, 3, 1, 0, 2, 3, 0})), 1u);
    // One inside the other, in one plane.
    EXPECT_EQ(pairs(two_triangles({0, 0, 0, 4, 0, 0, 2, 4, 0, 1.5f, 1, 0, 2.5f, 1, 0, 2, 2, 0})), 1u);
    // Sharing an edge, folded flat onto each other.
    EXPECT_EQ(pairs(two_triangles({0, 0, 0, 2, 0, 0, 1, 2, 0, 0, 0, 0, 0, 0, 0, 1, 1, 0}, {1, 0, 5})), 1u);
    // Sharing a vertex, the other's opposite side through it.
    EXPECT_EQ(pairs(two_triangles({0, 0, 0, 2, 0, 0, 1, 2, 0, 0, 0, 0, 1, 1, -1, 1, 1, 1}, {0, 4, 5})), 1u);
}

TEST(SelfIntersections, ApartOrJoinedPairsDoNotCount) {
    // Parallel planes, one voxel apart.
    EXPECT_EQ(pairs(two_triangles({0, 0, 0, 2, 0, 0, 1, 2, 0, 1, 1, 1, 3, 1, 1, 2, 3, 1})), 0u);
    // In one plane, side by side, not touching.
    EXPECT_EQ(pairs(two_triangles({0, 0, 0, 2, 0, 0, 1, 2, 0, 3, 0, 0, 5, 0, 0, 4, 2, 0})), 0u);
    // Sharing an edge, on either side of it.
    EXPECT_EQ(pairs(two_triangles({0, 0, 0, 2, 0, 0, 1, 2, 0, 0, 0, 0, 0, 0, 0, 1, -2, 0.5f}, {1, 0, 5})),
              0u);
    // Sharing a vertex, meeting only there.
    EXPECT_EQ(pairs(two_triangles({0, 0, 0, 2, 0, 0, 1, 2, 0, 0, 0, 0, -2, 0, 0, -1, -2, 1}, {0, 4, 5})), 0u);
    // A triangle with no area is not tested.
    EXPECT_EQ(pairs(two_triangles({0, 0, 0, 2, 0, 0, 1, 2, 0, 1, 1, -1, 1, 1, 1, 1, 1, 0.5f})), 0u);
}

TEST(SelfIntersections, BadPositionsAndEmptyMeshesGiveNoPairsAndNoCrash) {
    EXPECT_EQ(pairs(Mesh{}), 0u);
    const float nan = std::numeric_limits<float>::quiet_NaN(), inf = std::numeric_limits<float>::infinity();
    EXPECT_EQ(pairs(two_triangles({nan, nan, nan, nan, nan, nan, nan, nan, nan, nan, nan, nan, nan, nan, nan,
                                   nan, nan, nan})),
              0u);
    const Mesh partly = two_triangles({0, 0, 0, 2, 0, 0, 1, 2, 0, nan, 1, -1, 1, inf, 1, 1, 3, -inf});
    EXPECT_LE(pairs(partly), 1u);
}

// The warped meshes of white noise: the pairs found (the count and the first listed) do not depend
// on the thread count, and the listed ones are the first in (first, second) order.
TEST(SelfIntersections, TheResultDoesNotDependOnTheThreadCount) {
    std::uint64_t total = 0;
    for (std::uint64_t seed = 1; seed <= 6; ++seed) {
        const Volume v = white_noise(seed, {14, 15, 16});
        ExtractOptions o;
        o.record_grid_edges = true;
        Mesh m = marching_cubes(v, o);
        warp_mesh(m, v.dims());
        // A copy moved by a third of a voxel at every fifth vertex makes crossings to find.
        for (std::size_t i = 0; i < m.positions.size(); i += 15) m.positions[i] += 0.33f;
        const SelfIntersections one = find_self_intersections(m, 1, 3),
                                two = find_self_intersections(m, 2, 3),
                                three = find_self_intersections(m, 3, 3);
        EXPECT_EQ(one.pairs, two.pairs);
        EXPECT_EQ(one.pairs, three.pairs);
        EXPECT_EQ(one.listed, two.listed);
        EXPECT_EQ(one.listed, three.listed);
        EXPECT_LE(one.listed.size(), 3u);
        for (std::size_t i = 1; i < one.listed.size(); ++i)
            EXPECT_TRUE(one.listed[i - 1].first < one.listed[i].first ||
                        (one.listed[i - 1].first == one.listed[i].first &&
                         one.listed[i - 1].second < one.listed[i].second));
        total += one.pairs;
    }
    EXPECT_GT(total, 0u);
}

// Pairs that share one vertex are mostly settled by a shortcut (where each plane cuts the other
// triangle, along the line the planes share); it must agree with the pairwise predicate. Random
// pairs around a shared vertex, half of them on a coarse lattice so that corners fall in each
// other's planes and on each other's sides.
TEST(SelfIntersections, PairsSharingOneVertexAgreeWithThePairwiseTest) {
    std::mt19937_64 rng(7);
    std::uniform_real_distribution<double> u(-1.0, 1.0);
    int meeting = 0, apart_pairs = 0;
    for (int i = 0; i < 40000; ++i) {
        const bool lattice = i % 2 == 1;
        auto coordinate = [&] {
            const double x = u(rng);
            return float(lattice ? std::round(x * 3) / 3 : x);
        };
        Mesh m;
        m.positions = {0, 0, 0};
        for (int k = 0; k < 12; ++k) m.positions.push_back(coordinate());
        m.triangles = {0, 1, 2, 0, 3, 4};
        detail::Point3 pa[3], pb[3];
        const std::uint32_t ia[3] = {0, 1, 2}, ib[3] = {0, 3, 4};
        for (int k = 0; k < 3; ++k)
            for (int a = 0; a < 3; ++a)
                pa[k][a] = m.positions[3 * ia[k] + a], pb[k][a] = m.positions[3 * ib[k] + a];
        // (find_self_intersections does not test a triangle with no area.)
        auto flat = [](const detail::Point3* p) {
            const double u0 = p[1][0] - p[0][0], u1 = p[1][1] - p[0][1], u2 = p[1][2] - p[0][2];
            const double v0 = p[2][0] - p[0][0], v1 = p[2][1] - p[0][1], v2 = p[2][2] - p[0][2];
            return u1 * v2 - u2 * v1 == 0 && u2 * v0 - u0 * v2 == 0 && u0 * v1 - u1 * v0 == 0;
        };
        if (flat(pa) || flat(pb)) continue;
        const bool expected = detail::triangles_meet(pa, ia, pb, ib);
        ASSERT_EQ(find_self_intersections(m, 1).pairs, expected ? 1u : 0u) << "pair " << i;
        (expected ? meeting : apart_pairs) += 1;
    }
    EXPECT_GT(meeting, 5000);
    EXPECT_GT(apart_pairs, 5000);
}
