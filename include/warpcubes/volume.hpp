// Volume: a typed, axis-aligned 3D scalar grid with spacing and origin.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <string>
#include <utility>
#include <vector>

namespace warpcubes {

enum class ScalarType : std::uint8_t { u8, i8, u16, i16, u32, i32, f32, f64 };

/// Size in bytes of one sample of `type`.
std::size_t scalar_size(ScalarType type);
/// Short name: "u8", "i16", "f32", ...
const char* scalar_name(ScalarType type);
/// Parses a short name ("u8", "uint8", "float", "f64", ...); returns false if unknown.
bool parse_scalar_type(const std::string& name, ScalarType& type);

/// A 3D grid of samples stored x-fastest: sample (i, j, k) is at i + dims[0] * (j + dims[1] * k).
/// World position of sample (i, j, k) is origin + (i, j, k) * spacing, per axis.
/// A Volume either owns its bytes or views memory owned elsewhere (a memory map, a numpy
/// array); `keep_alive` holds whatever keeps viewed memory valid.
class Volume {
public:
    Volume() = default;
    /// An owning volume of the given shape, zero-filled.
    Volume(ScalarType type, std::array<std::size_t, 3> dims);
    /// A non-owning view of `data`; `keep_alive` (may be null) is retained for its lifetime.
    /// `file_mapping`: `data` is a read-only mapping of a file (see release_resident_pages).
    static Volume view(ScalarType type, std::array<std::size_t, 3> dims, const void* data,
                       std::shared_ptr<const void> keep_alive = nullptr, bool file_mapping = false);

    /// For a volume viewing a read-only file mapping (the readers map large raw inputs): gives the
    /// pages read so far back to the kernel, which reads them from the file again if they are
    /// touched. The samples do not change. Does nothing for a volume in memory. Marching Cubes
    /// calls it for the layers it has finished when asked (ExtractOptions::release_samples, which
    /// mesh_isosurface sets), so that they do not stay resident beside the mesh.
    void release_resident_pages() const noexcept;
    /// The same for z layers [first, end) only (whole pages inside them).
    void release_resident_pages(std::size_t first_layer, std::size_t end_layer) const noexcept;

    ScalarType type() const { return type_; }
    const std::array<std::size_t, 3>& dims() const { return dims_; }
    std::size_t sample_count() const { return dims_[0] * dims_[1] * dims_[2]; }
    std::size_t byte_size() const { return sample_count() * scalar_size(type_); }

    const void* data() const { return data_; }
    /// Writable bytes; only valid for an owning volume.
    void* mutable_data();

    /// Sample spacing per axis; negative when the axis points the other way (NRRD space directions).
    std::array<double, 3> spacing{1.0, 1.0, 1.0};
    std::array<double, 3> origin{0.0, 0.0, 0.0};
    /// Free-form description of where the data came from (file name, field name), for reports.
    std::string description;

    /// Sample (i, j, k) converted to double.
    double value(std::size_t i, std::size_t j, std::size_t k) const;
    /// Sample at linear index converted to double.
    double value(std::size_t linear) const;

private:
    ScalarType type_ = ScalarType::f32;
    std::array<std::size_t, 3> dims_{0, 0, 0};
    const void* data_ = nullptr;
    std::shared_ptr<void> owned_;
    std::shared_ptr<const void> keep_alive_;
    bool file_mapping_ = false;
};

/// Calls `fn(const T* samples)` with the volume's samples typed as their C++ type.
template <class Fn> decltype(auto) visit_samples(const Volume& volume, Fn&& fn) {
    const void* p = volume.data();
    switch (volume.type()) {
    case ScalarType::u8:
        return fn(static_cast<const std::uint8_t*>(p));
    case ScalarType::i8:
        return fn(static_cast<const std::int8_t*>(p));
    case ScalarType::u16:
        return fn(static_cast<const std::uint16_t*>(p));
    case ScalarType::i16:
        return fn(static_cast<const std::int16_t*>(p));
    case ScalarType::u32:
        return fn(static_cast<const std::uint32_t*>(p));
    case ScalarType::i32:
        return fn(static_cast<const std::int32_t*>(p));
    case ScalarType::f32:
        return fn(static_cast<const float*>(p));
    case ScalarType::f64:
        break;
    }
    return fn(static_cast<const double*>(p));
}

/// The smallest and largest finite sample (NaN and infinities skipped), read in parallel; both are
/// NaN when no sample is finite. The command line's default iso value is their midpoint.
std::pair<double, double> finite_sample_range(const Volume& volume, unsigned threads = 0);

} // namespace warpcubes
