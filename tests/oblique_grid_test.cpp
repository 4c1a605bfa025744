// Grids whose axes are turned in world space (GridToWorld, Volume::axes): the map itself, and the
// pipeline on an oblique grid, checked in world space against the analytic surface sampled there.
#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <random>

#include "test_volumes.hpp"
#include "warpcubes/pipeline.hpp"
#include "warpcubes/volume.hpp"

namespace {

using warpcubes::AxisDirections;
using warpcubes::GridToWorld;
using warpcubes::Volume;
using Vec = std::array<double, 3>;

double dot(const Vec& a, const Vec& b) {
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
}

/// A random rotation (a unit quaternion from seeded normals), its third axis negated when `mirror`.
AxisDirections random_axes(std::uint64_t seed, bool mirror) {
    std::mt19937_64 rng(seed);
    std::normal_distribution<double> n(0.0, 1.0);
    double q[4];
    double length = 0;
    for (double& x : q) {
        x = n(rng);
        length += x * x;
    }
    for (double& x : q) x /= std::sqrt(length);
    const double w = q[0], x = q[1], y = q[2], z = q[3];
    // The rotation matrix's columns are the images of the world axes.
    AxisDirections a{{{1 - 2 * (y * y + z * z), 2 * (x * y + w * z), 2 * (x * z - w * y)},
                      {2 * (x * y - w * z), 1 - 2 * (x * x + z * z), 2 * (y * z + w * x)},
                      {2 * (x * z + w * y), 2 * (y * z - w * x), 1 - 2 * (x * x + y * y)}}};
    if (mirror)
        for (double& c : a[2]) c = -c;
    return a;
}

/// The world position of grid point p, computed here from the definition.
Vec world_of(const Volume& v, const Vec& p) {
    Vec w = v.origin;
    for (int a = 0; a < 3; ++a)
        for (int r = 0; r < 3; ++r) w[r] += p[a] * v.spacing[a] * v.axes[a][r];
    return w;
}

/// A ball of radius `radius` about `centre` (world space), sampled as radius - distance on a grid
/// of the given placement.
Volume ball_on_grid(std::array<std::size_t, 3> dims, const Vec& spacing, const Vec& origin,
                    const AxisDirections& axes, const Vec& centre, double radius) {
    Volume shape;
    shape.spacing = spacing;
    shape.origin = origin;
    shape.axes = axes;
    Volume v = warpcubes::testing::float_volume(dims, [&](double i, double j, double k) {
        const Vec w = world_of(shape, {i, j, k});
        const Vec d{w[0] - centre[0], w[1] - centre[1], w[2] - centre[2]};
        return radius - std::sqrt(dot(d, d));
    });
    v.spacing = spacing;
    v.origin = origin;
    v.axes = axes;
    return v;
}

TEST(GridToWorld, IdentityAxesAreOriginPlusIndexTimesSpacingExactly) {
    const GridToWorld map{{0.7, -1.3, 2.9}, {-90.25, 12.5, 3.0}, warpcubes::identity_axes};
    const Vec w = map({3.25, 7.5, 11.0});
    EXPECT_EQ(w[0], -90.25 + 3.25 * 0.7);
    EXPECT_EQ(w[1], 12.5 + 7.5 * -1.3);
    EXPECT_EQ(w[2], 3.0 + 11.0 * 2.9);
    EXPECT_TRUE(map.mirrors()); // one flipped axis
    EXPECT_FALSE(map.keeps_angles());
    EXPECT_TRUE((GridToWorld{{2, -2, 2}, {0, 0, 0}, warpcubes::identity_axes}.keeps_angles()));
}

TEST(GridToWorld, GradientSatisfiesTheChainRule) {
    // For any map, the world gradient g of f must give g . (spacing[a] axes[a]) = d f / d i_a.
    std::mt19937_64 rng(11);
    std::uniform_real_distribution<double> u(-1.0, 1.0);
    for (int trial = 0; trial < 50; ++trial) {
        GridToWorld map;
        for (int a = 0; a < 3; ++a) {
            map.spacing[a] = 0.3 + std::abs(u(rng));
            double length = 0;
            for (double& c : map.axes[a]) {
                c = u(rng);
                length += c * c;
            }
            for (double& c : map.axes[a]) c /= std::sqrt(length);
        }
        const auto& x = map.axes;
        const double determinant = x[0][0] * (x[1][1] * x[2][2] - x[1][2] * x[2][1]) -
                                   x[0][1] * (x[1][0] * x[2][2] - x[1][2] * x[2][0]) +
                                   x[0][2] * (x[1][0] * x[2][1] - x[1][1] * x[2][0]);
        if (std::abs(determinant) < 0.05) continue; // nearly singular: no well-posed check
        const Vec d_index{u(rng), u(rng), u(rng)};
        const Vec per_axis{d_index[0] / map.spacing[0], d_index[1] / map.spacing[1],
                           d_index[2] / map.spacing[2]};
        const Vec g = map.gradient_to_world(per_axis);
        for (int a = 0; a < 3; ++a) {
            const Vec column{map.axes[a][0] * map.spacing[a], map.axes[a][1] * map.spacing[a],
                             map.axes[a][2] * map.spacing[a]};
            EXPECT_NEAR(dot(g, column), d_index[a], 1e-9) << "trial " << trial << " axis " << a;
        }
    }
}

TEST(ObliqueGrid, TurnedBallMeshesInWorldSpaceFacingOut) {
    // Balls on grids turned at random (half of them mirrored), checked in world space: every vertex
    // near the sphere, the normals outward, the enclosed volume the ball's; the grid-unit quality is
    // that of the same samples on an axis-aligned grid.
    for (std::uint64_t seed = 1; seed <= 8; ++seed) {
        SCOPED_TRACE("seed " + std::to_string(seed));
        const bool mirror = seed % 2 == 0;
        const AxisDirections axes = random_axes(seed, mirror);
        const double h = 0.8, radius = 7.3;
        const Vec origin{-20.0, 5.0, 40.0};
        // The centre at grid point (12.3, 11.7, 12.1).
        Volume shape;
        shape.spacing = {h, h, h};
        shape.origin = origin;
        shape.axes = axes;
        const Vec centre = world_of(shape, {12.3, 11.7, 12.1});
        const Volume v = ball_on_grid({25, 25, 25}, {h, h, h}, origin, axes, centre, radius);
        EXPECT_EQ(v.grid_to_world().mirrors(), mirror);
        EXPECT_TRUE(v.grid_to_world().keeps_angles());
        warpcubes::PipelineOptions options;
        options.extract.compute_normals = true;
        const warpcubes::PipelineResult r = warpcubes::mesh_isosurface(v, options);
        const warpcubes::Mesh& m = r.mesh;
        ASSERT_GT(m.triangle_count(), 1000u);
        EXPECT_LE(r.quality.B_max, 1.5);
        EXPECT_TRUE(r.quality.closed);
        EXPECT_FALSE(r.anisotropic); // a rotation keeps angles: no separate world quality
        double worst = 0, worst_normal = 1;
        for (std::size_t i = 0; i < m.vertex_count(); ++i) {
            const Vec p{m.positions[3 * i], m.positions[3 * i + 1], m.positions[3 * i + 2]};
            const Vec d{p[0] - centre[0], p[1] - centre[1], p[2] - centre[2]};
            const double distance = std::sqrt(dot(d, d));
            worst = std::max(worst, std::abs(distance - radius));
            const Vec n{m.normals[3 * i], m.normals[3 * i + 1], m.normals[3 * i + 2]};
            worst_normal = std::min(worst_normal, dot(n, d) / distance);
        }
        EXPECT_LT(worst, 0.5 * h) << "a vertex is more than half a voxel off the sphere";
        EXPECT_GT(worst_normal, 0.95) << "a normal does not point out of the ball";
        const double enclosed = warpcubes::testing::signed_volume6(m) / 6.0;
        const double ball = 4.0 / 3.0 * M_PI * radius * radius * radius;
        EXPECT_NEAR(enclosed, ball, 0.03 * ball) << "triangles inside out, or the wrong size";
        // The same samples on an axis-aligned grid: the same mesh in grid units.
        Volume aligned = v;
        aligned.axes = warpcubes::identity_axes;
        const warpcubes::PipelineResult a = warpcubes::mesh_isosurface(aligned, options);
        EXPECT_EQ(a.mesh.triangles.size(), m.triangles.size());
        EXPECT_EQ(a.quality.B_max, r.quality.B_max);
        EXPECT_EQ(a.quality.min_angle_deg, r.quality.min_angle_deg);
    }
}

TEST(ObliqueGrid, SkewedAxesAreMeasuredInWorldSpaceToo) {
    // Axes 20 degrees off perpendicular: the bound holds in grid units, world quality is measured
    // beside it, and the vertices still lie near the ball in world space.
    const double t = 20.0 * M_PI / 180.0;
    const AxisDirections axes{{{1, 0, 0}, {std::sin(t), std::cos(t), 0}, {0, 0, 1}}};
    const Vec origin{1, 2, 3};
    Volume shape;
    shape.spacing = {1, 1, 1};
    shape.origin = origin;
    shape.axes = axes;
    const Vec centre = world_of(shape, {12, 12.4, 11.8});
    const Volume v = ball_on_grid({25, 25, 25}, {1, 1, 1}, origin, axes, centre, 8.1);
    EXPECT_FALSE(v.grid_to_world().keeps_angles());
    warpcubes::PipelineOptions options;
    options.extract.compute_normals = true;
    const warpcubes::PipelineResult r = warpcubes::mesh_isosurface(v, options);
    EXPECT_TRUE(r.anisotropic);
    EXPECT_LE(r.quality.B_max, 1.5);
    EXPECT_EQ(r.quality_world.triangles, r.quality.triangles);
    EXPECT_NE(r.quality_world.B_max, r.quality.B_max);
    double worst = 0, worst_normal = 1;
    for (std::size_t i = 0; i < r.mesh.vertex_count(); ++i) {
        const Vec d{r.mesh.positions[3 * i] - centre[0], r.mesh.positions[3 * i + 1] - centre[1],
                    r.mesh.positions[3 * i + 2] - centre[2]};
        worst = std::max(worst, std::abs(std::sqrt(dot(d, d)) - 8.1));
        const Vec n{r.mesh.normals[3 * i], r.mesh.normals[3 * i + 1], r.mesh.normals[3 * i + 2]};
        worst_normal = std::min(worst_normal, dot(n, d) / std::sqrt(dot(d, d)));
    }
    EXPECT_LT(worst, 0.5);
    EXPECT_GT(worst_normal, 0.95) << "gradient normals must use the inverse transpose of skewed axes";
    EXPECT_GT(warpcubes::testing::signed_volume6(r.mesh), 0.0);
}

TEST(ObliqueGrid, ClosedBorderCapsLieHalfASampleOutsideTheTurnedFaces) {
    // A ball cut by the grid's faces, closed there: mapped back through the grid's own map (inverted
    // here), every vertex lies within the padded box, and the caps reach -0.5 and dims - 0.5.
    const AxisDirections axes = random_axes(99, true);
    const Vec origin{3, -4, 5}, spacing{1.2, 1.2, 1.2};
    Volume shape;
    shape.spacing = spacing;
    shape.origin = origin;
    shape.axes = axes;
    const std::array<std::size_t, 3> dims{16, 16, 16};
    const Vec centre = world_of(shape, {7.5, 7.5, 7.5});
    const Volume v = ball_on_grid(dims, spacing, origin, axes, centre, 10.5 * 1.2);
    warpcubes::PipelineOptions options;
    options.close_border = true;
    const warpcubes::PipelineResult r = warpcubes::mesh_isosurface(v, options);
    EXPECT_TRUE(r.quality.closed);
    EXPECT_GT(warpcubes::testing::signed_volume6(r.mesh), 0.0);
    Vec lo{1e9, 1e9, 1e9}, hi{-1e9, -1e9, -1e9};
    for (std::size_t i = 0; i < r.mesh.vertex_count(); ++i) {
        const Vec d{r.mesh.positions[3 * i] - origin[0], r.mesh.positions[3 * i + 1] - origin[1],
                    r.mesh.positions[3 * i + 2] - origin[2]};
        for (int a = 0; a < 3; ++a) {
            // Rotation (or mirror): the inverse is the transpose.
            const double index = dot(d, axes[a]) / spacing[a];
            lo[a] = std::min(lo[a], index);
            hi[a] = std::max(hi[a], index);
        }
    }
    for (int a = 0; a < 3; ++a) {
        EXPECT_NEAR(lo[a], -0.5, 1e-3) << "axis " << a;
        EXPECT_NEAR(hi[a], double(dims[a]) - 0.5, 1e-3) << "axis " << a;
    }
}

} // namespace
