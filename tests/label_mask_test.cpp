// Label maps (label_mask, --label): the mask against the labels compared here sample by sample, the
// plain mask's mesh against the grid edges it must cross, and the smoothed mask's mesh against the
// sphere it stands for.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <limits>
#include <random>
#include <set>
#include <string>
#include <vector>

#include "test_volumes.hpp"
#include "warpcubes/error.hpp"
#include "warpcubes/extract.hpp"
#include "warpcubes/label_mask.hpp"
#include "warpcubes/pipeline.hpp"
#include "warpcubes/quality.hpp"
#include "warpcubes/smooth_volume.hpp"

namespace warpcubes {
namespace {

// A label map of `type` with labels drawn from 0..4 in clumps (each sample copies a neighbour
// now and then), and NaN samples in float types.
Volume random_labels(ScalarType type, std::array<std::size_t, 3> d, std::uint64_t seed) {
    std::mt19937_64 rng(seed);
    Volume v(type, d);
    std::vector<double> values(v.sample_count());
    for (std::size_t n = 0; n < values.size(); ++n)
        values[n] = (n > 0 && rng() % 3 != 0) ? values[n - 1] : double(rng() % 5);
    visit_samples(v, [&](const auto* typed) {
        using T = std::remove_cv_t<std::remove_pointer_t<decltype(typed)>>;
        T* out = static_cast<T*>(v.mutable_data());
        for (std::size_t n = 0; n < values.size(); ++n) {
            out[n] = static_cast<T>(values[n]);
            if constexpr (std::is_floating_point_v<T>)
                if (rng() % 50 == 0) out[n] = std::numeric_limits<T>::quiet_NaN();
        }
    });
    v.spacing = {0.5, 1.5, 2.0};
    v.origin = {-3.0, 4.0, 10.0};
    v.description = "labels";
    return v;
}

TEST(LabelMask, MarksExactlyTheSamplesWithOneOfTheLabels) {
    const ScalarType types[] = {ScalarType::u8,  ScalarType::i8,  ScalarType::u16, ScalarType::i16,
                                ScalarType::u32, ScalarType::i32, ScalarType::f32, ScalarType::f64};
    for (ScalarType type : types) {
        const Volume v = random_labels(type, {9, 7, 8}, 5);
        const std::vector<double> labels{2, 4, 2.5, 70000, -1e9};
        const LabelMask m = label_mask(v, labels, 3);
        ASSERT_EQ(m.volume.type(), ScalarType::u8);
        ASSERT_EQ(m.volume.dims(), v.dims());
        EXPECT_EQ(m.volume.spacing, v.spacing);
        EXPECT_EQ(m.volume.origin, v.origin);
        EXPECT_EQ(m.volume.description, v.description);
        std::uint64_t expected = 0;
        for (std::size_t n = 0; n < v.sample_count(); ++n) {
            const double x = v.value(n);
            const bool in = x == 2 || x == 4;
            expected += in;
            ASSERT_EQ(m.volume.value(n), in ? 1.0 : 0.0) << scalar_name(type) << " sample " << n;
        }
        EXPECT_EQ(m.matched, expected) << scalar_name(type);
        EXPECT_GT(expected, 0u);
        const LabelMask one = label_mask(v, labels, 1);
        for (std::size_t n = 0; n < v.sample_count(); ++n) ASSERT_EQ(one.volume.value(n), m.volume.value(n));
    }
    // Labels an integer type cannot hold match nothing.
    const Volume u8 = random_labels(ScalarType::u8, {6, 6, 6}, 9);
    const std::vector<double> none{256, -1, 1.5};
    EXPECT_EQ(label_mask(u8, none).matched, 0u);
    EXPECT_THROW(label_mask(u8, std::vector<double>{}), InputError);
    EXPECT_THROW(label_mask(u8, std::vector<double>{std::nan("")}), InputError);
    for (double sigma : {-1.0, 0.0, 65.0, std::nan("")})
        EXPECT_THROW(smooth_volume(u8, sigma), InputError) << sigma;
}

TEST(LabelMask, ThePlainMasksMeshCrossesEveryEdgeBetweenRegionsHalfWayAndNeedsNoWarp) {
    for (std::uint64_t seed = 1; seed <= 12; ++seed) {
        const Volume v = random_labels(ScalarType::i16, {12, 11, 10}, seed);
        const std::vector<double> labels{double(seed % 5)};
        LabelMask m = label_mask(v, labels);
        m.volume.spacing = {1, 1, 1};
        m.volume.origin = {0, 0, 0};
        PipelineOptions o;
        o.extract.iso = label_mask_iso;
        o.warp = false;
        const PipelineResult r = mesh_isosurface(m.volume, o);
        // One vertex per grid edge between a labelled and an unlabelled sample.
        const auto& d = v.dims();
        std::size_t crossed = 0;
        auto in = [&](std::size_t i, std::size_t j, std::size_t k) { return v.value(i, j, k) == labels[0]; };
        for (std::size_t k = 0; k < d[2]; ++k)
            for (std::size_t j = 0; j < d[1]; ++j)
                for (std::size_t i = 0; i < d[0]; ++i) {
                    if (i + 1 < d[0]) crossed += in(i, j, k) != in(i + 1, j, k);
                    if (j + 1 < d[1]) crossed += in(i, j, k) != in(i, j + 1, k);
                    if (k + 1 < d[2]) crossed += in(i, j, k) != in(i, j, k + 1);
                }
        EXPECT_EQ(r.mesh.vertex_count(), crossed) << "seed " << seed;
        // Each vertex half-way along a grid edge: one coordinate at a half, the others whole.
        for (std::size_t n = 0; n < r.mesh.vertex_count(); ++n) {
            int halves = 0;
            for (int c = 0; c < 3; ++c) {
                const double x = r.mesh.positions[3 * n + std::size_t(c)];
                if (x - std::floor(x) == 0.5)
                    ++halves;
                else
                    ASSERT_EQ(x, std::floor(x)) << "seed " << seed << " vertex " << n;
            }
            ASSERT_EQ(halves, 1) << "seed " << seed << " vertex " << n;
        }
        // Such triangles are already within the bound: their angles lie in [30, 120] degrees.
        EXPECT_LE(r.quality.B_max, 1.0 + 1e-9) << "seed " << seed;
        EXPECT_GE(r.quality.min_angle_deg, 30.0 - 1e-6) << "seed " << seed;
        EXPECT_EQ(r.quality.non_manifold_edges, 0u);
        EXPECT_EQ(r.quality.inconsistently_oriented_edges, 0u);
    }
}

// The mean angle, in degrees, between each triangle's normal and the direction from `centre` to its
// centroid, weighted by area; and the largest distance of a vertex from the sphere of radius r.
struct SphereFit {
    double mean_normal_angle_deg = 0, max_distance = 0;
};

SphereFit fit_to_sphere(const Mesh& m, const std::array<double, 3>& centre, double r) {
    SphereFit f;
    double weight = 0;
    for (std::size_t t = 0; t < m.triangle_count(); ++t) {
        std::array<std::array<double, 3>, 3> p;
        for (int c = 0; c < 3; ++c)
            for (int a = 0; a < 3; ++a)
                p[c][a] = m.positions[3 * std::size_t{m.triangles[3 * t + std::size_t(c)]} + std::size_t(a)];
        std::array<double, 3> u, w, n, g;
        for (int a = 0; a < 3; ++a) u[a] = p[1][a] - p[0][a], w[a] = p[2][a] - p[0][a];
        n = {u[1] * w[2] - u[2] * w[1], u[2] * w[0] - u[0] * w[2], u[0] * w[1] - u[1] * w[0]};
        for (int a = 0; a < 3; ++a) g[a] = (p[0][a] + p[1][a] + p[2][a]) / 3 - centre[a];
        const double nn = std::sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]);
        const double gg = std::sqrt(g[0] * g[0] + g[1] * g[1] + g[2] * g[2]);
        const double cosine = (n[0] * g[0] + n[1] * g[1] + n[2] * g[2]) / (nn * gg);
        f.mean_normal_angle_deg += nn * std::acos(std::clamp(cosine, -1.0, 1.0)) * 180.0 / M_PI;
        weight += nn;
    }
    f.mean_normal_angle_deg /= weight;
    for (std::size_t v = 0; v < m.vertex_count(); ++v) {
        double s = 0;
        for (int a = 0; a < 3; ++a) {
            const double x = m.positions[3 * v + std::size_t(a)] - centre[a];
            s += x * x;
        }
        f.max_distance = std::max(f.max_distance, std::abs(std::sqrt(s) - r));
    }
    return f;
}

