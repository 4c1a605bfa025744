#include "warpcubes/label_mask.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <memory>
#include <string>
#include <type_traits>
#include <unordered_set>
#include <vector>

#include "parallel.hpp"
#include "warpcubes/error.hpp"
#include "warpcubes/mesh.hpp"

namespace warpcubes {

namespace {

/// Writes 1 or 0 per sample into `out`; returns the number of ones.
std::uint64_t fill_mask(const Volume& volume, std::span<const double> labels, unsigned workers,
                        std::uint8_t* out) {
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
                    out[n] = static_cast<std::uint8_t>(m);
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
                    out[n] = static_cast<std::uint8_t>(m);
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

} // namespace

LabelMask label_mask(const Volume& volume, std::span<const double> labels, unsigned threads) {
    if (labels.empty()) throw InputError("label mask: no label given");
    for (double l : labels)
        if (!std::isfinite(l))
            throw InputError("label mask: a label must be a finite number, not " + std::to_string(l));
    const unsigned workers = detail::resolve_threads(threads);
    // Every sample is written below, on all threads (their pages fault in there): no zero fill.
    std::shared_ptr<std::uint8_t[]> storage(new std::uint8_t[volume.sample_count()]);
    detail::advise_huge_pages(storage.get(), volume.sample_count());
    LabelMask mask;
    mask.matched = fill_mask(volume, labels, workers, storage.get());
    mask.volume = Volume::view(ScalarType::u8, volume.dims(), storage.get(), storage);
    mask.volume.spacing = volume.spacing;
    mask.volume.origin = volume.origin;
    mask.volume.description = volume.description;
    return mask;
}

std::vector<double> label_values(const Volume& volume, std::size_t most, unsigned threads) {
    const unsigned workers = detail::resolve_threads(threads);
    const std::size_t count = volume.sample_count();
    // Per range, its distinct values (stopping once there are too many), then merged in order.
    std::vector<std::vector<double>> parts(workers);
    visit_samples(volume, [&](const auto* in) {
        using T = std::remove_cv_t<std::remove_pointer_t<decltype(in)>>;
        detail::parallel_ranges(count, workers, [&](std::size_t w, std::size_t n0, std::size_t n1) {
            std::vector<double>& out = parts[w];
            if constexpr (std::is_integral_v<T> && sizeof(T) <= 2) {
                constexpr double lowest = double(std::numeric_limits<T>::min());
                std::vector<std::uint8_t> seen(std::size_t{1} << (8 * sizeof(T)), 0);
                for (std::size_t n = n0; n < n1; ++n)
                    seen[static_cast<std::size_t>(double(in[n]) - lowest)] = 1;
                for (std::size_t x = 0; x < seen.size(); ++x)
                    if (seen[x]) out.push_back(double(x) + lowest);
            } else {
                std::unordered_set<double> seen;
                for (std::size_t n = n0; n < n1 && seen.size() <= most; ++n) {
                    const double x = double(in[n]);
                    if (std::isfinite(x)) seen.insert(x == 0 ? 0.0 : x); // -0 is 0
                }
                out.assign(seen.begin(), seen.end());
            }
        });
    });
    std::vector<double> all;
    for (const auto& p : parts) all.insert(all.end(), p.begin(), p.end());
    std::sort(all.begin(), all.end());
    all.erase(std::unique(all.begin(), all.end()), all.end());
    if (all.size() > most)
        throw InputError("more than " + std::to_string(most) + " distinct sample values: not a label map");
    return all;
}

} // namespace warpcubes
