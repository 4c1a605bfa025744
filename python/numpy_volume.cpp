#include "numpy_volume.hpp"

#include <cmath>
#include <limits>
#include <string>

namespace py = pybind11;

namespace warpcubes::python {
namespace {

std::string shape_text(const py::array& a) {
    std::string s = "(";
    for (py::ssize_t i = 0; i < a.ndim(); ++i) {
        if (i > 0) s += ", ";
        s += std::to_string(a.shape(i));
    }
    if (a.ndim() == 1) s += ",";
    return s + ")";
}

/// The library type for a numpy dtype, if it has one (bool is read as u1).
bool library_type(const py::dtype& dtype, ScalarType& type) {
    const char kind = dtype.kind();
    const py::ssize_t size = dtype.itemsize();
    if (kind == 'b' && size == 1) {
        type = ScalarType::u8;
        return true;
    }
    if (kind == 'u' || kind == 'i') {
        const bool u = kind == 'u';
        switch (size) {
        case 1:
            type = u ? ScalarType::u8 : ScalarType::i8;
            return true;
        case 2:
            type = u ? ScalarType::u16 : ScalarType::i16;
            return true;
        case 4:
            type = u ? ScalarType::u32 : ScalarType::i32;
            return true;
        default:
            return false;
        }
    }
    if (kind == 'f' && (size == 4 || size == 8)) {
        type = size == 4 ? ScalarType::f32 : ScalarType::f64;
        return true;
    }
    return false;
}

/// The dtype a copy is made in for a dtype the library has no type for; empty if it cannot be meshed.
const char* conversion_dtype(const py::dtype& dtype) {
    const char kind = dtype.kind();
    if (kind == 'u' || kind == 'i') return "f8"; // 64-bit integers: exact up to 2**53
    if (kind == 'f') return dtype.itemsize() < 4 ? "f4" : "f8";
    return nullptr;
}

bool native_byte_order(const py::dtype& dtype) {
    const char order = dtype.attr("byteorder").cast<std::string>()[0];
    return order == '=' || order == '|' || dtype.itemsize() == 1;
}

} // namespace

NumpyVolume numpy_volume(const py::handle& object) {
    py::module_ np = py::module_::import("numpy");
    py::array a;
    try {
        a = np.attr("asarray")(object);
    } catch (py::error_already_set& e) {
        throw py::value_error(std::string("volume: cannot be read as an array: ") + e.what());
    }
    if (a.ndim() != 3) {
        throw py::value_error("volume: expected a 3-d array, got " + std::to_string(a.ndim()) +
                              "-d array of shape " + shape_text(a));
    }
    for (int axis = 0; axis < 3; ++axis) {
        if (a.shape(axis) < 2)
            throw py::value_error("volume: every axis needs at least 2 samples, got shape " + shape_text(a));
    }
    NumpyVolume v;
    ScalarType type = ScalarType::f64;
    if (!library_type(a.dtype(), type)) {
        const char* target = conversion_dtype(a.dtype());
        if (!target) {
            throw py::value_error("volume: unsupported dtype " + py::str(a.dtype()).cast<std::string>() +
                                  " (expected an integer, float or bool array)");
        }
        a = np.attr("array")(a, py::arg("dtype") = target, py::arg("order") = "K");
        library_type(a.dtype(), type);
        v.copied = true;
    } else if (!native_byte_order(a.dtype())) {
        a = np.attr("array")(a, py::arg("dtype") = a.dtype().attr("newbyteorder")("="),
                             py::arg("order") = "K");
        v.copied = true;
    }
    auto flag = [&](int bit) { return (py::detail::array_proxy(a.ptr())->flags & bit) != 0; };
    using api = py::detail::npy_api;
    if (!flag(api::NPY_ARRAY_ALIGNED_) ||
        (!flag(api::NPY_ARRAY_C_CONTIGUOUS_) && !flag(api::NPY_ARRAY_F_CONTIGUOUS_))) {
        a = np.attr("array")(a, py::arg("order") = "K", py::arg("copy") = true);
        v.copied = true;
    }
    if (!flag(api::NPY_ARRAY_C_CONTIGUOUS_) && !flag(api::NPY_ARRAY_F_CONTIGUOUS_))
        a = np.attr("ascontiguousarray")(a); // axes in memory in neither order, e.g. transposed (1, 0, 2)
    // A Fortran-ordered array is x-fastest as it is; a C-ordered one is, with its axes reversed.
    v.axes_reversed = !flag(api::NPY_ARRAY_F_CONTIGUOUS_);
    const std::array<std::size_t, 3> shape{static_cast<std::size_t>(a.shape(0)),
                                           static_cast<std::size_t>(a.shape(1)),
                                           static_cast<std::size_t>(a.shape(2))};
    const std::array<std::size_t, 3> dims =
        v.axes_reversed ? std::array<std::size_t, 3>{shape[2], shape[1], shape[0]} : shape;
    v.volume = Volume::view(type, dims, a.data());
    v.array = std::move(a);
    return v;
}

std::array<double, 2> sample_range(const Volume& volume) {
    return visit_samples(volume, [&](const auto* s) {
        double lo = std::numeric_limits<double>::infinity();
        double hi = -lo;
        const std::size_t n = volume.sample_count();
        for (std::size_t i = 0; i < n; ++i) {
            const double x = static_cast<double>(s[i]);
            if (x < lo) lo = x;
            if (x > hi) hi = x;
        }
        if (lo > hi) return std::array<double, 2>{std::nan(""), std::nan("")};
        return std::array<double, 2>{lo, hi};
    });
}

} // namespace warpcubes::python
