// Label maps (a segmentation: each sample names the region it belongs to): the mask of some labels,
// whose isosurface is the boundary of their region.
#pragma once

#include <cstdint>
#include <span>

#include "warpcubes/volume.hpp"

namespace warpcubes {

/// The iso value at which a label mask is meshed. On the plain mask every crossing lies half-way
/// along its grid edge, where vtkDiscreteFlyingEdges3D places its vertices too.
inline constexpr double label_mask_iso = 0.5;

struct LabelMaskOptions {
    /// Standard deviation, in samples, of a Gaussian blur of the mask (cut off at 3 sigma; samples
    /// beyond the border taken as the nearest one), so that the surface at label_mask_iso is smooth
    /// instead of following the voxels' faces; 0: no blur.
    double smooth_sigma = 0.0;
    unsigned threads = 0;
};

struct LabelMask {
    /// Same shape, placement and description as the label map: u8 without blur (1 for a sample
    /// equal to one of the labels exactly, else 0), f32 in [0, 1] with it.
    Volume volume;
    /// Samples equal to one of the labels.
    std::uint64_t matched = 0;
};

/// The mask of `labels` in `volume`. A label an integer type cannot hold matches nothing, and NaN
/// samples match nothing. InputError for an empty list, a label that is not finite, or a sigma that
/// is negative, not finite or over 64 samples.
LabelMask label_mask(const Volume& volume, std::span<const double> labels,
                     const LabelMaskOptions& options = {});

} // namespace warpcubes
