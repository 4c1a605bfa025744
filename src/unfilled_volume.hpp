// An owning volume whose samples are left for the caller to write: the copies the pipeline makes of
// its input (padded, masked, blurred, subsampled) write every sample once, on the threads that read
// them later, so a zero fill would only fault their pages in on one thread first.
#pragma once

#include <array>
#include <cstddef>
#include <memory>

#include "warpcubes/mesh.hpp"
#include "warpcubes/volume.hpp"

namespace warpcubes::detail {

struct UnfilledVolume {
    /// Placed and described as the volume it was made like (spacing, origin, axes, anatomical space,
    /// description).
    Volume volume;
    /// Its samples, unwritten.
    void* samples = nullptr;
};

inline UnfilledVolume unfilled_volume(ScalarType type, const std::array<std::size_t, 3>& dims,
                                      const Volume& like) {
    const std::size_t bytes = dims[0] * dims[1] * dims[2] * scalar_size(type);
    std::shared_ptr<unsigned char[]> storage(new unsigned char[bytes]);
    advise_huge_pages(storage.get(), bytes);
    UnfilledVolume out{Volume::view(type, dims, storage.get(), storage), storage.get()};
    out.volume.spacing = like.spacing;
    out.volume.origin = like.origin;
    out.volume.axes = like.axes;
    out.volume.space = like.space;
    out.volume.file_volumes = like.file_volumes;
    out.volume.description = like.description;
    return out;
}

} // namespace warpcubes::detail
