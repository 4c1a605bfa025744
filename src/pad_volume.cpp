#include "warpcubes/pad_volume.hpp"

#include <cmath>
#include <limits>
#include <memory>
#include <string>
#include <type_traits>

#include "parallel.hpp"
#include "unfilled_volume.hpp"
#include "warpcubes/error.hpp"
#include "warpcubes/mesh.hpp"

namespace warpcubes {

ScalarType padded_type(ScalarType type) {
    return type == ScalarType::u32 || type == ScalarType::i32 || type == ScalarType::f64 ? ScalarType::f64
                                                                                         : ScalarType::f32;
}

Volume pad_with_outside(const Volume& volume, double iso, unsigned threads) {
    if (!std::isfinite(iso))
        throw InputError("closing the surface at the border needs a finite iso value, not " +
                         std::to_string(iso));
    const auto& d = volume.dims();
    const std::array<std::size_t, 3> padded_dims{d[0] + 2, d[1] + 2, d[2] + 2};
    const ScalarType type = padded_type(volume.type());
    // Every sample is written below, once, on all threads.
    detail::UnfilledVolume padded = detail::unfilled_volume(type, padded_dims, volume);
    padded.volume.origin = volume.grid_to_world()({-1.0, -1.0, -1.0});
    auto fill = [&](auto* out) {
        using Out = std::remove_pointer_t<decltype(out)>;
        // Below iso in the padded type (the largest value of it below iso, where iso itself is one).
        Out below = static_cast<Out>(iso);
        while (!(double(below) < iso)) below = std::nextafter(below, -std::numeric_limits<Out>::infinity());
        // The sample beside a face sample of value x: outside, and crossed half-way from x when x is inside.
        auto beside = [&](Out x) -> Out {
            if (!(double(x) >= iso)) return x; // outside (NaN included): a copy
            const Out mirror = static_cast<Out>(2.0 * iso - double(x));
            return double(mirror) < iso ? mirror : below;
        };
        const std::size_t px = padded_dims[0], py = padded_dims[1], pz = padded_dims[2];
        if (d[0] == 0 || d[1] == 0 || d[2] == 0) {
            for (std::size_t n = 0; n < px * py * pz; ++n) out[n] = below;
            return;
        }
        auto at = [&](std::size_t i, std::size_t j, std::size_t k) -> Out& {
            return out[i + px * (j + py * k)];
        };
        visit_samples(volume, [&](const auto* in) {
            auto input_row = [&](std::size_t j, std::size_t k) { return in + d[0] * (j + d[1] * k); };
            // Each layer of the padded volume on its own. The first and the last: outside, but beside
            // the input's first and last layers. The others: the input's layer, framed by the samples
            // beside its faces, with outside samples at the frame's four corners.
            detail::parallel_for(pz, threads, [&](std::size_t k0, std::size_t k1) {
                for (std::size_t k = k0; k < k1; ++k) {
                    if (k == 0 || k + 1 == pz) {
                        for (std::size_t n = 0; n < px * py; ++n) out[px * py * k + n] = below;
                        const std::size_t from = k == 0 ? 0 : d[2] - 1;
                        for (std::size_t j = 0; j < d[1]; ++j) {
                            const auto* src = input_row(j, from);
                            for (std::size_t i = 0; i < d[0]; ++i)
                                at(i + 1, j + 1, k) = beside(static_cast<Out>(src[i]));
                        }
                        continue;
                    }
                    for (std::size_t j = 0; j < d[1]; ++j) {
                        Out* row = &at(1, j + 1, k);
                        const auto* src = input_row(j, k - 1);
                        for (std::size_t i = 0; i < d[0]; ++i) row[i] = static_cast<Out>(src[i]);
                        at(0, j + 1, k) = beside(row[0]);
                        at(px - 1, j + 1, k) = beside(row[d[0] - 1]);
                    }
                    for (std::size_t i = 0; i < d[0]; ++i) {
                        at(i + 1, 0, k) = beside(at(i + 1, 1, k));
                        at(i + 1, py - 1, k) = beside(at(i + 1, py - 2, k));
                    }
                    at(0, 0, k) = at(px - 1, 0, k) = at(0, py - 1, k) = at(px - 1, py - 1, k) = below;
                }
            });
        });
    };
    if (type == ScalarType::f64)
        fill(static_cast<double*>(padded.samples));
    else
        fill(static_cast<float*>(padded.samples));
    return padded.volume;
}

} // namespace warpcubes
