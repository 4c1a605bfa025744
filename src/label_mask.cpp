#include "warpcubes/label_mask.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <memory>
#include <string>
#include <type_traits>
#include <unordered_set>
#include <utility>
#include <vector>

#include "parallel.hpp"
#include "unfilled_volume.hpp"
#include "warpcubes/error.hpp"

namespace warpcubes {

namespace {

/// Writes 1 or 0 per sample into `out`; returns the number of ones.
std::uint64_t fill_mask(const Volume& volume, std::span<const double> labels, unsigned workers,
                        std::uint8_t* out) {
    const std::size_t count = volume.sample_count();
    std::vector<std::uint64_t> found(workers, 0);
    visit_samples(volume, [&](const auto* in) {
        using T = std::remove_cv_t<std::remove_pointer_t<decltype(in)>>;
        // 8- and 16-bit samples: one table entry per value; wider ones compared as doubles (exact
        // for all of them).
        constexpr bool tabled = std::is_integral_v<T> && sizeof(T) <= 2;
        std::vector<std::uint8_t> table;
        if constexpr (tabled) {
            table.assign(std::size_t{1} << (8 * sizeof(T)), 0);
            for (double l : labels)
                if (l == std::floor(l) && l >= double(std::numeric_limits<T>::min()) &&
                    l <= double(std::numeric_limits<T>::max()))
                    table[static_cast<std::size_t>(static_cast<T>(l) - std::numeric_limits<T>::min())] = 1;
        }
        auto matches = [&](T x) -> std::uint8_t {
            if constexpr (tabled) {
                return table[static_cast<std::size_t>(x - std::numeric_limits<T>::min())];
            } else {
                bool m = false;
                for (double l : labels) m |= double(x) == l;
                return m;
            }
        };
        detail::parallel_ranges(count, workers, [&](std::size_t w, std::size_t n0, std::size_t n1) {
            std::uint64_t hits = 0;
            for (std::size_t n = n0; n < n1; ++n) {
                out[n] = matches(in[n]);
                hits += out[n];
            }
            found[w] = hits;
        });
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
    // Every sample is written below, on all threads.
    detail::UnfilledVolume out = detail::unfilled_volume(ScalarType::u8, volume.dims(), volume);
    LabelMask mask;
    mask.matched = fill_mask(volume, labels, workers, static_cast<std::uint8_t*>(out.samples));
    mask.volume = std::move(out.volume);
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
                constexpr auto lowest = std::numeric_limits<T>::min();
                std::vector<std::uint8_t> seen(std::size_t{1} << (8 * sizeof(T)), 0);
                for (std::size_t n = n0; n < n1; ++n) seen[static_cast<std::size_t>(in[n] - lowest)] = 1;
                for (std::size_t x = 0; x < seen.size(); ++x)
                    if (seen[x]) out.push_back(double(x) + double(lowest));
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
