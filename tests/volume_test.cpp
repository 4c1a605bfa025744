// Volume helpers: the finite sample range, against a plain loop, for every sample type.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <limits>
#include <random>

#include "warpcubes/volume.hpp"

using namespace warpcubes;

namespace {

template <class T> void fill_random(Volume& v, std::mt19937_64& rng, bool specials) {
    T* s = static_cast<T*>(v.mutable_data());
    for (std::size_t n = 0; n < v.sample_count(); ++n) {
        if constexpr (std::is_integral_v<T>) {
            s[n] = static_cast<T>(rng());
        } else {
            s[n] = static_cast<T>(std::uniform_real_distribution<double>(-1e6, 1e6)(rng));
            if (specials && rng() % 5 == 0) {
                const T special[] = {std::numeric_limits<T>::quiet_NaN(), std::numeric_limits<T>::infinity(),
                                     -std::numeric_limits<T>::infinity()};
                s[n] = special[rng() % 3];
            }
        }
    }
}

std::pair<double, double> plain_range(const Volume& v) {
    double lo = std::numeric_limits<double>::infinity(), hi = -lo;
    for (std::size_t n = 0; n < v.sample_count(); ++n) {
        const double x = v.value(n);
        if (!std::isfinite(x)) continue;
        lo = std::min(lo, x);
        hi = std::max(hi, x);
    }
    return {lo, hi};
}

} // namespace

TEST(FiniteSampleRange, EqualsAPlainLoopForEveryTypeAndThreadCount) {
    std::mt19937_64 rng(5);
    const ScalarType types[] = {ScalarType::u8,  ScalarType::i8,  ScalarType::u16, ScalarType::i16,
                                ScalarType::u32, ScalarType::i32, ScalarType::f32, ScalarType::f64};
    // Sizes below, at and above the chunk of 2^20 samples the work is split into.
    const std::array<std::size_t, 3> shapes[] = {{1, 1, 1}, {7, 5, 3}, {128, 128, 64}, {129, 128, 65}};
    for (ScalarType type : types) {
        for (const auto& dims : shapes) {
            Volume v(type, dims);
            visit_samples(v, [&](const auto* s) {
                using T = std::remove_cv_t<std::remove_pointer_t<decltype(s)>>;
                fill_random<T>(v, rng, true);
            });
            const auto expected = plain_range(v);
            for (unsigned threads : {1u, 2u, 5u}) {
                const auto [lo, hi] = finite_sample_range(v, threads);
                if (!std::isfinite(expected.first)) {
                    EXPECT_TRUE(std::isnan(lo) && std::isnan(hi)) << scalar_name(type);
                    continue;
                }
                EXPECT_EQ(lo, expected.first) << scalar_name(type) << " " << dims[0];
                EXPECT_EQ(hi, expected.second) << scalar_name(type) << " " << dims[0];
            }
        }
    }
}

TEST(FiniteSampleRange, NoFiniteSampleGivesNaNAndExtremesCount) {
    Volume v(ScalarType::f32, {300, 300, 20});
    float* s = static_cast<float*>(v.mutable_data());
    for (std::size_t n = 0; n < v.sample_count(); ++n)
        s[n] = n % 2 ? std::numeric_limits<float>::infinity() : std::numeric_limits<float>::quiet_NaN();
    auto [lo, hi] = finite_sample_range(v, 2);
    EXPECT_TRUE(std::isnan(lo) && std::isnan(hi));
    // The largest finite floats are finite; a single finite sample is the whole range.
    s[v.sample_count() - 1] = std::numeric_limits<float>::max();
    s[1234567] = -std::numeric_limits<float>::max();
    std::tie(lo, hi) = finite_sample_range(v, 2);
    EXPECT_EQ(lo, -double(std::numeric_limits<float>::max()));
    EXPECT_EQ(hi, double(std::numeric_limits<float>::max()));
}
