// A coarser grid: every step-th sample along each axis, for a smaller mesh of a large volume.
#pragma once

#include <cstddef>

#include "warpcubes/volume.hpp"

namespace warpcubes {

/// A copy of `volume` holding its samples (i, j, k) with i, j and k multiples of `step` (the
/// first, last-but-a-remainder, ...: (d - 1) / step + 1 of them along an axis of d), of the same
/// type and description, its spacing `step` times larger and the same origin, so that every sample
/// kept has its world position. step 1 copies. InputError for step 0.
Volume subsample_volume(const Volume& volume, std::size_t step, unsigned threads = 0);

} // namespace warpcubes
