// VTK XML ImageData readers: .vti (the grid of one piece, and one scalar point array of it, in any
// of VTK's array encodings, vtk_xml.hpp) and .pvti (a parallel writer's summary file naming one
// .vti per piece of the whole grid, put together here).
#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <string>
#include <type_traits>
#include <vector>

#include "file_util.hpp"
#include "reader_util.hpp"
#include "vtk_xml.hpp"
#include "warpcubes/read_volume.hpp"

namespace warpcubes {

namespace {

using detail::VtkDataArray;
using detail::VtkXmlFile;

/// Exactly `count` numbers from a blank-separated attribute (`fallback` when absent).
std::vector<double> numbers(const VtkXmlFile& vti, const detail::XmlTag& tag, const char* key,
                            std::size_t count, std::vector<double> fallback) {
    const std::string* text = tag.attribute(key);
    if (text == nullptr) {
        if (fallback.empty()) vti.fail("<" + std::string(tag.name) + "> has no " + key);
        return fallback;
    }
    std::vector<double> out;
    for (std::string_view word : detail::blank_words(*text)) {
        double v = 0;
        if (!detail::parse_number(word, v) || !std::isfinite(v))
            vti.fail(std::string(key) + " holds '" + std::string(word) + "', not a finite number");
        out.push_back(v);
    }
    if (out.size() != count)
        vti.fail(std::string(key) + " has " + std::to_string(out.size()) + " numbers, not " +
                 std::to_string(count));
    return out;
}

/// An extent attribute: first and last index per axis, whole numbers, last >= first.
std::array<std::array<long long, 2>, 3> extent_of(const VtkXmlFile& file, const detail::XmlTag& tag,
                                                  const char* key) {
    const std::vector<double> e = numbers(file, tag, key, 6, {});
    std::array<std::array<long long, 2>, 3> out{};
    for (int a = 0; a < 3; ++a) {
        const double lo = e[std::size_t(2 * a)], hi = e[std::size_t(2 * a + 1)];
        if (lo != std::floor(lo) || hi != std::floor(hi) || hi < lo || std::abs(lo) >= 1e12 ||
            std::abs(hi) >= 1e12)
            file.fail(std::string(key) + " is not an index range per axis");
        out[std::size_t(a)] = {static_cast<long long>(lo), static_cast<long long>(hi)};
    }
    return out;
}

bool scalar_type_of(const std::string& vtk, ScalarType& type) {
    static const std::pair<const char*, ScalarType> types[] = {
        {"Int8", ScalarType::i8},     {"UInt8", ScalarType::u8},   {"Int16", ScalarType::i16},
        {"UInt16", ScalarType::u16},  {"Int32", ScalarType::i32},  {"UInt32", ScalarType::u32},
        {"Float32", ScalarType::f32}, {"Float64", ScalarType::f64}};
    for (const auto& [name, t] : types)
        if (vtk == name) {
            type = t;
            return true;
        }
    return false;
}

} // namespace

Volume read_vti(const std::string& path) {
    const detail::InputFile file(path);
    const detail::FileBytes bytes = detail::read_all(file);
    const char* begin = reinterpret_cast<const char*>(bytes.data.get());
    const VtkXmlFile vti(path, begin, begin + bytes.size, "ImageData", "vti");
    const detail::XmlTag& image = vti.dataset();

    // The grid: its extent (first and last index per axis), the piece's the same.
    const auto whole = extent_of(vti, image, "WholeExtent");
    std::array<std::size_t, 3> dims{};
    std::array<double, 3> first{};
    for (std::size_t a = 0; a < 3; ++a) {
        dims[a] = static_cast<std::size_t>(whole[a][1] - whole[a][0]) + 1;
        first[a] = double(whole[a][0]);
    }
    if (vti.piece().name.empty()) vti.fail("no Piece");
    if (extent_of(vti, vti.piece(), "Extent") != whole)
        vti.fail("the piece does not cover WholeExtent (a parallel writer's pieces are read through their "
                 ".pvti)");

    // The array meshed: the point data's active scalars, else its first one-component array.
    const detail::XmlTag* point_data = vti.element("PointData");
    const std::string* active = point_data ? point_data->attribute("Scalars") : nullptr;
    const VtkDataArray* array = nullptr;
    if (active != nullptr) {
        array = vti.find("PointData", *active);
        if (array == nullptr) vti.fail("PointData names Scalars '" + *active + "', which it does not hold");
    } else {
        for (const VtkDataArray& a : vti.arrays())
            if (a.section == "PointData" &&
                (array == nullptr || (a.components == 1 && array->components != 1)))
                array = &a;
        if (array == nullptr) vti.fail("no PointData array (cell data is not meshed)");
    }
    if (array->components != 1)
        vti.fail("PointData array '" + array->name + "' has " + std::to_string(array->components) +
                 " components; only scalars are meshed");
    ScalarType type{};
    if (!scalar_type_of(array->type, type))
        vti.fail("unsupported data type '" + array->type + "' of " + array->name);

    // Placement: world = Origin + Direction * diag(Spacing) * index, the index counted from the
    // extent's first (so the first sample is at the origin moved by that many steps).
    const std::vector<double> origin = numbers(vti, image, "Origin", 3, {0, 0, 0});
    const std::vector<double> spacing = numbers(vti, image, "Spacing", 3, {1, 1, 1});
    const std::vector<double> direction = numbers(vti, image, "Direction", 9, {1, 0, 0, 0, 1, 0, 0, 0, 1});
    double columns[3][3];
    for (int a = 0; a < 3; ++a)
        for (int r = 0; r < 3; ++r)
            columns[a][r] = direction[std::size_t(3 * r + a)] * spacing[std::size_t(a)];
    const detail::GridAxes grid = detail::grid_axes(path, columns);
    std::array<double, 3> world_origin{origin[0], origin[1], origin[2]};
    for (int a = 0; a < 3; ++a)
        for (int r = 0; r < 3; ++r) world_origin[std::size_t(r)] += columns[a][r] * first[std::size_t(a)];
    detail::check_signed_geometry(path, grid.spacing, world_origin);

    // The samples must fit in what the file can hold before any memory is taken for them.
    const std::size_t sample_bytes = detail::checked_volume_bytes(path, dims, scalar_size(type));
    const std::size_t count = dims[0] * dims[1] * dims[2];
    const bool ascii = array->format == "ascii";
    if (ascii ? count > array->text.size() : sample_bytes > vti.most_value_bytes())
        vti.fail(array->name + " is truncated: the file cannot hold " + std::to_string(count) + " samples");
    Volume volume(type, dims);
    if (ascii) {
        const std::vector<double> values = vti.values<double>(*array, count);
        void* out = volume.mutable_data();
        visit_samples(volume, [&](const auto* typed) {
            using T = std::remove_const_t<std::remove_pointer_t<decltype(typed)>>;
            T* dst = static_cast<T*>(out);
            for (std::size_t n = 0; n < count; ++n) {
                const double v = values[n];
                // A value the type cannot hold would not convert (integers: whole and in range;
                // float: finite ones within its range, NaN and infinities as they are).
                bool fits;
                if constexpr (std::is_integral_v<T>)
                    fits = v == std::floor(v) && v >= double(std::numeric_limits<T>::lowest()) &&
                           v <= double(std::numeric_limits<T>::max());
                else
                    fits = !std::isfinite(v) || std::abs(v) <= double(std::numeric_limits<T>::max());
                if (!fits)
                    vti.fail(array->name + " holds " + std::to_string(v) + ", which " + array->type +
                             " cannot");
                dst[n] = static_cast<T>(v);
            }
        });
    } else {
        vti.raw_values(*array, count, volume.mutable_data());
    }
    volume.spacing = grid.spacing;
    volume.origin = world_origin;
    volume.axes = grid.axes;
    volume.description = path;
    return volume;
}

Volume read_pvti(const std::string& path) {
    const detail::InputFile file(path);
    const detail::FileBytes bytes = detail::read_all(file);
    const char* begin = reinterpret_cast<const char*>(bytes.data.get());
    const VtkXmlFile pvti(path, begin, begin + bytes.size, "PImageData", "pvti", true);
    const detail::XmlTag& image = pvti.dataset();
    const auto whole = extent_of(pvti, image, "WholeExtent");
    const std::vector<detail::XmlTag>& pieces = pvti.pieces();
    if (pieces.empty()) pvti.fail("no Piece");
    if (pieces.size() > 100000) pvti.fail("more than 100000 pieces");

    std::array<std::size_t, 3> dims{};
    for (std::size_t a = 0; a < 3; ++a) dims[a] = static_cast<std::size_t>(whole[a][1] - whole[a][0]) + 1;
    detail::checked_volume_bytes(path, dims, 1);
    const std::size_t count = dims[0] * dims[1] * dims[2];

    // What the summary says first: every piece inside the whole grid, each from a file of its own (so
    // that what is read is bounded by the files there are), together covering it.
    struct Part {
        std::array<std::array<long long, 2>, 3> extent;
        std::string source;
        Volume volume;
    };
    std::vector<Part> parts;
    double claimed = 0;
    for (const detail::XmlTag& tag : pieces) {
        const auto extent = extent_of(pvti, tag, "Extent");
        double samples = 1;
        for (std::size_t a = 0; a < 3; ++a) {
            if (extent[a][0] < whole[a][0] || extent[a][1] > whole[a][1])
                pvti.fail("a piece's Extent lies outside WholeExtent");
            samples *= double(extent[a][1] - extent[a][0] + 1);
        }
        claimed += samples;
        const std::string* source = tag.attribute("Source");
        if (source == nullptr || source->empty()) pvti.fail("a Piece has no Source file");
        for (const Part& p : parts)
            if (p.source == *source) pvti.fail("two pieces name the same Source file " + *source);
        parts.push_back({extent, *source, Volume()});
    }
    if (claimed < double(count)) pvti.fail("the pieces leave samples of WholeExtent uncovered");

    // Each piece is a .vti of its own (its extent the piece's, placed like the whole), read and
    // checked before the whole grid is allocated.
    for (Part& part : parts) {
        Volume piece = read_vti(detail::resolve_beside(path, part.source));
        for (std::size_t a = 0; a < 3; ++a)
            if (piece.dims()[a] != static_cast<std::size_t>(part.extent[a][1] - part.extent[a][0]) + 1)
                pvti.fail(part.source + " does not hold the piece's Extent");
        if (&part != &parts.front()) {
            const Volume& first = parts.front().volume;
            if (piece.type() != first.type())
                pvti.fail(part.source + " holds another sample type than the first piece");
            if (piece.spacing != first.spacing || piece.axes != first.axes)
                pvti.fail(part.source + " is placed with another spacing or direction than the first piece");
        }
        part.volume = std::move(piece);
    }
    const Volume& first = parts.front().volume;
    const std::size_t sample_size = scalar_size(first.type());

    // The whole grid, each piece copied in row by row (pieces share their boundary samples); every
    // sample must be covered by one.
    Volume volume(first.type(), dims);
    std::vector<bool> covered(count, false);
    std::size_t covered_count = 0;
    unsigned char* out = static_cast<unsigned char*>(volume.mutable_data());
    for (const Part& part : parts) {
        const auto& d = part.volume.dims();
        const auto* in = static_cast<const unsigned char*>(part.volume.data());
        const std::size_t x0 = std::size_t(part.extent[0][0] - whole[0][0]);
        for (std::size_t k = 0; k < d[2]; ++k)
            for (std::size_t j = 0; j < d[1]; ++j) {
                const std::size_t y = std::size_t(part.extent[1][0] - whole[1][0]) + j;
                const std::size_t z = std::size_t(part.extent[2][0] - whole[2][0]) + k;
                const std::size_t at = x0 + dims[0] * (y + dims[1] * z);
                std::memcpy(out + at * sample_size, in + (d[0] * (j + d[1] * k)) * sample_size,
                            d[0] * sample_size);
                for (std::size_t i = 0; i < d[0]; ++i)
                    if (!covered[at + i]) covered[at + i] = true, ++covered_count;
            }
    }
    if (covered_count != count) pvti.fail("the pieces leave samples of WholeExtent uncovered");

    // Placed as the pieces are: the first sample of the whole is the first piece's origin moved back
    // by its offset in the whole grid.
    const GridToWorld map = first.grid_to_world();
    const std::array<double, 3> back{double(whole[0][0] - parts.front().extent[0][0]),
                                     double(whole[1][0] - parts.front().extent[1][0]),
                                     double(whole[2][0] - parts.front().extent[2][0])};
    volume.spacing = first.spacing;
    volume.axes = first.axes;
    volume.origin = map(back);
    // Every piece where the whole grid puts it (within rounding).
    for (const Part& part : parts) {
        const std::array<double, 3> at = volume.grid_to_world()({double(part.extent[0][0] - whole[0][0]),
                                                                 double(part.extent[1][0] - whole[1][0]),
                                                                 double(part.extent[2][0] - whole[2][0])});
        for (std::size_t r = 0; r < 3; ++r)
            if (std::abs(at[r] - part.volume.origin[r]) > 1e-6 * (1 + std::abs(at[r])))
                pvti.fail("the pieces are not placed on one grid (their origins disagree)");
    }
    detail::check_signed_geometry(path, volume.spacing, volume.origin);
    volume.description = path;
    return volume;
}

} // namespace warpcubes
