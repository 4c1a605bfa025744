// find_self_intersections on hand-made pairs of triangles, on bad positions, and its independence
// of the thread count. Its agreement with CGAL's exact test on rough meshes is checked in
// tests/cgal/self_intersection_test.cpp.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>

#include "test_volumes.hpp"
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
