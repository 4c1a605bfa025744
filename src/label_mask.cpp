// The mask of some labels, and its Gaussian blur: three separable passes (x along rows, y across
// the rows of a layer, z across the layers of a row of layers), each parallel over independent
// lines, so that the result does not depend on the thread count.
#include "warpcubes/label_mask.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <memory>
#include <string>
#include <type_traits>
#include <vector>

#include "parallel.hpp"
#include "warpcubes/error.hpp"
#include "warpcubes/mesh.hpp"

namespace warpcubes {

namespace {

/// Writes 1 or 0 per sample into `out` (u8 or f32); returns the number of ones.
template <class Out>
std::uint64_t fill_mask(const Volume& volume, std::span<const double> labels, unsigned workers, Out* out) {
    const std::size_t count = volume.sample_count();
    std::vector<std::uint64_t> found(workers, 0);
    visit_samples(volume, [&](const auto* in) {
        using T = std::remove_cv_t<std::remove_pointer_t<decltype(in)>>;
        if constexpr (std::is_integral_v<T> && sizeof(T) <= 2) {
            // 8- and 16-bit samples: one table entry per value.
            constexpr double lowest = double(std::numeric_limits<T>::min());
            constexpr std::size_t values = std::size_t{1} << (8 * sizeof(T));
            std::vector<std::uint8_t> table(values, 0);
            for (double l : labels)
                if (l == std::floor(l) && l >= lowest && l < lowest + double(values))
                    table[static_cast<std::size_t>(l - lowest)] = 1;
            detail::parallel_ranges(count, workers, [&](std::size_t w, std::size_t n0, std::size_t n1) {
                std::uint64_t hits = 0;
                for (std::size_t n = n0; n < n1; ++n) {
                    const std::uint8_t m = table[static_cast<std::size_t>(double(in[n]) - lowest)];
                    out[n] = static_cast<Out>(m);
                    hits += m;
                }
                found[w] = hits;
            });
        } else {
            // Wider samples, compared as doubles (exact for all of them).
            detail::parallel_ranges(count, workers, [&](std::size_t w, std::size_t n0, std::size_t n1) {
                std::uint64_t hits = 0;
                for (std::size_t n = n0; n < n1; ++n) {
                    const double x = double(in[n]);
                    bool m = false;
                    for (double l : labels) m |= x == l;
                    out[n] = static_cast<Out>(m);
                    hits += m;
                }
                found[w] = hits;
            });
        }
    });
    std::uint64_t matched = 0;
    for (std::uint64_t f : found) matched += f;
    return matched;
}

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

/// One blur pass over `lines` independent lines of `length` samples, `step` apart along the line;
/// line l starts at first(l) and is `width` contiguous lanes wide (all blurred at once).
template <class First>
void blur_lines(float* data, std::size_t lines, std::size_t length, std::size_t step, std::size_t width,
                const std::vector<float>& w, unsigned workers, First&& first) {
    const auto radius = static_cast<std::ptrdiff_t>(w.size() - 1);
    const auto last = static_cast<std::ptrdiff_t>(length) - 1;
    detail::parallel_for(lines, workers, [&](std::size_t l0, std::size_t l1) {
        std::vector<float> line(length * width);
        for (std::size_t l = l0; l < l1; ++l) {
            float* base = data + first(l);
            for (std::size_t i = 0; i < length; ++i)
                std::copy_n(base + i * step, width, line.data() + i * width);
            for (std::ptrdiff_t i = 0; i <= last; ++i) {
                float* out = base + std::size_t(i) * step;
                const float* centre = line.data() + std::size_t(i) * width;
                for (std::size_t x = 0; x < width; ++x) out[x] = w[0] * centre[x];
                for (std::ptrdiff_t r = 1; r <= radius; ++r) {
                    const float* below =
                        line.data() + std::size_t(std::max<std::ptrdiff_t>(i - r, 0)) * width;
                    const float* above = line.data() + std::size_t(std::min(i + r, last)) * width;
                    const float weight = w[std::size_t(r)];
                    for (std::size_t x = 0; x < width; ++x) out[x] += weight * (below[x] + above[x]);
                }
            }
        }
    });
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
            const float* centre = line.data() + radius;
            for (std::size_t i = 0; i < nx; ++i) {
                float sum = w[0] * centre[i];
                for (std::size_t k = 1; k <= radius; ++k) sum += w[k] * (centre[i - k] + centre[i + k]);
                row[i] = sum;
            }
        }
    });
}

} // namespace

LabelMask label_mask(const Volume& volume, std::span<const double> labels, const LabelMaskOptions& options) {
    if (labels.empty()) throw InputError("label mask: no label given");
    for (double l : labels)
        if (!std::isfinite(l))
            throw InputError("label mask: a label must be a finite number, not " + std::to_string(l));
    const double sigma = options.smooth_sigma;
    if (!(sigma >= 0 && sigma <= 64))
        throw InputError("label mask: the smoothing sigma must be 0 to 64 samples, not " +
                         std::to_string(sigma));
    const unsigned workers = detail::resolve_threads(options.threads);
    const auto& d = volume.dims();
    const std::size_t count = volume.sample_count();
    const bool smooth = sigma > 0;
    const ScalarType type = smooth ? ScalarType::f32 : ScalarType::u8;
    // Every sample is written below, on all threads (their pages fault in there): no zero fill.
    const std::size_t bytes = count * scalar_size(type);
    std::shared_ptr<unsigned char[]> storage(new unsigned char[bytes]);
    detail::advise_huge_pages(storage.get(), bytes);
    LabelMask mask;
    if (!smooth) {
        mask.matched = fill_mask(volume, labels, workers, storage.get());
    } else {
        auto* f = reinterpret_cast<float*>(storage.get());
        mask.matched = fill_mask(volume, labels, workers, f);
        const std::vector<float> w = gaussian_weights(sigma);
        const std::size_t nx = d[0], ny = d[1], nz = d[2];
        if (count > 0) {
            // x: each row; y: each layer, its rows as lanes; z: each row index j, the rows (j, k)
            // of every layer k as lanes.
            blur_rows(f, ny * nz, nx, w, workers);
            blur_lines(f, nz, ny, nx, nx, w, workers, [&](std::size_t k) { return k * nx * ny; });
            blur_lines(f, ny, nz, nx * ny, nx, w, workers, [&](std::size_t j) { return j * nx; });
        }
    }
    mask.volume = Volume::view(type, d, storage.get(), storage);
    mask.volume.spacing = volume.spacing;
    mask.volume.origin = volume.origin;
    mask.volume.description = volume.description;
    return mask;
}

} // namespace warpcubes
