// The element structure of a DICOM file, walked without a DICOM library: GDCM trusts every length it
// reads (it allocates what a header claims, and stops the process with a failed assertion on some
// damaged file meta groups), so read_dicom checks a file here before GDCM sees it.
#pragma once

#include <optional>
#include <string>
#include <string_view>

namespace warpcubes::detail {

/// Walks the file meta group and the whole data set (the pixel data's fragments too when
/// encapsulated, and whatever follows the pixel data): every element and item must lie within the
/// file and within the item or sequence holding it, undefined lengths are allowed only where DICOM
/// allows them, and nesting is bounded. A file without the "DICM" preamble must start with a data
/// set element. Returns the problem as a phrase for an error message (not_dicom_file when it is
/// not recognisably DICOM), or nothing when the structure is sound. Deflated data sets are not
/// walked (GDCM inflates them).
std::optional<std::string> dicom_layout_problem(const std::string& path);

/// What dicom_layout_problem returns for a file that is not recognisably DICOM (a README in a
/// folder of slices): not a damaged DICOM file.
inline constexpr std::string_view not_dicom_file = "not a DICOM file";

} // namespace warpcubes::detail
