// Reading volumes from NRRD, NumPy .npy and headerless raw files.
#pragma once

#include <array>
#include <cstddef>
#include <string>

#include "warpcubes/volume.hpp"

namespace warpcubes {

/// Layout of a headerless raw file: samples stored x-fastest after `header_bytes` bytes.
struct RawVolumeOptions {
    std::array<std::size_t, 3> dims{0, 0, 0};
    ScalarType type = ScalarType::u8;
    std::array<double, 3> spacing{1, 1, 1};
    std::array<double, 3> origin{0, 0, 0};
    bool big_endian = false;
    std::size_t header_bytes = 0;
};

/// Reads a NRRD file: attached (.nrrd) or detached (.nhdr, with the data file resolved relative to the
/// header's folder; "data file: LIST" and "%d" patterns are supported). Encodings raw and gzip; 3D
/// only (a 4D volume whose first axis has size 1 is accepted); axis-aligned space directions only.
/// Throws InputError("PATH: description") for anything malformed or unsupported.
Volume read_nrrd(const std::string& path);

/// Reads a NumPy .npy file (format versions 1, 2 and 3) holding a 3D array of u1, i1, u2, i2, u4, i4,
/// f4, f8 (either byte order) or b1 (read as u8). Array axis k becomes volume axis k, so element
/// [i][j][k] is sample (i, j, k). Fortran-ordered arrays are viewed without copying.
Volume read_npy(const std::string& path);

/// Reads a headerless raw file laid out as `options` describes. The file must hold exactly
/// header_bytes + samples * sample size bytes.
Volume read_raw(const std::string& path, const RawVolumeOptions& options);

/// Reads a volume chosen by the file extension (case-insensitive): .nrrd and .nhdr -> read_nrrd,
/// .npy -> read_npy. Anything else throws InputError.
Volume read_volume(const std::string& path);

} // namespace warpcubes
