// Inside/outside classification of samples, `double(value) >= iso`, computed in the samples' own type
// so that a loop over a row of samples vectorises: for floats against the smallest float that is at
// least iso, for integers against iso rounded up. NaN is outside either way.
#pragma once

#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <limits>
#include <type_traits>

// (Not under ThreadSanitizer: the clone's resolver runs while the program is being loaded, before
// the sanitizer's runtime is ready for the instrumented code.)
#if defined(__GNUC__) && !defined(__clang__) && defined(__x86_64__) && defined(__linux__) &&                 \
    !defined(__SANITIZE_THREAD__)
#define WARPCUBES_SIMD_CLONES __attribute__((target_clones("avx2", "default")))
#else
#define WARPCUBES_SIMD_CLONES
#endif

namespace warpcubes::detail {

template <class T> class InsideTest {
public:
    explicit InsideTest(double iso) {
        using L = std::numeric_limits<T>;
        if constexpr (std::is_integral_v<T>) {
            // No integer reaches a NaN iso or one above the type's range; every one reaches one below it.
            const double t = std::ceil(iso);
            none_ = std::isnan(iso) || t > double(L::max());
            threshold_ = none_ || t <= double(L::min()) ? L::min() : static_cast<T>(t);
        } else if constexpr (std::is_same_v<T, double>) {
            threshold_ = iso;
        } else if (std::isnan(iso)) {
            threshold_ = L::quiet_NaN(); // compares false with every value, as iso does
        } else if (iso > double(L::max())) {
            // Converting a double beyond the float range is undefined, so the ends are taken apart.
            threshold_ = L::infinity(); // only +inf reaches an iso beyond every finite float
        } else if (iso < -double(L::max())) {
            threshold_ = iso == -std::numeric_limits<double>::infinity() ? -L::infinity() : L::lowest();
        } else {
            T f = static_cast<T>(iso);
            if (double(f) < iso) f = std::nextafter(f, L::infinity());
            threshold_ = f;
        }
    }

    bool operator()(T value) const { return !none_ && value >= threshold_; }

    /// flags[i] = 1 when values[i] is inside, 0 when not, for i < n. Made for AVX2 too where the
    /// compiler can, chosen when the program starts by what the processor has (twice the samples
    /// per instruction in the pass that reads every sample).
    WARPCUBES_SIMD_CLONES
    void classify(const T* values, std::uint8_t* flags, std::size_t n) const {
        if (none_) {
            std::memset(flags, 0, n);
            return;
        }
        const T t = threshold_;
        for (std::size_t i = 0; i < n; ++i) flags[i] = values[i] >= t;
    }

private:
    bool none_ = false;
    T threshold_{};
};

} // namespace warpcubes::detail
