// NIfTI, MetaImage, VTK legacy and TIFF readers. Every fixture is built byte by byte here, from the
// formats' published layouts, into a fresh temporary folder.
#include <gtest/gtest.h>

#include <zlib.h>

#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>
#include <string>
#include <vector>

#include "input_error.hpp"
#include "test_files.hpp"
#include "warpcubes/error.hpp"
#include "warpcubes/read_volume.hpp"

namespace {

using warpcubes::AxisDirections;
using warpcubes::identity_axes;
using warpcubes::ScalarType;
using warpcubes::Volume;
using warpcubes::testing::TempDir;
using warpcubes::testing::write_file;

constexpr std::size_t nx = 3, ny = 4, nz = 5, n_samples = nx * ny * nz;

/// `bytes` of `value` in the requested byte order.
template <class T> std::string bytes_of(T value, bool big_endian) {
    unsigned char b[sizeof(T)];
    std::memcpy(b, &value, sizeof(T));
    std::string out(sizeof(T), '\0');
    for (std::size_t k = 0; k < sizeof(T); ++k)
        out[k] = static_cast<char>(big_endian ? b[sizeof(T) - 1 - k] : b[k]);
    return out;
}

template <class T> void put(std::string& buffer, std::size_t offset, T value, bool big_endian) {
    const std::string b = bytes_of(value, big_endian);
    buffer.replace(offset, b.size(), b);
}

/// Distinct sample values that use every byte, so that byte order mistakes show.
template <class T> std::vector<T> make_samples(std::size_t n = n_samples) {
    std::vector<T> v(n);
    for (std::size_t i = 0; i < n; ++i) {
        if constexpr (std::is_floating_point_v<T>) {
            v[i] = static_cast<T>((static_cast<double>(i) - 17.0) * 1.5 + 0.125);
        } else {
            const std::uint64_t bits = (i + 1) * 0x9E3779B97F4A7C15ull;
            std::memcpy(&v[i], &bits, sizeof(T));
        }
    }
    return v;
}

template <class T> std::string encode(const std::vector<T>& values, bool big_endian) {
    std::string out;
    for (const T& v : values) out += bytes_of(v, big_endian);
    return out;
}

template <class T> void expect_samples(const Volume& v, const std::vector<T>& expected) {
    ASSERT_EQ(v.dims(), (std::array<std::size_t, 3>{nx, ny, nz}));
    ASSERT_EQ(v.byte_size(), expected.size() * sizeof(T));
    ASSERT_EQ(std::memcmp(v.data(), expected.data(), v.byte_size()), 0);
}

std::string gzip_bytes(const std::string& data) {
    z_stream zs{};
    EXPECT_EQ(deflateInit2(&zs, 9, Z_DEFLATED, 15 + 16, 8, Z_DEFAULT_STRATEGY), Z_OK);
    std::string out(deflateBound(&zs, data.size()) + 64, '\0');
    zs.next_in = reinterpret_cast<Bytef*>(const_cast<char*>(data.data()));
    zs.avail_in = static_cast<uInt>(data.size());
    zs.next_out = reinterpret_cast<Bytef*>(out.data());
    zs.avail_out = static_cast<uInt>(out.size());
    EXPECT_EQ(deflate(&zs, Z_FINISH), Z_STREAM_END);
    out.resize(zs.total_out);
    deflateEnd(&zs);
    return out;
}

std::string zlib_bytes(const std::string& data) {
    uLongf size = compressBound(data.size());
    std::string out(size, '\0');
    EXPECT_EQ(compress(reinterpret_cast<Bytef*>(out.data()), &size,
                       reinterpret_cast<const Bytef*>(data.data()), data.size()),
              Z_OK);
    out.resize(size);
    return out;
}

// ---------------------------------------------------------------------------------------------
// NIfTI

/// The fields of a NIfTI header that the tests vary.
struct Nifti {
    int version = 1;
    bool big_endian = false;
    int datatype = 2;
    int bitpix = 8;
    std::vector<long long> dims{3, nx, ny, nz};
    double pixdim[4] = {1, 1.5, 2.0, 2.5};
    double vox_offset = -1; // -1: right after the header and its 4 extension bytes
    double slope = 0, inter = 0;
    int qform_code = 0, sform_code = 0;
    double quatern[3] = {0, 0, 0};
    double qoffset[3] = {0, 0, 0};
    double srow[3][4] = {{0, 0, 0, 0}, {0, 0, 0, 0}, {0, 0, 0, 0}};
    int xyz_units = 2;
    /// A .hdr of a .hdr/.img pair (magic ni1 / ni2), the samples in the .img from vox_offset.
    bool pair = false;

