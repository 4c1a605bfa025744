// The Gaussian blur (smooth_volume, --smooth): an impulse against the separable Gaussian computed
// here, constants kept, nothing spread from non-finite samples, and a noisy sphere's surface brought
// back to the sphere.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <limits>
#include <random>

#include "test_volumes.hpp"
#include "warpcubes/error.hpp"
#include "warpcubes/pipeline.hpp"
#include "warpcubes/quality.hpp"
#include "warpcubes/smooth_volume.hpp"

namespace warpcubes {
namespace {

TEST(SmoothVolume, SpreadsOneSampleAsASeparableGaussianForAnyThreadCount) {
    Volume v(ScalarType::u8, {15, 13, 17});
    static_cast<std::uint8_t*>(v.mutable_data())[7 + 15 * (6 + 13 * 8)] = 1;
    v.spacing = {0.5, 2, 3};
    v.origin = {1, 2, 3};
    v.description = "impulse";
    const Volume one = smooth_volume(v, 1.3, 1);
    ASSERT_EQ(one.type(), ScalarType::f32);
    EXPECT_EQ(one.spacing, v.spacing);
    EXPECT_EQ(one.origin, v.origin);
    EXPECT_EQ(one.description, v.description);
    auto g = [&](double x) { return std::exp(-0.5 * x * x / (1.3 * 1.3)); };
    double norm = 0;
    for (int x = -4; x <= 4; ++x) norm += g(x); // radius ceil(3 sigma) = 4
    double sum = 0;
    for (std::size_t k = 0; k < 17; ++k)
        for (std::size_t j = 0; j < 13; ++j)
            for (std::size_t i = 0; i < 15; ++i) {
                const double x = double(i) - 7, y = double(j) - 6, z = double(k) - 8;
                const bool near = std::abs(x) <= 4 && std::abs(y) <= 4 && std::abs(z) <= 4;
                const double want = near ? g(x) * g(y) * g(z) / (norm * norm * norm) : 0.0;
                ASSERT_NEAR(one.value(i, j, k), want, 1e-6) << i << " " << j << " " << k;
                sum += one.value(i, j, k);
            }
    EXPECT_NEAR(sum, 1.0, 1e-5);
    for (unsigned threads : {2u, 3u, 8u}) {
        const Volume m = smooth_volume(v, 1.3, threads);
        for (std::size_t n = 0; n < v.sample_count(); ++n) ASSERT_EQ(m.value(n), one.value(n));
    }
}

TEST(SmoothVolume, WorldSigmaIsSpreadPerAxisBySpacing) {
    // sigma 1.2 world units on spacings 0.4, -1.2, 0.8: 3, 1 and 1.5 samples along x, y and z; one
    // sample spreads as the product of three Gaussians of those widths, each cut at 3 sigma.
    Volume v(ScalarType::f32, {25, 11, 15});
    static_cast<float*>(v.mutable_data())[12 + 25 * (5 + 11 * 7)] = 1;
    v.spacing = {0.4, -1.2, 0.8};
    const std::array<double, 3> sigmas = world_sigmas(v, 1.2);
    EXPECT_NEAR(sigmas[0], 3.0, 1e-12);
    EXPECT_NEAR(sigmas[1], 1.0, 1e-12);
    EXPECT_NEAR(sigmas[2], 1.5, 1e-12);
    const Volume blurred = smooth_volume(v, sigmas, 2);
    auto profile = [](double sigma, double x) {
        const int radius = int(std::ceil(3 * sigma));
        if (std::abs(x) > radius) return 0.0;
        double norm = 0;
        for (int r = -radius; r <= radius; ++r) norm += std::exp(-0.5 * r * r / (sigma * sigma));
        return std::exp(-0.5 * x * x / (sigma * sigma)) / norm;
    };
    for (std::size_t k = 0; k < 15; ++k)
        for (std::size_t j = 0; j < 11; ++j)
            for (std::size_t i = 0; i < 25; ++i) {
                const double want =
                    profile(3.0, double(i) - 12) * profile(1.0, double(j) - 5) * profile(1.5, double(k) - 7);
                ASSERT_NEAR(blurred.value(i, j, k), want, 1e-6) << i << " " << j << " " << k;
            }
    // Equal sigmas are the single-sigma blur, bit for bit.
    const Volume same = smooth_volume(v, {1.3, 1.3, 1.3}, 2), single = smooth_volume(v, 1.3, 2);
    for (std::size_t n = 0; n < v.sample_count(); ++n) ASSERT_EQ(same.value(n), single.value(n));
    EXPECT_THROW(smooth_volume(v, {1.0, 0.0, 1.0}), InputError);
    EXPECT_THROW(smooth_volume(v, {1.0, 1.0, 65.0}), InputError);
}

TEST(SmoothVolume, KeepsAConstantAndSpreadsNothingFromNonFiniteSamples) {
    // A constant stays itself up to the border (the border's samples repeat beyond it).
    Volume c = testing::float_volume({6, 5, 9}, [](double, double, double) { return 2.5; });
    const Volume sc = smooth_volume(c, 2.0, 2);
    for (std::size_t n = 0; n < c.sample_count(); ++n) ASSERT_NEAR(sc.value(n), 2.5, 1e-5);
    // NaN and -inf stand for the smallest finite sample, +inf for the largest.
    Volume v = testing::float_volume({9, 9, 9}, [](double x, double, double) { return x; }); // 0..8
    auto* s = static_cast<float*>(v.mutable_data());
    s[4 + 9 * (4 + 9 * 4)] = std::numeric_limits<float>::quiet_NaN();
    s[2 + 9 * (2 + 9 * 2)] = -std::numeric_limits<float>::infinity();
    s[6 + 9 * (6 + 9 * 6)] = std::numeric_limits<float>::infinity();
    Volume expected_input = testing::float_volume({9, 9, 9}, [](double x, double, double) { return x; });
    auto* e = static_cast<float*>(expected_input.mutable_data());
    e[4 + 9 * (4 + 9 * 4)] = 0, e[2 + 9 * (2 + 9 * 2)] = 0, e[6 + 9 * (6 + 9 * 6)] = 8;
    const Volume got = smooth_volume(v, 1.0, 2), want = smooth_volume(expected_input, 1.0, 2);
    for (std::size_t n = 0; n < v.sample_count(); ++n) {
        ASSERT_TRUE(std::isfinite(got.value(n))) << n;
        ASSERT_EQ(got.value(n), want.value(n)) << n;
    }
}

TEST(SmoothVolume, BringsANoisySpheresSurfaceBackToTheSphere) {
    const double r = 10.0;
    for (std::uint64_t seed = 1; seed <= 3; ++seed) {
        std::mt19937_64 rng(seed);
        std::normal_distribution<double> noise(0.0, 0.35);
        const std::array<double, 3> c{16.2, 15.7, 16.4};
        const Volume v = testing::float_volume({33, 33, 33}, [&](double x, double y, double z) {
            return r -
                   std::sqrt((x - c[0]) * (x - c[0]) + (y - c[1]) * (y - c[1]) + (z - c[2]) * (z - c[2])) +
                   noise(rng);
        });
        PipelineOptions o;
        o.extract.iso = 0.0;
        o.extract.threads = 2;
        const PipelineResult noisy = mesh_isosurface(v, o),
                             smoothed = mesh_isosurface(smooth_volume(v, 1.0, 2), o);
        auto worst = [&](const Mesh& m) {
            double d = 0;
            for (std::size_t n = 0; n < m.vertex_count(); ++n) {
                double s = 0;
                for (int a = 0; a < 3; ++a) {
                    const double x = m.positions[3 * n + std::size_t(a)] - c[a];
                    s += x * x;
                }
                d = std::max(d, std::abs(std::sqrt(s) - r));
            }
            return d;
        };
        // Noise of 0.35 in a unit gradient moves the surface by about as much, and leaves specks.
        EXPECT_GT(worst(noisy.mesh), 0.6) << "seed " << seed;
        EXPECT_GT(noisy.quality.components, 1u) << "seed " << seed;
        // A blur of sigma 1 leaves a fifth of the noise (1 / (2 sqrt(pi))^(3/2)) and one sphere,
        // moved in by about sigma^2 / r (the blur of a sphere's distance).
        EXPECT_LT(worst(smoothed.mesh), 0.45) << "seed " << seed;
        EXPECT_EQ(smoothed.quality.components, 1u) << "seed " << seed;
        EXPECT_EQ(smoothed.quality.euler_characteristic, 2) << "seed " << seed;
        EXPECT_LE(smoothed.quality.B_max, 1.5) << "seed " << seed;
    }
}

} // namespace
} // namespace warpcubes
