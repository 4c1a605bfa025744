// Volumes for tests: seeded random fields and small helpers.
#pragma once

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <random>
#include <vector>

#include "warpcubes/mesh.hpp"
#include "warpcubes/volume.hpp"

namespace warpcubes::testing {

/// A float volume of the given dims filled by f(i, j, k) in index space.
template <class F> Volume float_volume(std::array<std::size_t, 3> dims, F&& f) {
    Volume v(ScalarType::f32, dims);
    float* s = static_cast<float*>(v.mutable_data());
    for (std::size_t k = 0; k < dims[2]; ++k)
        for (std::size_t j = 0; j < dims[1]; ++j)
            for (std::size_t i = 0; i < dims[0]; ++i)
                s[i + dims[0] * (j + dims[1] * k)] = static_cast<float>(f(double(i), double(j), double(k)));
    return v;
}

/// Sets every border sample of a float volume to `value` (so a surface at iso > value closes).
inline void fill_border(Volume& v, float value) {
    const auto d = v.dims();
    float* s = static_cast<float*>(v.mutable_data());
    for (std::size_t k = 0; k < d[2]; ++k)
        for (std::size_t j = 0; j < d[1]; ++j)
            for (std::size_t i = 0; i < d[0]; ++i)
                if (i == 0 || j == 0 || k == 0 || i + 1 == d[0] || j + 1 == d[1] || k + 1 == d[2])
                    s[i + d[0] * (j + d[1] * k)] = value;
}

/// Sum of random Gaussians in index space, positive inside at iso 0.
inline Volume gaussian_blobs(std::uint64_t seed, std::array<std::size_t, 3> dims, int count) {
    std::mt19937_64 rng(seed);
    std::uniform_real_distribution<double> u(0.0, 1.0);
    struct Blob {
        double c[3], s, w;
    };
    std::vector<Blob> blobs;
    for (int n = 0; n < count; ++n) {
        Blob b{};
        for (int a = 0; a < 3; ++a) b.c[a] = u(rng) * double(dims[a] - 1);
        b.s = 1.0 + 0.15 * double(dims[0]) * u(rng);
        b.w = (u(rng) < 0.25 ? -0.7 : 1.0) * (0.5 + u(rng));
        blobs.push_back(b);
    }
    return float_volume(dims, [&](double x, double y, double z) {
        double sum = -0.35;
        for (const Blob& b : blobs) {
            const double dx = x - b.c[0], dy = y - b.c[1], dz = z - b.c[2];
            sum += b.w * std::exp(-(dx * dx + dy * dy + dz * dz) / (2 * b.s * b.s));
        }
        return sum;
    });
}

/// White noise in [-1, 1].
inline Volume white_noise(std::uint64_t seed, std::array<std::size_t, 3> dims) {
    std::mt19937_64 rng(seed);
    std::uniform_real_distribution<double> u(-1.0, 1.0);
    return float_volume(dims, [&](double, double, double) { return u(rng); });
}

/// Blurs a float volume in place by `passes` passes of a 7-point average (each sample and its six
/// neighbours, clamped at the border). `levels` > 0: the last pass's averages are rounded to
/// multiples of 1 / levels before they are stored as floats.
inline void blur_7_point(Volume& v, int passes, double levels = 0) {
    const auto d = v.dims();
    float* s = static_cast<float*>(v.mutable_data());
    std::vector<float> next(v.sample_count());
    auto at = [&](std::size_t x, std::size_t y, std::size_t z) {
        return double(s[(z * d[1] + y) * d[0] + x]);
    };
    for (int p = 0; p < passes; ++p) {
        const bool round = levels > 0 && p + 1 == passes;
        for (std::size_t z = 0; z < d[2]; ++z)
            for (std::size_t y = 0; y < d[1]; ++y)
                for (std::size_t x = 0; x < d[0]; ++x) {
                    const double sum = at(x, y, z) + at(x ? x - 1 : x, y, z) +
                                       at(x + 1 < d[0] ? x + 1 : x, y, z) + at(x, y ? y - 1 : y, z) +
                                       at(x, y + 1 < d[1] ? y + 1 : y, z) + at(x, y, z ? z - 1 : z) +
                                       at(x, y, z + 1 < d[2] ? z + 1 : z);
                    const double mean = sum / 7;
                    next[(z * d[1] + y) * d[0] + x] =
                        float(round ? std::round(mean * levels) / levels : mean);
                }
        std::copy(next.begin(), next.end(), s);
    }
}

/// One volume of the rough campaign (bench/rough_campaign.cpp): white noise of a size and seed
/// given by `seed` and `levels`, blurred by `passes` 7-point passes, then, for levels > 0, rounded
/// to multiples of 1 / (levels * (passes + 1)), which puts many samples exactly at iso 0.
inline Volume rough_lattice_volume(int levels, int passes, int seed) {
    const std::size_t n = 16 + std::size_t(seed * 7 + levels) % 17;
    Volume v = white_noise(std::uint64_t(seed) * 1000 + std::uint64_t(levels) * 10 + std::uint64_t(passes),
                           {n, n + std::size_t(seed) % 3, n + 1});
    blur_7_point(v, passes);
    if (levels > 0) {
        const double q = double(levels) * (passes + 1);
        float* s = static_cast<float*>(v.mutable_data());
        for (std::size_t i = 0; i < v.sample_count(); ++i) s[i] = float(std::round(double(s[i]) * q) / q);
    }
    return v;
}

/// A u8 copy of a float volume: round(scale * v + offset), clamped to [0, 255].
inline Volume quantize_u8(const Volume& f, double scale, double offset) {
    Volume q(ScalarType::u8, f.dims());
    auto* dst = static_cast<std::uint8_t*>(q.mutable_data());
    for (std::size_t n = 0; n < f.sample_count(); ++n)
        dst[n] = static_cast<std::uint8_t>(std::clamp(std::round(scale * f.value(n) + offset), 0.0, 255.0));
    q.spacing = f.spacing;
    q.origin = f.origin;
    return q;
}

/// Six times the signed volume enclosed by a closed mesh (positive when normals point outward).
inline double signed_volume6(const Mesh& m) {
    double sum = 0;
    for (std::size_t t = 0; t < m.triangle_count(); ++t) {
        const float* a = &m.positions[3 * m.triangles[3 * t]];
        const float* b = &m.positions[3 * m.triangles[3 * t + 1]];
        const float* c = &m.positions[3 * m.triangles[3 * t + 2]];
        sum += double(a[0]) * (double(b[1]) * c[2] - double(b[2]) * c[1]) -
               double(a[1]) * (double(b[0]) * c[2] - double(b[2]) * c[0]) +
               double(a[2]) * (double(b[0]) * c[1] - double(b[1]) * c[0]);
    }
    return sum;
}

/// Euler characteristic V - E + F counted directly (unique undirected edges by sorting).
inline long long euler_direct(const Mesh& m) {
    std::vector<std::uint64_t> edges;
    std::vector<bool> used(m.vertex_count(), false);
    for (std::size_t t = 0; t < m.triangle_count(); ++t)
        for (int e = 0; e < 3; ++e) {
            std::uint64_t a = m.triangles[3 * t + e], b = m.triangles[3 * t + (e + 1) % 3];
            used[a] = true;
            if (a > b) std::swap(a, b);
            edges.push_back(a << 32 | b);
        }
    std::sort(edges.begin(), edges.end());
    const long long e = std::unique(edges.begin(), edges.end()) - edges.begin();
    const long long v = std::count(used.begin(), used.end(), true);
    return v - e + static_cast<long long>(m.triangle_count());
}

} // namespace warpcubes::testing
