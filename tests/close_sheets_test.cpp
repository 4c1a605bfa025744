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

// A slab 2.5 voxels thick, tilted so that its normal is within 25 degrees of z: every z line
// through it crosses both faces about 2.7 samples apart, and no x or y line crosses both within
// four samples (nor at an angle steep enough). Counted here from the samples: the z lines with two
// sign changes at most four samples apart.
TEST(CloseSheets, EveryLineThroughAThinSlabIsAPlace) {
    const double n[3] = {0.3, 0.2, std::sqrt(1 - 0.3 * 0.3 - 0.2 * 0.2)};
    const Volume v = float_volume({40, 40, 80}, [&](double x, double y, double z) {
        const double d = n[0] * (x - 19.6) + n[1] * (y - 20.3) + n[2] * (z - 40.2);
        return 1.25 - std::abs(d);
    });
    const float* s = static_cast<const float*>(v.data());
    std::uint64_t expected = 0;
    for (std::size_t j = 0; j < 40; ++j)
        for (std::size_t i = 0; i < 40; ++i) {
            int last = -100;
            for (int k = 0; k + 1 < 80; ++k) {
                const bool a = s[i + 40 * (j + 40 * std::size_t(k))] >= 0,
                           b = s[i + 40 * (j + 40 * std::size_t(k + 1))] >= 0;
                if (a == b) continue;
                expected += k - last <= int(detail::close_sheet_samples);
                last = k;
            }
        }
    ASSERT_GT(expected, 1000u);
    const detail::CloseSheets close = close_sheets_of(v, 0.0);
    EXPECT_EQ(close.places, expected);
    // Near the slab, and far from it: it lies within z = 30..51 (blocks 3-6 of 8 samples), and the
    // blocks next to those count as near.
    EXPECT_TRUE(close.near({20, 20, 40}));
    EXPECT_FALSE(close.near({20, 20, 4}));
    EXPECT_FALSE(close.near({20, 20, 76}));
}

// A line that grazes a smooth surface crosses it twice close together; such places are not
// sheets coming close, and a sphere (the lines at its poles and equator graze it) has none.
TEST(CloseSheets, ASmoothSphereHasNone) {
    std::uint64_t grazing = 0;
    const Volume v = float_volume({64, 64, 64}, [](double x, double y, double z) {
        return 24.0 - std::sqrt((x - 31.7) * (x - 31.7) + (y - 32.2) * (y - 32.2) + (z - 31.9) * (z - 31.9));
    });
    // The grazing lines are there to be told apart: x lines with two crossings within four samples.
    const float* s = static_cast<const float*>(v.data());
    for (std::size_t k = 0; k < 64; ++k)
        for (std::size_t j = 0; j < 64; ++j) {
            int last = -100;
            for (int i = 0; i + 1 < 64; ++i) {
                const bool a = s[std::size_t(i) + 64 * (j + 64 * k)] >= 0,
                           b = s[std::size_t(i) + 1 + 64 * (j + 64 * k)] >= 0;
                if (a == b) continue;
                grazing += i - last <= int(detail::close_sheet_samples);
                last = i;
            }
        }
    ASSERT_GT(grazing, 0u);
    const detail::CloseSheets close = close_sheets_of(v, 0.0);
    EXPECT_EQ(close.places, 0u);
    EXPECT_FALSE(close.near({32, 32, 32}));
}

} // namespace
} // namespace warpcubes
