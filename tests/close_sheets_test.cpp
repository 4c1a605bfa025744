// Finding where two sheets of the surface come close (src/close_sheets.hpp), against counts taken
// from the samples here.
#include <gtest/gtest.h>

#include <cmath>

#include "close_sheets.hpp"
#include "test_volumes.hpp"
#include "warp_mesh.hpp"
#include "warpcubes/extract.hpp"

namespace warpcubes {
namespace {

using testing::float_volume;

detail::CloseSheets close_sheets_of(const Volume& v, double iso) {
    ExtractOptions o;
    o.iso = iso;
    Mesh mesh = marching_cubes(v, o);
    detail::WarpMesh m(mesh, v.dims(), 1);
    return detail::find_close_sheets(m, v.dims());
}

// Pairs of sign changes (value >= 0 or not) at most close_sheet_samples apart, one after the other,
// on the grid lines along `axis`, counted from the samples.
std::uint64_t close_pairs_along(const Volume& v, int axis) {
    const auto d = v.dims();
    const float* s = static_cast<const float*>(v.data());
    const int u = (axis + 1) % 3, w = (axis + 2) % 3;
    std::uint64_t pairs = 0;
    for (std::size_t b = 0; b < d[std::size_t(w)]; ++b)
        for (std::size_t a = 0; a < d[std::size_t(u)]; ++a) {
            long last = -100;
            for (std::size_t t = 0; t + 1 < d[std::size_t(axis)]; ++t) {
                auto inside = [&](std::size_t along) {
                    std::size_t p[3];
                    p[axis] = along, p[u] = a, p[w] = b;
                    return s[p[0] + d[0] * (p[1] + d[1] * p[2])] >= 0;
                };
                if (inside(t) == inside(t + 1)) continue;
                pairs += long(t) - last <= long(detail::close_sheet_samples);
                last = long(t);
            }
        }
    return pairs;
}

// A slab 2.5 voxels thick, tilted so that its normal is within 25 degrees of z: every z line
// through it crosses both faces about 2.7 samples apart, and no x or y line crosses both within
// four samples (nor at an angle steep enough). The places are the z lines with two sign changes at
// most four samples apart, counted from the samples.
TEST(CloseSheets, EveryLineThroughAThinSlabIsAPlace) {
    const double n[3] = {0.3, 0.2, std::sqrt(1 - 0.3 * 0.3 - 0.2 * 0.2)};
    const Volume v = float_volume({40, 40, 80}, [&](double x, double y, double z) {
        const double d = n[0] * (x - 19.6) + n[1] * (y - 20.3) + n[2] * (z - 40.2);
        return 1.25 - std::abs(d);
    });
    const std::uint64_t expected = close_pairs_along(v, 2);
    ASSERT_GT(expected, 1000u);
    EXPECT_EQ(close_pairs_along(v, 0) + close_pairs_along(v, 1), 0u);
    const detail::CloseSheets close = close_sheets_of(v, 0.0);
    EXPECT_EQ(close.places, expected);
    // Near the slab, and far from it: it lies within z = 30..51 (blocks 3-6 of 8 samples), and the
    // blocks next to those count as near.
    EXPECT_TRUE(close.near({20, 20, 40}));
    EXPECT_FALSE(close.near({20, 20, 4}));
    EXPECT_FALSE(close.near({20, 20, 76}));
}

// The same across x, next to the volume's first sample: the x lines of the first row of the first
// layer count too.
TEST(CloseSheets, AThinSlabAtTheGridsCornerIsFoundOnEveryLine) {
    const double n[3] = {std::sqrt(1 - 0.2 * 0.2 - 0.25 * 0.25), 0.2, 0.25};
    const Volume v = float_volume({24, 16, 12}, [&](double x, double y, double z) {
        const double d = n[0] * (x - 4.1) + n[1] * (y - 8.2) + n[2] * (z - 6.3);
        return 1.25 - std::abs(d);
    });
    const std::uint64_t expected = close_pairs_along(v, 0);
    ASSERT_EQ(expected, 16u * 12u);
    EXPECT_EQ(close_sheets_of(v, 0.0).places, expected);
}

// One sample exactly at iso among samples below it: Marching Cubes puts the six vertices around it
// at the sample itself, in eight triangles without area. Their fans have no direction, and each
// grid line through the sample, crossed on both sides of it, is a place (where sheets touch).
TEST(CloseSheets, ASampleAtIsoIsAPlaceOnEachLineThroughIt) {
    Volume v(ScalarType::u8, {12, 12, 12});
    auto* s = static_cast<std::uint8_t*>(v.mutable_data());
    for (std::size_t i = 0; i < v.sample_count(); ++i) s[i] = 0;
    s[5 + 12 * (5 + 12 * 5)] = 100;
    const detail::CloseSheets close = close_sheets_of(v, 100.0);
    EXPECT_EQ(close.places, 3u);
    EXPECT_TRUE(close.near({5, 5, 5}));
}

// A line that grazes a smooth surface crosses it twice close together; such places are not
// sheets coming close, and a sphere (the lines at its poles and equator graze it) has none.
TEST(CloseSheets, ASmoothSphereHasNone) {
    const Volume v = float_volume({64, 64, 64}, [](double x, double y, double z) {
        return 24.0 - std::sqrt((x - 31.7) * (x - 31.7) + (y - 32.2) * (y - 32.2) + (z - 31.9) * (z - 31.9));
    });
    // The grazing lines are there to be told apart: lines with two crossings within four samples.
    ASSERT_GT(close_pairs_along(v, 0) + close_pairs_along(v, 1) + close_pairs_along(v, 2), 0u);
    const detail::CloseSheets close = close_sheets_of(v, 0.0);
    EXPECT_EQ(close.places, 0u);
    EXPECT_FALSE(close.near({32, 32, 32}));
}

} // namespace
} // namespace warpcubes