TEST(LabelMask, ASmoothedBallsMaskGivesASmoothSphereWithinTheBound) {
    const double r = 9.3;
    std::mt19937_64 rng(3);
    std::uniform_real_distribution<double> shift(-0.5, 0.5);
    for (int round = 0; round < 4; ++round) {
        const std::array<double, 3> c{16 + shift(rng), 16 + shift(rng), 16 + shift(rng)};
        // Label 7 inside the ball, 3 outside it.
        Volume v(ScalarType::u16, {33, 33, 33});
        auto* s = static_cast<std::uint16_t*>(v.mutable_data());
        for (std::size_t k = 0, n = 0; k < 33; ++k)
            for (std::size_t j = 0; j < 33; ++j)
                for (std::size_t i = 0; i < 33; ++i, ++n) {
                    const double x = double(i) - c[0], y = double(j) - c[1], z = double(k) - c[2];
                    s[n] = x * x + y * y + z * z <= r * r ? 7 : 3;
                }
        const std::vector<double> labels{7};
        PipelineOptions o;
        o.extract.iso = label_mask_iso;
        o.extract.threads = 2;
        const PipelineResult plain = mesh_isosurface(label_mask(v, labels).volume, o);
        const PipelineResult smoothed = mesh_isosurface(smooth_volume(label_mask(v, labels).volume, 1.0), o);
        const SphereFit a = fit_to_sphere(plain.mesh, c, r), b = fit_to_sphere(smoothed.mesh, c, r);
        // The plain mask's surface follows the voxels' faces; the smoothed one the sphere.
        EXPECT_GT(a.mean_normal_angle_deg, 15.0) << "round " << round;
        EXPECT_LT(b.mean_normal_angle_deg, 5.0) << "round " << round;
        EXPECT_LT(b.max_distance, 1.0) << "round " << round;
        for (const PipelineResult* p : {&plain, &smoothed}) {
            EXPECT_LE(p->quality.B_max, 1.5);
            EXPECT_TRUE(p->quality.closed);
            EXPECT_TRUE(p->quality.oriented);
            EXPECT_EQ(p->quality.euler_characteristic, 2);
        }
    }
}

