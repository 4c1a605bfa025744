// A numpy array seen as a warpcubes::Volume, without copying when its layout allows it.
#pragma once

#include <pybind11/numpy.h>

#include <array>

#include "warpcubes/volume.hpp"

namespace warpcubes::python {

/// How an array was turned into a Volume.
///
/// The Volume is x-fastest: sample (i, j, k) at i + nx * (j + ny * k). A Fortran-ordered array
/// already is, so array axis a is volume axis a. A C-ordered array is the same memory read with
/// the axes reversed: volume axis a is array axis 2 - a, and `axes_reversed` is set.
struct NumpyVolume {
    Volume volume;
    /// The array whose memory the volume views (the input itself, or a converted copy).
    pybind11::array array;
    bool axes_reversed = false;
    /// True when the input could not be viewed as it is and was copied (non-contiguous, unaligned,
    /// non-native byte order, or a dtype the library has no type for).
    bool copied = false;
};

/// Views `object` (anything numpy.asarray accepts) as a Volume. Throws pybind11::value_error for
/// anything that is not a 3-d array of at least 2x2x2 samples with a numeric dtype. u1 i1 u2 i2 u4 i4 f4
/// f8 and bool (as u1) in C or Fortran order are viewed without a copy; i8 u8 are copied as f8, f2 as
/// f4. A copy keeps the input's axis order in memory (numpy's order='K'), so it meshes as a contiguous
/// array of the same order would. Needs the GIL.
NumpyVolume numpy_volume(const pybind11::handle& object);

/// Smallest and largest sample, NaNs ignored; {NaN, NaN} when every sample is NaN. Does not need the
/// GIL.
std::array<double, 2> sample_range(const Volume& volume);

/// Maps a per-array-axis triple to per-volume-axis (reversed when the axes are).
inline std::array<double, 3> to_volume_axes(const NumpyVolume& v, const std::array<double, 3>& a) {
    return v.axes_reversed ? std::array<double, 3>{a[2], a[1], a[0]} : a;
}

} // namespace warpcubes::python
