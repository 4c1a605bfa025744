// Volume readers: NRRD, NPY, raw and dispatch by extension. Every fixture is written by the test into
// a fresh temporary folder.
#include <gtest/gtest.h>

#include "input_error.hpp"
#include "test_files.hpp"
#include <unistd.h>
#include <zlib.h>

#include <atomic>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <functional>
#include <limits>
#include <string>
#include <vector>

#include "warpcubes/error.hpp"
#include "warpcubes/read_volume.hpp"

namespace {

namespace fs = std::filesystem;
using warpcubes::InputError;
using warpcubes::ScalarType;
using warpcubes::Volume;

using warpcubes::testing::TempDir;
using warpcubes::testing::write_file;

/// gzip-wrapped deflate of `data`.
std::string gzip(const std::string& data) {
    z_stream zs{};
    EXPECT_EQ(deflateInit2(&zs, Z_BEST_COMPRESSION, Z_DEFLATED, 15 + 16, 8, Z_DEFAULT_STRATEGY), Z_OK);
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

/// gzip through zlib's gzFile API, as teem writes it.
std::string gzip_with_gzwrite(const TempDir& dir, const std::string& data) {
    const std::string tmp = dir.file("gzwrite.tmp.gz");
    gzFile gz = gzopen(tmp.c_str(), "wb9");
    EXPECT_NE(gz, nullptr);
    EXPECT_EQ(gzwrite(gz, data.data(), static_cast<unsigned>(data.size())), static_cast<int>(data.size()));
    EXPECT_EQ(gzclose(gz), Z_OK);
    std::ifstream in(tmp, std::ios::binary);
    std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    fs::remove(tmp);
    return bytes;
}

template <class T> std::vector<T> make_samples(std::size_t n) {
    std::vector<T> v(n);
    for (std::size_t i = 0; i < n; ++i) {
        if constexpr (std::is_floating_point_v<T>) {
            v[i] = static_cast<T>((static_cast<double>(i) - 30.0) * 1.25 + 0.0625);
        } else {
            // Spread bits across every byte so that byte order mistakes show.
            const std::uint64_t bits = (i + 1) * 0x9E3779B97F4A7C15ull;
            T t;
            std::memcpy(&t, &bits, sizeof(T));
            v[i] = t;
        }
    }
    return v;
}

template <class T> std::string encode(const std::vector<T>& values, bool big_endian) {
    std::string out(values.size() * sizeof(T), '\0');
    for (std::size_t i = 0; i < values.size(); ++i) {
        unsigned char b[sizeof(T)];
        std::memcpy(b, &values[i], sizeof(T));
        for (std::size_t k = 0; k < sizeof(T); ++k) {
            out[i * sizeof(T) + k] = static_cast<char>(big_endian ? b[sizeof(T) - 1 - k] : b[k]);
        }
    }
    return out;
}

constexpr std::size_t nx = 3, ny = 4, nz = 5, n_samples = nx * ny * nz;

template <class T> void expect_samples(const Volume& v, const std::vector<T>& expected) {
    ASSERT_EQ(v.dims(), (std::array<std::size_t, 3>{nx, ny, nz}));
    ASSERT_EQ(v.sample_count(), expected.size());
    const T* s = static_cast<const T*>(v.data());
    for (std::size_t i = 0; i < expected.size(); ++i) {
        if constexpr (std::is_floating_point_v<T>) {
            ASSERT_EQ(std::memcmp(&s[i], &expected[i], sizeof(T)), 0) << "sample " << i;
        } else {
            ASSERT_EQ(s[i], expected[i]) << "sample " << i;
        }
    }
}

std::string nrrd_header(const std::string& type, const std::string& extra, const std::string& sizes = "3 4 5",
                        int dimension = 3) {
    return "NRRD0004\n# Complete NRRD file format specification at:\ntype: " + type +
           "\ndimension: " + std::to_string(dimension) + "\nsizes: " + sizes + "\n" + extra;
}

// ---------------------------------------------------------------------------------------------
// NRRD

class NrrdReader : public ::testing::Test {
protected:
    TempDir dir;

    /// Writes an attached raw little-endian u8 volume with `extra` header lines and returns its path.
    std::string attached_u8(const std::string& name, const std::string& extra,
                            const std::string& data = std::string(n_samples, '\x07')) {
        const std::string path = dir.file(name);
        write_file(path, nrrd_header("uchar", "encoding: raw\n" + extra) + "\n" + data);
        return path;
    }
};

struct TypeCase {
    const char* spelling;
    ScalarType type;
};

const TypeCase nrrd_types[] = {
    {"signed char", ScalarType::i8},
    {"int8", ScalarType::i8},
    {"int8_t", ScalarType::i8},
    {"uchar", ScalarType::u8},
    {"unsigned char", ScalarType::u8},
    {"uint8", ScalarType::u8},
    {"uint8_t", ScalarType::u8},
    {"short", ScalarType::i16},
    {"short int", ScalarType::i16},
    {"signed short", ScalarType::i16},
    {"signed short int", ScalarType::i16},
    {"int16", ScalarType::i16},
    {"int16_t", ScalarType::i16},
    {"ushort", ScalarType::u16},
    {"unsigned short", ScalarType::u16},
    {"unsigned short int", ScalarType::u16},
    {"uint16", ScalarType::u16},
    {"uint16_t", ScalarType::u16},
    {"int", ScalarType::i32},
    {"signed int", ScalarType::i32},
    {"int32", ScalarType::i32},
    {"int32_t", ScalarType::i32},
    {"uint", ScalarType::u32},
    {"unsigned int", ScalarType::u32},
    {"uint32", ScalarType::u32},
    {"uint32_t", ScalarType::u32},
    {"float", ScalarType::f32},
    {"double", ScalarType::f64},
};

template <class Fn> void with_samples(ScalarType type, Fn&& fn) {
    switch (type) {
    case ScalarType::u8:
        fn(make_samples<std::uint8_t>(n_samples));
        break;
    case ScalarType::i8:
        fn(make_samples<std::int8_t>(n_samples));
        break;
    case ScalarType::u16:
        fn(make_samples<std::uint16_t>(n_samples));
        break;
    case ScalarType::i16:
        fn(make_samples<std::int16_t>(n_samples));
        break;
    case ScalarType::u32:
        fn(make_samples<std::uint32_t>(n_samples));
        break;
    case ScalarType::i32:
        fn(make_samples<std::int32_t>(n_samples));
        break;
    case ScalarType::f32:
        fn(make_samples<float>(n_samples));
        break;
    case ScalarType::f64:
        fn(make_samples<double>(n_samples));
        break;
    }
}

TEST_F(NrrdReader, EveryTypeSpellingBothEndiansRawAndGzip) {
    int file_number = 0;
    for (const TypeCase& tc : nrrd_types) {
        for (bool big : {false, true}) {
            for (const char* encoding : {"raw", "gzip", "gz"}) {
                with_samples(tc.type, [&](const auto& samples) {
                    const std::string data = encode(samples, big);
                    const bool gz = std::string(encoding) != "raw";
                    const std::string path = dir.file("t" + std::to_string(file_number++) + ".nrrd");
                    write_file(path,
                               nrrd_header(tc.spelling, std::string("encoding: ") + encoding +
                                                            "\nendian: " + (big ? "big" : "little") + "\n") +
                                   "\n" + (gz ? gzip(data) : data));
                    SCOPED_TRACE(std::string(tc.spelling) + " " + encoding + (big ? " big" : " little"));
                    const Volume v = warpcubes::read_nrrd(path);
                    EXPECT_EQ(v.type(), tc.type);
                    expect_samples(v, samples);
                    EXPECT_EQ(v.spacing, (std::array<double, 3>{1, 1, 1}));
                    EXPECT_EQ(v.origin, (std::array<double, 3>{0, 0, 0}));
                });
            }
        }
    }
}

TEST_F(NrrdReader, SampleOrderIsXFastest) {
    std::vector<std::uint16_t> samples(n_samples);
    for (std::size_t k = 0; k < nz; ++k)
        for (std::size_t j = 0; j < ny; ++j)
            for (std::size_t i = 0; i < nx; ++i)
                samples[i + nx * (j + ny * k)] = std::uint16_t(100 * i + 10 * j + k);
    const std::string path = dir.file("order.nrrd");
    write_file(path,
               nrrd_header("ushort", "encoding: raw\nendian: little\n") + "\n" + encode(samples, false));
    const Volume v = warpcubes::read_nrrd(path);
    EXPECT_EQ(v.value(2, 3, 4), 234.0);
    EXPECT_EQ(v.value(1, 0, 3), 103.0);
}

TEST_F(NrrdReader, GzipWrittenWithGzFileApi) {
    const auto samples = make_samples<float>(n_samples);
    const std::string path = dir.file("gzfile.nrrd");
    write_file(path, nrrd_header("float", "encoding: gzip\nendian: little\n") + "\n" +
                         gzip_with_gzwrite(dir, encode(samples, false)));
    expect_samples(warpcubes::read_nrrd(path), samples);
}

TEST_F(NrrdReader, DetachedHeaderWithRelativeDataFile) {
    const auto samples = make_samples<std::int16_t>(n_samples);
    write_file(dir.file("data/vol.raw"), encode(samples, true));
    const std::string path = dir.file("vol.nhdr");
    write_file(path, nrrd_header("short", "encoding: raw\nendian: big\ndata file: data/vol.raw\n"));
    expect_samples(warpcubes::read_nrrd(path), samples);
}

TEST_F(NrrdReader, DetachedHeaderWithGzipAndAbsoluteDataFile) {
    const auto samples = make_samples<double>(n_samples);
    const std::string data_path = dir.file("elsewhere/vol.raw.gz");
    write_file(data_path, gzip(encode(samples, false)));
    const std::string path = dir.file("hdr/vol.nhdr");
    write_file(path, nrrd_header("double", "encoding: gzip\nendian: little\ndata file: " + data_path + "\n"));
    expect_samples(warpcubes::read_nrrd(path), samples);
}

TEST_F(NrrdReader, DataFileList) {
    const auto samples = make_samples<std::uint32_t>(n_samples);
    const std::string data = encode(samples, false);
    const std::size_t slab = data.size() / nz;
    std::string list;
    for (std::size_t k = 0; k < nz; ++k) {
        const std::string name = "slice_" + std::to_string(k) + ".raw";
        write_file(dir.file(name), data.substr(k * slab, slab));
        list += name + "\n";
    }
    const std::string path = dir.file("list.nhdr");
    write_file(path, nrrd_header("uint", "encoding: raw\nendian: little\ndata file: LIST 2\n" + list));
    expect_samples(warpcubes::read_nrrd(path), samples);
}

TEST_F(NrrdReader, DataFileNumberPattern) {
    const auto samples = make_samples<std::int32_t>(n_samples);
    const std::string data = encode(samples, true);
    const std::size_t slab = data.size() / nz;
    for (std::size_t k = 0; k < nz; ++k) {
        char name[32];
        std::snprintf(name, sizeof name, "img%03d.raw.gz", static_cast<int>(2 * k + 1));
        write_file(dir.file(std::string("slices/") + name), gzip(data.substr(k * slab, slab)));
    }
    const std::string path = dir.file("pattern.nhdr");
    write_file(path,
               nrrd_header("int", "encoding: gzip\nendian: big\ndata file: slices/img%03d.raw.gz 1 9 2 2\n"));
    expect_samples(warpcubes::read_nrrd(path), samples);
}

TEST_F(NrrdReader, SpacingsField) {
    const std::string path = attached_u8("spacings.nrrd", "spacings: 0.5 1.25 3\n");
    const Volume v = warpcubes::read_nrrd(path);
    EXPECT_EQ(v.spacing, (std::array<double, 3>{0.5, 1.25, 3.0}));
    EXPECT_EQ(v.origin, (std::array<double, 3>{0, 0, 0}));
}

TEST_F(NrrdReader, SpaceDirectionsAndOrigin) {
    const std::string path = attached_u8(
        "directions.nrrd", "space: left-posterior-superior\nspace directions: (0.75,0,0) (0, 2,0) "
                           "(0,0,1.5)\nspace origin: (-10.5,20,3.25)\nkinds: domain domain domain\n");
    const Volume v = warpcubes::read_nrrd(path);
    EXPECT_EQ(v.spacing, (std::array<double, 3>{0.75, 2.0, 1.5}));
    EXPECT_EQ(v.origin, (std::array<double, 3>{-10.5, 20.0, 3.25}));
}

TEST_F(NrrdReader, SpaceFieldNamesTheAnatomicalFrame) {
    using warpcubes::AnatomicalSpace;
    const std::string geometry = "space directions: (1,0,0) (0,1,0) (0,0,1)\nspace origin: (1,2,3)\n";
    const std::pair<const char*, AnatomicalSpace> cases[] = {
        {"left-posterior-superior", AnatomicalSpace::lps},
        {"LPS", AnatomicalSpace::lps},
        {"Right-Anterior-Superior", AnatomicalSpace::ras},
        {"ras", AnatomicalSpace::ras},
        {"left-anterior-superior", AnatomicalSpace::las},
        {"LAS", AnatomicalSpace::las},
        {"scanner-xyz", AnatomicalSpace::none},
        {"3D-right-handed", AnatomicalSpace::none}};
    for (const auto& [name, space] : cases) {
        const Volume v =
            warpcubes::read_nrrd(attached_u8("s.nrrd", std::string("space: ") + name + "\n" + geometry));
        EXPECT_EQ(v.space, space) << name;
        EXPECT_EQ(v.origin, (std::array<double, 3>{1, 2, 3})) << name;
    }
    // No space field (spacings alone, or a space dimension): no anatomical frame.
    EXPECT_EQ(warpcubes::read_nrrd(attached_u8("n.nrrd", "spacings: 1 1 1\n")).space, AnatomicalSpace::none);
    EXPECT_EQ(warpcubes::read_nrrd(attached_u8("d.nrrd", "space dimension: 3\n" + geometry)).space,
              AnatomicalSpace::none);
}

TEST_F(NrrdReader, SpaceOriginWithSpacings) {
    const std::string path =
        attached_u8("origin.nrrd", "spacings: 2 2 2\nspace dimension: 3\nspace origin: (1,2,3)\n");
    const Volume v = warpcubes::read_nrrd(path);
    EXPECT_EQ(v.spacing, (std::array<double, 3>{2, 2, 2}));
    EXPECT_EQ(v.origin, (std::array<double, 3>{1, 2, 3}));
}

TEST_F(NrrdReader, ByteSkipAttachedAndDetached) {
    const auto samples = make_samples<std::uint16_t>(n_samples);
    const std::string data = encode(samples, false);
    const std::string attached = dir.file("skip.nrrd");
    write_file(attached, nrrd_header("ushort", "encoding: raw\nendian: little\nbyte skip: 7\n") + "\n" +
                             std::string(7, 'J') + data);
    expect_samples(warpcubes::read_nrrd(attached), samples);

    write_file(dir.file("skip.raw"), std::string(100, '\xff') + data);
    const std::string detached = dir.file("skip.nhdr");
    write_file(detached,
               nrrd_header("ushort", "encoding: raw\nendian: little\nbyte skip: 100\ndata file: skip.raw\n"));
    expect_samples(warpcubes::read_nrrd(detached), samples);

    // -1: the data are the last bytes of the file.
    write_file(dir.file("tail.raw"), std::string(33, '\x01') + data);
    const std::string tail = dir.file("tail.nhdr");
    write_file(tail,
               nrrd_header("ushort", "encoding: raw\nendian: little\nbyte skip: -1\ndata file: tail.raw\n"));
    expect_samples(warpcubes::read_nrrd(tail), samples);
}

TEST_F(NrrdReader, LineSkipAndGzipByteSkip) {
    const auto samples = make_samples<float>(n_samples);
    const std::string data = encode(samples, false);
    write_file(dir.file("lines.raw"), "first line\nsecond line\n" + data);
    const std::string lines = dir.file("lines.nhdr");
    write_file(lines,
               nrrd_header("float", "encoding: raw\nendian: little\nline skip: 2\ndata file: lines.raw\n"));
    expect_samples(warpcubes::read_nrrd(lines), samples);

    // For gzip, byte skip counts inflated bytes.
    write_file(dir.file("gskip.raw.gz"), gzip(std::string(12, 'h') + data));
    const std::string gskip = dir.file("gskip.nhdr");
    write_file(
        gskip,
        nrrd_header("float", "encoding: gzip\nendian: little\nbyte skip: 12\ndata file: gskip.raw.gz\n"));
    expect_samples(warpcubes::read_nrrd(gskip), samples);
}

TEST_F(NrrdReader, FourDimensionalWithLeadingUnitAxis) {
    const auto samples = make_samples<std::uint8_t>(n_samples);
    const std::string path = dir.file("four.nrrd");
    write_file(path,
               nrrd_header("uchar",
                           "encoding: raw\nspace: RAS\nspace directions: none (0.5,0,0) (0,0.5,0) (0,0,4)\n",
                           "1 3 4 5", 4) +
                   "\n" + encode(samples, false));
    const Volume v = warpcubes::read_nrrd(path);
    expect_samples(v, samples);
    EXPECT_EQ(v.spacing, (std::array<double, 3>{0.5, 0.5, 4}));
}

TEST_F(NrrdReader, FrameReadsOneVolumeOfAFourDimensionalFile) {
    // Three volumes of 3 x 4 x 5 u16 samples, value 1000 t + the sample's 3D index, with the axis of
    // volumes first (a diffusion list, interleaved), in the middle, or last (a time series).
    const std::size_t frames = 3;
    struct Layout {
        int list_axis;
        std::string fields;
        bool gzipped;
    };
    const Layout layouts[] = {
        {0,
         "kinds: list domain domain domain\nspace: LPS\nspace directions: none (0.5,0,0) (0,1,0) (0,0,2)\n",
         true},
        {1, "space: RAS\nspace directions: (0.5,0,0) none (0,1,0) (0,0,2)\n", false},
        {3, "kinds: domain domain domain time\nspacings: 0.5 1 2 nan\n", false},
        {3, "kinds: domain domain domain time\nspacings: 0.5 1 2 nan\n", true},
    };
    for (const Layout& layout : layouts) {
        SCOPED_TRACE("axis of volumes " + std::to_string(layout.list_axis));
        std::array<std::size_t, 4> sizes{};
        for (int a = 0, n = 0; a < 4; ++a)
            sizes[a] = a == layout.list_axis ? frames : (n++ == 0 ? nx : n == 2 ? ny : nz);
        // Samples in file order (axis 0 fastest).
        std::vector<std::uint16_t> file;
        for (std::size_t d = 0; d < sizes[3]; ++d)
            for (std::size_t c = 0; c < sizes[2]; ++c)
                for (std::size_t b = 0; b < sizes[1]; ++b)
                    for (std::size_t a = 0; a < sizes[0]; ++a) {
                        std::array<std::size_t, 4> at{a, b, c, d};
                        std::size_t t = 0, spatial[3], n = 0;
                        for (int axis = 0; axis < 4; ++axis) {
                            if (axis == layout.list_axis)
                                t = at[axis];
                            else
                                spatial[n++] = at[axis];
                        }
                        file.push_back(static_cast<std::uint16_t>(1000 * t + spatial[0] +
                                                                  nx * (spatial[1] + ny * spatial[2])));
                    }
        const std::string data = encode(file, false);
        const std::string path = dir.file("four_" + std::to_string(layout.list_axis) + ".nrrd");
        write_file(path, nrrd_header("ushort",
                                     std::string("endian: little\nencoding: ") +
                                         (layout.gzipped ? "gzip" : "raw") + "\n" + layout.fields,
                                     std::to_string(sizes[0]) + " " + std::to_string(sizes[1]) + " " +
                                         std::to_string(sizes[2]) + " " + std::to_string(sizes[3]),
                                     4) +
                             "\n" + (layout.gzipped ? gzip(data) : data));
        EXPECT_INPUT_ERROR(path, warpcubes::read_nrrd(path),
                           "a 4d file of 3 volumes: choose one with --frame N (0 to 2)");
        EXPECT_INPUT_ERROR(path, warpcubes::read_nrrd(path, 3),
                           "--frame 3 is past the last volume (the file has 3, 0 to 2)");
        for (std::size_t t = 0; t < frames; ++t) {
            const Volume v = warpcubes::read_volume(path, {"", "", t});
            ASSERT_EQ(v.dims(), (std::array<std::size_t, 3>{nx, ny, nz}));
            for (std::size_t n = 0; n < n_samples; ++n)
                ASSERT_EQ(v.value(n), double(1000 * t + n)) << "frame " << t;
            EXPECT_EQ(v.spacing, (std::array<double, 3>{0.5, 1, 2}));
        }
    }
    // Two axes not in space, or none that says so: refused.
    const std::string two = dir.file("two_lists.nrrd");
    write_file(two, nrrd_header("uchar", "encoding: raw\nkinds: list domain domain list\n", "2 3 4 2", 4) +
                        "\n" + std::string(48, '\0'));
    EXPECT_INPUT_ERROR(two, warpcubes::read_nrrd(two, 0), "found 2");
}

TEST_F(NrrdReader, CommentsKeyValuesCrLfAndFieldCase) {
    const auto samples = make_samples<std::int8_t>(n_samples);
    const std::string path = dir.file("crlf.nrrd");
    write_file(
        path,
        "NRRD0005\r\n# a comment\r\nTYPE: int8\r\nDimension: 3\r\nmy key:=some: value\r\nsizes: 3 4 5\r\n"
        "Encoding: RAW\r\ncontent: something\r\nspacings:  1 2 3 \r\n\r\n" +
            encode(samples, false));
    const Volume v = warpcubes::read_nrrd(path);
    expect_samples(v, samples);
    EXPECT_EQ(v.spacing, (std::array<double, 3>{1, 2, 3}));
    EXPECT_EQ(v.description, path);
}

TEST_F(NrrdReader, AllFormatVersions) {
    for (int version = 1; version <= 5; ++version) {
        const std::string path = dir.file(std::string("v").append(std::to_string(version)).append(".nrrd"));
        write_file(path, "NRRD000" + std::to_string(version) +
                             "\ntype: uchar\ndimension: 3\nsizes: 3 4 5\nencoding: raw\n\n" +
                             std::string(n_samples, '\x05'));
        EXPECT_EQ(warpcubes::read_nrrd(path).value(2, 3, 4), 5.0);
    }
}

TEST_F(NrrdReader, RejectsTruncatedRawData) {
    const std::string path = attached_u8("short.nrrd", "", std::string(n_samples - 1, '\x01'));
    EXPECT_INPUT_ERROR(path, warpcubes::read_nrrd(path), "truncated: expected 60 bytes of data, found 59");
}

TEST_F(NrrdReader, AcceptsTrailingRawBytes) {
    const std::string path = attached_u8("long.nrrd", "", std::string(n_samples + 5, '\x01'));
    EXPECT_EQ(warpcubes::read_nrrd(path).value(0, 0, 0), 1.0);
}

TEST_F(NrrdReader, RejectsBadSizesAndDimensions) {
    const std::string one = dir.file("one.nrrd");
    write_file(one, nrrd_header("uchar", "encoding: raw\n", "3 1 5") + "\n" + std::string(15, '\0'));
    EXPECT_INPUT_ERROR(one, warpcubes::read_nrrd(one), "at least 2");

    const std::string two = dir.file("two.nrrd");
    write_file(two, nrrd_header("uchar", "encoding: raw\n", "3 4", 2) + "\n" + std::string(12, '\0'));
    EXPECT_INPUT_ERROR(two, warpcubes::read_nrrd(two), "only 3d volumes are supported");

    const std::string four = dir.file("four.nrrd");
    write_file(four, nrrd_header("uchar", "encoding: raw\n", "2 3 4 5", 4) + "\n" + std::string(120, '\0'));
    EXPECT_INPUT_ERROR(four, warpcubes::read_nrrd(four),
                       "a 4d file needs exactly one axis that is not in space");

    const std::string mismatch = dir.file("mismatch.nrrd");
    write_file(mismatch, nrrd_header("uchar", "encoding: raw\n", "3 4") + "\n" + std::string(12, '\0'));
    EXPECT_INPUT_ERROR(mismatch, warpcubes::read_nrrd(mismatch), "'sizes' has 2 values");

    const std::string overflow = dir.file("overflow.nrrd");
    write_file(overflow, nrrd_header("double", "encoding: raw\n", "4294967296 4294967296 4294967296") + "\n");
    EXPECT_INPUT_ERROR(overflow, warpcubes::read_nrrd(overflow), "overflows");

    // Huge but representable: refused from the file size, before any allocation.
    const std::string huge = dir.file("huge.nrrd");
    write_file(huge, nrrd_header("float", "encoding: raw\n", "100000 100000 100000") + "\n" +
                         std::string(64, '\0'));
    EXPECT_INPUT_ERROR(huge, warpcubes::read_nrrd(huge), "truncated: expected 4000000000000000 bytes");

    const std::string huge_gz = dir.file("huge_gz.nrrd");
    write_file(huge_gz, nrrd_header("float", "encoding: gzip\n", "100000 100000 100000") + "\n" +
                            gzip(std::string(1000, '\0')));
    EXPECT_INPUT_ERROR(huge_gz, warpcubes::read_nrrd(huge_gz), "truncated");
}

TEST_F(NrrdReader, NegativeSpaceDirectionsKeepTheirSign) {
    const std::string path = attached_u8("lps.nrrd", "space directions: (-0.5,0,0) (0,-2,0) (0,0,3)\n");
    const Volume v = warpcubes::read_nrrd(path);
    EXPECT_EQ(v.spacing[0], -0.5);
    EXPECT_EQ(v.spacing[1], -2.0);
    EXPECT_EQ(v.spacing[2], 3.0);
}

TEST_F(NrrdReader, RejectsBadSpacings) {
    const char* cases[][2] = {
        {"spacings: 1 0 1\n", "spacing must be finite and positive"},
        {"spacings: 1 nan 1\n", "spacing must be finite and positive"},
        {"spacings: 1 1 -2\n", "spacing must be finite and positive"},
        {"spacings: 1 inf 1\n", "spacing must be finite and positive"},
        {"spacings: 1 1\n", "'spacings' has 2 values"},
        {"spacings: 1 x 1\n", "invalid value for 'spacings'"},
        {"space directions: (1,0,0) (0,0,0) (0,0,1)\n", "the direction of axis 1 is the zero vector"},
        {"space directions: (1,1,0) (2,2,0) (0,0,1)\n", "orientation matrix is singular"},
        {"space directions: (1,1,0) (0,1,1) (1,2,1)\n", "orientation matrix is singular"},
        {"space directions: (1,0,0) (0,1,nan) (0,0,1)\n", "space directions must be finite"},
        {"space directions: (1,0,0) (0,1,0)\n", "'space directions' has 2 entries"},
        {"space directions: (1,0) (0,1) (0,0)\n", "3d spaces"},
        {"space directions: (1,0,0) none (0,0,1)\n", "is none"},
        {"space origin: (1,nan,0)\n", "origin must be finite"},
        {"space origin: 1,2,3\n", "invalid value for 'space origin'"},
    };
    int n = 0;
    for (const auto& c : cases) {
        SCOPED_TRACE(c[0]);
        const std::string path = attached_u8("geometry" + std::to_string(n++) + ".nrrd", c[0]);
        EXPECT_INPUT_ERROR(path, warpcubes::read_nrrd(path), c[1]);
    }
}

TEST_F(NrrdReader, RejectsUnknownTypesAndEncodings) {
    const std::string unknown = dir.file("unknown_type.nrrd");
    write_file(unknown, nrrd_header("quaternion", "encoding: raw\n") + "\n" + std::string(n_samples, '\0'));
    EXPECT_INPUT_ERROR(unknown, warpcubes::read_nrrd(unknown), "unknown type 'quaternion'");

    const std::string int64 = dir.file("int64.nrrd");
    write_file(int64, nrrd_header("int64", "encoding: raw\n") + "\n" + std::string(8 * n_samples, '\0'));
    EXPECT_INPUT_ERROR(int64, warpcubes::read_nrrd(int64), "unsupported type 'int64'");

    for (const char* encoding : {"ascii", "hex", "bzip2", "weird"}) {
        const std::string path = dir.file(std::string("enc_") + encoding + ".nrrd");
        write_file(path,
                   nrrd_header("uchar", std::string("encoding: ") + encoding + "\n") + "\n" + "1 2 3\n");
        EXPECT_INPUT_ERROR(path, warpcubes::read_nrrd(path),
                           std::string("unsupported encoding '") + encoding + "'");
    }

    const std::string endian = dir.file("endian.nrrd");
    write_file(endian,
               nrrd_header("short", "encoding: raw\nendian: middle\n") + "\n" + std::string(120, '\0'));
    EXPECT_INPUT_ERROR(endian, warpcubes::read_nrrd(endian), "unknown endian 'middle'");
}

TEST_F(NrrdReader, RejectsBadGzipData) {
    const std::string data(n_samples, '\x03');
    const std::string too_long = dir.file("too_long.nrrd");
    write_file(too_long, nrrd_header("uchar", "encoding: gzip\n") + "\n" + gzip(data + "x"));
    EXPECT_INPUT_ERROR(too_long, warpcubes::read_nrrd(too_long), "trailing data");

    const std::string too_short = dir.file("too_short.nrrd");
    write_file(too_short, nrrd_header("uchar", "encoding: gzip\n") + "\n" + gzip(data.substr(1)));
    EXPECT_INPUT_ERROR(too_short, warpcubes::read_nrrd(too_short),
                       "truncated: expected 60 bytes of data, found 59");

    std::string noise(4000, '\0');
    for (std::size_t i = 0; i < noise.size(); ++i) noise[i] = static_cast<char>((i * 2654435761u) >> 13);
    std::string cut_stream = gzip(noise);
    cut_stream.resize(cut_stream.size() / 2);
    const std::string cut = dir.file("cut.nrrd");
    write_file(cut, nrrd_header("uchar", "encoding: gzip\n", "10 20 20") + "\n" + cut_stream);
    EXPECT_INPUT_ERROR(cut, warpcubes::read_nrrd(cut), "truncated");

    // The whole stream minus its 8-byte trailer: all samples present but the stream never ends.
    std::string no_trailer = gzip(data);
    no_trailer.resize(no_trailer.size() - 8);
    const std::string trailer = dir.file("no_trailer.nrrd");
    write_file(trailer, nrrd_header("uchar", "encoding: gzip\n") + "\n" + no_trailer);
    EXPECT_INPUT_ERROR(trailer, warpcubes::read_nrrd(trailer), "truncated");

    std::string bad_stream = gzip(std::string(n_samples, 'z'));
    for (std::size_t i = 10; i < bad_stream.size() - 8; ++i) bad_stream[i] = static_cast<char>(0xff);
    const std::string corrupt = dir.file("corrupt.nrrd");
    write_file(corrupt, nrrd_header("uchar", "encoding: gzip\n") + "\n" + bad_stream);
    EXPECT_INPUT_ERROR(corrupt, warpcubes::read_nrrd(corrupt), "corrupt gzip data");

    const std::string not_gzip = dir.file("not_gzip.nrrd");
    write_file(not_gzip, nrrd_header("uchar", "encoding: gzip\n") + "\n" + data);
    EXPECT_INPUT_ERROR(not_gzip, warpcubes::read_nrrd(not_gzip), "corrupt gzip data");

    const std::string minus_one = dir.file("minus_one.nrrd");
    write_file(minus_one, nrrd_header("uchar", "encoding: gzip\nbyte skip: -1\n") + "\n" + gzip(data));
    EXPECT_INPUT_ERROR(minus_one, warpcubes::read_nrrd(minus_one), "byte skip -1");
}

TEST_F(NrrdReader, RejectsMalformedHeaders) {
    const std::string garbage = dir.file("garbage.nrrd");
    std::string noise(500, '\0');
    for (std::size_t i = 0; i < noise.size(); ++i) noise[i] = static_cast<char>((i * 131 + 7) & 0xff);
    write_file(garbage, noise);
    EXPECT_INPUT_ERROR(garbage, warpcubes::read_nrrd(garbage), "not a nrrd file");

    const std::string empty = dir.file("empty.nrrd");
    write_file(empty, "");
    EXPECT_INPUT_ERROR(empty, warpcubes::read_nrrd(empty), "not a nrrd file");

    const std::string version = dir.file("version.nrrd");
    write_file(version, "NRRD0009\ntype: uchar\n\n");
    EXPECT_INPUT_ERROR(version, warpcubes::read_nrrd(version), "unsupported nrrd version");

    const std::string line = dir.file("line.nrrd");
    write_file(line, "NRRD0004\ntype: uchar\nthis is not a field\n\n");
    EXPECT_INPUT_ERROR(line, warpcubes::read_nrrd(line), "invalid nrrd header line 3");

    const std::string binary = dir.file("binary.nrrd");
    write_file(binary, std::string("NRRD0004\ntype: uc\0har\n\n", 24));
    EXPECT_INPUT_ERROR(binary, warpcubes::read_nrrd(binary), "binary data in header");

    const std::string missing = dir.file("missing.nrrd");
    write_file(missing, "NRRD0004\ntype: uchar\ndimension: 3\nencoding: raw\n\n" + std::string(60, '\0'));
    EXPECT_INPUT_ERROR(missing, warpcubes::read_nrrd(missing), "missing required field 'sizes'");

    const std::string dimension = dir.file("dimension.nrrd");
    write_file(dimension, "NRRD0004\ntype: uchar\ndimension: three\n\n");
    EXPECT_INPUT_ERROR(dimension, warpcubes::read_nrrd(dimension), "invalid value for 'dimension'");

    const std::string no_data = dir.file("no_data.nhdr");
    write_file(no_data, nrrd_header("uchar", "encoding: raw\n"));
    EXPECT_INPUT_ERROR(no_data, warpcubes::read_nrrd(no_data), "no data");

    const std::string bad_skip = dir.file("bad_skip.nrrd");
    write_file(bad_skip,
               nrrd_header("uchar", "encoding: raw\nbyte skip: -2\n") + "\n" + std::string(60, '\0'));
    EXPECT_INPUT_ERROR(bad_skip, warpcubes::read_nrrd(bad_skip), "invalid value for 'byte skip'");
}

TEST_F(NrrdReader, RejectsMissingFilesAndDirectories) {
    const std::string missing = dir.file("does_not_exist.nrrd");
    EXPECT_INPUT_ERROR(missing, warpcubes::read_nrrd(missing), "cannot open: No such file or directory");

    const std::string folder = dir.file("folder.nrrd");
    fs::create_directories(folder);
    EXPECT_INPUT_ERROR(folder, warpcubes::read_nrrd(folder), "is a directory");

    EXPECT_INPUT_ERROR("/dev/null", warpcubes::read_nrrd("/dev/null"), "not a regular file");

    const std::string detached = dir.file("lost.nhdr");
    write_file(detached, nrrd_header("uchar", "encoding: raw\ndata file: lost.raw\n"));
    EXPECT_INPUT_ERROR(detached, warpcubes::read_nrrd(detached), "data file lost.raw: cannot open");

    const std::string short_data = dir.file("short_data.nhdr");
    write_file(dir.file("short_data.raw"), std::string(10, '\0'));
    write_file(short_data, nrrd_header("uchar", "encoding: raw\ndata file: short_data.raw\n"));
    EXPECT_INPUT_ERROR(short_data, warpcubes::read_nrrd(short_data),
                       "truncated: expected 60 bytes of data, found 10");

    const std::string list = dir.file("bad_list.nhdr");
    write_file(dir.file("a.raw"), std::string(30, '\0'));
    write_file(dir.file("b.raw"), std::string(30, '\0'));
    write_file(list, nrrd_header("uchar", "encoding: raw\ndata file: LIST\na.raw\nb.raw\n"));
    EXPECT_EQ(warpcubes::read_nrrd(list).sample_count(), n_samples);
    const std::string uneven = dir.file("uneven.nhdr");
    write_file(uneven,
               nrrd_header("uchar",
                           "encoding: raw\ndata file: LIST\na.raw\nb.raw\na.raw\nb.raw\na.raw\nb.raw\n"
                           "a.raw\n"));
    EXPECT_INPUT_ERROR(uneven, warpcubes::read_nrrd(uneven), "cannot split");
}

// ---------------------------------------------------------------------------------------------
// NPY

/// An .npy file: magic, version, header dict padded to a multiple of 64 and the data bytes.
std::string make_npy(const std::string& descr, bool fortran, const std::string& shape,
                     const std::string& data, int major = 1) {
    std::string dict = "{'descr': '" + descr + "', 'fortran_order': " + (fortran ? "True" : "False") +
                       ", 'shape': " + shape + ", }";
    const std::size_t prefix = major == 1 ? 10 : 12;
    std::size_t total = prefix + dict.size() + 1;
    dict.append((64 - total % 64) % 64, ' ');
    dict += '\n';
    std::string out = "\x93NUMPY";
    out += static_cast<char>(major);
    out += '\0';
    const std::size_t len = dict.size();
    out += static_cast<char>(len & 0xff);
    out += static_cast<char>((len >> 8) & 0xff);
    if (major != 1) {
        out += static_cast<char>((len >> 16) & 0xff);
        out += static_cast<char>((len >> 24) & 0xff);
    }
    return out + dict + data;
}

class NpyReader : public ::testing::Test {
protected:
    TempDir dir;
};

/// Element [i][j][k] of an (a, b, c) array in C and in Fortran order, and the check that it lands at
/// sample (i, j, k).
template <class T>
void check_npy_layouts(const TempDir& dir, const std::string& descr, bool big, ScalarType type, std::size_t a,
                       std::size_t b, std::size_t c) {
    const auto values = make_samples<T>(a * b * c);
    auto element = [&](std::size_t i, std::size_t j, std::size_t k) { return values[(i * b + j) * c + k]; };
    std::vector<T> c_order(a * b * c), f_order(a * b * c);
    for (std::size_t i = 0; i < a; ++i)
        for (std::size_t j = 0; j < b; ++j)
            for (std::size_t k = 0; k < c; ++k) {
                c_order[(i * b + j) * c + k] = element(i, j, k);
                f_order[i + a * (j + b * k)] = element(i, j, k);
            }
    const std::string shape =
        "(" + std::to_string(a) + ", " + std::to_string(b) + ", " + std::to_string(c) + ")";
    for (bool fortran : {false, true}) {
        SCOPED_TRACE(descr + (fortran ? " fortran" : " c"));
        const std::string path = dir.file("a" + std::to_string(fortran) + descr.substr(1) +
                                          (big ? "b" : "l") + std::to_string(a) + ".npy");
        write_file(path, make_npy(descr, fortran, shape, encode(fortran ? f_order : c_order, big)));
        const Volume v = warpcubes::read_npy(path);
        ASSERT_EQ(v.type(), type);
        ASSERT_EQ(v.dims(), (std::array<std::size_t, 3>{a, b, c}));
        EXPECT_EQ(v.spacing, (std::array<double, 3>{1, 1, 1}));
        EXPECT_EQ(v.origin, (std::array<double, 3>{0, 0, 0}));
        const T* s = static_cast<const T*>(v.data());
        for (std::size_t i = 0; i < a; ++i)
            for (std::size_t j = 0; j < b; ++j)
                for (std::size_t k = 0; k < c; ++k) {
                    const T expected = element(i, j, k);
                    ASSERT_EQ(std::memcmp(&s[i + a * (j + b * k)], &expected, sizeof(T)), 0)
                        << "[" << i << "][" << j << "][" << k << "]";
                }
    }
}

TEST_F(NpyReader, CAndFortranOrderForEveryDtypeAndByteOrder) {
    check_npy_layouts<std::uint8_t>(dir, "|u1", false, ScalarType::u8, 3, 4, 5);
    check_npy_layouts<std::int8_t>(dir, "|i1", false, ScalarType::i8, 3, 4, 5);
    check_npy_layouts<std::uint8_t>(dir, "|b1", false, ScalarType::u8, 3, 4, 5);
    check_npy_layouts<std::uint16_t>(dir, "<u2", false, ScalarType::u16, 3, 4, 5);
    check_npy_layouts<std::uint16_t>(dir, ">u2", true, ScalarType::u16, 3, 4, 5);
    check_npy_layouts<std::int16_t>(dir, "<i2", false, ScalarType::i16, 3, 4, 5);
    check_npy_layouts<std::int16_t>(dir, ">i2", true, ScalarType::i16, 3, 4, 5);
    check_npy_layouts<std::uint32_t>(dir, "<u4", false, ScalarType::u32, 3, 4, 5);
    check_npy_layouts<std::uint32_t>(dir, ">u4", true, ScalarType::u32, 3, 4, 5);
    check_npy_layouts<std::int32_t>(dir, "<i4", false, ScalarType::i32, 3, 4, 5);
    check_npy_layouts<std::int32_t>(dir, ">i4", true, ScalarType::i32, 3, 4, 5);
    check_npy_layouts<float>(dir, "<f4", false, ScalarType::f32, 3, 4, 5);
    check_npy_layouts<float>(dir, ">f4", true, ScalarType::f32, 3, 4, 5);
    check_npy_layouts<double>(dir, "<f8", false, ScalarType::f64, 3, 4, 5);
    check_npy_layouts<double>(dir, ">f8", true, ScalarType::f64, 3, 4, 5);
}

TEST_F(NpyReader, LargerThanOneTransposeTile) {
    check_npy_layouts<float>(dir, "<f4", false, ScalarType::f32, 37, 6, 70);
    check_npy_layouts<std::uint16_t>(dir, ">u2", true, ScalarType::u16, 65, 3, 33);
}

TEST_F(NpyReader, ValueAtIJKIsSampleIJK) {
    // np.arange(24, dtype='<i2').reshape(2, 3, 4): element [i][j][k] = 12 i + 4 j + k.
    std::vector<std::int16_t> arange(24);
    for (int n = 0; n < 24; ++n) arange[n] = static_cast<std::int16_t>(n);
    const std::string path = dir.file("arange.npy");
    write_file(path, make_npy("<i2", false, "(2, 3, 4)", encode(arange, false)));
    const Volume v = warpcubes::read_npy(path);
    ASSERT_EQ(v.dims(), (std::array<std::size_t, 3>{2, 3, 4}));
    for (std::size_t i = 0; i < 2; ++i)
        for (std::size_t j = 0; j < 3; ++j)
            for (std::size_t k = 0; k < 4; ++k) EXPECT_EQ(v.value(i, j, k), double(12 * i + 4 * j + k));
}

TEST_F(NpyReader, FortranOrderIsViewedWithoutCopy) {
    const auto samples = make_samples<float>(n_samples);
    const std::string path = dir.file("fortran.npy");
    write_file(path, make_npy("<f4", true, "(3, 4, 5)", encode(samples, false)));
    Volume v = warpcubes::read_npy(path);
    EXPECT_THROW(v.mutable_data(), warpcubes::RuntimeError); // a view, not an owning copy
    expect_samples(v, samples);
    Volume copy = v; // the viewed bytes stay alive with every copy
    v = Volume();
    expect_samples(copy, samples);
}

TEST_F(NpyReader, HeaderVersions2And3) {
    const auto samples = make_samples<std::uint16_t>(n_samples);
    for (int major : {2, 3}) {
        const std::string path = dir.file(std::string("v").append(std::to_string(major)).append(".npy"));
        write_file(path, make_npy("<u2", true, "(3, 4, 5)", encode(samples, false), major));
        expect_samples(warpcubes::read_npy(path), samples);
    }
}

TEST_F(NpyReader, ToleratesKeyOrderAndPython2Longs) {
    std::string dict = "{\"shape\": (3L, 4L, 5L), \"fortran_order\": True, \"descr\": \"<u2\"}";
    dict += std::string((64 - (10 + dict.size() + 1) % 64) % 64, ' ') + "\n";
    std::string file = std::string("\x93NUMPY\x01\x00", 8);
    file += static_cast<char>(dict.size());
    file += '\0';
    const auto samples = make_samples<std::uint16_t>(n_samples);
    const std::string path = dir.file("order.npy");
    write_file(path, file + dict + encode(samples, false));
    expect_samples(warpcubes::read_npy(path), samples);
}

TEST_F(NpyReader, RejectsBadFiles) {
    const std::string data(8 * n_samples, '\0');
    struct Case {
        std::string bytes;
        const char* fragment;
    };
    const Case cases[] = {
        {make_npy("<f4", false, "(3, 20)", data.substr(0, 240)), "expected a 3d array, got shape (3, 20)"},
        {make_npy("<f4", false, "(1, 3, 4, 5)", data.substr(0, 240)),
         "expected a 3d array, got shape (1, 3, 4, 5)"},
        {make_npy("<f4", false, "(60,)", data.substr(0, 240)), "got shape (60,)"},
        {make_npy("<i8", false, "(3, 4, 5)", data), "unsupported dtype '<i8'"},
        {make_npy("<c8", false, "(3, 4, 5)", data), "unsupported dtype '<c8'"},
        {make_npy("<U3", false, "(3, 4, 5)", data), "unsupported dtype"},
        {make_npy("<f4", false, "(3, 4, 5)", data.substr(0, 239)),
         "truncated: expected 240 bytes of data, found 239"},
        {make_npy("<f4", false, "(3, 4, 5)", data.substr(0, 243)), "file has 3 trailing bytes"},
        {make_npy("<f4", false, "(3, 1, 5)", data.substr(0, 60)), "at least 2"},
        {std::string("\x93NUMPX\x01\x00\x10\x00", 10) + std::string(16, ' '), "not an npy file"},
        {"hello", "not an npy file"},
        {std::string("\x93NUMPY\x04\x00\x10\x00", 10) + std::string(16, ' '), "unsupported npy version 4.0"},
        {std::string("\x93NUMPY\x01\x00\xff\x00", 10) + "{}", "truncated npy header"},
        {std::string("\x93NUMPY\x01\x00\x10\x00", 10) + "{'descr': '<f4',", "invalid npy header"},
        {std::string("\x93NUMPY\x01\x00\x10\x00", 10) + "not a dictionary", "invalid npy header"},
        {std::string("\x93NUMPY\x01\x00\x20\x00", 10) + "{'descr': '<f4', 'shape': (3,)}\n",
         "missing 'fortran_order'"},
    };
    int n = 0;
    for (const Case& c : cases) {
        SCOPED_TRACE(c.fragment);
        const std::string path = dir.file("bad" + std::to_string(n++) + ".npy");
        write_file(path, c.bytes);
        EXPECT_INPUT_ERROR(path, warpcubes::read_npy(path), c.fragment);
    }
    std::string structured = "\x93NUMPY";
    structured += std::string("\x01\x00", 2);
    std::string dict = "{'descr': [('a', '<f4')], 'fortran_order': False, 'shape': (3, 4, 5), }\n";
    structured += static_cast<char>(dict.size());
    structured += '\0';
    const std::string path = dir.file("structured.npy");
    write_file(path, structured + dict + data);
    EXPECT_INPUT_ERROR(path, warpcubes::read_npy(path), "structured");

    const std::string missing = dir.file("missing.npy");
    EXPECT_INPUT_ERROR(missing, warpcubes::read_npy(missing), "cannot open: No such file or directory");
}

// ---------------------------------------------------------------------------------------------
// Raw

class RawReader : public ::testing::Test {
protected:
    TempDir dir;
};

TEST_F(RawReader, ReadsLittleAndBigEndianWithHeader) {
    const auto samples = make_samples<std::int32_t>(n_samples);
    const std::string little = dir.file("little.raw");
    write_file(little, encode(samples, false));
    warpcubes::RawVolumeOptions options;
    options.dims = {nx, ny, nz};
    options.type = ScalarType::i32;
    options.spacing = {0.5, 0.25, 2};
    options.origin = {-1, 2, 3};
    const Volume v = warpcubes::read_raw(little, options);
    expect_samples(v, samples);
    EXPECT_EQ(v.spacing, options.spacing);
    EXPECT_EQ(v.origin, options.origin);

    const auto doubles = make_samples<double>(n_samples);
    const std::string big = dir.file("big.dat");
    write_file(big, std::string(17, 'H') + encode(doubles, true));
    options.type = ScalarType::f64;
    options.big_endian = true;
    options.header_bytes = 17;
    expect_samples(warpcubes::read_raw(big, options), doubles);
}

TEST_F(RawReader, RejectsWrongSizesAndOptions) {
    const std::string path = dir.file("vol.raw");
    write_file(path, std::string(2 * n_samples, '\0'));
    warpcubes::RawVolumeOptions options;
    options.dims = {nx, ny, nz};
    options.type = ScalarType::u16;
    EXPECT_EQ(warpcubes::read_raw(path, options).sample_count(), n_samples);

    options.header_bytes = 2;
    EXPECT_INPUT_ERROR(path, warpcubes::read_raw(path, options),
                       "truncated: expected 120 bytes of data, found 118");
    options.header_bytes = 200;
    EXPECT_INPUT_ERROR(path, warpcubes::read_raw(path, options),
                       "truncated: expected 120 bytes of data, found 0");
    options.header_bytes = 0;
    options.type = ScalarType::u8;
    EXPECT_INPUT_ERROR(path, warpcubes::read_raw(path, options), "file has 60 trailing bytes");
    options.type = ScalarType::u16;
    options.dims = {nx, 1, nz};
    EXPECT_INPUT_ERROR(path, warpcubes::read_raw(path, options), "at least 2");
    options.dims = {0, 0, 0};
    EXPECT_INPUT_ERROR(path, warpcubes::read_raw(path, options), "at least 2");
    options.dims = {nx, ny, nz};
    options.spacing = {1, 0, 1};
    EXPECT_INPUT_ERROR(path, warpcubes::read_raw(path, options), "spacing must be finite and positive");
    options.spacing = {1, std::numeric_limits<double>::quiet_NaN(), 1};
    EXPECT_INPUT_ERROR(path, warpcubes::read_raw(path, options), "spacing must be finite and positive");
    options.spacing = {1, 1, 1};
    options.origin = {0, std::numeric_limits<double>::infinity(), 0};
    EXPECT_INPUT_ERROR(path, warpcubes::read_raw(path, options), "origin must be finite");
    options.origin = {0, 0, 0};
    options.dims = {std::size_t{1} << 40, std::size_t{1} << 40, 2};
    EXPECT_INPUT_ERROR(path, warpcubes::read_raw(path, options), "overflows");

    const std::string missing = dir.file("missing.raw");
    options.dims = {nx, ny, nz};
    EXPECT_INPUT_ERROR(missing, warpcubes::read_raw(missing, options),
                       "cannot open: No such file or directory");
    EXPECT_INPUT_ERROR(dir.path().string(), warpcubes::read_raw(dir.path().string(), options),
                       "is a directory");
}

// ---------------------------------------------------------------------------------------------
// Dispatch

class ReadVolume : public ::testing::Test {
protected:
    TempDir dir;
};

TEST_F(ReadVolume, DispatchesByExtension) {
    const auto samples = make_samples<std::uint8_t>(n_samples);
    const std::string nrrd = dir.file("a.NRRD");
    write_file(nrrd, nrrd_header("uchar", "encoding: raw\n") + "\n" + encode(samples, false));
    expect_samples(warpcubes::read_volume(nrrd), samples);

    write_file(dir.file("b.raw"), encode(samples, false));
    const std::string nhdr = dir.file("b.nhdr");
    write_file(nhdr, nrrd_header("uchar", "encoding: raw\ndata file: b.raw\n"));
    expect_samples(warpcubes::read_volume(nhdr), samples);

    const std::string npy = dir.file("c.Npy");
    write_file(npy, make_npy("|u1", true, "(3, 4, 5)", encode(samples, false)));
    expect_samples(warpcubes::read_volume(npy), samples);
}

TEST_F(ReadVolume, UnknownExtensionAsksForRawOptions) {
    for (const char* name : {"vol.raw", "vol", "vol.nii.bz2", ".npy"}) {
        const std::string path = dir.file(name);
        write_file(path, std::string(60, '\0'));
        EXPECT_INPUT_ERROR(path, warpcubes::read_volume(path),
                           "unknown volume format; for raw data give --dims and --type");
    }
}

TEST_F(ReadVolume, MissingFileNamesPathAndReason) {
    const std::string path = dir.file("nothing.nrrd");
    EXPECT_INPUT_ERROR(path, warpcubes::read_volume(path), path + ": cannot open: No such file or directory");
}

} // namespace
