#include "warpcubes/volume.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>
#include <type_traits>
#include <vector>

#include "page_release.hpp"
#include "reader_util.hpp"
#include "parallel.hpp"
#include "warpcubes/error.hpp"
#include "warpcubes/mesh.hpp"

namespace warpcubes {

std::size_t scalar_size(ScalarType type) {
    switch (type) {
    case ScalarType::u8:
    case ScalarType::i8:
        return 1;
    case ScalarType::u16:
    case ScalarType::i16:
        return 2;
    case ScalarType::u32:
    case ScalarType::i32:
    case ScalarType::f32:
        return 4;
    case ScalarType::f64:
        break;
    }
    return 8;
}

const char* scalar_name(ScalarType type) {
    switch (type) {
    case ScalarType::u8:
        return "u8";
    case ScalarType::i8:
        return "i8";
    case ScalarType::u16:
        return "u16";
    case ScalarType::i16:
        return "i16";
    case ScalarType::u32:
        return "u32";
    case ScalarType::i32:
        return "i32";
    case ScalarType::f32:
        return "f32";
    case ScalarType::f64:
        break;
    }
    return "f64";
}

bool parse_scalar_type(const std::string& name, ScalarType& type) {
    struct Alias {
        const char* name;
        ScalarType type;
    };
    static const Alias aliases[] = {
        {"u8", ScalarType::u8},   {"uint8", ScalarType::u8},    {"uchar", ScalarType::u8},
        {"i8", ScalarType::i8},   {"int8", ScalarType::i8},     {"char", ScalarType::i8},
        {"u16", ScalarType::u16}, {"uint16", ScalarType::u16},  {"ushort", ScalarType::u16},
        {"i16", ScalarType::i16}, {"int16", ScalarType::i16},   {"short", ScalarType::i16},
        {"u32", ScalarType::u32}, {"uint32", ScalarType::u32},  {"uint", ScalarType::u32},
        {"i32", ScalarType::i32}, {"int32", ScalarType::i32},   {"int", ScalarType::i32},
        {"f32", ScalarType::f32}, {"float32", ScalarType::f32}, {"float", ScalarType::f32},
        {"f64", ScalarType::f64}, {"float64", ScalarType::f64}, {"double", ScalarType::f64},
    };
    for (const Alias& a : aliases) {
        if (name == a.name) {
            type = a.type;
            return true;
        }
    }
    return false;
}

Volume::Volume(ScalarType type, std::array<std::size_t, 3> dims) : type_(type), dims_(dims) {
    const std::size_t bytes = sample_count() * scalar_size(type);
    std::shared_ptr<unsigned char[]> storage(new unsigned char[bytes > 0 ? bytes : 1]);
    detail::advise_huge_pages(storage.get(), bytes);
    std::memset(storage.get(), 0, bytes > 0 ? bytes : 1);
    data_ = storage.get();
    owned_ = std::shared_ptr<void>(storage, storage.get());
}

Volume Volume::view(ScalarType type, std::array<std::size_t, 3> dims, const void* data,
                    std::shared_ptr<const void> keep_alive, bool file_mapping) {
    Volume v;
    v.type_ = type;
    v.dims_ = dims;
    v.data_ = data;
    v.keep_alive_ = std::move(keep_alive);
    v.file_mapping_ = file_mapping;
    return v;
}

void Volume::release_resident_pages() const noexcept {
    release_resident_pages(0, dims_[2]);
}

void Volume::release_resident_pages(std::size_t first_layer, std::size_t end_layer) const noexcept {
    end_layer = std::min(end_layer, dims_[2]);
    if (!file_mapping_ || data_ == nullptr || first_layer >= end_layer) return;
    const std::size_t layer_bytes = dims_[0] * dims_[1] * scalar_size(type_);
    // Whole pages inside the layers only: the first and last may hold bytes of the file's header or
    // of the layers beside them.
    detail::release_pages(static_cast<const char*>(data_) + first_layer * layer_bytes,
                          (end_layer - first_layer) * layer_bytes);
}

void* Volume::mutable_data() {
    if (!owned_) throw RuntimeError("volume does not own its samples and cannot be written");
    return owned_.get();
}

double Volume::value(std::size_t linear) const {
    return visit_samples(*this, [&](const auto* s) { return static_cast<double>(s[linear]); });
}

double Volume::value(std::size_t i, std::size_t j, std::size_t k) const {
    return value(i + dims_[0] * (j + dims_[1] * k));
}

namespace {

/// Range of n >= 1 samples. Integers are all finite; for floats the comparisons are written so that a
/// NaN or an infinity changes nothing and the loop still vectorises.
template <class T> std::pair<double, double> range_of(const T* s, std::size_t n) {
    if constexpr (std::is_integral_v<T>) {
        T lo = s[0], hi = s[0];
        for (std::size_t m = 0; m < n; ++m) {
            lo = s[m] < lo ? s[m] : lo;
            hi = s[m] > hi ? s[m] : hi;
        }
        return {static_cast<double>(lo), static_cast<double>(hi)};
    } else {
        const T big = std::numeric_limits<T>::max();
        T lo = std::numeric_limits<T>::infinity(), hi = -lo;
        for (std::size_t m = 0; m < n; ++m) {
            const T v = s[m];
            const bool finite = v >= -big && v <= big;
            lo = finite && v < lo ? v : lo;
            hi = finite && v > hi ? v : hi;
        }
        if (lo > hi)
            return {std::numeric_limits<double>::quiet_NaN(), std::numeric_limits<double>::quiet_NaN()};
        return {static_cast<double>(lo), static_cast<double>(hi)};
    }
}

} // namespace

namespace {

std::array<double, 3> cross(const std::array<double, 3>& a, const std::array<double, 3>& b) {
    return {a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]};
}

double dot(const std::array<double, 3>& a, const std::array<double, 3>& b) {
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
}

} // namespace

