// A Gaussian blur of a volume, for a smooth surface from noisy samples or from a label mask.
#pragma once

#include <array>

#include "warpcubes/volume.hpp"

namespace warpcubes {

/// An f32 copy of `volume` blurred by a Gaussian of standard deviation `sigma`, in samples along
/// every axis (cut off at 3 sigma; samples beyond the border taken as the nearest one), with the
/// same placement and description. Before the blur, NaN and -inf samples are taken as the smallest
/// finite sample and +inf as the largest (0 where there is none), so that nothing spreads from
/// them. The result does not depend on `threads`. InputError for a sigma that is not in (0, 64].
Volume smooth_volume(const Volume& volume, double sigma, unsigned threads = 0);
/// The same with a standard deviation per axis, in samples (each in (0, 64]): a blur given in world
/// units on a grid of unequal spacings (sigma / |spacing[a]| along axis a; world_sigmas()).
Volume smooth_volume(const Volume& volume, const std::array<double, 3>& sigmas, unsigned threads = 0);
/// The per-axis standard deviations, in samples, of a Gaussian of `world_sigma` world units
/// (millimetres for medical formats) on the volume's grid: world_sigma / |spacing[a]|.
std::array<double, 3> world_sigmas(const Volume& volume, double world_sigma);

} // namespace warpcubes
