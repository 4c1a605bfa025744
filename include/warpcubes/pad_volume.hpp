// Closing the surface where it meets the volume's border: the volume padded with a layer of samples
// outside, placed so that the surface closes half a sample beyond the volume's faces.
#pragma once

#include "warpcubes/volume.hpp"

namespace warpcubes {

/// A copy of `volume` with one more sample on each side of every axis, and its origin one spacing
/// lower on every axis, so that every sample of `volume` keeps its world position. Each new sample
/// beside a face of the volume is outside for `iso` (value >= iso is inside): beside an inside
/// sample s it is 2 iso - s (just below iso where that is not below it), so that Marching Cubes
/// crosses the edge between them half-way; beside an outside sample, a copy of it. The new samples
/// at the volume's edges and corners are outside too. A surface meshed from the copy at `iso` is
/// therefore closed: where it met the volume's border it is capped, half a sample outside the
/// volume's faces, and the gradient across a cap is what it was across the face. 8- and 16-bit
/// integers and f32 samples become f32, 32-bit integers and f64 become f64 (exactly, in both).
/// InputError for a NaN or infinite iso.
Volume pad_with_outside(const Volume& volume, double iso, unsigned threads = 0);

/// The sample type of pad_with_outside's copy of a volume of `type`: f64 for u32, i32 and f64, f32
/// for the others.
ScalarType padded_type(ScalarType type);

} // namespace warpcubes
