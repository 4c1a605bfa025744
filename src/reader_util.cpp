#include "reader_util.hpp"

#include <charconv>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>

#include "file_util.hpp"

namespace warpcubes::detail {

std::string_view trim_blanks(std::string_view s) {
    auto blank = [](char c) { return c == ' ' || c == '\t' || c == '\r'; };
    while (!s.empty() && blank(s.front())) s.remove_prefix(1);
    while (!s.empty() && blank(s.back())) s.remove_suffix(1);
    return s;
}

std::vector<std::string_view> blank_words(std::string_view s) {
    std::vector<std::string_view> words;
    std::size_t i = 0;
    auto blank = [](char c) { return c == ' ' || c == '\t' || c == '\r'; };
    while (i < s.size()) {
        while (i < s.size() && blank(s[i])) ++i;
        const std::size_t start = i;
        while (i < s.size() && !blank(s[i])) ++i;
        if (i > start) words.push_back(s.substr(start, i - start));
    }
    return words;
}

bool parse_number(std::string_view s, double& value) {
    s = trim_blanks(s);
    if (!s.empty() && s.front() == '+') s.remove_prefix(1);
    if (s.empty()) return false;
    const auto [end, ec] = std::from_chars(s.data(), s.data() + s.size(), value);
    return ec == std::errc() && end == s.data() + s.size();
}

bool parse_integer(std::string_view s, long long& value) {
    s = trim_blanks(s);
    if (!s.empty() && s.front() == '+') s.remove_prefix(1);
    if (s.empty()) return false;
    const auto [end, ec] = std::from_chars(s.data(), s.data() + s.size(), value);
    return ec == std::errc() && end == s.data() + s.size();
}

bool equals_ignoring_case(std::string_view a, std::string_view b) {
    return a.size() == b.size() && to_lower(a) == to_lower(b);
}

bool path_ends_with(const std::string& path, std::string_view suffix) {
    const std::string lower = to_lower(path);
    return lower.size() >= suffix.size() &&
           lower.compare(lower.size() - suffix.size(), suffix.size(), suffix) == 0;
}

void check_signed_geometry(const std::string& prefix, const std::array<double, 3>& spacing,
                           const std::array<double, 3>& origin) {
    check_geometry(prefix, {std::abs(spacing[0]), std::abs(spacing[1]), std::abs(spacing[2])}, origin);
}

GridAxes grid_axes(const std::string& prefix, const double (&columns)[3][3]) {
    GridAxes out;
    bool aligned = true;
    double length[3];
    for (int axis = 0; axis < 3; ++axis) {
        const double* c = columns[axis];
        for (int row = 0; row < 3; ++row) {
            if (!std::isfinite(c[row])) throw_input_error(prefix, "orientation matrix must be finite");
        }
        length[axis] = std::sqrt(c[0] * c[0] + c[1] * c[1] + c[2] * c[2]);
        for (int row = 0; row < 3; ++row)
            if (row != axis && std::abs(c[row]) > 1e-6 * length[axis]) aligned = false;
        out.spacing[static_cast<std::size_t>(axis)] = c[axis];
    }
    if (aligned) return out; // a zero column gives a zero spacing, which check_signed_geometry refuses
    for (int axis = 0; axis < 3; ++axis) {
        if (!(length[axis] > 0))
            throw_input_error(prefix, "orientation matrix is singular (index axis " + std::to_string(axis) +
                                          " has no direction)");
        out.spacing[static_cast<std::size_t>(axis)] = length[axis];
        for (int row = 0; row < 3; ++row) out.axes[axis][row] = columns[axis][row] / length[axis];
    }
    if (!(std::abs(axes_determinant(out.axes)) > 1e-6))
        throw_input_error(prefix, "orientation matrix is singular (the index axes lie in one plane)");
    return out;
}

std::size_t chosen_frame(const std::string& path, std::uint64_t frames, std::optional<std::size_t> frame,
                         const std::string& described) {
    if (frames > 1 && !frame)
        throw_input_error(path, described + ": choose one with --frame N (0 to " +
                                    std::to_string(frames - 1) + ")");
    if (frame && *frame >= frames)
        throw_input_error(path, "--frame " + std::to_string(*frame) +
                                    " is past the last volume (the file has " + std::to_string(frames) +
                                    ", 0 to " + std::to_string(frames - 1) + ")");
    return frame ? *frame : 0;
}

void gather_runs(const unsigned char* from, std::size_t run, std::size_t stride, std::size_t runs,
                 unsigned char* to) {
    if (run == stride) {
        std::memcpy(to, from, run * runs);
        return;
    }
    for (std::size_t r = 0; r < runs; ++r) std::memcpy(to + r * run, from + r * stride, run);
}

std::string resolve_beside(const std::string& header_path, std::string_view name) {
    const std::filesystem::path p(name);
    if (p.is_absolute()) return std::string(name);
    return (std::filesystem::path(header_path).parent_path() / p).string();
}

Volume read_samples(const InputFile& file, bool gzip, const FileBytes& compressed, std::uint64_t offset,
                    ScalarType type, const std::array<std::size_t, 3>& dims, bool more_follows,
                    bool may_map) {
    const std::size_t bytes = dims[0] * dims[1] * dims[2] * scalar_size(type);
    if (gzip) {
        if ((offset + bytes) / max_deflate_ratio > compressed.size + 64)
            file.fail("truncated: expected " + std::to_string(bytes) + " bytes of data, but " +
                      std::to_string(compressed.size) + " bytes of gzip data cannot hold them");
        Volume volume(type, dims);
        inflate_exact(file.path(), compressed.data.get(), compressed.size, offset, volume.mutable_data(),
                      bytes, more_follows);
        return volume;
    }
    const std::uint64_t available = file.size() > offset ? file.size() - offset : 0;
    if (available < bytes)
        file.fail("truncated: expected " + std::to_string(bytes) + " bytes of data, found " +
                  std::to_string(available));
    const void* mapped = nullptr;
    std::shared_ptr<const void> mapping;
    if (may_map && worth_mapping(offset, bytes, scalar_size(type), false))
        mapping = file.map(offset, bytes, mapped);
    if (mapping) return Volume::view(type, dims, mapped, std::move(mapping), true);
    Volume volume(type, dims);
    file.read_exact(offset, volume.mutable_data(), bytes);
    return volume;
}

Volume scaled_to_float(const Volume& volume, double slope, double intercept) {
    Volume out(ScalarType::f32, volume.dims());
    float* dst = static_cast<float*>(out.mutable_data());
    visit_samples(volume, [&](const auto* src) {
        for (std::size_t n = 0, count = volume.sample_count(); n < count; ++n)
            dst[n] = static_cast<float>(slope * static_cast<double>(src[n]) + intercept);
    });
    out.spacing = volume.spacing;
    out.origin = volume.origin;
    out.axes = volume.axes;
    out.space = volume.space;
    out.file_volumes = volume.file_volumes;
    out.description = volume.description;
    return out;
}

} // namespace warpcubes::detail
