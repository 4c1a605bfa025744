// Tests of measure_quality(), quality_to_json() and print_quality_summary() on hand-built meshes whose
// answers are derived here by formula.
#include "warpcubes/quality.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <limits>
#include <numbers>
#include <sstream>
#include <string>
#include <vector>

#include "warpcubes/error.hpp"
#include "warpcubes/mesh.hpp"

namespace {

using warpcubes::measure_quality;
using warpcubes::Mesh;
using warpcubes::QualityReport;

constexpr double pi = std::numbers::pi;
constexpr double deg = 180.0 / pi;
const double inf = std::numeric_limits<double>::infinity();

struct P {
    double x, y, z;
};

Mesh make_mesh(const std::vector<P>& points, const std::vector<std::uint32_t>& triangles) {
    Mesh mesh;
    for (const P& p : points) {
        mesh.positions.push_back(static_cast<float>(p.x));
        mesh.positions.push_back(static_cast<float>(p.y));
        mesh.positions.push_back(static_cast<float>(p.z));
    }
    mesh.triangles.assign(triangles.begin(), triangles.end());
    return mesh;
}

P position(const Mesh& mesh, std::uint32_t v) {
    return {mesh.positions[3 * v], mesh.positions[3 * v + 1], mesh.positions[3 * v + 2]};
}

/// Flips every triangle of a convex closed mesh whose normal points towards the mesh centroid.
void orient_outward(Mesh& mesh) {
    P c{0, 0, 0};
    std::size_t n = mesh.vertex_count();
    for (std::uint32_t v = 0; v < n; ++v) {
        P p = position(mesh, v);
        c.x += p.x / n, c.y += p.y / n, c.z += p.z / n;
    }
    for (std::size_t t = 0; t < mesh.triangle_count(); ++t) {
        std::uint32_t* tri = &mesh.triangles[3 * t];
        P a = position(mesh, tri[0]), b = position(mesh, tri[1]), d = position(mesh, tri[2]);
        P u{b.x - a.x, b.y - a.y, b.z - a.z}, w{d.x - a.x, d.y - a.y, d.z - a.z};
        P normal{u.y * w.z - u.z * w.y, u.z * w.x - u.x * w.z, u.x * w.y - u.y * w.x};
        P out{(a.x + b.x + d.x) / 3 - c.x, (a.y + b.y + d.y) / 3 - c.y, (a.z + b.z + d.z) / 3 - c.z};
        if (normal.x * out.x + normal.y * out.y + normal.z * out.z < 0) std::swap(tri[1], tri[2]);
    }
}

/// Appends `from` to `into`; vertex i of `from` becomes into's vertex shared[i] when shared[i] >= 0.
void append(Mesh& into, const Mesh& from, const std::vector<int>& shared = {}) {
    std::vector<std::uint32_t> index(from.vertex_count());
    for (std::uint32_t v = 0; v < from.vertex_count(); ++v) {
        if (v < shared.size() && shared[v] >= 0) {
            index[v] = static_cast<std::uint32_t>(shared[v]);
        } else {
            index[v] = static_cast<std::uint32_t>(into.vertex_count());
            for (int k = 0; k < 3; ++k) into.positions.push_back(from.positions[3 * v + k]);
        }
    }
    for (std::uint32_t v : from.triangles) into.triangles.push_back(index[v]);
}

Mesh tetrahedron(P shift = {0, 0, 0}, double scale = 1.0) {
    std::vector<P> corners = {{1, 1, 1}, {1, -1, -1}, {-1, 1, -1}, {-1, -1, 1}};
    for (P& p : corners) p = {shift.x + scale * p.x, shift.y + scale * p.y, shift.z + scale * p.z};
    Mesh mesh = make_mesh(corners, {0, 1, 2, 0, 1, 3, 0, 2, 3, 1, 2, 3});
    orient_outward(mesh);
    return mesh;
}

Mesh cube() {
    std::vector<P> corners;
    for (int v = 0; v < 8; ++v)
        corners.push_back({double(v & 1), double((v >> 1) & 1), double((v >> 2) & 1)});
    // Faces as quads (corner indices in cyclic order), each split along one diagonal.
    const std::uint32_t quads[6][4] = {{0, 1, 3, 2}, {4, 5, 7, 6}, {0, 1, 5, 4},
                                       {2, 3, 7, 6}, {0, 2, 6, 4}, {1, 3, 7, 5}};
    std::vector<std::uint32_t> triangles;
    for (const auto& q : quads) triangles.insert(triangles.end(), {q[0], q[1], q[2], q[0], q[2], q[3]});
    Mesh mesh = make_mesh(corners, triangles);
    orient_outward(mesh);
    return mesh;
}

/// A torus from an n x m parametric grid; `jitter` > 0 moves each vertex pseudo-randomly by up to
/// that much per coordinate.
Mesh torus(std::uint32_t n, std::uint32_t m, double jitter = 0.0) {
    const double R = 3.0, r = 1.0;
    std::vector<P> points;
    std::uint64_t state = 12345;
    auto random = [&] {
        state = state * 6364136223846793005ULL + 1442695040888963407ULL;
        return static_cast<double>(state >> 11) / 9007199254740992.0 * 2.0 - 1.0;
    };
    for (std::uint32_t j = 0; j < m; ++j) {
        for (std::uint32_t i = 0; i < n; ++i) {
            double theta = 2 * pi * i / n, phi = 2 * pi * j / m;
            P p{(R + r * std::cos(phi)) * std::cos(theta), (R + r * std::cos(phi)) * std::sin(theta),
                r * std::sin(phi)};
            if (jitter > 0) p = {p.x + jitter * random(), p.y + jitter * random(), p.z + jitter * random()};
            points.push_back(p);
        }
    }
    std::vector<std::uint32_t> triangles;
    for (std::uint32_t j = 0; j < m; ++j) {
        for (std::uint32_t i = 0; i < n; ++i) {
            std::uint32_t a = i + n * j, b = (i + 1) % n + n * j, c = (i + 1) % n + n * ((j + 1) % m),
                          d = i + n * ((j + 1) % m);
            triangles.insert(triangles.end(), {a, b, c, a, c, d});
        }
    }
    return make_mesh(points, triangles);
}

/// Angles (radians) of a triangle by the law of cosines, smallest first.
std::array<double, 3> angles_by_cosines(const Mesh& mesh, std::size_t t) {
    const std::uint32_t* tri = &mesh.triangles[3 * t];
    P p[3] = {position(mesh, tri[0]), position(mesh, tri[1]), position(mesh, tri[2])};
    auto dist = [](P a, P b) { return std::hypot(a.x - b.x, a.y - b.y, a.z - b.z); };
    double a = dist(p[1], p[2]), b = dist(p[0], p[2]), c = dist(p[0], p[1]);
    std::array<double, 3> angle = {std::acos((b * b + c * c - a * a) / (2 * b * c)),
                                   std::acos((a * a + c * c - b * b) / (2 * a * c)),
                                   std::acos((a * a + b * b - c * c) / (2 * a * b))};
    std::sort(angle.begin(), angle.end());
    return angle;
}

std::uint64_t sum(const auto& histogram) {
    std::uint64_t s = 0;
    for (auto x : histogram) s += x;
    return s;
}

TEST(Quality, RegularTetrahedron) {
    Mesh mesh = tetrahedron();
    QualityReport q = measure_quality(mesh);
    EXPECT_EQ(q.vertices, 4u);
    EXPECT_EQ(q.unreferenced_vertices, 0u);
    EXPECT_EQ(q.triangles, 4u);
    EXPECT_EQ(q.edges, 6u);
    EXPECT_NEAR(q.min_angle_deg, 60.0, 1e-12);
    EXPECT_NEAR(q.max_angle_deg, 60.0, 1e-12);
    EXPECT_NEAR(q.mean_min_angle_deg, 60.0, 1e-12);
    EXPECT_NEAR(q.B_max, 1.0 / std::sqrt(3.0), 1e-14);
    EXPECT_NEAR(q.B_mean, 1.0 / std::sqrt(3.0), 1e-14);
    EXPECT_NEAR(q.B_p50, 1.0 / std::sqrt(3.0), 1e-14);
    EXPECT_NEAR(q.B_p999, 1.0 / std::sqrt(3.0), 1e-14);
    EXPECT_NEAR(q.shortest_edge, 2 * std::sqrt(2.0), 1e-14);
    EXPECT_NEAR(q.longest_edge, 2 * std::sqrt(2.0), 1e-14);
    // Height of an equilateral triangle of side s is s sqrt(3) / 2.
    EXPECT_NEAR(q.min_altitude, 2 * std::sqrt(2.0) * std::sqrt(3.0) / 2, 1e-14);
    EXPECT_EQ(q.min_angle_below_10, 0u);
    EXPECT_EQ(q.min_angle_below_19_47, 0u);
    EXPECT_EQ(q.min_angle_below_30, 0u);
    EXPECT_EQ(q.zero_area, 0u);
    EXPECT_EQ(q.B_over_1_5, 0u);
    EXPECT_EQ(q.min_angle_histogram[9], 4u);
    EXPECT_EQ(q.B_histogram[0], 4u);
    EXPECT_EQ(q.boundary_edges, 0u);
    EXPECT_EQ(q.non_manifold_edges, 0u);
    EXPECT_EQ(q.non_manifold_vertices, 0u);
    EXPECT_EQ(q.inconsistently_oriented_edges, 0u);
    EXPECT_EQ(q.degenerate_index_triangles, 0u);
    EXPECT_EQ(q.euler_characteristic, 2);
    EXPECT_EQ(q.components, 1u);
    EXPECT_TRUE(q.closed);
    EXPECT_TRUE(q.oriented);
    EXPECT_TRUE(q.manifold);
    EXPECT_EQ(q.genus, 0);
}

TEST(Quality, EquilateralTriangle) {
    // Edges all sqrt(2), exactly equal in float.
    QualityReport q = measure_quality(make_mesh({{1, 0, 0}, {0, 1, 0}, {0, 0, 1}}, {0, 1, 2}));
    EXPECT_NEAR(q.min_angle_deg, 60.0, 1e-12);
    EXPECT_NEAR(q.max_angle_deg, 60.0, 1e-12);
    EXPECT_NEAR(q.B_max, 1.0 / std::sqrt(3.0), 1e-14);
    EXPECT_EQ(q.worst_triangle, 0);
    EXPECT_NEAR(q.worst_centroid[0], 1.0 / 3, 1e-7);
    EXPECT_NEAR(q.worst_centroid[1], 1.0 / 3, 1e-7);
    EXPECT_NEAR(q.worst_centroid[2], 1.0 / 3, 1e-7);
    EXPECT_EQ(q.edges, 3u);
    EXPECT_EQ(q.boundary_edges, 3u);
    EXPECT_EQ(q.euler_characteristic, 1);
    EXPECT_FALSE(q.closed);
    EXPECT_TRUE(q.manifold);
    EXPECT_TRUE(q.oriented);
    EXPECT_EQ(q.genus, -1);
}

TEST(Quality, RightIsoscelesTriangle) {
    QualityReport q = measure_quality(make_mesh({{0, 0, 0}, {1, 0, 0}, {0, 1, 0}}, {0, 1, 2}));
    // R = hypotenuse / 2 = sqrt(2) / 2, shortest edge 1.
    EXPECT_NEAR(q.B_max, std::sqrt(2.0) / 2, 1e-15);
    EXPECT_NEAR(q.min_angle_deg, 45.0, 1e-12);
    EXPECT_NEAR(q.max_angle_deg, 90.0, 1e-12);
    EXPECT_NEAR(q.min_altitude, std::sqrt(2.0) / 2, 1e-15);
    EXPECT_NEAR(q.shortest_edge, 1.0, 1e-15);
    EXPECT_NEAR(q.longest_edge, std::sqrt(2.0), 1e-15);
    EXPECT_EQ(q.min_angle_histogram[7], 1u);
    EXPECT_EQ(q.B_histogram[0], 1u);
}

TEST(Quality, ThirtySixtyNinetyTriangle) {
    const double s = static_cast<float>(std::sqrt(3.0)); // the long leg, as stored
    QualityReport q = measure_quality(make_mesh({{0, 0, 0}, {s, 0, 0}, {0, 1, 0}}, {0, 1, 2}));
    const double hypotenuse = std::sqrt(s * s + 1);
    EXPECT_NEAR(q.B_max, hypotenuse / 2 / 1.0, 1e-14);
    EXPECT_NEAR(q.B_max, 1.0, 1e-7);
    EXPECT_NEAR(q.min_angle_deg, std::atan(1 / s) * deg, 1e-12);
    EXPECT_NEAR(q.max_angle_deg, 90.0, 1e-12);
    EXPECT_NEAR(q.min_angle_deg + q.max_angle_deg + std::atan(s) * deg, 180.0, 1e-12);
}

TEST(Quality, Needle) {
    const double eps = static_cast<float>(1e-3);
    QualityReport q = measure_quality(make_mesh({{0, 0, 0}, {1, 0, 0}, {1, eps, 0}}, {0, 1, 2}));
    EXPECT_NEAR(q.min_angle_deg, std::atan(eps) * deg, 1e-12);
    EXPECT_NEAR(q.max_angle_deg, 90.0, 1e-12);
    // Right angle at (1, 0, 0): R = sqrt(1 + eps^2) / 2, l = eps.
    EXPECT_NEAR(q.B_max, std::sqrt(1 + eps * eps) / (2 * eps), 1e-10);
    EXPECT_NEAR(q.B_max, 1 / (2 * std::sin(std::atan(eps))), 1e-10);
    EXPECT_NEAR(q.min_altitude, eps / std::sqrt(1 + eps * eps), 1e-15);
    EXPECT_NEAR(q.shortest_edge, eps, 1e-15);
    EXPECT_EQ(q.min_angle_below_10, 1u);
    EXPECT_EQ(q.min_angle_below_19_47, 1u);
    EXPECT_EQ(q.min_angle_below_30, 1u);
    EXPECT_EQ(q.B_over_1_5, 1u);
    EXPECT_EQ(q.zero_area, 0u);
    EXPECT_EQ(q.min_angle_histogram[0], 1u);
    EXPECT_EQ(q.B_histogram[4], 1u);
}

TEST(Quality, BadAngleCountsFollowTheirThresholds) {
    // Isoceles triangles with apex angle 2 atan(w) at the origin and base angles near 90 degrees; their
    // smallest angle is the apex angle. Apex angles: 8, 15, 25 and 40 degrees.
    std::vector<P> points;
    std::vector<std::uint32_t> triangles;
    const double apex[4] = {8, 15, 25, 40};
    for (std::uint32_t i = 0; i < 4; ++i) {
        double w = std::tan(apex[i] / 2 / deg);
        double z = 10.0 * i;
        points.insert(points.end(), {{0, 0, z}, {1, -w, z}, {1, w, z}});
        triangles.insert(triangles.end(), {3 * i, 3 * i + 1, 3 * i + 2});
    }
    QualityReport q = measure_quality(make_mesh(points, triangles));
    EXPECT_EQ(q.min_angle_below_10, 1u);
    EXPECT_EQ(q.min_angle_below_19_47, 2u);
    EXPECT_EQ(q.B_over_1_5, 2u);
    EXPECT_EQ(q.min_angle_below_30, 3u);
    EXPECT_NEAR(q.min_angle_deg, 8.0, 1e-5);
    EXPECT_NEAR(q.B_max, 1 / (2 * std::sin(8.0 / deg)), 1e-4);
    EXPECT_EQ(q.worst_triangle, 0);
    // Buckets of 6 degrees: 8 -> 1, 15 -> 2, 25 -> 4, 40 -> 6.
    EXPECT_EQ(q.min_angle_histogram[1], 1u);
    EXPECT_EQ(q.min_angle_histogram[2], 1u);
    EXPECT_EQ(q.min_angle_histogram[4], 1u);
    EXPECT_EQ(q.min_angle_histogram[6], 1u);
    // B = 1 / (2 sin apex): 3.59 -> (2, 5], 1.93 -> (1.5, 2], 1.18 -> [1, 1.5], 0.78 -> [0, 1).
    EXPECT_EQ(q.B_histogram[0], 1u);
    EXPECT_EQ(q.B_histogram[1], 1u);
    EXPECT_EQ(q.B_histogram[2], 1u);
    EXPECT_EQ(q.B_histogram[3], 1u);
    EXPECT_EQ(q.B_histogram[4], 0u);
    EXPECT_EQ(q.components, 4u);
}

TEST(Quality, ZeroAreaTriangles) {
    // Triangle 0 is collinear, triangle 1 repeats a vertex index, triangle 2 is fine.
    Mesh mesh = make_mesh({{0, 0, 0}, {1, 0, 0}, {3, 0, 0}, {0, 1, 0}}, {0, 1, 2, 0, 0, 1, 0, 1, 3});
    QualityReport q = measure_quality(mesh);
    EXPECT_EQ(q.zero_area, 2u);
    EXPECT_EQ(q.degenerate_index_triangles, 1u);
    EXPECT_EQ(q.B_max, inf);
    EXPECT_EQ(q.worst_triangle, 0);
    EXPECT_NEAR(q.worst_centroid[0], 4.0 / 3, 1e-15);
    EXPECT_EQ(q.min_angle_deg, 0.0);
    EXPECT_EQ(q.max_angle_deg, 180.0);
    EXPECT_NEAR(q.mean_min_angle_deg, 45.0 / 3, 1e-12);
    EXPECT_NEAR(q.B_mean, std::sqrt(2.0) / 2, 1e-15); // finite ones only
    EXPECT_EQ(q.B_p50, inf);                          // rank ceil(1.5) = 2 of {0.707, inf, inf}
    EXPECT_EQ(q.min_altitude, 0.0);
    EXPECT_EQ(q.shortest_edge, 0.0);
    EXPECT_EQ(q.min_angle_below_10, 2u);
    EXPECT_EQ(q.B_over_1_5, 2u);
    EXPECT_EQ(q.min_angle_histogram[0], 2u);
    EXPECT_EQ(q.B_histogram[4], 2u);
    // Topology sees triangles 0 and 2 only: edges 01, 12, 02, 13, 03; 01 shared.
    EXPECT_EQ(q.vertices, 4u);
    EXPECT_EQ(q.edges, 5u);
    EXPECT_EQ(q.boundary_edges, 4u);
    EXPECT_EQ(q.euler_characteristic, 4 - 5 + 2);
    EXPECT_EQ(q.inconsistently_oriented_edges, 1u); // both run 0 -> 1
}

TEST(Quality, ZeroAreaThresholdIsRelative) {
    // Area = h / 2 with longest edge 1: zero-area iff h / 2 <= 1e-12.
    QualityReport flat = measure_quality(make_mesh({{0, 0, 0}, {1, 0, 0}, {0.5, 1e-13, 0}}, {0, 1, 2}));
    EXPECT_EQ(flat.zero_area, 1u);
    EXPECT_EQ(flat.B_max, inf);
    QualityReport thin = measure_quality(make_mesh({{0, 0, 0}, {1, 0, 0}, {0.5, 1e-11, 0}}, {0, 1, 2}));
    EXPECT_EQ(thin.zero_area, 0u);
    const double h = static_cast<float>(1e-11);
    // Sides sqrt(0.25 + h^2) (the shortest, l) twice and 1, A = h / 2: R = side^2 / (4A) = side^2 / (2h).
    const double side = std::sqrt(0.25 + h * h);
    EXPECT_NEAR(thin.B_max / ((side * side * 1.0 / (4 * 0.5 * h)) / side), 1.0, 1e-6);
    EXPECT_NEAR(thin.max_angle_deg, 180.0 - 2 * std::atan(2 * h) * deg, 1e-9);
}

TEST(Quality, OpenSquare) {
    QualityReport q =
        measure_quality(make_mesh({{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {0, 1, 0}}, {0, 1, 2, 0, 2, 3}));
    EXPECT_EQ(q.vertices, 4u);
    EXPECT_EQ(q.edges, 5u);
    EXPECT_EQ(q.boundary_edges, 4u);
    EXPECT_EQ(q.euler_characteristic, 1);
    EXPECT_EQ(q.components, 1u);
    EXPECT_FALSE(q.closed);
    EXPECT_TRUE(q.oriented);
    EXPECT_TRUE(q.manifold);
    EXPECT_EQ(q.genus, -1);
}

TEST(Quality, CubeSurface) {
    QualityReport q = measure_quality(cube());
    EXPECT_EQ(q.vertices, 8u);
    EXPECT_EQ(q.triangles, 12u);
    EXPECT_EQ(q.edges, 18u);
    EXPECT_EQ(q.euler_characteristic, 2);
    EXPECT_TRUE(q.closed);
    EXPECT_TRUE(q.oriented);
    EXPECT_TRUE(q.manifold);
    EXPECT_EQ(q.genus, 0);
    EXPECT_NEAR(q.B_max, std::sqrt(2.0) / 2, 1e-15);
    EXPECT_NEAR(q.min_angle_deg, 45.0, 1e-12);
    EXPECT_NEAR(q.max_angle_deg, 90.0, 1e-12);
}

TEST(Quality, Torus) {
    const std::uint32_t n = 24, m = 12;
    Mesh mesh = torus(n, m);
    QualityReport q = measure_quality(mesh);
    EXPECT_EQ(q.vertices, n * m);
    EXPECT_EQ(q.triangles, 2u * n * m);
    EXPECT_EQ(q.edges, 3u * n * m);
    EXPECT_EQ(q.euler_characteristic, 0);
    EXPECT_EQ(q.components, 1u);
    EXPECT_TRUE(q.closed);
    EXPECT_TRUE(q.oriented);
    EXPECT_TRUE(q.manifold);
    EXPECT_EQ(q.genus, 1);
}

TEST(Quality, TwoDisjointTetrahedra) {
    Mesh mesh = tetrahedron();
    append(mesh, tetrahedron({10, 0, 0}, 0.5));
    QualityReport q = measure_quality(mesh);
    EXPECT_EQ(q.components, 2u);
    EXPECT_EQ(q.euler_characteristic, 4);
    EXPECT_EQ(q.genus, 0);
    EXPECT_NEAR(q.shortest_edge, std::sqrt(2.0), 1e-14);
    EXPECT_NEAR(q.longest_edge, 2 * std::sqrt(2.0), 1e-14);
}

TEST(Quality, FlippedTriangle) {
    Mesh mesh = tetrahedron();
    std::swap(mesh.triangles[1], mesh.triangles[2]);
    QualityReport q = measure_quality(mesh);
    EXPECT_EQ(q.inconsistently_oriented_edges, 3u);
    EXPECT_FALSE(q.oriented);
    EXPECT_TRUE(q.closed);
    EXPECT_TRUE(q.manifold);
    EXPECT_EQ(q.genus, -1);
    EXPECT_EQ(q.euler_characteristic, 2);
}

TEST(Quality, ThreeTrianglesOnOneEdge) {
    Mesh mesh =
        make_mesh({{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {0, -1, 0}, {0, 0, 1}}, {0, 1, 2, 1, 0, 3, 0, 1, 4});
    QualityReport q = measure_quality(mesh);
    EXPECT_EQ(q.non_manifold_edges, 1u);
    EXPECT_EQ(q.edges, 7u);
    EXPECT_EQ(q.boundary_edges, 6u);
    EXPECT_EQ(q.non_manifold_vertices, 0u); // all three triangles share the edge: one fan
    EXPECT_FALSE(q.manifold);
    EXPECT_FALSE(q.closed);
    EXPECT_EQ(q.euler_characteristic, 5 - 7 + 3);
    EXPECT_EQ(q.genus, -1);
}

TEST(Quality, TetrahedraSharingOneVertex) {
    Mesh mesh = tetrahedron();
    // A second tetrahedron whose corner 0 sits on the first one's corner 0, at (1, 1, 1).
    append(mesh, tetrahedron({2, 2, 2}, -1.0), {0, -1, -1, -1});
    ASSERT_EQ(mesh.vertex_count(), 7u);
    QualityReport q = measure_quality(mesh);
    EXPECT_EQ(q.non_manifold_vertices, 1u);
    EXPECT_EQ(q.non_manifold_edges, 0u);
    EXPECT_EQ(q.boundary_edges, 0u);
    EXPECT_EQ(q.inconsistently_oriented_edges, 0u);
    EXPECT_FALSE(q.manifold);
    EXPECT_TRUE(q.closed);
    EXPECT_EQ(q.components, 1u);
    EXPECT_EQ(q.euler_characteristic, 7 - 12 + 8);
    EXPECT_EQ(q.genus, -1);
}

TEST(Quality, BowtieVertex) {
    // Two triangles touching at vertex 0 only.
    Mesh mesh = make_mesh({{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {-1, 0, 0}, {-1, -1, 0}}, {0, 1, 2, 0, 3, 4});
    QualityReport q = measure_quality(mesh);
    EXPECT_EQ(q.non_manifold_vertices, 1u);
    EXPECT_EQ(q.components, 1u);
    EXPECT_EQ(q.boundary_edges, 6u);
}

TEST(Quality, UnreferencedVertex) {
    Mesh mesh = tetrahedron();
    for (float x : {5.0f, 5.0f, 5.0f}) mesh.positions.push_back(x);
    QualityReport q = measure_quality(mesh);
    EXPECT_EQ(q.vertices, 4u);
    EXPECT_EQ(q.unreferenced_vertices, 1u);
    EXPECT_EQ(q.euler_characteristic, 2);
    EXPECT_EQ(q.components, 1u);
}

TEST(Quality, PercentilesOfAList) {
    using warpcubes::nearest_rank_percentile;
    std::vector<double> ten;
    for (int i = 10; i >= 1; --i) ten.push_back(i);
    EXPECT_EQ(nearest_rank_percentile(ten, 50), 5.0);  // rank 5
    EXPECT_EQ(nearest_rank_percentile(ten, 90), 9.0);  // rank 9
    EXPECT_EQ(nearest_rank_percentile(ten, 99), 10.0); // rank ceil(9.9) = 10
    EXPECT_EQ(nearest_rank_percentile(ten, 99.9), 10.0);
    EXPECT_EQ(nearest_rank_percentile(ten, 0), 1.0); // rank at least 1
    EXPECT_EQ(nearest_rank_percentile(ten, 100), 10.0);
    EXPECT_EQ(nearest_rank_percentile(ten, 35), 4.0); // rank ceil(3.5) = 4
    std::vector<double> thousand;
    for (int i = 1; i <= 1000; ++i) thousand.push_back((i * 389) % 1000 + 1); // 1..1000, shuffled
    EXPECT_EQ(nearest_rank_percentile(thousand, 99.9), 999.0);                // rank exactly 999
    EXPECT_EQ(nearest_rank_percentile(thousand, 99), 990.0);
    EXPECT_EQ(nearest_rank_percentile(thousand, 50), 500.0);
    EXPECT_EQ(nearest_rank_percentile({}, 50), 0.0);
    EXPECT_EQ(nearest_rank_percentile({7.0}, 99.9), 7.0);
}

TEST(Quality, PercentilesOfAMesh) {
    // Three equilateral triangles, one right isosceles, one zero-area: B sorted is
    // {1/sqrt(3) x3, sqrt(2)/2, inf}.
    std::vector<P> points;
    std::vector<std::uint32_t> triangles;
    auto add = [&](P a, P b, P c) {
        auto v = static_cast<std::uint32_t>(points.size());
        points.insert(points.end(), {a, b, c});
        triangles.insert(triangles.end(), {v, v + 1, v + 2});
    };
    add({0, 0, 0}, {2, 0, 0}, {4, 0, 0});
    add({1, 0, 0}, {0, 1, 0}, {0, 0, 1});
    add({0, 0, 0}, {1, 0, 0}, {0, 1, 0});
    add({3, 0, 0}, {2, 1, 0}, {2, 0, 1});
    add({5, 0, 0}, {4, 1, 0}, {4, 0, 1});
    QualityReport q = measure_quality(make_mesh(points, triangles));
    const double e = 1 / std::sqrt(3.0), r = std::sqrt(2.0) / 2;
    EXPECT_NEAR(q.B_p50, e, 1e-14); // rank 3
    EXPECT_EQ(q.B_p90, inf);        // rank ceil(4.5) = 5
    EXPECT_EQ(q.B_p99, inf);
    EXPECT_EQ(q.B_p999, inf);
    EXPECT_NEAR(q.B_mean, (3 * e + r) / 4, 1e-14);
    EXPECT_EQ(q.worst_triangle, 0);
    EXPECT_EQ(q.min_angle_histogram[9], 3u);
    EXPECT_EQ(q.min_angle_histogram[7], 1u);
    EXPECT_EQ(q.min_angle_histogram[0], 1u);
    EXPECT_EQ(q.B_histogram[0], 4u);
    EXPECT_EQ(q.B_histogram[4], 1u);
    EXPECT_NEAR(q.mean_min_angle_deg, (3 * 60.0 + 45.0 + 0.0) / 5, 1e-12);
}

TEST(Quality, JitteredTorusAgainstLawOfCosines) {
    Mesh mesh = torus(60, 40, 0.08);
    QualityReport q = measure_quality(mesh);
    double min_angle = inf, max_angle = 0, B_max = 0;
    std::uint64_t below_10 = 0, below_asin_third = 0, below_30 = 0;
    for (std::size_t t = 0; t < mesh.triangle_count(); ++t) {
        std::array<double, 3> a = angles_by_cosines(mesh, t);
        min_angle = std::min(min_angle, a[0] * deg);
        max_angle = std::max(max_angle, a[2] * deg);
        B_max = std::max(B_max, 1 / (2 * std::sin(a[0])));
        below_10 += a[0] * deg < 10;
        below_asin_third += a[0] < std::asin(1.0 / 3);
        below_30 += a[0] * deg < 30;
    }
    EXPECT_NEAR(q.min_angle_deg, min_angle, 1e-9);
    EXPECT_NEAR(q.max_angle_deg, max_angle, 1e-9);
    EXPECT_NEAR(q.B_max / B_max, 1.0, 1e-9);
    EXPECT_EQ(q.min_angle_below_10, below_10);
    EXPECT_EQ(q.min_angle_below_19_47, below_asin_third);
    EXPECT_EQ(q.B_over_1_5, below_asin_third);
    EXPECT_EQ(q.min_angle_below_30, below_30);
    EXPECT_GT(below_asin_third, 0u);
    EXPECT_EQ(sum(q.min_angle_histogram), q.triangles);
    EXPECT_EQ(sum(q.B_histogram), q.triangles);
    EXPECT_EQ(q.genus, 1);
}

// Above a million triangles the percentiles are picked from buckets of B's bit pattern, counted per
// thread. Every thread count must agree exactly, and with B by the law of cosines. The plain torus
// repeats a few B values many times (a bucket too full to gather: the selection in the whole array).
TEST(Quality, PercentilesOfALargeMeshAreTheSameForEveryThreadCount) {
    for (double jitter : {0.08, 0.0}) {
        const Mesh mesh = torus(1100, 500, jitter); // 1.1 M triangles
        const QualityReport one = measure_quality(mesh, 1);
        std::vector<double> B;
        for (std::size_t t = 0; t < mesh.triangle_count(); ++t)
            B.push_back(1 / (2 * std::sin(angles_by_cosines(mesh, t)[0])));
        const double p50 = warpcubes::nearest_rank_percentile(B, 50);
        const double p999 = warpcubes::nearest_rank_percentile(B, 99.9);
        EXPECT_NEAR(one.B_p50 / p50, 1.0, 1e-9) << jitter;
        EXPECT_NEAR(one.B_p999 / p999, 1.0, 1e-9) << jitter;
        for (unsigned threads : {2u, 3u}) {
            const QualityReport q = measure_quality(mesh, threads);
            EXPECT_EQ(q.B_p50, one.B_p50) << jitter << " " << threads;
            EXPECT_EQ(q.B_p90, one.B_p90) << jitter << " " << threads;
            EXPECT_EQ(q.B_p99, one.B_p99) << jitter << " " << threads;
            EXPECT_EQ(q.B_p999, one.B_p999) << jitter << " " << threads;
        }
        if (jitter > 0) {
            EXPECT_LT(one.B_p50, one.B_p999); // the values are spread
        }
    }
}

TEST(Quality, ThreadCountIndependence) {
    Mesh mesh = torus(400, 300, 0.01); // 240000 triangles, many chunks
    // Add some damage so every counter is exercised: a flipped triangle, a repeated index, a fin.
    std::swap(mesh.triangles[3 * 1000 + 1], mesh.triangles[3 * 1000 + 2]);
    mesh.triangles[3 * 5000 + 1] = mesh.triangles[3 * 5000];
    mesh.triangles.insert(mesh.triangles.end(), {0, 1, 777});
    QualityReport one = measure_quality(mesh, 1);
    EXPECT_EQ(one.degenerate_index_triangles, 1u);
    EXPECT_GT(one.inconsistently_oriented_edges, 0u);
    EXPECT_EQ(one.non_manifold_edges, 1u);
    const std::string expected = warpcubes::quality_to_json(one);
    for (unsigned threads : {2u, 4u, 7u, 0u}) {
        QualityReport other = measure_quality(mesh, threads);
        EXPECT_EQ(warpcubes::quality_to_json(other), expected) << threads << " threads";
        EXPECT_EQ(other.mean_min_angle_deg, one.mean_min_angle_deg);
        EXPECT_EQ(other.B_mean, one.B_mean);
        EXPECT_EQ(other.worst_triangle, one.worst_triangle);
    }
}

// A mesh numbered layer by layer (as Marching Cubes numbers it) has its vertices' triangle lists
// gathered per chunk of vertices; one numbered at random has them made for the whole mesh first.
// Both must give the same report, damage included, for every thread count.
TEST(Quality, TheSameReportWhateverTheVertexNumbering) {
    Mesh ordered = torus(800, 500, 0.01); // 400000 vertices, 800000 triangles
    std::swap(ordered.triangles[3 * 1000 + 1], ordered.triangles[3 * 1000 + 2]);
    ordered.triangles[3 * 5000 + 1] = ordered.triangles[3 * 5000];
    ordered.triangles.insert(ordered.triangles.end(), {0, 1, 777});
    // Two more components: a tetrahedron's worth of triangles at the end, and an unreferenced vertex.
    const auto n = static_cast<std::uint32_t>(ordered.vertex_count());
    for (float x : {5.f, 0.f, 0.f, 6.f, 0.f, 0.f, 5.f, 1.f, 0.f, 5.f, 0.f, 1.f, 9.f, 9.f, 9.f})
        ordered.positions.push_back(x);
    ordered.triangles.insert(ordered.triangles.end(), {n, n + 2, n + 1, n, n + 1, n + 3, n, n + 3, n + 2});
    // The same mesh with its vertices renumbered at random (positions moved with them).
    const std::size_t nv = ordered.vertex_count();
    std::vector<std::uint32_t> new_index(nv);
    for (std::uint32_t v = 0; v < nv; ++v) new_index[v] = v;
    std::uint64_t state = 12345;
    for (std::size_t i = nv - 1; i > 0; --i) {
        state = state * 6364136223846793005ull + 1442695040888963407ull;
        std::swap(new_index[i], new_index[(state >> 33) % (i + 1)]);
    }
    Mesh shuffled = ordered;
    for (std::uint32_t v = 0; v < nv; ++v)
        for (int k = 0; k < 3; ++k) shuffled.positions[3 * new_index[v] + k] = ordered.positions[3 * v + k];
    for (std::uint32_t& v : shuffled.triangles) v = new_index[v];
    const QualityReport one = measure_quality(ordered, 1);
    EXPECT_EQ(one.components, 2u);
    EXPECT_EQ(one.unreferenced_vertices, 1u);
    EXPECT_EQ(one.non_manifold_edges, 1u);
    EXPECT_EQ(one.boundary_edges, 8u); // 3 round the repeated index, 2 of the fin, 3 of the open tetrahedron
    EXPECT_GT(one.inconsistently_oriented_edges, 0u);
    const std::string expected = warpcubes::quality_to_json(one);
    for (unsigned threads : {1u, 2u, 3u}) {
        EXPECT_EQ(warpcubes::quality_to_json(measure_quality(ordered, threads)), expected) << threads;
        EXPECT_EQ(warpcubes::quality_to_json(measure_quality(shuffled, threads)), expected) << threads;
    }
}

TEST(Quality, InvalidInput) {
    Mesh mesh = tetrahedron();
    mesh.triangles[5] = 4;
    EXPECT_THROW(measure_quality(mesh), warpcubes::InputError);
    mesh = tetrahedron();
    mesh.triangles.push_back(0);
    EXPECT_THROW(measure_quality(mesh), warpcubes::InputError);
}

TEST(Quality, EmptyMesh) {
    QualityReport q = measure_quality(Mesh{});
    EXPECT_EQ(q.triangles, 0u);
    EXPECT_EQ(q.vertices, 0u);
    EXPECT_EQ(q.worst_triangle, -1);
    EXPECT_EQ(q.B_max, 0.0);
    EXPECT_EQ(q.components, 0u);
}

TEST(Quality, Json) {
    Mesh mesh = tetrahedron();
    mesh.triangles.insert(mesh.triangles.end(), {0, 0, 1}); // zero-area: B_max = inf -> null
    std::string json = warpcubes::quality_to_json(measure_quality(mesh));
    ASSERT_FALSE(json.empty());
    EXPECT_EQ(json.front(), '{');
    EXPECT_EQ(json.back(), '}');
    int braces = 0, brackets = 0;
    bool in_string = false;
    for (char c : json) {
        if (c == '"') in_string = !in_string;
        if (in_string) continue;
        braces += (c == '{') - (c == '}');
        brackets += (c == '[') - (c == ']');
        EXPECT_GE(braces, 0);
        EXPECT_GE(brackets, 0);
    }
    EXPECT_FALSE(in_string);
    EXPECT_EQ(braces, 0);
    EXPECT_EQ(brackets, 0);
    for (const char* key : {"vertices",
                            "unreferenced_vertices",
                            "triangles",
                            "edges",
                            "min_angle_deg",
                            "max_angle_deg",
                            "mean_min_angle_deg",
                            "b_max",
                            "b_mean",
                            "b_p50",
                            "b_p90",
                            "b_p99",
                            "b_p999",
                            "min_angle_below_10",
                            "min_angle_below_19_47",
                            "min_angle_below_30",
                            "zero_area",
                            "b_over_1_5",
                            "shortest_edge",
                            "longest_edge",
                            "min_altitude",
                            "worst_triangle",
                            "worst_centroid",
                            "min_angle_histogram",
                            "b_histogram",
                            "boundary_edges",
                            "non_manifold_edges",
                            "non_manifold_vertices",
                            "inconsistently_oriented_edges",
                            "degenerate_index_triangles",
                            "euler_characteristic",
                            "components",
                            "closed",
                            "oriented",
                            "manifold",
                            "genus"}) {
        std::string quoted;
        quoted += '"';
        quoted += key;
        quoted += "\": ";
        EXPECT_NE(json.find(quoted), std::string::npos) << key;
    }
    EXPECT_NE(json.find("\"b_max\": null"), std::string::npos);
    EXPECT_NE(json.find("\"degenerate_index_triangles\": 1"), std::string::npos);
    EXPECT_NE(json.find("\"closed\": true"), std::string::npos);
    EXPECT_EQ(json.find("inf"), std::string::npos);
    EXPECT_EQ(json.find("nan"), std::string::npos);
}

TEST(Quality, Summary) {
    std::ostringstream out;
    warpcubes::print_quality_summary(out, measure_quality(torus(12, 8)));
    std::string text = out.str();
    EXPECT_EQ(std::count(text.begin(), text.end(), '\n'), 8);
    EXPECT_NE(text.find("genus 1"), std::string::npos);
    EXPECT_NE(text.find("triangles 192"), std::string::npos);
}

// The smallest angle of every triangle, from the law of cosines on the stored (float) points, against
// the measured minimum, mean and histogram: 200 000 seeded random triangles of every shape, from
// slivers to equilateral ones (the measurement does not call atan2 per triangle).
TEST(QualitySmallestAngle, AgreesWithTheLawOfCosinesOnRandomTriangles) {
    std::uint64_t state = 0x9e3779b97f4a7c15ull;
    auto uniform = [&] { // xorshift64*, in [0, 1)
        state ^= state >> 12, state ^= state << 25, state ^= state >> 27;
        return double((state * 0x2545f4914f6cdd1dull) >> 11) / double(1ull << 53);
    };
    std::vector<P> points;
    std::vector<std::uint32_t> triangles;
    const std::uint32_t count = 200000;
    for (std::uint32_t i = 0; i < count; ++i) {
        // Near-equilateral, ordinary and needle-like shapes: a random apex over a unit base, spread
        // over scales from 1e-3 to 1e2.
        const double height = std::pow(10.0, -3 + 5 * uniform()), along = 2 * uniform() - 0.5;
        const double z = 7.0 * i;
        points.insert(points.end(),
                      {{0, 0, z}, {1, 0, z}, {along, height * (uniform() < 0.5 ? 1 : 0.866), z}});
        triangles.insert(triangles.end(), {3 * i, 3 * i + 1, 3 * i + 2});
    }
    const Mesh mesh = make_mesh(points, triangles);
    double expected_min = 360, expected_sum = 0;
    std::array<std::uint64_t, 10> expected_histogram{};
    for (std::uint32_t i = 0; i < count; ++i) {
        double q[3][3];
        for (int c = 0; c < 3; ++c)
            for (int k = 0; k < 3; ++k) q[c][k] = mesh.positions[3 * (3 * i + c) + k];
        auto length = [&](int a, int b) {
            return std::sqrt((q[a][0] - q[b][0]) * (q[a][0] - q[b][0]) +
                             (q[a][1] - q[b][1]) * (q[a][1] - q[b][1]) +
                             (q[a][2] - q[b][2]) * (q[a][2] - q[b][2]));
        };
        double l[3] = {length(1, 2), length(2, 0), length(0, 1)};
        std::sort(l, l + 3);
        // The smallest angle faces the shortest edge (law of cosines, clamped against rounding).
        const double cosine =
            std::clamp((l[1] * l[1] + l[2] * l[2] - l[0] * l[0]) / (2 * l[1] * l[2]), -1.0, 1.0);
        const double angle = std::acos(cosine) * deg;
        expected_min = std::min(expected_min, angle);
        expected_sum += angle;
        ++expected_histogram[std::min<std::size_t>(9, static_cast<std::size_t>(angle / 6.0))];
    }
    for (unsigned threads : {1u, 2u}) {
        const QualityReport r = measure_quality(mesh, threads);
        ASSERT_EQ(r.zero_area, 0u);
        // acos near 0 loses digits that atan2 keeps: the bounds below are acos's, not the measurement's.
        EXPECT_NEAR(r.min_angle_deg, expected_min, 1e-6 * std::max(1.0, expected_min));
        EXPECT_NEAR(r.mean_min_angle_deg, expected_sum / count, 1e-9);
        // A triangle within acos's rounding of a bucket's edge may land on either side.
        std::uint64_t moved = 0;
        for (int b = 0; b < 10; ++b)
            moved += std::uint64_t(
                std::llabs(std::int64_t(r.min_angle_histogram[b]) - std::int64_t(expected_histogram[b])));
        EXPECT_LE(moved, 2u);
    }
}

// A triangle with a NaN position has no area to speak of: it counts as zero-area, with a smallest
// angle of 0 (so the reported minimum comes from it, not from some other triangle's numbers).
TEST(QualitySmallestAngle, ANaNPositionCountsAsZeroAreaWithAngleZero) {
    const double nan = std::numeric_limits<double>::quiet_NaN();
    const QualityReport q = measure_quality(
        make_mesh({{nan, 0, 0}, {1, 0, 0}, {0, 1, 0}, {0, 0, 5}, {1, 0, 5}, {0, 1, 5}}, {0, 1, 2, 3, 4, 5}));
    EXPECT_EQ(q.zero_area, 1u);
    EXPECT_EQ(q.min_angle_deg, 0.0);
    EXPECT_EQ(q.min_angle_histogram[0], 1u);
    EXPECT_NEAR(q.mean_min_angle_deg, 45.0 / 2, 1e-12);
}

} // namespace
