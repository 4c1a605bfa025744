// FreeSurfer MGH volumes (.mgh), and the same gzip-compressed (.mgz, .mgh.gz).
//
// Layout, all big-endian: version (low byte 1; FreeSurfer 8 keeps an intent code in the bits above),
// width, height, depth, frames, type, dof (int32 each), good_ras_flag (int16), then, meaningful when
// that flag is positive, the voxel sizes (3 floats), the direction cosines of the three index axes
// (9 floats: x_r x_a x_s, y_r y_a y_s, z_r z_a z_s) and the RAS position of the volume's centre
// (3 floats). The samples start at byte 284, x fastest, the frames one after another; scan
// parameters and tags may follow them and are not read.
#include <cmath>
#include <cstring>
#include <string>

#include "file_util.hpp"
#include "reader_util.hpp"
#include "warpcubes/error.hpp"
#include "warpcubes/read_volume.hpp"

namespace warpcubes {
namespace {

using detail::throw_input_error;

constexpr std::size_t mgh_fields_size = 90; // the fields above; the rest of the header is unused
constexpr std::uint64_t mgh_data_offset = 284;

std::int32_t big_int32(const unsigned char* b) {
    return static_cast<std::int32_t>(std::uint32_t{b[0]} << 24 | std::uint32_t{b[1]} << 16 |
                                     std::uint32_t{b[2]} << 8 | std::uint32_t{b[3]});
}
std::int16_t big_int16(const unsigned char* b) {
    return static_cast<std::int16_t>(std::uint16_t(b[0] << 8 | b[1]));
}
float big_float(const unsigned char* b) {
    const std::uint32_t bits = static_cast<std::uint32_t>(big_int32(b));
    float value;
    std::memcpy(&value, &bits, sizeof value);
    return value;
}

/// The sample type of FreeSurfer's type code, or false (with the code's name, when it has one).
bool mgh_type(std::int32_t code, ScalarType& type, const char*& name) {
    name = nullptr;
    switch (code) {
    case 0:
        type = ScalarType::u8;
        return true; // MRI_UCHAR
    case 1:
        type = ScalarType::i32;
        return true; // MRI_INT
    case 3:
        type = ScalarType::f32;
        return true; // MRI_FLOAT
    case 4:
        type = ScalarType::i16;
        return true; // MRI_SHORT
    case 10:
        type = ScalarType::u16;
        return true; // MRI_USHRT
    case 2:
        name = "MRI_LONG";
        return false;
    case 5:
        name = "MRI_BITMAP";
        return false;
    case 6:
        name = "MRI_TENSOR";
        return false;
    case 7:
        name = "MRI_FLOAT_COMPLEX";
        return false;
    case 8:
        name = "MRI_DOUBLE_COMPLEX";
        return false;
    case 9:
        name = "MRI_RGB";
        return false;
    default:
        return false;
    }
}

} // namespace

Volume read_mgh(const std::string& path, std::optional<std::size_t> frame) {
    using namespace detail;
    InputFile file(path);
    const bool gzip = starts_as_gzip(file);

    FileBytes compressed;
    unsigned char h[mgh_fields_size];
    std::size_t got;
    if (gzip) {
        compressed = read_all(file);
        got = inflate_prefix(path, compressed.data.get(), compressed.size, h, sizeof h);
    } else {
        got = file.read_some(0, h, sizeof h);
    }
    if (got < sizeof h)
        throw_input_error(path, "truncated header: " + std::to_string(got) + " of " +
                                    std::to_string(mgh_data_offset) + " bytes");
    const std::int32_t version = big_int32(h);
    if ((version & 0xff) != 1 || version < 0 || version > 0xffffff)
        throw_input_error(path, "not an MGH file (version " + std::to_string(version) + ", expected 1)");

    std::int32_t extent[4];
    const char* const extent_name[4] = {"width", "height", "depth", "frames"};
    for (int i = 0; i < 4; ++i) {
        extent[i] = big_int32(h + 4 + 4 * i);
        if (extent[i] < 1)
            throw_input_error(path,
                              std::string("invalid ") + extent_name[i] + " " + std::to_string(extent[i]));
    }
    const std::int32_t type_code = big_int32(h + 20);
    ScalarType type{};
    const char* type_name = nullptr;
    if (!mgh_type(type_code, type, type_name)) {
        throw_input_error(path, type_name != nullptr ? std::string("unsupported type ") + type_name
                                                     : "unknown type " + std::to_string(type_code));
    }
    const auto frames = static_cast<std::uint64_t>(extent[3]);
    const std::uint64_t frame_index =
        chosen_frame(path, frames, frame, "a 4d file of " + std::to_string(frames) + " volumes");
    const std::array<std::size_t, 3> dims{static_cast<std::size_t>(extent[0]),
                                          static_cast<std::size_t>(extent[1]),
                                          static_cast<std::size_t>(extent[2])};
    const std::size_t sample_size = scalar_size(type);
    const std::size_t bytes = checked_volume_bytes(path, dims, sample_size);
    // frames < 2^31 and bytes < 2^63 / 2^31 keep the frame's first byte in range.
    if (frame_index > 0 && bytes > (std::uint64_t{1} << 62) / frames)
        throw_input_error(path, "the volumes are too large to address");
    const std::uint64_t offset = mgh_data_offset + frame_index * bytes;

    // Geometry: the header's when good_ras_flag is positive, else FreeSurfer's default for a volume
    // without one: 1 mm voxels, coronal slices (x toward the left, y toward inferior, z toward
    // anterior, "LIA") and the centre at the origin.
    const bool good_ras = big_int16(h + 28) > 0;
    double delta[3] = {1, 1, 1}, cosines[3][3] = {{-1, 0, 0}, {0, 0, -1}, {0, 1, 0}}, centre[3] = {0, 0, 0};
    if (good_ras) {
        for (int a = 0; a < 3; ++a) {
            delta[a] = big_float(h + 30 + 4 * a);
            for (int row = 0; row < 3; ++row) cosines[a][row] = big_float(h + 42 + 12 * a + 4 * row);
            centre[a] = big_float(h + 78 + 4 * a);
        }
    }
    // Index (i, j, k) lies at centre + sum over axes of cosines[a] * delta[a] * (index[a] - dims[a] / 2):
    // FreeSurfer's centre is the point at half the extents, not the middle sample.
    double columns[3][3];
    std::array<double, 3> origin{};
    for (int row = 0; row < 3; ++row) {
        origin[row] = centre[row];
        for (int a = 0; a < 3; ++a) {
            columns[a][row] = cosines[a][row] * delta[a];
            origin[row] -= columns[a][row] * (static_cast<double>(dims[a]) / 2);
        }
        if (!std::isfinite(centre[row])) throw_input_error(path, "the volume's centre is not finite");
    }
    const GridAxes grid = grid_axes(path, columns);
    check_signed_geometry(path, grid.spacing, origin);

    const bool swap = host_is_little_endian() && sample_size > 1;
    // Mapped only when no byte swap is needed (u8).
    Volume volume = read_samples(file, gzip, compressed, offset, type, dims, true, !swap);
    if (swap) swap_bytes(volume.mutable_data(), volume.sample_count(), sample_size);
    volume.spacing = grid.spacing;
    volume.origin = origin;
    volume.axes = grid.axes;
    // FreeSurfer's world is scanner RAS; the default placement is a guess, and names no frame.
    volume.space = good_ras ? AnatomicalSpace::ras : AnatomicalSpace::none;
    volume.description = path;
    volume.file_volumes = static_cast<std::size_t>(frames);
    return volume;
}

} // namespace warpcubes