    std::string header() const {
        const bool be = big_endian;
        if (version == 1) {
            std::string h(352, '\0');
            put<std::int32_t>(h, 0, 348, be);
            for (std::size_t i = 0; i < dims.size(); ++i)
                put<std::int16_t>(h, 40 + 2 * i, static_cast<std::int16_t>(dims[i]), be);
            put<std::int16_t>(h, 70, static_cast<std::int16_t>(datatype), be);
            put<std::int16_t>(h, 72, static_cast<std::int16_t>(bitpix), be);
            for (std::size_t i = 0; i < 4; ++i) put<float>(h, 76 + 4 * i, static_cast<float>(pixdim[i]), be);
            put<float>(h, 108, static_cast<float>(vox_offset < 0 ? (pair ? 0 : 352) : vox_offset), be);
            put<float>(h, 112, static_cast<float>(slope), be);
            put<float>(h, 116, static_cast<float>(inter), be);
            h[123] = static_cast<char>(xyz_units);
            put<std::int16_t>(h, 252, static_cast<std::int16_t>(qform_code), be);
            put<std::int16_t>(h, 254, static_cast<std::int16_t>(sform_code), be);
            for (std::size_t i = 0; i < 3; ++i) {
                put<float>(h, 256 + 4 * i, static_cast<float>(quatern[i]), be);
                put<float>(h, 268 + 4 * i, static_cast<float>(qoffset[i]), be);
                for (std::size_t j = 0; j < 4; ++j)
                    put<float>(h, 280 + 16 * i + 4 * j, static_cast<float>(srow[i][j]), be);
            }
            h.replace(344, 4, std::string(pair ? "ni1\0" : "n+1\0", 4));
            return h;
        }
        std::string h(544, '\0');
        put<std::int32_t>(h, 0, 540, be);
        h.replace(4, 8, std::string(pair ? "ni2\0\r\n\032\n" : "n+2\0\r\n\032\n", 8));
        put<std::int16_t>(h, 12, static_cast<std::int16_t>(datatype), be);
        put<std::int16_t>(h, 14, static_cast<std::int16_t>(bitpix), be);
        for (std::size_t i = 0; i < dims.size(); ++i) put<std::int64_t>(h, 16 + 8 * i, dims[i], be);
        for (std::size_t i = 0; i < 4; ++i) put<double>(h, 104 + 8 * i, pixdim[i], be);
        put<std::int64_t>(h, 168, static_cast<std::int64_t>(vox_offset < 0 ? (pair ? 0 : 544) : vox_offset),
                          be);
        put<double>(h, 176, slope, be);
        put<double>(h, 184, inter, be);
        put<std::int32_t>(h, 344, qform_code, be);
        put<std::int32_t>(h, 348, sform_code, be);
        for (std::size_t i = 0; i < 3; ++i) {
            put<double>(h, 352 + 8 * i, quatern[i], be);
            put<double>(h, 376 + 8 * i, qoffset[i], be);
            for (std::size_t j = 0; j < 4; ++j) put<double>(h, 400 + 32 * i + 8 * j, srow[i][j], be);
        }
        put<std::int32_t>(h, 500, xyz_units, be);
        return h;
    }
};

class NiftiReader : public ::testing::Test {
public:
    TempDir dir;
    std::string write(const std::string& name, const Nifti& n, const std::string& data) {
        const std::string path = dir.file(name);
        write_file(path, n.header() + data);
        return path;
    }
};

template <class T> void nifti_type_round_trip(NiftiReader& test, int datatype, ScalarType type) {
    const std::vector<T> samples = make_samples<T>();
    for (int version : {1, 2}) {
        for (bool big : {false, true}) {
            SCOPED_TRACE("nifti-" + std::to_string(version) + (big ? " big" : " little") + " datatype " +
                         std::to_string(datatype));
            Nifti n;
            n.version = version;
            n.big_endian = big;
            n.datatype = datatype;
            n.bitpix = static_cast<int>(8 * sizeof(T));
            const std::string path = test.write("t.nii", n, encode(samples, big));
            const Volume v = warpcubes::read_nifti(path);
            EXPECT_EQ(v.type(), type);
            expect_samples(v, samples);
            // No sform or qform: pixdim alone, origin 0, in no anatomical frame.
            EXPECT_EQ(v.spacing, (std::array<double, 3>{1.5, 2.0, 2.5}));
            EXPECT_EQ(v.origin, (std::array<double, 3>{0, 0, 0}));
            EXPECT_EQ(v.space, warpcubes::AnatomicalSpace::none);
        }
    }
}

TEST_F(NiftiReader, EveryDatatypeVersionAndByteOrder) {
    nifti_type_round_trip<std::uint8_t>(*this, 2, ScalarType::u8);
    nifti_type_round_trip<std::int8_t>(*this, 256, ScalarType::i8);
    nifti_type_round_trip<std::uint16_t>(*this, 512, ScalarType::u16);
    nifti_type_round_trip<std::int16_t>(*this, 4, ScalarType::i16);
    nifti_type_round_trip<std::uint32_t>(*this, 768, ScalarType::u32);
    nifti_type_round_trip<std::int32_t>(*this, 8, ScalarType::i32);
    nifti_type_round_trip<float>(*this, 16, ScalarType::f32);
    nifti_type_round_trip<double>(*this, 64, ScalarType::f64);
}

TEST_F(NiftiReader, SformGivesSignedSpacingAndOrigin) {
    for (int version : {1, 2}) {
        Nifti n;
        n.version = version;
        n.sform_code = 1;
        n.qform_code = 1; // sform wins
        n.quatern[2] = 1; // a qform that would flip x and y
        n.srow[0][0] = -0.75;
        n.srow[0][3] = 12.5;
        n.srow[1][1] = 1.25;
        n.srow[1][3] = -3;
        n.srow[2][2] = 3.5;
        n.srow[2][3] = 7;
        const Volume v = warpcubes::read_nifti(write("s.nii", n, std::string(n_samples, '\1')));
        EXPECT_EQ(v.spacing, (std::array<double, 3>{-0.75, 1.25, 3.5}));
        EXPECT_EQ(v.origin, (std::array<double, 3>{12.5, -3, 7}));
        EXPECT_EQ(v.space, warpcubes::AnatomicalSpace::ras); // scanner space
    }
}

TEST_F(NiftiReader, QformRotationAndQfac) {
    // Quaternion (0, 0, 0, 1) is a half turn about z: x and y point the other way. qfac -1 flips z.
    Nifti n;
    n.qform_code = 1;
    n.quatern[2] = 1;
    n.pixdim[0] = -1;
    n.qoffset[0] = 4;
    n.qoffset[1] = 5;
    n.qoffset[2] = -6;
    const Volume v = warpcubes::read_nifti(write("q.nii", n, std::string(n_samples, '\1')));
    EXPECT_NEAR(v.spacing[0], -1.5, 1e-12);
    EXPECT_NEAR(v.spacing[1], -2.0, 1e-12);
    EXPECT_NEAR(v.spacing[2], -2.5, 1e-12);
    EXPECT_EQ(v.origin, (std::array<double, 3>{4, 5, -6}));
    EXPECT_EQ(v.space, warpcubes::AnatomicalSpace::ras);
}

TEST_F(NiftiReader, MetreUnitsBecomeMillimetres) {
    Nifti n;
    n.xyz_units = 1;
    n.pixdim[1] = 0.001;
    const Volume v = warpcubes::read_nifti(write("m.nii", n, std::string(n_samples, '\1')));
    EXPECT_NEAR(v.spacing[0], 1.0, 1e-6);
    EXPECT_NEAR(v.spacing[1], 2000.0, 1e-6);
}

TEST_F(NiftiReader, ObliqueAndPermutedAffinesGiveAxisDirections) {
    // A sform turned by 30 degrees about z, with voxel sizes 1.5, 2, 2.5: the columns' lengths are
    // the spacings and their unit vectors the axes.
    const double c = std::cos(M_PI / 6), s = std::sin(M_PI / 6);
    Nifti n;
    n.sform_code = 2;
    const double h[3] = {1.5, 2.0, 2.5};
    const double axes[3][3] = {{c, s, 0}, {-s, c, 0}, {0, 0, 1}};
    for (int a = 0; a < 3; ++a)
        for (int r = 0; r < 3; ++r) n.srow[r][a] = float(axes[a][r] * h[a]);
    n.srow[0][3] = 10, n.srow[1][3] = -20, n.srow[2][3] = 30;
    const Volume v = warpcubes::read_nifti(write("o.nii", n, std::string(n_samples, '\1')));
    for (int a = 0; a < 3; ++a) {
        EXPECT_NEAR(v.spacing[a], h[a], 1e-6);
        for (int r = 0; r < 3; ++r) EXPECT_NEAR(v.axes[a][r], axes[a][r], 1e-6) << a << r;
    }
    EXPECT_EQ(v.origin, (std::array<double, 3>{10, -20, 30}));
    // Sample (1, 2, 3) in world space is the sform applied to it.
    const auto w = v.grid_to_world()({1, 2, 3});
    for (int r = 0; r < 3; ++r) {
        const double expected = n.srow[r][0] * 1.0 + n.srow[r][1] * 2.0 + n.srow[r][2] * 3.0 + n.srow[r][3];
        EXPECT_NEAR(w[r], expected, 1e-5);
    }
    EXPECT_FALSE(v.grid_to_world().keeps_angles()); // unequal spacings
    EXPECT_FALSE(v.grid_to_world().mirrors());
    // Swapped x and y: a permutation, which mirrors (determinant -1).
    Nifti p;
    p.sform_code = 1;
    p.srow[0][1] = 1;
    p.srow[1][0] = 1;
    p.srow[2][2] = 1;
    const Volume permuted = warpcubes::read_nifti(write("p.nii", p, std::string(n_samples, '\1')));
    EXPECT_EQ(permuted.spacing, (std::array<double, 3>{1, 1, 1}));
    EXPECT_EQ(permuted.axes, (AxisDirections{{{0, 1, 0}, {1, 0, 0}, {0, 0, 1}}}));
    EXPECT_TRUE(permuted.grid_to_world().mirrors());
    EXPECT_TRUE(permuted.grid_to_world().keeps_angles());
    // Rounding noise off the diagonal is not obliqueness.
    Nifti q = p;
    q.srow[0][1] = 1e-9;
    q.srow[1][0] = 0;
    q.srow[0][0] = 2;
    q.srow[1][1] = 1;
    const Volume aligned = warpcubes::read_nifti(write("q.nii", q, std::string(n_samples, '\1')));
    EXPECT_EQ(aligned.spacing[0], 2.0);
    EXPECT_EQ(aligned.axes, identity_axes);
}

TEST_F(NiftiReader, QuaternionRotationGivesAxisDirections) {
    // qform: a rotation by 90 degrees about x (quaternion b = sin 45, c = d = 0), pixdim 1, 2, 3:
    // axis y goes to +z and axis z to -y.
    Nifti n;
    n.qform_code = 1;
    n.quatern[0] = float(std::sqrt(0.5));
    n.pixdim[1] = 1, n.pixdim[2] = 2, n.pixdim[3] = 3;
    const Volume v = warpcubes::read_nifti(write("r.nii", n, std::string(n_samples, '\1')));
    const AxisDirections expected{{{1, 0, 0}, {0, 0, 1}, {0, -1, 0}}};
    for (int a = 0; a < 3; ++a) {
        EXPECT_NEAR(v.spacing[a], a + 1.0, 1e-6);
        for (int r = 0; r < 3; ++r) EXPECT_NEAR(v.axes[a][r], expected[a][r], 1e-6) << a << r;
    }
}

TEST_F(NiftiReader, ScaleSlopeGivesFloatVolume) {
    const std::vector<std::int16_t> samples = make_samples<std::int16_t>();
    Nifti n;
    n.datatype = 4;
    n.bitpix = 16;
    n.slope = 0.5;
    n.inter = -3;
    const Volume v = warpcubes::read_nifti(write("scaled.nii", n, encode(samples, false)));
    ASSERT_EQ(v.type(), ScalarType::f32);
    for (std::size_t i = 0; i < n_samples; ++i) {
        ASSERT_EQ(static_cast<const float*>(v.data())[i], static_cast<float>(samples[i] * 0.5 - 3)) << i;
    }
    EXPECT_EQ(v.spacing, (std::array<double, 3>{1.5, 2.0, 2.5}));
    for (double slope : {0.0, std::numeric_limits<double>::quiet_NaN(), 1.0}) {
        n.slope = slope;
        n.inter = 0;
        const Volume raw = warpcubes::read_nifti(write("unscaled.nii", n, encode(samples, false)));
        EXPECT_EQ(raw.type(), ScalarType::i16) << slope;
        expect_samples(raw, samples);
    }
}

TEST_F(NiftiReader, GzipAndDispatchAndFourthAxisOfOne) {
    const std::vector<float> samples = make_samples<float>();
    for (int version : {1, 2}) {
        Nifti n;
        n.version = version;
        n.datatype = 16;
        n.bitpix = 32;
        n.dims = {4, nx, ny, nz, 1};
        n.vox_offset = version == 1 ? 400 : 600; // room for an extension
        std::string file = n.header();
        file.resize(static_cast<std::size_t>(n.vox_offset), 'x');
        file += encode(samples, false);
        const std::string gz = dir.file("v.NII.GZ");
        write_file(gz, gzip_bytes(file));
        expect_samples(warpcubes::read_volume(gz), samples);
        const std::string plain = dir.file("v.Nii");
        write_file(plain, file);
        expect_samples(warpcubes::read_volume(plain), samples);

        write_file(gz, gzip_bytes(file).substr(0, gzip_bytes(file).size() / 2));
        EXPECT_INPUT_ERROR(gz, warpcubes::read_nifti(gz), "truncated");
        std::string garbage = gzip_bytes(file);
        for (std::size_t i = 20; i < garbage.size() - 8; ++i) garbage[i] = static_cast<char>(i * 7);
        write_file(gz, garbage);
        EXPECT_INPUT_ERROR(gz, warpcubes::read_nifti(gz), "gzip");
    }
}

TEST_F(NiftiReader, FrameReadsOneVolumeOfSeveral) {
    // Six volumes as dim[4] = 3, dim[5] = 2 (the fourth fastest), volume f holding f * 10 + sample,
    // raw and gzip-compressed: frame f reads volume f alone; none, or one past the end, is refused.
    Nifti n;
    n.dims = {5, nx, ny, nz, 3, 2};
    std::string data;
    for (int f = 0; f < 6; ++f)
        for (std::size_t s = 0; s < n_samples; ++s) data += char(f * 10 + int(s % 7));
    const std::string raw = write("frames.nii", n, data);
    const std::string gz = dir.file("frames.nii.gz");
    write_file(gz, gzip_bytes(n.header() + data));
    for (const std::string& path : {raw, gz}) {
        SCOPED_TRACE(path);
        for (std::size_t f : {0u, 4u, 5u}) {
            const Volume v = warpcubes::read_nifti(path, f);
            ASSERT_EQ(v.dims(), (std::array<std::size_t, 3>{nx, ny, nz}));
            for (std::size_t s = 0; s < n_samples; ++s)
                ASSERT_EQ(v.value(s), double(f * 10 + s % 7)) << "frame " << f << " sample " << s;
        }
        EXPECT_INPUT_ERROR(path, warpcubes::read_nifti(path),
                           "a 5d file of 6 volumes: choose one with --frame N");
        EXPECT_INPUT_ERROR(path, warpcubes::read_nifti(path, 6), "--frame 6 is past the last volume");
        // Through read_volume, as the command line reads it.
        EXPECT_EQ(warpcubes::read_volume(path, {"", "", 5}).value(0), 50.0);
    }
    // A 3D file is frame 0 of one.
    Nifti one;
    const std::string single = write("one.nii", one, std::string(n_samples, '\3'));
    EXPECT_EQ(warpcubes::read_nifti(single, 0).value(0), 3.0);
    EXPECT_INPUT_ERROR(single, warpcubes::read_nifti(single, 1), "--frame 1 is past the last volume");
}

TEST_F(NiftiReader, MalformedHeaders) {
    const std::string data(n_samples, '\1');
    auto expect_error = [&](const Nifti& n, const std::string& bytes, const char* fragment) {
        const std::string path = write("bad.nii", n, bytes);
        EXPECT_INPUT_ERROR(path, warpcubes::read_nifti(path), fragment);
    };
    Nifti n;
    expect_error(n, data.substr(0, 10), "truncated");
    n.dims = {3, nx, ny, -5};
    expect_error(n, data, "invalid dim[3]");
    n.dims = {2, nx, ny};
    expect_error(n, data, "only 3d");
    n.dims = {4, nx, ny, nz, 2};
    expect_error(n, data + data, "a 4d file of 2 volumes: choose one with --frame N (0 to 1)");
    n.dims = {3, nx, ny, nz};
    n.datatype = 32;
    expect_error(n, data, "unsupported datatype complex64");
    n.datatype = 3;
    expect_error(n, data, "unknown datatype 3");
    n.datatype = 2;
    n.vox_offset = 100;
    expect_error(n, data, "vox_offset");
    n.vox_offset = -1;
    n.pixdim[2] = 0;
    expect_error(n, data, "spacing");
    n.pixdim[2] = std::numeric_limits<double>::quiet_NaN();
    expect_error(n, data, "spacing");
    n.pixdim[2] = 1;
    n.dims = {3, 30000, 30000, 30000};
    expect_error(n, data, "truncated");

    const std::string path = dir.file("magic.nii");
    std::string h = Nifti{}.header();
    h[345] = '?';
    write_file(path, h + data);
    EXPECT_INPUT_ERROR(path, warpcubes::read_nifti(path), "bad magic");
    h.replace(344, 4, std::string("ni1\0", 4));
    write_file(path, h + data);
    EXPECT_INPUT_ERROR(path, warpcubes::read_nifti(path), "the header of a .hdr/.img pair");
    write_file(path, std::string(400, 'z'));
    EXPECT_INPUT_ERROR(path, warpcubes::read_nifti(path), "not a nifti file");
}

/// A .hdr/.img pair: the header alone in the .hdr, the samples in the .img from vox_offset, either
/// file gzip-compressed or not, named by either file; the same samples and placement as one .nii.
TEST_F(NiftiReader, PairsReadTheSamplesFromTheImageFile) {
    const std::vector<std::int16_t> samples = make_samples<std::int16_t>();
    for (int version : {1, 2}) {
        for (bool big : {false, true}) {
            SCOPED_TRACE("nifti-" + std::to_string(version) + (big ? " big" : " little"));
            Nifti n;
            n.version = version;
            n.big_endian = big;
            n.datatype = 4;
            n.bitpix = 16;
            n.sform_code = 1;
            n.srow[0][0] = -2, n.srow[1][2] = 3, n.srow[2][1] = 2.5;
            n.srow[0][3] = 10, n.srow[1][3] = -20, n.srow[2][3] = 30;
            const Volume single = warpcubes::read_nifti(write("single.nii", n, encode(samples, big)));
            n.pair = true;
            for (double offset : {0.0, 16.0}) {
                n.vox_offset = offset;
                const std::string stem = dir.file("pair" + std::to_string(version) + (big ? "b" : "l") +
                                                  std::to_string(int(offset)));
                const std::string image = std::string(std::size_t(offset), '\x55') + encode(samples, big);
                write_file(stem + ".hdr", n.header());
                write_file(stem + ".img", image);
                write_file(stem + "z.hdr.gz", gzip_bytes(n.header()));
                write_file(stem + "z.img.gz", gzip_bytes(image));
                write_file(stem + "m.hdr", n.header()); // a plain header beside a compressed image
                write_file(stem + "m.img.gz", gzip_bytes(image));
                for (const std::string& name : {stem + ".hdr", stem + ".img", stem + "z.hdr.gz",
                                                stem + "z.img.gz", stem + "m.hdr", stem + "m.img.gz"}) {
                    SCOPED_TRACE(name);
                    const Volume v = warpcubes::read_volume(name);
                    ASSERT_EQ(v.type(), ScalarType::i16);
                    for (std::size_t i = 0; i < n_samples; ++i) ASSERT_EQ(v.value(i), single.value(i)) << i;
                    EXPECT_EQ(v.spacing, single.spacing);
                    EXPECT_EQ(v.origin, single.origin);
                    EXPECT_EQ(v.axes, single.axes);
                    EXPECT_EQ(v.space, warpcubes::AnatomicalSpace::ras);
                }
            }
        }
    }
    // The other file's extension in the same case.
    Nifti n;
    n.pair = true;
    write_file(dir.file("UPPER.HDR"), n.header());
    write_file(dir.file("UPPER.IMG"), std::string(n_samples, '\7'));
    EXPECT_EQ(warpcubes::read_volume(dir.file("UPPER.IMG")).value(n_samples - 1), 7.0);
}

TEST_F(NiftiReader, PairsWithAMissingOrWrongFileAreRefused) {
    Nifti n;
    n.pair = true;
    const std::string lone = dir.file("lone.hdr");
    write_file(lone, n.header());
    EXPECT_INPUT_ERROR(lone, warpcubes::read_nifti(lone), "the img file of its .hdr/.img pair is missing");
    const std::string orphan = dir.file("orphan.img");
    write_file(orphan, std::string(n_samples, '\1'));
    EXPECT_INPUT_ERROR(orphan, warpcubes::read_nifti(orphan),
                       "the hdr file of its .hdr/.img pair is missing");
    // The .img holds too few samples.
    write_file(dir.file("short.hdr"), n.header());
    write_file(dir.file("short.img"), std::string(n_samples - 1, '\1'));
    EXPECT_INPUT_ERROR(dir.file("short.img"), warpcubes::read_nifti(dir.file("short.hdr")), "truncated");
    // An Analyze 7.5 header: the NIfTI-1 size, no magic.
    std::string analyze = Nifti{}.header();
    analyze.replace(344, 4, std::string(4, '\0'));
    write_file(dir.file("analyze.hdr"), analyze.substr(0, 348));
    write_file(dir.file("analyze.img"), std::string(n_samples, '\1'));
    EXPECT_INPUT_ERROR(dir.file("analyze.hdr"), warpcubes::read_nifti(dir.file("analyze.img")),
                       "Analyze 7.5");
}

// ---------------------------------------------------------------------------------------------
// MetaImage

class MetaImageReader : public ::testing::Test {
public:
    TempDir dir;
};

template <class T> void meta_type_round_trip(MetaImageReader& test, const char* name, ScalarType type) {
    const std::vector<T> samples = make_samples<T>();
    for (bool big : {false, true}) {
        SCOPED_TRACE(std::string(name) + (big ? " msb" : " lsb"));
        const std::string raw = test.dir.file("t.raw");
        write_file(raw, encode(samples, big));
        const std::string mhd = test.dir.file("t.mhd");
        write_file(mhd, std::string("ObjectType = Image\nNDims = 3\nDimSize = 3 4 5\nElementType = ") + name +
                            "\nElementSpacing = 0.5 1 2\nOffset = -1 2.5 3\nBinaryData = True\n"
                            "BinaryDataByteOrderMSB = " +
                            (big ? "True" : "False") + "\nElementDataFile = t.raw\n");
        const Volume v = warpcubes::read_volume(mhd);
        EXPECT_EQ(v.type(), type);
        expect_samples(v, samples);
        EXPECT_EQ(v.spacing, (std::array<double, 3>{0.5, 1, 2}));
        EXPECT_EQ(v.origin, (std::array<double, 3>{-1, 2.5, 3}));
        EXPECT_EQ(v.space, warpcubes::AnatomicalSpace::lps); // ITK's physical space
    }
}

TEST_F(MetaImageReader, EveryElementTypeAndByteOrder) {
    meta_type_round_trip<std::uint8_t>(*this, "MET_UCHAR", ScalarType::u8);
    meta_type_round_trip<std::int8_t>(*this, "MET_CHAR", ScalarType::i8);
    meta_type_round_trip<std::uint16_t>(*this, "MET_USHORT", ScalarType::u16);
    meta_type_round_trip<std::int16_t>(*this, "MET_SHORT", ScalarType::i16);
    meta_type_round_trip<std::uint32_t>(*this, "MET_UINT", ScalarType::u32);
    meta_type_round_trip<std::int32_t>(*this, "MET_INT", ScalarType::i32);
    meta_type_round_trip<float>(*this, "MET_FLOAT", ScalarType::f32);
    meta_type_round_trip<double>(*this, "MET_DOUBLE", ScalarType::f64);
}

TEST_F(MetaImageReader, LocalCompressedHeaderSizeListAndPattern) {
    const std::vector<std::int16_t> samples = make_samples<std::int16_t>();
    const std::string data = encode(samples, false);
    const std::string head = "NDims = 3\nDimSize = 3 4 5\nElementType = MET_SHORT\n";
    // .mha with the samples after the header.
    const std::string mha = dir.file("local.mha");
    write_file(mha, head + "ElementDataFile = LOCAL\n" + data);
    expect_samples(warpcubes::read_volume(mha), samples);
    // Compressed, with and without CompressedDataSize.
    const std::string packed = zlib_bytes(data);
    write_file(mha, head + "CompressedData = True\nCompressedDataSize = " + std::to_string(packed.size()) +
                        "\nElementDataFile = LOCAL\n" + packed);
    expect_samples(warpcubes::read_volume(mha), samples);
    write_file(mha, head + "CompressedData = True\nElementDataFile = LOCAL\n" + packed);
    expect_samples(warpcubes::read_volume(mha), samples);
    // HeaderSize skips bytes of the data file; -1 takes the last bytes.
    write_file(dir.file("skip.raw"), std::string(17, '#') + data);
    const std::string mhd = dir.file("skip.mhd");
    write_file(mhd, head + "HeaderSize = 17\nElementDataFile = skip.raw\n");
    expect_samples(warpcubes::read_volume(mhd), samples);
    write_file(mhd, head + "HeaderSize = -1\nElementDataFile = skip.raw\n");
    expect_samples(warpcubes::read_volume(mhd), samples);
    // One file per slice, listed or numbered.
    const std::size_t slice = nx * ny * sizeof(std::int16_t);
    std::string list = head + "ElementDataFile = LIST 2D\n";
    for (std::size_t z = 0; z < nz; ++z) {
        write_file(dir.file("slices/s" + std::to_string(z + 1) + ".raw"), data.substr(z * slice, slice));
        list += "slices/s" + std::to_string(z + 1) + ".raw\n";
    }
    write_file(mhd, list);
    expect_samples(warpcubes::read_volume(mhd), samples);
    write_file(mhd, head + "ElementDataFile = slices/s%d.raw 1 5 1 2\n");
    expect_samples(warpcubes::read_volume(mhd), samples);
}

TEST_F(MetaImageReader, TransformMatrixFlipsAndTurns) {
    const std::string mha = dir.file("t.mha");
    const std::string head = "NDims = 3\nDimSize = 3 4 5\nElementType = MET_UCHAR\nElementSize = 2 3 4\n";
    write_file(mha, head +
                        "TransformMatrix = -1 0 0 0 1 0 0 0 -1\nPosition = 1 2 3\nElementDataFile = LOCAL\n" +
                        std::string(n_samples, '\1'));
    const Volume v = warpcubes::read_metaimage(mha);
    EXPECT_EQ(v.spacing, (std::array<double, 3>{-2, 3, -4}));
    EXPECT_EQ(v.origin, (std::array<double, 3>{1, 2, 3}));
    // MetaIO's matrix row by row: column a (where index axis a points) is (m[a], m[3 + a], m[6 + a]).
    write_file(mha, head + "TransformMatrix = 0.8 0.6 0 -0.6 0.8 0 0 0 1\nElementDataFile = LOCAL\n" +
                        std::string(n_samples, '\1'));
    const Volume turned = warpcubes::read_metaimage(mha);
    EXPECT_EQ(turned.spacing, (std::array<double, 3>{2, 3, 4}));
    const AxisDirections expected{{{0.8, -0.6, 0}, {0.6, 0.8, 0}, {0, 0, 1}}};
    for (int a = 0; a < 3; ++a)
        for (int r = 0; r < 3; ++r) EXPECT_NEAR(turned.axes[a][r], expected[a][r], 1e-12) << a << r;
    write_file(mha, head + "TransformMatrix = 0.8 0.6 0 0.8 0.6 0 0 0 1\nElementDataFile = LOCAL\n" +
                        std::string(n_samples, '\1'));
    EXPECT_INPUT_ERROR(mha, warpcubes::read_metaimage(mha), "orientation matrix is singular");
}

TEST_F(MetaImageReader, FrameReadsOneChannelOfOneStep) {
    // 3 x 4 x 5 samples, 2 channels interleaved, 3 steps of a fourth axis: sample value
    // 1000 step + 100 channel + its 3D index; ITK writes the 4D geometry with four values per axis.
    const std::size_t channels = 2, steps = 3;
    std::vector<std::int16_t> file;
    for (std::size_t t = 0; t < steps; ++t)
        for (std::size_t n = 0; n < n_samples; ++n)
            for (std::size_t c = 0; c < channels; ++c)
                file.push_back(static_cast<std::int16_t>(1000 * t + 100 * c + n));
    const std::string mha = dir.file("four.mha");
    write_file(mha, "ObjectType = Image\nNDims = 4\nDimSize = 3 4 5 3\nElementNumberOfChannels = 2\n"
                    "ElementType = MET_SHORT\nElementSpacing = 0.5 1 2 7\nOffset = 1 2 3 0\n"
                    "TransformMatrix = 1 0 0 0 0 1 0 0 0 0 1 0 0 0 0 1\nElementDataFile = LOCAL\n" +
                        encode(file, false));
    EXPECT_INPUT_ERROR(mha, warpcubes::read_metaimage(mha), "a file of 6 volumes (2 channels of 3 steps)");
    EXPECT_INPUT_ERROR(mha, warpcubes::read_metaimage(mha, 6), "--frame 6 is past the last volume");
    for (std::size_t f = 0; f < channels * steps; ++f) {
        const Volume v = warpcubes::read_volume(mha, {"", "", f});
        ASSERT_EQ(v.dims(), (std::array<std::size_t, 3>{nx, ny, nz}));
        for (std::size_t n = 0; n < n_samples; ++n)
            ASSERT_EQ(v.value(n), double(1000 * (f / channels) + 100 * (f % channels) + n)) << "frame " << f;
        EXPECT_EQ(v.spacing, (std::array<double, 3>{0.5, 1, 2}));
        EXPECT_EQ(v.origin, (std::array<double, 3>{1, 2, 3}));
    }
    // The same samples in other layouts: one step per data file (a LIST), raw or zlib-compressed; the
    // whole stream compressed in the header's file; and one channel (a time series), where a step is
    // the volume. Only the step asked for is read, so each layout is checked frame by frame.
    const std::string raw = encode(file, false);
    const std::size_t step_bytes = raw.size() / steps;
    const std::string geometry = "ElementType = MET_SHORT\nElementSpacing = 0.5 1 2 7\n";
    for (bool packed : {false, true}) {
        std::string list = "ObjectType = Image\nNDims = 4\nDimSize = 3 4 5 3\nElementNumberOfChannels = 2\n" +
                           geometry + (packed ? "CompressedData = True\n" : "") + "ElementDataFile = LIST\n";
        for (std::size_t t = 0; t < steps; ++t) {
            const std::string name = "step" + std::to_string(t) + (packed ? ".zraw" : ".raw");
            const std::string part = raw.substr(t * step_bytes, step_bytes);
            write_file(dir.file(name), packed ? zlib_bytes(part) : part);
            list += name + "\n";
        }
        const std::string mhd = dir.file(packed ? "list_packed.mhd" : "list.mhd");
        write_file(mhd, list);
        const std::string local = dir.file(packed ? "packed.mha" : "plain.mha");
        write_file(local, "ObjectType = Image\nNDims = 4\nDimSize = 3 4 5 3\nElementNumberOfChannels = 2\n" +
                              geometry + (packed ? "CompressedData = True\n" : "") +
                              "ElementDataFile = LOCAL\n" + (packed ? zlib_bytes(raw) : raw));
        for (const std::string& path : {mhd, local})
            for (std::size_t f = 0; f < channels * steps; ++f) {
                const Volume v = warpcubes::read_metaimage(path, f);
                for (std::size_t n = 0; n < n_samples; ++n)
                    ASSERT_EQ(v.value(n), double(1000 * (f / channels) + 100 * (f % channels) + n))
                        << path << " frame " << f;
            }
    }
    std::vector<std::int16_t> series;
    for (std::size_t t = 0; t < steps; ++t)
        for (std::size_t n = 0; n < n_samples; ++n) series.push_back(static_cast<std::int16_t>(1000 * t + n));
    for (bool packed : {false, true}) {
        const std::string mha = dir.file(packed ? "series_packed.mha" : "series.mha");
        write_file(mha, "NDims = 4\nDimSize = 3 4 5 3\n" + geometry +
                            (packed ? "CompressedData = True\n" : "") + "ElementDataFile = LOCAL\n" +
                            (packed ? zlib_bytes(encode(series, false)) : encode(series, false)));
        for (std::size_t t = 0; t < steps; ++t) {
            const Volume v = warpcubes::read_metaimage(mha, t);
            for (std::size_t n = 0; n < n_samples; ++n)
                ASSERT_EQ(v.value(n), double(1000 * t + n)) << mha << " step " << t;
        }
    }
    // Geometry of space alone in a 4D file is read too; a matrix of the wrong size is not.
    write_file(mha,
               "NDims = 4\nDimSize = 3 4 5 3\nElementNumberOfChannels = 2\nElementType = MET_SHORT\n"
               "ElementSpacing = 0.5 1 2\nTransformMatrix = 1 0 0 0 1 0 0 0 1\nElementDataFile = LOCAL\n" +
                   encode(file, false));
    EXPECT_INPUT_ERROR(mha, warpcubes::read_metaimage(mha, 0), "TransformMatrix needs 16 values, got 9");
}

TEST_F(MetaImageReader, MalformedHeaders) {
    const std::string mha = dir.file("bad.mha");
    const std::string data(n_samples * 2, '\1');
    auto expect_error = [&](const std::string& header, const std::string& payload, const char* fragment) {
        write_file(mha, header + payload);
        EXPECT_INPUT_ERROR(mha, warpcubes::read_metaimage(mha), fragment);
    };
    const std::string tail = "ElementDataFile = LOCAL\n";
    expect_error("NDims = 3\nDimSize = 3 4 5\nElementType = MET_SHORT\n" + tail, data.substr(0, 50),
                 "truncated");
    expect_error("NDims = 2\nDimSize = 3 4\nElementType = MET_SHORT\n" + tail, data, "only 3d");
    expect_error("NDims = 3\nDimSize = 3 4\nElementType = MET_SHORT\n" + tail, data, "DimSize needs 3");
    expect_error("NDims = 3\nDimSize = 3 4 5\nElementType = MET_LONG_LONG\n" + tail, data,
                 "unsupported ElementType");
    expect_error("NDims = 3\nDimSize = 3 4 5\nElementType = MET_SHORT\nElementSpacing = 1 0 1\n" + tail, data,
                 "spacing must be finite and positive");
    expect_error("NDims = 3\nDimSize = 3 4 5\nElementType = MET_SHORT\nElementSpacing = 1 nan 1\n" + tail,
                 data, "spacing must be finite and positive, got nan");
    expect_error("NDims = 3\nDimSize = 3 4 5\nElementType = MET_SHORT\nElementSpacing = 1 x 1\n" + tail, data,
                 "invalid value for ElementSpacing");
    expect_error("NDims = 3\nDimSize = 3 4 5\nElementType = MET_SHORT\nCompressedData = True\n" + tail,
                 std::string(40, '\x55'), "gzip");
    expect_error("NDims = 3\nDimSize = 3 4 5\nElementType = MET_SHORT\n", "", "ElementDataFile");
    expect_error("NDims = 3\nDimSize = 3 4 5\nElementType = MET_SHORT\nElementNumberOfChannels = 3\n" + tail,
                 data, "a file of 3 volumes (3 channels of 1 step): choose one with --frame N (0 to 2)");
    expect_error("NDims = 3\nDimSize = 3 4 5\nElementType = MET_SHORT\nElementNumberOfChannels = 0\n" + tail,
                 data, "invalid value for ElementNumberOfChannels");
    expect_error("NDims = 5\nDimSize = 3 4 5 1 1\nElementType = MET_SHORT\n" + tail, data, "only 3d");
    expect_error("NDims = 3\nDimSize = 3 4 5\nElementType = MET_SHORT\nElementDataFile = missing.raw\n", "",
                 "cannot open");
    expect_error("this is not a header\n", "", "invalid metaimage header line 1");
}

// ---------------------------------------------------------------------------------------------
// VTK legacy

std::string vtk_header(const char* encoding, const std::string& type, const std::string& geometry,
                       const std::string& lookup = "LOOKUP_TABLE default\n") {
    return std::string("# vtk DataFile Version 3.0\nmade by a test\n") + encoding +
           "\nDATASET STRUCTURED_POINTS\nDIMENSIONS 3 4 5\n" + geometry + "POINT_DATA 60\nSCALARS values " +
           type + " 1\n" + lookup;
}

class VtkReader : public ::testing::Test {
public:
    TempDir dir;
};

template <class T> void vtk_type_round_trip(VtkReader& test, const char* name, ScalarType type) {
    SCOPED_TRACE(name);
    const std::vector<T> samples = make_samples<T>();
    const std::string path = test.dir.file("t.vtk");
    write_file(path,
               vtk_header("BINARY", name, "SPACING 0.5 2 3\nORIGIN 1 -2 3.5\n") + encode(samples, true));
    const Volume v = warpcubes::read_volume(path);
    EXPECT_EQ(v.type(), type);
    expect_samples(v, samples);
    EXPECT_EQ(v.spacing, (std::array<double, 3>{0.5, 2, 3}));
    EXPECT_EQ(v.origin, (std::array<double, 3>{1, -2, 3.5}));
}

TEST_F(VtkReader, EveryBinaryType) {
    vtk_type_round_trip<std::uint8_t>(*this, "unsigned_char", ScalarType::u8);
    vtk_type_round_trip<std::int8_t>(*this, "char", ScalarType::i8);
    vtk_type_round_trip<std::uint16_t>(*this, "unsigned_short", ScalarType::u16);
    vtk_type_round_trip<std::int16_t>(*this, "short", ScalarType::i16);
    vtk_type_round_trip<std::uint32_t>(*this, "unsigned_int", ScalarType::u32);
    vtk_type_round_trip<std::int32_t>(*this, "int", ScalarType::i32);
    vtk_type_round_trip<float>(*this, "float", ScalarType::f32);
    vtk_type_round_trip<double>(*this, "double", ScalarType::f64);
}

TEST_F(VtkReader, AsciiAspectRatioAndNoLookupTable) {
    const std::vector<float> samples = make_samples<float>();
    std::string text;
    for (std::size_t i = 0; i < samples.size(); ++i)
        text += std::to_string(samples[i]) + (i % 7 == 6 ? "\n" : " ");
    const std::string path = dir.file("a.vtk");
    write_file(path, vtk_header("ASCII", "float", "ASPECT_RATIO 2 2 1\n", "") + text);
    const Volume v = warpcubes::read_vtk(path);
    ASSERT_EQ(v.type(), ScalarType::f32);
    expect_samples(v, samples);
    EXPECT_EQ(v.spacing, (std::array<double, 3>{2, 2, 1}));
    EXPECT_EQ(v.origin, (std::array<double, 3>{0, 0, 0}));

    std::string ints;
    for (std::size_t i = 0; i < n_samples; ++i) ints += std::to_string(static_cast<int>(i) - 30) + "\r\n";
    write_file(path, vtk_header("ASCII", "short", "") + ints);
    const Volume s = warpcubes::read_vtk(path);
    ASSERT_EQ(s.type(), ScalarType::i16);
    for (std::size_t i = 0; i < n_samples; ++i) ASSERT_EQ(s.value(i), static_cast<double>(i) - 30);
}

TEST_F(VtkReader, BinaryWithoutLookupTableAndNoNewlineInTheSamples) {
    // Over a megabyte of samples with no newline byte: the header must not be looked for in them.
    const std::string path = dir.file("big.vtk");
    const std::size_t n = 128 * 128 * 80;
    std::string samples(n, 'A');
    for (std::size_t i = 0; i < n; i += 1000) samples[i] = 'B';
    write_file(path,
               "# vtk DataFile Version 3.0\nbig\nBINARY\nDATASET STRUCTURED_POINTS\nDIMENSIONS 128 128 80\n"
               "POINT_DATA " +
                   std::to_string(n) + "\nSCALARS v unsigned_char\n" + samples);
    const Volume v = warpcubes::read_vtk(path);
    ASSERT_EQ(v.sample_count(), n);
    EXPECT_EQ(std::memcmp(v.data(), samples.data(), n), 0);
}

TEST_F(VtkReader, MalformedFiles) {
    const std::string path = dir.file("bad.vtk");
    auto expect_error = [&](const std::string& bytes, const char* fragment) {
        write_file(path, bytes);
        EXPECT_INPUT_ERROR(path, warpcubes::read_vtk(path), fragment);
    };
    expect_error(vtk_header("BINARY", "float", "") + std::string(100, '\0'), "truncated");
    expect_error(vtk_header("ASCII", "float", "") + "1 2 3", "truncated");
    expect_error(vtk_header("ASCII", "float", "") + std::string(60, 'x') + std::string(200, ' '),
                 "invalid value");
    expect_error(vtk_header("ASCII", "unsigned_char", "") + std::string(60 * 3, ' ').replace(0, 3, "300"),
                 "does not fit");
    expect_error(vtk_header("BINARY", "bit", "") + std::string(1000, '\0'), "unsupported scalar type");
    expect_error(vtk_header("BINARY", "float", "SPACING 1 0 1\n") + std::string(1000, '\0'), "spacing");
    expect_error("# vtk DataFile Version 3.0\nx\nBINARY\nDATASET STRUCTURED_GRID\n", "unsupported dataset");
    expect_error("# vtk DataFile Version 3.0\nx\nBINARY\nDATASET STRUCTURED_POINTS\nDIMENSIONS 3 4 5\n"
                 "POINT_DATA 61\nSCALARS v float\n",
                 "does not match DIMENSIONS");
    expect_error("# vtk DataFile Version 3.0\nx\nBINARY\nDATASET STRUCTURED_POINTS\nDIMENSIONS 3 4 5\n"
                 "POINT_DATA 60\nVECTORS v float\n",
                 "expected SCALARS");
    expect_error("NRRD0004\n", "not a vtk legacy file");
}

// ---------------------------------------------------------------------------------------------
// TIFF

/// A baseline TIFF writer: one IFD per page, one strip per page.
struct TiffPage {
    std::uint32_t width = nx, height = ny;
    std::uint16_t bits = 8, format = 1, samples_per_pixel = 1, compression = 1;
    std::string data;
    std::string description;
    double x_resolution = 0, y_resolution = 0;
    std::uint16_t resolution_unit = 1;
    bool tiled = false;
};

std::string tiff_file(const std::vector<TiffPage>& pages, bool big) {
    std::string out = big ? std::string("MM\0*", 4) : std::string("II*\0", 4);
    out += bytes_of<std::uint32_t>(0, big); // first IFD offset, patched below
    std::size_t link = 4;                   // where the offset of the next IFD goes
    for (const TiffPage& p : pages) {
        const std::size_t data_at = out.size();
        out += p.data;
        const std::size_t text_at = out.size();
        out += p.description + '\0';
        const std::size_t rational_at = out.size();
        auto rational = [&](double v) {
            out += bytes_of<std::uint32_t>(static_cast<std::uint32_t>(std::lround(v * 1000)), big);
            out += bytes_of<std::uint32_t>(1000, big);
        };
        rational(p.x_resolution);
        rational(p.y_resolution);
        if (out.size() % 2) out += '\0';
        struct Entry {
            std::uint16_t tag, type;
            std::uint32_t count, value;
        };
        std::vector<Entry> entries = {{256, 4, 1, p.width},
                                      {257, 4, 1, p.height},
                                      {258, 3, 1, p.bits},
                                      {259, 3, 1, p.compression},
                                      {262, 3, 1, 1}};
        if (!p.description.empty())
            entries.push_back({270, 2, static_cast<std::uint32_t>(p.description.size() + 1),
                               static_cast<std::uint32_t>(text_at)});
        if (p.tiled) {
            entries.push_back({322, 4, 1, 16});
            entries.push_back({323, 4, 1, 16});
            entries.push_back({324, 4, 1, static_cast<std::uint32_t>(data_at)});
            entries.push_back({325, 4, 1, static_cast<std::uint32_t>(p.data.size())});
        } else {
            entries.push_back({273, 4, 1, static_cast<std::uint32_t>(data_at)});
        }
        entries.push_back({277, 3, 1, p.samples_per_pixel});
        if (!p.tiled) {
            entries.push_back({278, 4, 1, p.height});
            entries.push_back({279, 4, 1, static_cast<std::uint32_t>(p.data.size())});
        }
        if (p.x_resolution > 0) {
            entries.push_back({282, 5, 1, static_cast<std::uint32_t>(rational_at)});
            entries.push_back({283, 5, 1, static_cast<std::uint32_t>(rational_at + 8)});
            entries.push_back({296, 3, 1, p.resolution_unit});
        }
        entries.push_back({339, 3, 1, p.format});
        const std::size_t ifd_at = out.size();
        put<std::uint32_t>(out, link, static_cast<std::uint32_t>(ifd_at), big);
        out += bytes_of<std::uint16_t>(static_cast<std::uint16_t>(entries.size()), big);
        for (const Entry& e : entries) {
            out += bytes_of(e.tag, big) + bytes_of(e.type, big) + bytes_of(e.count, big);
            if (e.type == 3 && e.count == 1) {
                out +=
                    bytes_of<std::uint16_t>(static_cast<std::uint16_t>(e.value), big) + std::string(2, '\0');
            } else {
                out += bytes_of(e.value, big);
            }
        }
        link = out.size();
        out += bytes_of<std::uint32_t>(0, big);
    }
    return out;
}

class TiffReader : public ::testing::Test {
public:
    TempDir dir;
    void SetUp() override {
        const std::string probe = dir.file("probe.tif");
        write_file(probe, "nothing");
        try {
            warpcubes::read_tiff(probe);
        } catch (const warpcubes::InputError& e) {
            if (std::string(e.what()).find("built without TIFF support") != std::string::npos)
                GTEST_SKIP() << "built without libtiff";
        }
    }
    template <class T>
    std::vector<TiffPage> stack(const std::vector<T>& samples, std::uint16_t format, bool big) {
        std::vector<TiffPage> pages(nz);
        const std::size_t per_page = nx * ny;
        for (std::size_t z = 0; z < nz; ++z) {
            pages[z].bits = static_cast<std::uint16_t>(8 * sizeof(T));
            pages[z].format = format;
            pages[z].data =
                encode(std::vector<T>(samples.begin() + static_cast<std::ptrdiff_t>(z * per_page),
                                      samples.begin() + static_cast<std::ptrdiff_t>((z + 1) * per_page)),
                       big);
        }
        return pages;
    }
};

TEST_F(TiffReader, StacksOfEveryTypeAndByteOrder) {
    for (bool big : {false, true}) {
        SCOPED_TRACE(big ? "MM" : "II");
        const std::string path = dir.file("s.tiff");
        const auto u8 = make_samples<std::uint8_t>();
        write_file(path, tiff_file(stack(u8, 1, big), big));
        const Volume a = warpcubes::read_volume(path);
        EXPECT_EQ(a.type(), ScalarType::u8);
        expect_samples(a, u8);
        EXPECT_EQ(a.spacing, (std::array<double, 3>{1, 1, 1}));
        const auto i8 = make_samples<std::int8_t>();
        write_file(path, tiff_file(stack(i8, 2, big), big));
        expect_samples(warpcubes::read_tiff(path), i8);
        const auto u16 = make_samples<std::uint16_t>();
        write_file(path, tiff_file(stack(u16, 1, big), big));
        expect_samples(warpcubes::read_tiff(path), u16);
        const auto i16 = make_samples<std::int16_t>();
        write_file(path, tiff_file(stack(i16, 2, big), big));
        const Volume b = warpcubes::read_tiff(path);
        EXPECT_EQ(b.type(), ScalarType::i16);
        expect_samples(b, i16);
        const auto f32 = make_samples<float>();
        write_file(path, tiff_file(stack(f32, 3, big), big));
        const Volume c = warpcubes::read_tiff(path);
        EXPECT_EQ(c.type(), ScalarType::f32);
        expect_samples(c, f32);
    }
}

TEST_F(TiffReader, SpacingFromResolutionAndImageJ) {
    auto pages = stack(make_samples<std::uint8_t>(), 1, false);
    for (TiffPage& p : pages) {
        p.x_resolution = 2;    // pixels per centimetre: 5 mm
        p.y_resolution = 0.25; // 40 mm
        p.resolution_unit = 3;
    }
    const std::string path = dir.file("r.tif");
    write_file(path, tiff_file(pages, false));
    const Volume v = warpcubes::read_tiff(path);
    EXPECT_NEAR(v.spacing[0], 5, 1e-9);
    EXPECT_NEAR(v.spacing[1], 40, 1e-9);
    EXPECT_EQ(v.spacing[2], 1);
    // An ImageJ description keeps its own unit and gives z.
    pages[0].description = "ImageJ=1.54f\nimages=5\nslices=5\nunit=micron\nspacing=2.5\nloop=false\n";
    write_file(path, tiff_file(pages, false));
    const Volume w = warpcubes::read_tiff(path);
    EXPECT_NEAR(w.spacing[0], 0.5, 1e-9);
    EXPECT_NEAR(w.spacing[1], 4, 1e-9);
    EXPECT_EQ(w.spacing[2], 2.5);
    pages[0].description = "ImageJ=1.54f\nimages=5\nchannels=5\n";
    write_file(path, tiff_file(pages, false));
    EXPECT_INPUT_ERROR(path, warpcubes::read_tiff(path), "hyperstack");
}

TEST_F(TiffReader, MalformedStacks) {
    const std::string path = dir.file("bad.tif");
    auto expect_error = [&](const std::vector<TiffPage>& pages, const char* fragment) {
        SCOPED_TRACE(fragment);
        write_file(path, tiff_file(pages, false));
        EXPECT_INPUT_ERROR(path, warpcubes::read_tiff(path), fragment);
    };
    const auto good = stack(make_samples<std::uint16_t>(), 1, false);
    auto pages = good;
    pages[3].width = 4;
    pages[3].data += std::string(ny * 2, '\0');
    expect_error(pages, "same size");
    pages = good;
    pages[0].samples_per_pixel = 3;
    expect_error(pages, "single-channel");
    // The file ends inside the last page's directory.
    const std::string whole = tiff_file(good, false);
    write_file(path, whole.substr(0, whole.size() - 20));
    EXPECT_INPUT_ERROR(path, warpcubes::read_tiff(path), "truncated or corrupt");
    // Strip byte counts beyond the end of the file.
    pages = good;
    pages[4].data.resize(4);
    std::string lying = tiff_file(pages, false);
    write_file(path, lying);
    try {
        const Volume v = warpcubes::read_tiff(path);
        // libtiff may re-estimate a single uncompressed strip from the image size; then the samples
        // come from the bytes that follow, which exist.
        EXPECT_EQ(v.dims()[2], nz);
    } catch (const warpcubes::InputError& e) {
        EXPECT_NE(std::string(e.what()).find(path + ": "), std::string::npos);
    }
    pages = good;
    pages[1].bits = 12;
    expect_error(pages, "unsupported sample type");
    pages = good;
    pages[0].compression = 34712; // JPEG 2000: not in libtiff
    expect_error(pages, "compression");
    pages = good;
    for (TiffPage& p : pages) {
        p.tiled = true;
        p.data.resize(16 * 16 * 2);
    }
    expect_error(pages, "tiled");
    expect_error({good[0]}, "at least 2 pages");
    write_file(path, "II*\0garbage");
    EXPECT_INPUT_ERROR(path, warpcubes::read_tiff(path), "tiff");
    write_file(path, "plain text, not an image");
    EXPECT_INPUT_ERROR(path, warpcubes::read_tiff(path), "tiff");
}

} // namespace
