// Reading volumes from NRRD, NIfTI, MetaImage, VTK legacy, TIFF, NumPy .npy, headerless raw, DICOM
// and OpenVDB files.
#pragma once

#include <array>
#include <cstddef>
#include <optional>
#include <string>

#include "warpcubes/mesh_blocks.hpp"
#include "warpcubes/volume.hpp"

namespace warpcubes {

/// Layout of a headerless raw file: samples stored x-fastest after `header_bytes` bytes.
struct RawVolumeOptions {
    std::array<std::size_t, 3> dims{0, 0, 0};
    ScalarType type = ScalarType::u8;
    std::array<double, 3> spacing{1, 1, 1};
    std::array<double, 3> origin{0, 0, 0};
    bool big_endian = false;
    std::size_t header_bytes = 0;
};

/// Reads a NRRD file: attached (.nrrd) or detached (.nhdr, with the data file resolved relative to the
/// header's folder; "data file: LIST" and "%d" patterns are supported). Encodings raw and gzip. 3D,
/// or 4D with one axis not in space (its space direction none, else its kind not domain or space,
/// else a first axis of size 1: diffusion lists, vectors, time series), which counts the file's
/// volumes: `frame` reads that one (needed when there are several; InputError names how many).
/// Space directions that are not axis-aligned give Volume::axes (GridToWorld); a singular set is
/// refused. The "space" field gives Volume::space. Throws InputError("PATH: description") for
/// anything malformed or unsupported.
Volume read_nrrd(const std::string& path, std::optional<std::size_t> frame = std::nullopt);

/// Reads a NumPy .npy file (format versions 1, 2 and 3) holding a 3D array of u1, i1, u2, i2, u4, i4,
/// f4, f8 (either byte order) or b1 (read as u8). Array axis k becomes volume axis k, so element
/// [i][j][k] is sample (i, j, k). Fortran-ordered arrays are viewed without copying.
Volume read_npy(const std::string& path);

/// Reads a headerless raw file laid out as `options` describes. The file must hold exactly
/// header_bytes + samples * sample size bytes.
Volume read_raw(const std::string& path, const RawVolumeOptions& options);

/// Reads a NIfTI-1 or NIfTI-2 volume, either byte order: a single file (.nii, or .nii.gz
/// gzip-compressed) or a two-file pair (magic ni1 / ni2), named by its .hdr or its .img, either of
/// them possibly gzip-compressed (.hdr.gz, .img.gz), the samples read from the .img at vox_offset.
/// An Analyze 7.5 .hdr (no magic) is refused. 3D, or 4D and up with every extent past the third equal to 1.
/// Types u8 i8 u16 i16 u32 i32 f32 f64. Geometry comes from the sform (sform_code > 0), else the qform
/// (qform_code > 0), else pixdim alone. An axis-aligned affine (diagonal, negative entries giving negative
/// spacings) gives identity axes; an oblique or permuted one its columns' lengths as spacings and their
/// directions as Volume::axes (a singular one is refused). World coordinates are the file's (RAS, in
/// millimetres; metre and micron units are converted). A scl_slope that is finite and non-zero (and not the
/// identity 1, 0) gives an f32 volume holding slope * value + scl_inter. A file of several 3D volumes (dims
/// past the third, as fMRI, diffusion or 4D CT; counted over dim[4..7], the fourth fastest) needs `frame`,
/// which reads that volume alone; without it, or out of range, InputError names how many there are.
Volume read_nifti(const std::string& path, std::optional<std::size_t> frame = std::nullopt);

/// Reads a FreeSurfer MGH volume: .mgh, or gzip-compressed .mgz / .mgh.gz (told by the gzip magic,
/// whatever the name). Big-endian; MRI_UCHAR, MRI_SHORT, MRI_USHRT, MRI_INT and MRI_FLOAT samples.
/// With good_ras_flag > 0 the voxel sizes, direction cosines and centre place the grid in scanner
/// RAS (AnatomicalSpace::ras; the centre is the point at half the extents); otherwise FreeSurfer's
/// default (1 mm coronal slices, "LIA", centred on the origin) in no named frame. A file of several
/// frames needs `frame`, as read_nifti; only that frame's bytes are read.
Volume read_mgh(const std::string& path, std::optional<std::size_t> frame = std::nullopt);

/// Reads a MetaImage volume: .mhd with ElementDataFile naming a file, a LIST of files or a numbered
/// "name%03d.raw first last step" pattern, or .mha with ElementDataFile = LOCAL. NDims 3; MET_UCHAR,
/// MET_CHAR, MET_USHORT, MET_SHORT, MET_UINT, MET_INT, MET_FLOAT, MET_DOUBLE; either byte order;
/// CompressedData (zlib); HeaderSize (-1: the data are the last bytes of the file). The origin is
/// Offset (or Origin, Position); an axis-aligned TransformMatrix flips axes by negative spacings, any
/// other (not singular) gives Volume::axes. Several 3D volumes (ElementNumberOfChannels > 1, a vector
/// image's channels interleaved per sample, and NDims 4, a fourth axis of steps; volume n is channel
/// n % channels of step n / channels) need `frame`, as read_nifti.
Volume read_metaimage(const std::string& path, std::optional<std::size_t> frame = std::nullopt);

/// Reads a VTK XML ImageData file (.vti, as ParaView and VTK write it): one piece covering the whole
/// extent; the point data's active scalars (else its first one-component array) of any VTK numeric
/// type but 64-bit integers; ascii, inline binary, or appended raw or base64 data, uncompressed or
/// zlib-compressed (vtkZLibDataCompressor), UInt32 or UInt64 headers, either byte order. Origin,
/// Spacing and Direction place the grid (an extent not starting at 0 moves the origin); a Direction
/// that is not axis-aligned gives Volume::axes. Throws InputError("PATH: invalid vti: ...").
Volume read_vti(const std::string& path);

/// Reads the summary file of a parallel VTK ImageData dataset (.pvti, as ParaView and
/// vtkXMLPImageDataWriter write it): each Piece's Source, a .vti of that piece's extent, read by
/// read_vti and put into the WholeExtent grid (pieces share their boundary samples; together they must
/// cover it, with one sample type and one placement). Throws InputError("PATH: invalid pvti: ...").
Volume read_pvti(const std::string& path);

/// Reads a VTK legacy file (.vtk) holding DATASET STRUCTURED_POINTS with one scalar point array
/// (SCALARS name type [1]), BINARY (big-endian) or ASCII. DIMENSIONS, SPACING (or ASPECT_RATIO) and
/// ORIGIN give the geometry.
Volume read_vtk(const std::string& path);

/// Reads a multi-page TIFF stack (.tif, .tiff) with libtiff: page k is slice z = k, all pages the
/// same size, one channel of 8, 16 or 32-bit integers or 32/64-bit floats, in strips, with any
/// compression libtiff was built with. Spacing is 1 / XResolution and 1 / YResolution (inch and
/// centimetre units converted to millimetres unless an ImageJ description gives its own unit) and z
/// from an ImageJ description's "spacing="; 1 otherwise. The origin is 0. Throws InputError when the
/// library was built without libtiff.
Volume read_tiff(const std::string& path);

/// Reads a DICOM image series in DICOM patient coordinates (LPS, millimetres): world x, y, z are the
/// patient's left, posterior and superior directions. `path` is a folder (its files are scanned, not
/// its subfolders; files that are not DICOM are skipped) or one file: a multi-frame image is read on
/// its own, a single-frame one with the files of its folder that share its SeriesInstanceUID. A folder
/// with several series needs `series_uid`. Slices are sorted by ImagePositionPatient along the slice
/// normal and must be evenly spaced (within 1% of the step, or 1e-3 mm) and aligned; volume axis x runs
/// along the image rows (column index), y down the columns (row index), z along the slices, each
/// permuted and signed onto the patient axis it follows where ImageOrientationPatient is axis-aligned
/// (within 1e-4); an oblique series keeps those axes, with the row, column and normal directions as
/// Volume::axes (row and column must be unit vectors within 1e-2, perpendicular within 1e-3). Spacing:
/// PixelSpacing (row spacing, column spacing) and the slice step; origin: the first voxel's position. Samples
/// are RescaleSlope * stored + RescaleIntercept (DoseGridScaling for RT dose): i16 when that is exact and
/// fits, else i32 for integer rescales, else f32. A series whose positions each hold T slices (a
/// time series: cardiac phases, perfusion) holds T volumes and needs `frame`, as read_nifti; the slices
/// at one position are ordered by TemporalPositionIdentifier, then TriggerTime, then InstanceNumber,
/// then file name, and only volume `frame`'s files are decoded. Needs GDCM (otherwise InputError
/// "built without DICOM support"). Throws InputError("PATH: description").
Volume read_dicom(const std::string& path, const std::string& series_uid = "",
                  std::optional<std::size_t> frame = std::nullopt);

/// Reads a float or double grid of an OpenVDB file (`grid_name`, or the first float or double grid when
/// empty) as a sparse block volume: the sample grid is the active voxel bounding box grown by one voxel
/// on each side, with the grid's values there (the background outside the tree's nodes), and only the
/// blocks whose nodes have values on both sides of iso are read (see marching_cubes_blocks). The
/// transform must be linear, axis-aligned and uniformly scaled: spacing is the voxel size and origin the
/// world position of sample (0, 0, 0). The default iso is 0 for a level set, else the midpoint of the
/// active values. Needs OpenVDB (otherwise InputError "built without OpenVDB support").
/// OpenVDB reads the file in a child process (it is not safe on damaged files). Before the fork, TBB's
/// idle worker threads in this process are ended (tbb::finalize; TBB starts new ones at its next
/// parallel work), since a child forked beside them can hang. While another thread keeps TBB busy, or
/// when called from inside a TBB task, the file is read in this process instead.
BlockVolume read_openvdb(const std::string& path, const std::string& grid_name = "");

/// What read_volume passes on to the DICOM, OpenVDB and NIfTI readers.
struct VolumeReadOptions {
    std::string dicom_series;
    std::string vdb_grid;
    /// Which 3D volume of a NIfTI, NRRD, MetaImage or MGH file or a DICOM time series holding several
    /// to read (read_nifti, read_nrrd, read_metaimage, read_mgh, read_dicom); none for a 3D file.
    std::optional<std::size_t> frame;
};

/// True when `path` names an OpenVDB file (.vdb), which mesh_isosurface reads block by block.
bool is_block_volume_path(const std::string& path);

/// Reads a volume chosen by the file extension (case-insensitive): .nrrd and .nhdr -> read_nrrd,
/// .npy -> read_npy, .nii, .nii.gz, .hdr, .img (and .hdr.gz, .img.gz) -> read_nifti, .mhd and .mha ->
/// read_metaimage, .mgh, .mgz and .mgh.gz -> read_mgh, .vtk -> read_vtk, .vti -> read_vti, .pvti ->
/// read_pvti, .tif and .tiff -> read_tiff, a folder or .dcm -> read_dicom, .vdb -> read_openvdb densified
/// (refused over 2^31 samples). Anything else throws InputError.
Volume read_volume(const std::string& path);
Volume read_volume(const std::string& path, const VolumeReadOptions& options);

} // namespace warpcubes