const char* space_name(AnatomicalSpace space) {
    switch (space) {
    case AnatomicalSpace::ras:
        return "RAS";
    case AnatomicalSpace::las:
        return "LAS";
    case AnatomicalSpace::lps:
        return "LPS";
    case AnatomicalSpace::none:
        break;
    }
    return "none";
}

bool parse_space(const std::string& name, AnatomicalSpace& space) {
    for (AnatomicalSpace s : {AnatomicalSpace::ras, AnatomicalSpace::las, AnatomicalSpace::lps}) {
        if (detail::equals_ignoring_case(name, space_name(s))) {
            space = s;
            return true;
        }
    }
    return false;
}

namespace {

/// The sign of world x, y and z in `space` against RAS.
std::array<double, 3> signs_from_ras(AnatomicalSpace space) {
    switch (space) {
    case AnatomicalSpace::las:
        return {-1.0, 1.0, 1.0};
    case AnatomicalSpace::lps:
        return {-1.0, -1.0, 1.0};
    default:
        return {1.0, 1.0, 1.0};
    }
}

} // namespace

void change_space(Volume& volume, AnatomicalSpace to) {
    if (to == volume.space) return;
    if (volume.space == AnatomicalSpace::none)
        throw InputError(std::string("the coordinates are in no anatomical frame the file names, so they "
                                     "cannot be given in ") +
                         space_name(to));
    if (to == AnatomicalSpace::none) {
        volume.space = to;
        return;
    }
    const std::array<double, 3> from = signs_from_ras(volume.space), want = signs_from_ras(to);
    const bool aligned = volume.axes == identity_axes;
    for (int r = 0; r < 3; ++r) {
        const double flip = from[r] * want[r];
        volume.origin[r] *= flip;
        if (aligned) {
            volume.spacing[r] *= flip; // grid axis r runs along world axis r
        } else {
            for (int a = 0; a < 3; ++a) volume.axes[a][r] *= flip;
        }
    }
    volume.space = to;
}

double axes_determinant(const AxisDirections& axes) {
    return dot(axes[0], cross(axes[1], axes[2]));
}

std::array<double, 3> GridToWorld::operator()(const std::array<double, 3>& p) const {
    std::array<double, 3> w = origin;
    if (axis_aligned()) {
        for (int a = 0; a < 3; ++a) w[a] += p[a] * spacing[a];
        return w;
    }
    for (int a = 0; a < 3; ++a) {
        const double step = p[a] * spacing[a];
        for (int r = 0; r < 3; ++r) w[r] += step * axes[a][r];
    }
    return w;
}

bool GridToWorld::mirrors() const {
    const double determinant = axes_determinant(axes);
    return determinant * spacing[0] * spacing[1] * spacing[2] < 0;
}

bool GridToWorld::keeps_angles() const {
    // The Gram matrix of the scaled axes must be s^2 times the identity.
    std::array<std::array<double, 3>, 3> column{};
    for (int a = 0; a < 3; ++a)
        for (int r = 0; r < 3; ++r) column[a][r] = axes[a][r] * spacing[a];
    const double s2 = dot(column[0], column[0]);
    const double tolerance = 1e-6 * s2;
    for (int a = 0; a < 3; ++a)
        for (int b = a; b < 3; ++b) {
            const double g = dot(column[a], column[b]);
            if (std::abs(g - (a == b ? s2 : 0.0)) > tolerance) return false;
        }
    return true;
}

std::array<double, 3> GridToWorld::gradient_to_world(const std::array<double, 3>& per_axis) const {
    if (axis_aligned()) return per_axis;
    // The rows of the axes' inverse are the cross products of the other two axes over the
    // determinant; the world gradient is their combination weighted by the per-axis derivatives.
    const double determinant = axes_determinant(axes);
    std::array<double, 3> g{0.0, 0.0, 0.0};
    for (int a = 0; a < 3; ++a) {
        const std::array<double, 3> row = cross(axes[(a + 1) % 3], axes[(a + 2) % 3]);
        for (int r = 0; r < 3; ++r) g[r] += per_axis[a] * row[r] / determinant;
    }
    return g;
}

std::pair<double, double> finite_sample_range(const Volume& volume, unsigned threads) {
    return visit_samples(volume, [&](const auto* s) {
        const std::size_t n = volume.sample_count();
        constexpr std::size_t chunk = std::size_t{1} << 20;
        const std::size_t chunks = (n + chunk - 1) / chunk;
        std::vector<std::pair<double, double>> parts(chunks);
        detail::parallel_for(chunks, threads, [&](std::size_t c0, std::size_t c1) {
            for (std::size_t c = c0; c < c1; ++c)
                parts[c] = range_of(s + c * chunk, std::min(chunk, n - c * chunk));
        });
        double lo = std::numeric_limits<double>::quiet_NaN(), hi = lo;
        for (const auto& [a, b] : parts) {
            if (!(a <= b)) continue;
            lo = !(lo <= a) ? a : lo;
            hi = !(hi >= b) ? b : hi;
        }
        return std::make_pair(lo, hi);
    });
}

} // namespace warpcubes
