// Volume reading dispatched by file extension (a folder is a DICOM series).
#include <filesystem>

#include "file_util.hpp"
#include "warpcubes/read_volume.hpp"

namespace warpcubes {

bool is_block_volume_path(const std::string& path) {
    return detail::lowercase_extension(path) == ".vdb";
}

Volume read_volume(const std::string& path) {
    return read_volume(path, VolumeReadOptions{});
}

Volume read_volume(const std::string& path, const VolumeReadOptions& options) {
    const std::string ext = detail::lowercase_extension(path);
    if (ext == ".nrrd" || ext == ".nhdr") return read_nrrd(path, options.frame);
    if (ext == ".npy") return read_npy(path);
    const std::string lower = detail::to_lower(path);
    if (ext == ".nii" || ext == ".hdr" || ext == ".img" ||
        (ext == ".gz" &&
         (lower.ends_with(".nii.gz") || lower.ends_with(".hdr.gz") || lower.ends_with(".img.gz"))))
        return read_nifti(path, options.frame);
    if (ext == ".mhd" || ext == ".mha") return read_metaimage(path, options.frame);
    if (ext == ".mgh" || ext == ".mgz" || (ext == ".gz" && detail::to_lower(path).ends_with(".mgh.gz")))
        return read_mgh(path, options.frame);
    if (ext == ".vtk") return read_vtk(path);
    if (ext == ".vti") return read_vti(path);
    if (ext == ".pvti") return read_pvti(path);
    if (ext == ".tif" || ext == ".tiff") return read_tiff(path);
    std::error_code ec;
    if (ext == ".dcm" || std::filesystem::is_directory(path, ec))
        return read_dicom(path, options.dicom_series, options.frame);
    if (ext == ".vdb") {
        const BlockVolume blocks = read_openvdb(path, options.vdb_grid);
        const auto& d = blocks.source.dims;
        if (double(d[0]) * double(d[1]) * double(d[2]) > double(std::size_t{1} << 31))
            detail::throw_input_error(path, "the grid is too large to read densely; mesh it block by block");
        Volume volume = blocks.source.read_box({0, 0, 0}, d);
        volume.spacing = blocks.spacing;
        volume.origin = blocks.origin;
        volume.description = blocks.description;
        return volume;
    }
    detail::throw_input_error(path, "unknown volume format; for raw data give --dims and --type");
}

} // namespace warpcubes
