// The inside test in the samples' own type against its definition, double(value) >= iso, at and
// around every kind of threshold: exact, between two floats, beyond the type's range, NaN, infinities.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <limits>
#include <random>
#include <vector>

#include "classify.hpp"

using warpcubes::detail::InsideTest;

namespace {

template <class T> std::vector<T> probe_values(const std::vector<double>& isos, std::mt19937_64& rng) {
    using L = std::numeric_limits<T>;
    std::vector<T> v{L::lowest(), L::max(), T(0), T(1)};
    if constexpr (std::is_floating_point_v<T>) {
        v.insert(v.end(), {L::infinity(), -L::infinity(), L::quiet_NaN(), L::denorm_min(), -L::denorm_min(),
                           L::min(), T(-0.0)});
    } else {
        v.push_back(T(L::min() + 1));
        v.push_back(T(L::max() - 1));
    }
    // Every iso's nearest values of T and their neighbours.
    for (double iso : isos) {
        if (!std::isfinite(iso) || iso < double(L::lowest()) || iso > double(L::max())) continue;
        const T near = static_cast<T>(iso);
        v.push_back(near);
        if constexpr (std::is_floating_point_v<T>) {
            v.push_back(std::nextafter(near, L::infinity()));
            v.push_back(std::nextafter(near, -L::infinity()));
        } else {
            if (near < L::max()) v.push_back(T(near + 1));
            if (near > L::lowest()) v.push_back(T(near - 1));
        }
    }
    for (int n = 0; n < 2000; ++n) {
        if constexpr (std::is_floating_point_v<T>)
            v.push_back(static_cast<T>(std::uniform_real_distribution<double>(-300, 300)(rng)));
        else
            v.push_back(static_cast<T>(rng()));
    }
    return v;
}

template <class T> void check_type(const char* name) {
    std::mt19937_64 rng(3);
    std::vector<double> isos{0.0,
                             -0.0,
                             0.5,
                             1.0 / 3.0,
                             -1.0 / 3.0,
                             127.5,
                             127.0,
                             -128.0,
                             -128.5,
                             255.0,
                             255.5,
                             65535,
                             1e-45,
                             1e-46,
                             -1e-46,
                             3e38,
                             3.5e38,
                             -3.5e38,
                             1e300,
                             -1e300,
                             std::numeric_limits<double>::infinity(),
                             -std::numeric_limits<double>::infinity(),
                             std::numeric_limits<double>::quiet_NaN(),
                             double(std::numeric_limits<float>::max()),
                             std::nextafter(double(std::numeric_limits<float>::max()), 1e300),
                             std::nextafter(1.0, 2.0),
                             std::nextafter(1.0, 0.0)};
    for (int n = 0; n < 200; ++n) isos.push_back(std::uniform_real_distribution<double>(-300, 300)(rng));
    const std::vector<T> values = probe_values<T>(isos, rng);
    std::vector<std::uint8_t> flags(values.size());
    for (double iso : isos) {
        const InsideTest<T> inside(iso);
        inside.classify(values.data(), flags.data(), values.size());
        for (std::size_t n = 0; n < values.size(); ++n) {
            const bool expected = static_cast<double>(values[n]) >= iso;
            ASSERT_EQ(inside(values[n]), expected) << name << " value " << +values[n] << " iso " << iso;
            ASSERT_EQ(flags[n], expected ? 1 : 0) << name << " value " << +values[n] << " iso " << iso;
        }
    }
}

} // namespace

TEST(InsideTest, AgreesWithTheDoubleComparisonForEveryType) {
    check_type<std::uint8_t>("u8");
    check_type<std::int8_t>("i8");
    check_type<std::uint16_t>("u16");
    check_type<std::int16_t>("i16");
    check_type<std::uint32_t>("u32");
    check_type<std::int32_t>("i32");
    check_type<float>("f32");
    check_type<double>("f64");
}
