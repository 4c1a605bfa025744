// VTK XML ImageData (.vti) reader: the grid of one piece, and one scalar point array of it, in any
// of VTK's array encodings (vtk_xml.hpp).
#include <cmath>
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
    const std::vector<double> whole = numbers(vti, image, "WholeExtent", 6, {});
    std::array<std::size_t, 3> dims{};
    std::array<double, 3> first{};
    for (int a = 0; a < 3; ++a) {
        const double lo = whole[2 * a], hi = whole[2 * a + 1];
        if (lo != std::floor(lo) || hi != std::floor(hi) || hi < lo || hi - lo >= 1e12)
            vti.fail("WholeExtent is not an index range per axis");
        dims[std::size_t(a)] = static_cast<std::size_t>(hi - lo) + 1;
        first[std::size_t(a)] = lo;
    }
    if (vti.piece().name.empty()) vti.fail("no Piece");
    if (numbers(vti, vti.piece(), "Extent", 6, {}) != whole)
        vti.fail("the piece does not cover WholeExtent (pieces of a larger grid are not supported)");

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

} // namespace warpcubes
