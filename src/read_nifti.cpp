// NIfTI-1 and NIfTI-2 volumes, either byte order: single files (.nii, .nii.gz) and .hdr/.img pairs
// (each file possibly gzip-compressed).
//
// The header is parsed here rather than through nifti2_io: every size in it is checked against the
// file (or against what the compressed stream can hold) before anything is allocated, and the gzip
// data goes through the bounded inflate_exact.
#include <cctype>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <limits>
#include <optional>
#include <string>
#include <utility>

#include <zlib.h>

#include "file_util.hpp"
#include "reader_util.hpp"
#include "warpcubes/error.hpp"
#include "warpcubes/read_volume.hpp"

namespace warpcubes {
namespace {

using detail::throw_input_error;

constexpr std::size_t nifti1_header_size = 348;
constexpr std::size_t nifti2_header_size = 540;

/// Reads numbers out of the header bytes in the file's byte order.
class HeaderBytes {
public:
    HeaderBytes(const unsigned char* bytes, bool swap) : bytes_(bytes), swap_(swap) {}
    template <class T> T get(std::size_t offset) const {
        unsigned char b[sizeof(T)];
        std::memcpy(b, bytes_ + offset, sizeof(T));
        if (swap_) detail::swap_bytes(b, 1, sizeof(T));
        T value;
        std::memcpy(&value, b, sizeof(T));
        return value;
    }

private:
    const unsigned char* bytes_;
    bool swap_;
};

/// The header fields the reader uses, in NIfTI-2 widths.
struct NiftiHeader {
    int version = 1;
    bool swap = false;
    long long dim[8]{};
    double pixdim[8]{};
    int datatype = 0;
    double vox_offset = 0;
    double scl_slope = 0;
    double scl_inter = 0;
    int qform_code = 0;
    int sform_code = 0;
    double quatern[3]{};
    double qoffset[3]{};
    double srow[3][4]{};
    int xyz_units = 0;
    /// The magic says the samples are in a file of their own (ni1, ni2: a .hdr/.img pair).
    bool pair = false;
};

NiftiHeader parse_header(const std::string& path, const unsigned char* bytes, std::size_t size) {
    if (size < 4) throw_input_error(path, "not a nifti file (too short for a header)");
    std::int32_t sizeof_hdr;
    std::memcpy(&sizeof_hdr, bytes, 4);
    std::int32_t swapped = sizeof_hdr;
    detail::swap_bytes(&swapped, 1, 4);
    NiftiHeader h;
    if (sizeof_hdr == 348 || sizeof_hdr == 540) {
        h.swap = false;
    } else if (swapped == 348 || swapped == 540) {
        h.swap = true;
        sizeof_hdr = swapped;
    } else {
        throw_input_error(path, "not a nifti file (header size field is neither 348 nor 540)");
    }
    h.version = sizeof_hdr == 348 ? 1 : 2;
    const std::size_t need = h.version == 1 ? nifti1_header_size : nifti2_header_size;
    if (size < need) {
        throw_input_error(path, "truncated: the nifti-" + std::to_string(h.version) + " header needs " +
                                    std::to_string(need) + " bytes, found " + std::to_string(size));
    }
    const HeaderBytes hb(bytes, h.swap);
    if (h.version == 1) {
        const std::string magic(reinterpret_cast<const char*>(bytes) + 344, 4);
        h.pair = magic == std::string("ni1\0", 4);
        if (!h.pair && magic != std::string("n+1\0", 4)) {
            // An Analyze 7.5 header has the same size and no magic.
            throw_input_error(path,
                              detail::path_ends_with(path, ".hdr") || detail::path_ends_with(path, ".hdr.gz")
                                  ? "an Analyze 7.5 header (no nifti magic) is not supported; convert it "
                                    "to nifti"
                                  : "not a nifti-1 file (bad magic)");
        }
        for (int i = 0; i < 8; ++i) {
            h.dim[i] = hb.get<std::int16_t>(40 + 2 * static_cast<std::size_t>(i));
            h.pixdim[i] = hb.get<float>(76 + 4 * static_cast<std::size_t>(i));
        }
        h.datatype = hb.get<std::int16_t>(70);
        h.vox_offset = hb.get<float>(108);
        h.scl_slope = hb.get<float>(112);
        h.scl_inter = hb.get<float>(116);
        h.xyz_units = bytes[123] & 0x07;
        h.qform_code = hb.get<std::int16_t>(252);
        h.sform_code = hb.get<std::int16_t>(254);
        for (std::size_t i = 0; i < 3; ++i) {
            h.quatern[i] = hb.get<float>(256 + 4 * i);
            h.qoffset[i] = hb.get<float>(268 + 4 * i);
            for (std::size_t j = 0; j < 4; ++j) h.srow[i][j] = hb.get<float>(280 + 16 * i + 4 * j);
        }
    } else {
        const std::string magic(reinterpret_cast<const char*>(bytes) + 4, 8);
        h.pair = magic == std::string("ni2\0\r\n\032\n", 8);
        if (!h.pair && magic != std::string("n+2\0\r\n\032\n", 8))
            throw_input_error(path, "not a nifti-2 file (bad magic)");
        h.datatype = hb.get<std::int16_t>(12);
        for (std::size_t i = 0; i < 8; ++i) {
            h.dim[i] = hb.get<std::int64_t>(16 + 8 * i);
            h.pixdim[i] = hb.get<double>(104 + 8 * i);
        }
        h.vox_offset = static_cast<double>(hb.get<std::int64_t>(168));
        h.scl_slope = hb.get<double>(176);
        h.scl_inter = hb.get<double>(184);
        h.qform_code = hb.get<std::int32_t>(344);
        h.sform_code = hb.get<std::int32_t>(348);
        for (std::size_t i = 0; i < 3; ++i) {
            h.quatern[i] = hb.get<double>(352 + 8 * i);
            h.qoffset[i] = hb.get<double>(376 + 8 * i);
            for (std::size_t j = 0; j < 4; ++j) h.srow[i][j] = hb.get<double>(400 + 32 * i + 8 * j);
        }
        h.xyz_units = hb.get<std::int32_t>(500) & 0x07;
    }
    return h;
}

bool nifti_type(int datatype, ScalarType& type) {
    switch (datatype) {
    case 2:
        type = ScalarType::u8;
        return true;
    case 4:
        type = ScalarType::i16;
        return true;
    case 8:
        type = ScalarType::i32;
        return true;
    case 16:
        type = ScalarType::f32;
        return true;
    case 64:
        type = ScalarType::f64;
        return true;
    case 256:
        type = ScalarType::i8;
        return true;
    case 512:
        type = ScalarType::u16;
        return true;
    case 768:
        type = ScalarType::u32;
        return true;
    default:
        return false;
    }
}

const char* nifti_type_name(int datatype) {
    switch (datatype) {
    case 1:
        return "binary (1 bit)";
    case 32:
        return "complex64";
    case 128:
        return "rgb24";
    case 1024:
        return "int64";
    case 1280:
        return "uint64";
    case 1536:
        return "float128";
    case 1792:
        return "complex128";
    case 2048:
        return "complex256";
    case 2304:
        return "rgba32";
    default:
        return nullptr;
    }
}

/// Millimetres per unit of the header's spatial unit code (0, unknown, is taken as mm).
double millimetres_per_unit(int xyz_units) {
    switch (xyz_units) {
    case 1:
        return 1000.0; // metre
    case 3:
        return 0.001; // micron
    default:
        return 1.0;
    }
}

/// Spacing, origin and axis directions from sform, else qform, else pixdim.
void nifti_geometry(const std::string& path, const NiftiHeader& h, std::array<double, 3>& spacing,
                    std::array<double, 3>& origin, AxisDirections& axes) {
    double columns[3][3];
    if (h.sform_code > 0) {
        for (int axis = 0; axis < 3; ++axis) {
            for (int row = 0; row < 3; ++row) columns[axis][row] = h.srow[row][axis];
        }
        for (std::size_t row = 0; row < 3; ++row) origin[row] = h.srow[row][3];
    } else if (h.qform_code > 0) {
        const double b = h.quatern[0], c = h.quatern[1], d = h.quatern[2];
        const double aa = 1.0 - (b * b + c * c + d * d);
        const double a = aa > 0 ? std::sqrt(aa) : 0.0;
        const double r[3][3] = {{a * a + b * b - c * c - d * d, 2 * (b * c - a * d), 2 * (b * d + a * c)},
                                {2 * (b * c + a * d), a * a + c * c - b * b - d * d, 2 * (c * d - a * b)},
                                {2 * (b * d - a * c), 2 * (c * d + a * b), a * a + d * d - c * c - b * b}};
        const double qfac = h.pixdim[0] < 0 ? -1.0 : 1.0;
        for (int axis = 0; axis < 3; ++axis) {
            const double scale = h.pixdim[axis + 1] * (axis == 2 ? qfac : 1.0);
            for (int row = 0; row < 3; ++row) columns[axis][row] = r[row][axis] * scale;
        }
        for (std::size_t row = 0; row < 3; ++row) origin[row] = h.qoffset[row];
    } else {
        for (std::size_t axis = 0; axis < 3; ++axis) {
            spacing[axis] = h.pixdim[axis + 1];
            origin[axis] = 0.0;
        }
        detail::check_geometry(path, spacing, origin);
        return;
    }
    const detail::GridAxes grid = detail::grid_axes(path, columns);
    spacing = grid.spacing;
    axes = grid.axes;
    detail::check_signed_geometry(path, spacing, origin);
}

/// The files of a .hdr/.img pair when `path` names either (each may end in .gz): the header's and the
/// samples' paths. For any other name, `path` and "". The other file's name has the same stem and its
/// extension in the same case ("IMG" beside "HDR"), compressed or not, whichever is there.
std::pair<std::string, std::string> pair_files(const std::string& path) {
    const std::size_t gz = detail::path_ends_with(path, ".gz") ? 3 : 0;
    if (path.size() < gz + 4) return {path, ""};
    const std::size_t dot = path.size() - gz - 4;
    const std::string ext = detail::to_lower(std::string_view(path).substr(dot, 4));
    if (ext != ".hdr" && ext != ".img") return {path, ""};
    std::string other = ext == ".hdr" ? "img" : "hdr";
    if (std::isupper(static_cast<unsigned char>(path[dot + 1])))
        for (char& c : other) c = static_cast<char>(std::toupper(static_cast<unsigned char>(c)));
    const std::string stem = path.substr(0, dot + 1) + other;
    std::string partner;
    for (const std::string& candidate : {stem + path.substr(path.size() - gz), stem + (gz ? "" : ".gz")}) {
        std::error_code ec;
        if (std::filesystem::is_regular_file(candidate, ec)) {
            partner = candidate;
            break;
        }
    }
    if (partner.empty())
        throw_input_error(path, "the " + other + " file of its .hdr/.img pair is missing (" + stem + ")");
    return ext == ".hdr" ? std::pair{path, partner} : std::pair{partner, path};
}

} // namespace

Volume read_nifti(const std::string& path, std::optional<std::size_t> frame) {
    using namespace detail;
    // Named as either file of a .hdr/.img pair, the header is read from the .hdr; errors in it name
    // that file.
    const auto [header_path, image_path] = pair_files(path);
    InputFile header_file(header_path);
    bool gzip = starts_as_gzip(header_file);
    FileBytes compressed;
    unsigned char header_bytes[nifti2_header_size];
    std::size_t header_got;
    if (gzip) {
        compressed = read_all(header_file);
        header_got = inflate_prefix(header_path, compressed.data.get(), compressed.size, header_bytes,
                                    sizeof header_bytes);
    } else {
        header_got = header_file.read_some(0, header_bytes, sizeof header_bytes);
    }
    const NiftiHeader h = parse_header(header_path, header_bytes, header_got);
    if (h.pair && image_path.empty())
        throw_input_error(path, "the header of a .hdr/.img pair (its magic says the samples are in a file "
                                "of their own): name it .hdr, beside its .img");
    // The samples: in the .img of a pair (from vox_offset, usually 0), else after the header.
    std::optional<InputFile> image_file;
    if (h.pair) {
        image_file.emplace(image_path);
        gzip = starts_as_gzip(*image_file);
        compressed = gzip ? read_all(*image_file) : FileBytes{};
    }
    const InputFile& file = h.pair ? *image_file : header_file;

    const long long ndim = h.dim[0];
    if (ndim < 1 || ndim > 7)
        throw_input_error(path, "invalid dim[0] " + std::to_string(ndim) + " (must be 1 to 7)");
    if (ndim < 3) throw_input_error(path, "only 3d volumes are supported, got " + std::to_string(ndim) + "d");
    for (long long i = 1; i <= ndim; ++i) {
        if (h.dim[i] < 1) {
            throw_input_error(path, "invalid dim[" + std::to_string(i) + "] " + std::to_string(h.dim[i]));
        }
    }
    // The 3D volumes the file holds: the product of the extents past the third (each at most
    // 2^63 - 1, so the product is checked as it grows).
    std::uint64_t frames = 1;
    for (long long i = 4; i <= ndim; ++i) {
        const auto extent = static_cast<std::uint64_t>(h.dim[i]);
        if (extent > (std::uint64_t{1} << 40) / frames)
            throw_input_error(path, "too many volumes (dim[4..] = " + std::to_string(h.dim[4]) + "...)");
        frames *= extent;
    }
    const std::uint64_t frame_index =
        chosen_frame(path, frames, frame,
                     "a " + std::to_string(ndim) + "d file of " + std::to_string(frames) + " volumes");
    ScalarType type{};
    if (!nifti_type(h.datatype, type)) {
        const char* name = nifti_type_name(h.datatype);
        throw_input_error(path, name != nullptr ? std::string("unsupported datatype ") + name
                                                : "unknown datatype " + std::to_string(h.datatype));
    }
    const std::array<std::size_t, 3> dims{static_cast<std::size_t>(h.dim[1]),
                                          static_cast<std::size_t>(h.dim[2]),
                                          static_cast<std::size_t>(h.dim[3])};
    const std::size_t bytes = checked_volume_bytes(path, dims, scalar_size(type));

    const std::size_t min_offset = h.pair ? 0 : h.version == 1 ? 352 : 544;
    if (!std::isfinite(h.vox_offset) || h.vox_offset < static_cast<double>(min_offset) ||
        h.vox_offset > 1e15 || h.vox_offset != std::floor(h.vox_offset)) {
        char text[64];
        std::snprintf(text, sizeof text, "%g", h.vox_offset);
        throw_input_error(path, std::string("invalid vox_offset ") + text +
                                    " (must be a whole number >= " + std::to_string(min_offset) + ")");
    }
    // The frame's first byte: frame_index < frames <= 2^40 and bytes < 2^63 / 2^40 are checked.
    if (frame_index > 0 && bytes > (std::uint64_t{1} << 62) / frames)
        throw_input_error(path, "the volumes are too large to address");
    const std::uint64_t offset = static_cast<std::uint64_t>(h.vox_offset) + frame_index * bytes;

    std::array<double, 3> spacing{1, 1, 1};
    std::array<double, 3> origin{0, 0, 0};
    AxisDirections axes = identity_axes;
    nifti_geometry(path, h, spacing, origin, axes);
    const double unit = millimetres_per_unit(h.xyz_units);
    for (std::size_t axis = 0; axis < 3; ++axis) {
        spacing[axis] *= unit;
        origin[axis] *= unit;
    }
    // Converting metres or microns can overflow a finite value or flush a tiny one to zero.
    detail::check_signed_geometry(path, spacing, origin);

    Volume volume = read_samples(file, gzip, compressed, offset, type, dims, frame_index + 1 < frames, false);
    if (h.swap && scalar_size(type) > 1)
        swap_bytes(volume.mutable_data(), volume.sample_count(), scalar_size(type));
    volume.spacing = spacing;
    volume.origin = origin;
    volume.axes = axes;
    // The sform and qform place the grid in scanner space, RAS; pixdim alone places it nowhere.
    volume.space = h.sform_code > 0 || h.qform_code > 0 ? AnatomicalSpace::ras : AnatomicalSpace::none;
    volume.description = path;
    volume.file_volumes = static_cast<std::size_t>(frames);

    const bool scaled =
        std::isfinite(h.scl_slope) && h.scl_slope != 0.0 && !(h.scl_slope == 1.0 && h.scl_inter == 0.0);
    if (scaled) {
        if (!std::isfinite(h.scl_inter)) throw_input_error(path, "scl_inter must be finite");
        return scaled_to_float(volume, h.scl_slope, h.scl_inter);
    }
    return volume;
}

} // namespace warpcubes
