// A Gaussian blur of a volume, for a smooth surface from noisy samples or from a label mask.
#pragma once

#include "warpcubes/volume.hpp"

namespace warpcubes {

/// An f32 copy of `volume` blurred by a Gaussian of standard deviation `sigma`, in samples along
/// every axis (cut off at 3 sigma; samples beyond the border taken as the nearest one), with the
/// same placement and description. Before the blur, NaN and -inf samples are taken as the smallest
/// finite sample and +inf as the largest (0 where there is none), so that nothing spreads from
/// them. The result does not depend on `threads`. InputError for a sigma that is not in (0, 64].
Volume smooth_volume(const Volume& volume, double sigma, unsigned threads = 0);

} // namespace warpcubes
