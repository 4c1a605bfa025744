// Private helpers shared by the NIfTI, MetaImage, VTK and TIFF readers: text header parsing, the
// axis-aligned geometry check, and intensity scaling into a float volume.
#pragma once

#include <array>
#include <string>
#include <string_view>
#include <vector>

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

/// Checks the geometry of an axis-aligned volume whose spacing may be negative (an axis pointing the
/// other way): every |spacing| finite and non-zero, every origin component finite.
void check_signed_geometry(const std::string& prefix, const std::array<double, 3>& spacing,
                           const std::array<double, 3>& origin);

/// Splits a 3x3 linear map (columns are the world directions of the index axes) into per-axis
/// signed spacings. Throws InputError("PREFIX: oblique orientation not supported ...") unless every
/// column has exactly one non-zero entry, on its own axis; entries smaller than 1e-6 of the column's
/// length are taken as rounding noise.
std::array<double, 3> axis_aligned_spacing(const std::string& prefix, const double (&columns)[3][3]);

/// A new owning f32 volume holding slope * value + intercept for every sample of `volume`.
Volume scaled_to_float(const Volume& volume, double slope, double intercept);

} // namespace warpcubes::detail