TEST(LabelMask, LabelValuesAreTheDistinctFiniteSamples) {
    for (ScalarType type :
         {ScalarType::u8, ScalarType::i16, ScalarType::u32, ScalarType::f32, ScalarType::f64}) {
        Volume v = random_labels(type, {10, 9, 7}, 21);
        std::set<double> want;
        for (std::size_t n = 0; n < v.sample_count(); ++n)
            if (std::isfinite(v.value(n))) want.insert(v.value(n));
        for (unsigned threads : {1u, 3u}) {
            const std::vector<double> got = label_values(v, 5, threads);
            EXPECT_EQ(got, std::vector<double>(want.begin(), want.end())) << scalar_name(type);
        }
        EXPECT_THROW(label_values(v, want.size() - 1), InputError) << scalar_name(type);
    }
    // -0 is the label 0.
    Volume z = testing::float_volume({3, 3, 3}, [](double x, double, double) { return x == 0 ? -0.0 : 0.0; });
    EXPECT_EQ(label_values(z, 10), std::vector<double>{0.0});
}

// The guarantee on the input --label --smooth makes: random label maps of clumps, their mask
// blurred by sigmas from 0.5 to 2 samples, warped.
TEST(LabelMask, TheWarpMeetsTheBoundOnSmoothedRandomLabelMaps) {
    std::size_t triangles = 0;
    for (std::uint64_t seed = 1; seed <= 48; ++seed) {
        const std::size_t n = 14 + seed % 11;
        const Volume labels = random_labels(ScalarType::u8, {n, n + seed % 3, n + 2}, 100 + seed);
        const std::vector<double> chosen{double(seed % 5), double((seed + 2) % 5)};
        const double sigma = 0.5 + 0.25 * double(seed % 7);
        Volume v = smooth_volume(
            label_mask(labels, std::vector<double>(chosen.begin(), chosen.begin() + 1 + seed % 2)).volume,
            sigma, 2);
        v.spacing = {1, 1, 1};
        PipelineOptions o;
        o.extract.iso = label_mask_iso;
        o.extract.threads = 2;
        o.close_border = seed % 4 == 0;
        const PipelineResult r = mesh_isosurface(v, o);
        const std::string what = "seed " + std::to_string(seed) + " sigma " + std::to_string(sigma);
        const QualityReport& q = r.quality;
        triangles += q.triangles;
        if (q.triangles == 0) continue;
        EXPECT_LE(q.B_max, 1.5) << what;
        EXPECT_GE(q.shortest_edge, 0.4) << what;
        EXPECT_EQ(q.zero_area, 0u) << what;
        EXPECT_EQ(q.non_manifold_edges, 0u) << what;
        EXPECT_EQ(q.non_manifold_vertices, 0u) << what;
        EXPECT_EQ(q.inconsistently_oriented_edges, 0u) << what;
        EXPECT_EQ(q.boundary_edges == 0, r.quality_before_warp.boundary_edges == 0) << what;
        EXPECT_EQ(q.euler_characteristic, r.quality_before_warp.euler_characteristic - r.warp.bubbles_euler)
            << what;
    }
    EXPECT_GT(triangles, 48u * 500u);
}

} // namespace
} // namespace warpcubes
