// Inside/outside classification of samples, `double(value) >= iso`, computed in the samples' own type
// so that a loop over a row of samples vectorises: for floats against the smallest float that is at
// least iso, for integers against iso rounded up. NaN is outside either way.
#pragma once

#include <cmath>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <type_traits>

namespace warpcubes::detail {

template <class T> class InsideTest {
public:
    explicit InsideTest(double iso) {
        using L = std::numeric_limits<T>;
        if constexpr (std::is_integral_v<T>) {
            const double t = std::ceil(iso);
            if (std::isnan(iso) || t > double(L::max())) {
                kind_ = Kind::none;
            } else if (t <= double(L::min())) {
                kind_ = Kind::all;
            } else {
                threshold_ = static_cast<T>(t);
            }
        } else if constexpr (std::is_same_v<T, double>) {
            threshold_ = iso;
        } else {
            // Floats: the conversion of a double beyond the float range is undefined, so the ends
            // are taken apart first.
            if (std::isnan(iso)) {
                kind_ = Kind::none;
            } else if (iso > double(L::max())) {
                threshold_ = L::infinity(); // only +inf reaches an iso beyond every finite float
            } else if (iso < -double(L::max())) {
                threshold_ = iso == -std::numeric_limits<double>::infinity() ? -L::infinity() : L::lowest();
            } else {
                T f = static_cast<T>(iso);
                if (double(f) < iso) f = std::nextafter(f, L::infinity());
                threshold_ = f;
            }
        }
    }

    bool operator()(T value) const {
        if constexpr (std::is_integral_v<T>) {
            if (kind_ != Kind::compare) return kind_ == Kind::all;
        } else {
            if (kind_ == Kind::none) return false;
        }
        return value >= threshold_;
    }

    /// flags[i] = 1 when values[i] is inside, 0 when not, for i < n.
    void classify(const T* values, std::uint8_t* flags, std::size_t n) const {
        if (kind_ != Kind::compare) {
            for (std::size_t i = 0; i < n; ++i) flags[i] = kind_ == Kind::all;
            return;
        }
        const T t = threshold_;
        for (std::size_t i = 0; i < n; ++i) flags[i] = values[i] >= t;
    }

private:
    enum class Kind { compare, none, all };
    Kind kind_ = Kind::compare;
    T threshold_{};
};

} // namespace warpcubes::detail
