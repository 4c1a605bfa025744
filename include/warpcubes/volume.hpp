// Volume: a typed 3D scalar grid placed in world space by spacing, origin and axis directions.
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

/// The world direction of each grid axis: axes[a] is the unit vector index axis a points along
/// (column a of ITK's direction matrix, of NIfTI's sform without the voxel sizes).
using AxisDirections = std::array<std::array<double, 3>, 3>;
inline constexpr AxisDirections identity_axes{{{1.0, 0.0, 0.0}, {0.0, 1.0, 0.0}, {0.0, 0.0, 1.0}}};

/// The determinant of the matrix whose columns are the axes: 1 for a rotation, -1 for a mirrored
/// one, near 0 for axes that (nearly) lie in one plane.
double axes_determinant(const AxisDirections& axes);

/// The map from grid units (index space) to world coordinates:
/// world = origin + i * spacing[0] * axes[0] + j * spacing[1] * axes[1] + k * spacing[2] * axes[2].
/// With identity axes (an axis-aligned grid) that is origin + (i, j, k) * spacing per axis, exactly.
struct GridToWorld {
    std::array<double, 3> spacing{1.0, 1.0, 1.0};
    std::array<double, 3> origin{0.0, 0.0, 0.0};
    AxisDirections axes = identity_axes;

    /// The world position of grid point p.
    std::array<double, 3> operator()(const std::array<double, 3>& p) const;
    /// Whether the axes are the world's own (each axis along its world axis; flips are in the spacing).
    bool axis_aligned() const { return axes == identity_axes; }
    /// Whether the map turns a right-handed frame into a left-handed one: triangles keep their
    /// outward orientation only when reversed.
    bool mirrors() const;
    /// Whether the map keeps every angle (a rotation, possibly mirrored, times one scale): world
    /// quality is then the grid's. Not so for unequal spacings or axes that are not perpendicular.
    bool keeps_angles() const;
    /// A gradient in world units from one whose component a is the derivative along axis a per
    /// world unit of spacing (d f / d i_a / spacing[a]): the inverse transpose of the axes applied.
    std::array<double, 3> gradient_to_world(const std::array<double, 3>& per_axis) const;
};

/// The anatomical frame a volume's world coordinates are in, when its file names one. Each letter
/// is the direction its axis grows toward, seen from the subject: RAS (NIfTI's scanner space) has +x
/// toward the subject's right, +y anterior, +z superior; LPS (DICOM's patient space, ITK's, most NRRD
/// files') has +x toward the left and +y posterior; LAS has +x toward the left, +y anterior. `none`:
/// the coordinates are not anatomical, or the file does not say (.vti, .vtk, TIFF, .npy, raw, VDB).
enum class AnatomicalSpace : std::uint8_t { none, ras, las, lps };
/// "RAS", "LAS", "LPS", or "none".
const char* space_name(AnatomicalSpace space);
/// Parses "ras", "las" or "lps" (any case); returns false for anything else.
bool parse_space(const std::string& name, AnatomicalSpace& space);

/// A 3D grid of samples stored x-fastest: sample (i, j, k) is at i + dims[0] * (j + dims[1] * k).
/// World position of sample (i, j, k): see GridToWorld (origin + (i, j, k) * spacing per axis for
/// the usual axis-aligned grid).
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
    /// The world directions of the grid axes: identity for an axis-aligned grid (the readers give
    /// one wherever the file's orientation is axis-aligned, its flips as negative spacings); the
    /// file's unit directions, and positive spacings, for an oblique or permuted one.
    AxisDirections axes = identity_axes;
    /// The anatomical frame of the world coordinates (set by the readers from the file).
    AnatomicalSpace space = AnatomicalSpace::none;
    /// How many 3D volumes the file holds (a 4D NIfTI, NRRD or MetaImage: VolumeReadOptions::frame
    /// chose this one); 1 for a 3D file.
    std::size_t file_volumes = 1;
    /// spacing, origin and axes as one map.
    GridToWorld grid_to_world() const { return {spacing, origin, axes}; }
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

/// Re-expresses `volume`'s placement in the anatomical frame `to`: world x (and y) change sign
/// between frames that disagree on them (RAS and LPS differ in both, a half turn about z; LAS differs
/// from RAS in x alone, a mirror), applied to the origin and to the spacings (an axis-aligned grid)
/// or the axes (a turned one). The samples do not change. Throws InputError when the volume's space
/// is none and `to` is not: nothing says which way its axes point in the body.
void change_space(Volume& volume, AnatomicalSpace to);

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
