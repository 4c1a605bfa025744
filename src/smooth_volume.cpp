// The Gaussian blur: three separable passes (x along each row; y across the rows of each layer; z
// across the layers, for each row index), each parallel over independent lines, so that the result
// does not depend on the thread count.
#include "warpcubes/smooth_volume.hpp"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <limits>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "parallel.hpp"
#include "unfilled_volume.hpp"
#include "warpcubes/error.hpp"

namespace warpcubes {

namespace {

/// The normalised Gaussian weights w[0..radius] (w[-r] = w[r]).
std::vector<float> gaussian_weights(double sigma) {
    const auto radius = static_cast<std::size_t>(std::ceil(3.0 * sigma));
    std::vector<double> w(radius + 1);
    double sum = 0;
    for (std::size_t r = 0; r <= radius; ++r) {
        w[r] = std::exp(-0.5 * double(r * r) / (sigma * sigma));
        sum += r == 0 ? w[r] : 2 * w[r];
    }
    std::vector<float> out(radius + 1);
    for (std::size_t r = 0; r <= radius; ++r) out[r] = static_cast<float>(w[r] / sum);
    return out;
}

/// The blur along x: each row padded with its end samples, then every output from the padded row.
void blur_rows(float* data, std::size_t rows, std::size_t nx, const std::vector<float>& w, unsigned workers) {
    const std::size_t radius = w.size() - 1;
    detail::parallel_for(rows, workers, [&](std::size_t r0, std::size_t r1) {
        std::vector<float> line(nx + 2 * radius);
        for (std::size_t r = r0; r < r1; ++r) {
            float* row = data + r * nx;
            std::fill_n(line.begin(), radius, row[0]);
            std::copy_n(row, nx, line.begin() + std::ptrdiff_t(radius));
            std::fill_n(line.begin() + std::ptrdiff_t(radius + nx), radius, row[nx - 1]);
            for (std::size_t i = 0; i < nx; ++i) {
                const float* centre = line.data() + radius + i;
                float sum = w[0] * centre[0];
                for (std::size_t k = 1; k <= radius; ++k)
                    sum += w[k] * (centre[-std::ptrdiff_t(k)] + centre[std::ptrdiff_t(k)]);
                row[i] = sum;
            }
        }
    });
}

/// The blur across rows: `lines` independent lines of `length` rows of `nx` samples, `step` apart;
/// line l's first row starts at first(l). All nx lanes of a row are blurred at once.
template <class First>
void blur_across(float* data, std::size_t lines, std::size_t length, std::size_t step, std::size_t nx,
                 const std::vector<float>& w, unsigned workers, First&& first) {
    const auto radius = static_cast<std::ptrdiff_t>(w.size() - 1);
    const auto last = static_cast<std::ptrdiff_t>(length) - 1;
    detail::parallel_for(lines, workers, [&](std::size_t l0, std::size_t l1) {
        std::vector<float> line(length * nx);
        for (std::size_t l = l0; l < l1; ++l) {
            float* base = data + first(l);
            for (std::size_t i = 0; i < length; ++i) std::copy_n(base + i * step, nx, line.data() + i * nx);
            for (std::ptrdiff_t i = 0; i <= last; ++i) {
                float* out = base + std::size_t(i) * step;
                const float* centre = line.data() + std::size_t(i) * nx;
                for (std::size_t x = 0; x < nx; ++x) out[x] = w[0] * centre[x];
                for (std::ptrdiff_t r = 1; r <= radius; ++r) {
                    const float* below = line.data() + std::size_t(std::max<std::ptrdiff_t>(i - r, 0)) * nx;
                    const float* above = line.data() + std::size_t(std::min(i + r, last)) * nx;
                    const float weight = w[std::size_t(r)];
                    for (std::size_t x = 0; x < nx; ++x) out[x] += weight * (below[x] + above[x]);
                }
            }
        }
    });
}

} // namespace

Volume smooth_volume(const Volume& volume, double sigma, unsigned threads) {
    return smooth_volume(volume, {sigma, sigma, sigma}, threads);
}

std::array<double, 3> world_sigmas(const Volume& volume, double world_sigma) {
    std::array<double, 3> sigmas{};
    for (int a = 0; a < 3; ++a) sigmas[a] = world_sigma / std::abs(volume.spacing[a]);
    return sigmas;
}

Volume smooth_volume(const Volume& volume, const std::array<double, 3>& sigmas, unsigned threads) {
    for (double sigma : sigmas)
        if (!(sigma > 0 && sigma <= 64))
            throw InputError("smoothing: sigma must be in (0, 64] samples, not " + std::to_string(sigma));
    const unsigned workers = detail::resolve_threads(threads);
    const auto& d = volume.dims();
    const std::size_t count = volume.sample_count();
    // Every sample is written below, on all threads.
    detail::UnfilledVolume out = detail::unfilled_volume(ScalarType::f32, d, volume);
    auto* f = static_cast<float*>(out.samples);
    std::atomic<bool> non_finite{false};
    visit_samples(volume, [&](const auto* in) {
        detail::parallel_for(count, workers, [&](std::size_t n0, std::size_t n1) {
            bool seen = false;
            for (std::size_t n = n0; n < n1; ++n) {
                f[n] = static_cast<float>(in[n]);
                seen |= !std::isfinite(f[n]);
            }
            if (seen) non_finite.store(true, std::memory_order_relaxed);
        });
    });
    if (non_finite.load()) {
        // In f32: a finite sample of a wider type may round to infinity there too.
        Volume copy = Volume::view(ScalarType::f32, d, f);
        const std::pair<double, double> range = finite_sample_range(copy, workers);
        const bool any = std::isfinite(range.first);
        const double lo = any ? range.first : 0.0, hi = any ? range.second : 0.0;
        detail::parallel_for(count, workers, [&](std::size_t n0, std::size_t n1) {
            for (std::size_t n = n0; n < n1; ++n)
                if (!std::isfinite(f[n])) f[n] = static_cast<float>(f[n] > 0 ? hi : lo);
        });
    }
    if (count > 0) {
        const std::size_t nx = d[0], ny = d[1], nz = d[2];
        blur_rows(f, ny * nz, nx, gaussian_weights(sigmas[0]), workers);
        blur_across(f, nz, ny, nx, nx, gaussian_weights(sigmas[1]), workers,
                    [&](std::size_t k) { return k * nx * ny; });
        blur_across(f, ny, nz, nx * ny, nx, gaussian_weights(sigmas[2]), workers,
                    [&](std::size_t j) { return j * nx; });
    }
    return out.volume;
}

} // namespace warpcubes
