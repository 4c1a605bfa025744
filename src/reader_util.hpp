// Private helpers shared by the NIfTI, MetaImage, VTK and TIFF readers: text header parsing, the
// axis-aligned geometry check, and intensity scaling into a float volume.
#pragma once

#include <array>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "file_util.hpp"
#include "warpcubes/volume.hpp"

namespace warpcubes::detail {

/// `s` without leading and trailing blanks (space, tab, CR).
std::string_view trim_blanks(std::string_view s);
/// Blank-separated words of `s`.
std::vector<std::string_view> blank_words(std::string_view s);
/// Parses the whole of `s` (blanks around allowed) as a number; false when it is not one.
bool parse_number(std::string_view s, double& value);
bool parse_integer(std::string_view s, long long& value);
/// ASCII case-insensitive equality.
bool equals_ignoring_case(std::string_view a, std::string_view b);
/// True when the lowercased path ends with `suffix` (given in lowercase).
bool path_ends_with(const std::string& path, std::string_view suffix);

/// The volume `frame` names of a file holding `frames` 3D volumes (`described` says so for the
/// refusal: "a 4d file of 3 volumes"); 0 for a file of one. InputError when there are several and no
/// frame is named ("DESCRIBED: choose one with --frame N (0 to T-1)"), or when it is past the last.
std::size_t chosen_frame(const std::string& path, std::uint64_t frames, std::optional<std::size_t> frame,
                         const std::string& described);

/// Copies `runs` runs of `run` bytes, `stride` bytes apart from `from` on, one after another to `to`:
/// one volume of a file holding several, its samples interleaved with the others' (NRRD's list axis,
/// MetaImage's channels) or in one block (a slowest axis of volumes: one run).
void gather_runs(const unsigned char* from, std::size_t run, std::size_t stride, std::size_t runs,
                 unsigned char* to);

/// A file name read in a header, as a path: an absolute name as it is, a relative one from the
/// header's folder (detached NRRD data, MetaImage data files, the pieces of a .pvti).
std::string resolve_beside(const std::string& header_path, std::string_view name);

/// Checks the geometry of an axis-aligned volume whose spacing may be negative (an axis pointing the
/// other way): every |spacing| finite and non-zero, every origin component finite.
void check_signed_geometry(const std::string& prefix, const std::array<double, 3>& spacing,
                           const std::array<double, 3>& origin);

/// A grid's spacings and axis directions (Volume::spacing, Volume::axes).
struct GridAxes {
    std::array<double, 3> spacing{1.0, 1.0, 1.0};
    AxisDirections axes = identity_axes;
};

/// Splits a 3x3 linear map (columns are the world steps of the index axes) into spacings and axis
/// directions. An axis-aligned map (every column on its own axis; entries smaller than 1e-6 of the
/// column's length are taken as rounding noise) gives signed spacings and identity axes; any other
/// (oblique, permuted) gives the columns' lengths and unit directions. Throws InputError for a
/// non-finite entry or a singular map (a zero column of an oblique map, axes in one plane); a zero
/// column of an axis-aligned map gives a zero spacing, for check_signed_geometry to refuse.
GridAxes grid_axes(const std::string& prefix, const double (&columns)[3][3]);

/// One volume's samples as stored: `bytes` of them at `offset` of `file`, or of the gzip stream
/// `compressed` holds (the whole file, read) when `gzip`. InputError "truncated" when they are not all
/// there; `more_follows` as for inflate_exact. Mapped in place when `may_map` and worth_mapping allows
/// (samples of `sample_size` bytes needing no swap); otherwise read into a new volume.
Volume read_samples(const InputFile& file, bool gzip, const FileBytes& compressed, std::uint64_t offset,
                    ScalarType type, const std::array<std::size_t, 3>& dims, bool more_follows, bool may_map);

/// A new owning f32 volume holding slope * value + intercept for every sample of `volume`.
Volume scaled_to_float(const Volume& volume, double slope, double intercept);

} // namespace warpcubes::detail
