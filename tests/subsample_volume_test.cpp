// A coarser grid (subsample_volume, --step): the samples kept, sample by sample, and their world
// positions.
#include <gtest/gtest.h>

#include <cstdint>
#include <random>

#include "warpcubes/error.hpp"
#include "warpcubes/subsample_volume.hpp"

namespace warpcubes {
namespace {

TEST(SubsampleVolume, KeepsEveryStepthSampleAtItsWorldPosition) {
    std::mt19937_64 rng(17);
    for (const std::array<std::size_t, 3> d :
         {std::array<std::size_t, 3>{11, 7, 9}, {1, 5, 8}, {16, 16, 3}}) {
        Volume v(ScalarType::u16, d);
        auto* s = static_cast<std::uint16_t*>(v.mutable_data());
        for (std::size_t n = 0; n < v.sample_count(); ++n) s[n] = static_cast<std::uint16_t>(rng());
        v.spacing = {0.5, -2.0, 1.25};
        v.origin = {3.0, 40.0, -7.0};
        v.description = "noise";
        for (std::size_t step : {1u, 2u, 3u, 4u, 20u}) {
            for (unsigned threads : {1u, 3u}) {
                const Volume c = subsample_volume(v, step, threads);
                ASSERT_EQ(c.type(), v.type());
                EXPECT_EQ(c.description, v.description);
                EXPECT_EQ(c.origin, v.origin);
                for (int a = 0; a < 3; ++a) {
                    EXPECT_EQ(c.dims()[a], (d[a] + step - 1) / step) << "axis " << a << " step " << step;
                    EXPECT_EQ(c.spacing[a], v.spacing[a] * double(step));
                }
                for (std::size_t k = 0; k < c.dims()[2]; ++k)
                    for (std::size_t j = 0; j < c.dims()[1]; ++j)
                        for (std::size_t i = 0; i < c.dims()[0]; ++i) {
                            ASSERT_EQ(c.value(i, j, k), v.value(i * step, j * step, k * step))
                                << i << " " << j << " " << k << " step " << step;
                            // The world position of the sample kept is the one it had.
                            for (int a = 0; a < 3; ++a) {
                                const std::size_t at[3] = {i, j, k};
                                EXPECT_DOUBLE_EQ(c.origin[a] + double(at[a]) * c.spacing[a],
                                                 v.origin[a] + double(at[a] * step) * v.spacing[a]);
                            }
                        }
            }
        }
    }
    EXPECT_THROW(subsample_volume(Volume(ScalarType::u8, {2, 2, 2}), 0), InputError);
}

} // namespace
} // namespace warpcubes
