// Headerless raw volumes; large ones are memory-mapped when their layout allows.
#include <cstdint>
#include <memory>

#include "file_util.hpp"
#include "warpcubes/read_volume.hpp"

namespace warpcubes {

Volume read_raw(const std::string& path, const RawVolumeOptions& options) {
    using namespace detail;
    const std::size_t sample_size = scalar_size(options.type);
    const std::size_t bytes = checked_volume_bytes(path, options.dims, sample_size);
    check_geometry(path, options.spacing, options.origin);

    InputFile file(path);
    std::size_t needed = 0;
    if (!checked_add(options.header_bytes, bytes, needed)) throw_input_error(path, "volume size overflows");
    if (file.size() < needed) {
        const std::uint64_t found =
            file.size() > options.header_bytes ? file.size() - options.header_bytes : 0;
        throw_input_error(path, "truncated: expected " + std::to_string(bytes) + " bytes of data, found " +
                                    std::to_string(found));
    }
    if (file.size() > needed) {
        throw_input_error(path, "file has " + std::to_string(file.size() - needed) + " trailing bytes");
    }

    const bool swap = sample_size > 1 && options.big_endian == host_is_little_endian();
    Volume volume;
    const void* mapped = nullptr;
    std::shared_ptr<const void> mapping;
    if (worth_mapping(options.header_bytes, bytes, sample_size, swap))
        mapping = file.map(options.header_bytes, bytes, mapped);
    if (mapping) {
        volume = Volume::view(options.type, options.dims, mapped, std::move(mapping), true);
    } else {
        volume = Volume(options.type, options.dims);
        file.read_exact(options.header_bytes, volume.mutable_data(), bytes);
        if (swap) swap_bytes(volume.mutable_data(), volume.sample_count(), sample_size);
    }
    volume.spacing = options.spacing;
    volume.origin = options.origin;
    volume.description = path;
    return volume;
}

} // namespace warpcubes
