// Label maps (a segmentation: each sample names the region it belongs to): the mask of some labels,
// whose isosurface is the boundary of their region.
#pragma once

#include <cstdint>
#include <span>
#include <vector>

#include "warpcubes/volume.hpp"

namespace warpcubes {

/// The iso value at which a label mask is meshed. On the plain mask every crossing lies half-way
/// along its grid edge, where vtkDiscreteFlyingEdges3D places its vertices too.
inline constexpr double label_mask_iso = 0.5;

struct LabelMask {
    /// u8, of the same shape, placement and description as the label map: 1 for a sample equal to
    /// one of the labels exactly, else 0 (smooth_volume blurs it for a smooth surface).
    Volume volume;
    /// Samples equal to one of the labels.
    std::uint64_t matched = 0;
};

/// The mask of `labels` in `volume`. A label an integer type cannot hold matches nothing, and NaN
/// samples match nothing. InputError for an empty list or a label that is not finite.
LabelMask label_mask(const Volume& volume, std::span<const double> labels, unsigned threads = 0);

/// The distinct finite values of `volume`'s samples, in increasing order: the labels of a label
/// map. InputError when there are more than `most` (not a label map, or too many to mesh each).
std::vector<double> label_values(const Volume& volume, std::size_t most, unsigned threads = 0);

} // namespace warpcubes
