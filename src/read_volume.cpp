// Volume reading dispatched by file extension.
#include "warpcubes/read_volume.hpp"
#include "file_util.hpp"

namespace warpcubes {

Volume read_volume(const std::string& path) {
    const std::string ext = detail::lowercase_extension(path);
    if (ext == ".nrrd" || ext == ".nhdr") return read_nrrd(path);
    if (ext == ".npy") return read_npy(path);
    if (ext == ".nii" || (ext == ".gz" && detail::to_lower(path).ends_with(".nii.gz")))
        return read_nifti(path);
    if (ext == ".mhd" || ext == ".mha") return read_metaimage(path);
    if (ext == ".vtk") return read_vtk(path);
    if (ext == ".tif" || ext == ".tiff") return read_tiff(path);
    detail::throw_input_error(path, "unknown volume format; for raw data give --dims and --type");
}

} // namespace warpcubes
