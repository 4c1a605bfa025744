#include "warpcubes/subsample_volume.hpp"

#include <cstring>
#include <memory>
#include <type_traits>

#include "parallel.hpp"
#include "unfilled_volume.hpp"
#include "warpcubes/error.hpp"

namespace warpcubes {

Volume subsample_volume(const Volume& volume, std::size_t step, unsigned threads) {
    if (step == 0) throw InputError("subsampling: the step must be at least 1");
    const auto& d = volume.dims();
    std::array<std::size_t, 3> out_dims{};
    for (int a = 0; a < 3; ++a) out_dims[a] = d[a] == 0 ? 0 : (d[a] - 1) / step + 1;
    detail::UnfilledVolume out = detail::unfilled_volume(volume.type(), out_dims, volume);
    for (int a = 0; a < 3; ++a) out.volume.spacing[a] = volume.spacing[a] * double(step);
    visit_samples(volume, [&](const auto* in) {
        using T = std::remove_cv_t<std::remove_pointer_t<decltype(in)>>;
        T* samples = static_cast<T*>(out.samples);
        const std::size_t nx = out_dims[0], ny = out_dims[1];
        // Each output layer on its own: its rows read every step-th sample of every step-th row.
        detail::parallel_for(out_dims[2], threads, [&](std::size_t k0, std::size_t k1) {
            for (std::size_t k = k0; k < k1; ++k)
                for (std::size_t j = 0; j < ny; ++j) {
                    const T* row = in + d[0] * (j * step + d[1] * (k * step));
                    T* to = samples + nx * (j + ny * k);
                    for (std::size_t i = 0; i < nx; ++i) to[i] = row[i * step];
                }
        });
    });
    return out.volume;
}

} // namespace warpcubes
