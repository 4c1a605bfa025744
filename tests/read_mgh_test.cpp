// FreeSurfer MGH/MGZ reader. The files are built here byte by byte from the published layout
// (big-endian header of 284 bytes, samples x fastest, frames one after another), and every sample and
// the world position of every grid corner are checked against what the header says.
#include <gtest/gtest.h>

#include <zlib.h>

#include <array>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <string>
#include <vector>

#include "input_error.hpp"
#include "test_files.hpp"
#include "warpcubes/read_volume.hpp"

namespace {

using warpcubes::AnatomicalSpace;
using warpcubes::ScalarType;
using warpcubes::Volume;
using warpcubes::testing::TempDir;
using warpcubes::testing::write_file;

template <class T> void put_big(std::string& out, std::size_t at, T value) {
    unsigned char b[sizeof(T)];
    std::memcpy(b, &value, sizeof(T));
    for (std::size_t k = 0; k < sizeof(T); ++k) out[at + k] = static_cast<char>(b[sizeof(T) - 1 - k]);
}

struct MghGeometry {
    bool good_ras = true;
    std::array<float, 3> delta{1, 1, 1};
    std::array<std::array<float, 3>, 3> cosines{{{1, 0, 0}, {0, 1, 0}, {0, 0, 1}}}; // per index axis
    std::array<float, 3> centre{0, 0, 0};
};

/// An MGH file of `frames` volumes of `dims`; sample n of frame f (x fastest) is sample(f, n).
template <class T, class Sample>
std::string mgh_bytes(int type_code, std::array<int, 3> dims, int frames, const MghGeometry& g,
                      Sample&& sample, std::int32_t version = 1) {
    std::string out(284, '\0');
    put_big<std::int32_t>(out, 0, version);
    for (int a = 0; a < 3; ++a) put_big<std::int32_t>(out, 4 + 4 * std::size_t(a), dims[a]);
    put_big<std::int32_t>(out, 16, frames);
    put_big<std::int32_t>(out, 20, type_code);
    put_big<std::int16_t>(out, 28, g.good_ras ? 1 : 0);
    for (std::size_t a = 0; a < 3; ++a) {
        put_big<float>(out, 30 + 4 * a, g.delta[a]);
        for (std::size_t r = 0; r < 3; ++r) put_big<float>(out, 42 + 12 * a + 4 * r, g.cosines[a][r]);
        put_big<float>(out, 78 + 4 * a, g.centre[a]);
    }
    const std::size_t n = std::size_t(dims[0]) * std::size_t(dims[1]) * std::size_t(dims[2]);
    for (int f = 0; f < frames; ++f)
        for (std::size_t i = 0; i < n; ++i) {
            std::string b(sizeof(T), '\0');
            put_big<T>(b, 0, sample(f, i));
            out += b;
        }
    // What FreeSurfer writes after the samples: TR, flip angle, TE, TI, FoV, then tags.
    out += std::string(5 * 4, '\x01') + std::string(12, '\x7f');
    return out;
}

std::string gzip(const std::string& bytes) {
    z_stream zs{};
    EXPECT_EQ(deflateInit2(&zs, 6, Z_DEFLATED, 15 + 16, 8, Z_DEFAULT_STRATEGY), Z_OK);
    std::string out(deflateBound(&zs, uLong(bytes.size())) + 64, '\0');
    zs.next_in = reinterpret_cast<Bytef*>(const_cast<char*>(bytes.data()));
    zs.avail_in = uInt(bytes.size());
    zs.next_out = reinterpret_cast<Bytef*>(out.data());
    zs.avail_out = uInt(out.size());
    EXPECT_EQ(deflate(&zs, Z_FINISH), Z_STREAM_END);
    out.resize(zs.total_out);
    deflateEnd(&zs);
    return out;
}

/// world(i, j, k) = centre + sum over axes a of cosines[a] * delta[a] * (index[a] - dims[a] / 2).
std::array<double, 3> expected_world(const MghGeometry& g, std::array<int, 3> dims,
                                     std::array<double, 3> index) {
    std::array<double, 3> p{};
    for (int r = 0; r < 3; ++r) {
        p[r] = g.centre[r];
        for (int a = 0; a < 3; ++a) p[r] += double(g.cosines[a][r]) * g.delta[a] * (index[a] - dims[a] / 2.0);
    }
    return p;
}

void expect_corners_at(const Volume& v, const MghGeometry& g, std::array<int, 3> dims) {
    const auto to_world = v.grid_to_world();
    for (int corner = 0; corner < 8; ++corner) {
        const std::array<double, 3> index{double(corner & 1 ? dims[0] - 1 : 0),
                                          double(corner & 2 ? dims[1] - 1 : 0),
                                          double(corner & 4 ? dims[2] - 1 : 0)};
        const auto got = to_world(index), want = expected_world(g, dims, index);
        for (int r = 0; r < 3; ++r) EXPECT_NEAR(got[r], want[r], 1e-9 * (1 + std::abs(want[r]))) << corner;
    }
}

TEST(MghReader, ReadsEveryTypeSampleBySampleAndPlacesTheGrid) {
    TempDir dir;
    const std::array<int, 3> dims{3, 4, 5};
    MghGeometry g; // a turned, anisotropic grid: about z by 30 degrees, then y flipped
    const float c = std::cos(0.5235988f), s = std::sin(0.5235988f);
    g.cosines = {{{c, s, 0}, {s, -c, 0}, {0, 0, 1}}};
    g.delta = {0.5f, 1.25f, 2.0f};
    g.centre = {10.5f, -20.25f, 3.0f};
    auto value = [](int f, std::size_t i) {
        return double(i % 7) * 3.0 + double(f) * 100.0 + double(i) / 8.0;
    };
    // Writes the file of samples sample(f, i) of type T and checks both frames against them.
    auto check = [&](const std::string& name, int code, ScalarType type, auto sample, bool compressed) {
        using T = decltype(sample(0, 0));
        const std::string path = dir.file(name);
        const std::string bytes = mgh_bytes<T>(code, dims, 2, g, sample);
        write_file(path, compressed ? gzip(bytes) : bytes);
        for (int f = 0; f < 2; ++f) {
            const Volume v = warpcubes::read_mgh(path, std::size_t(f));
            ASSERT_EQ(v.type(), type) << name;
            ASSERT_EQ(v.dims(), (std::array<std::size_t, 3>{3, 4, 5}));
            EXPECT_EQ(v.file_volumes, 2u);
            EXPECT_EQ(v.space, AnatomicalSpace::ras);
            for (std::size_t i = 0; i < v.sample_count(); ++i)
                ASSERT_EQ(v.value(i), double(sample(f, i))) << name << " frame " << f << " sample " << i;
            expect_corners_at(v, g, dims);
        }
    };
    check(
        "u8.mgh", 0, ScalarType::u8, [&](int f, std::size_t i) { return std::uint8_t(value(f, i)); }, false);
    check(
        "i16.mgh", 4, ScalarType::i16, [&](int f, std::size_t i) { return std::int16_t(-value(f, i)); },
        false);
    check(
        "u16.mgh", 10, ScalarType::u16,
        [&](int f, std::size_t i) { return std::uint16_t(value(f, i) * 200); }, false);
    check(
        "i32.mgh", 1, ScalarType::i32,
        [&](int f, std::size_t i) { return std::int32_t(value(f, i) * -70000); }, false);
    check(
        "f32.mgz", 3, ScalarType::f32, [&](int f, std::size_t i) { return float(value(f, i)); }, true);
    check(
        "i16.mgz", 4, ScalarType::i16, [&](int f, std::size_t i) { return std::int16_t(value(f, i) * 9); },
        true);
}

TEST(MghReader, SamplesKeepTheirSignAndByteOrder) {
    TempDir dir;
    const std::array<int, 3> dims{2, 2, 2};
    const std::int16_t values[8] = {-32768, -2, -1, 0, 1, 255, 256, 32767};
    const std::string path = dir.file("signs.mgh");
    write_file(path, mgh_bytes<std::int16_t>(4, dims, 1, MghGeometry{},
                                             [&](int, std::size_t i) { return values[i]; }));
    const Volume v = warpcubes::read_mgh(path);
    for (std::size_t i = 0; i < 8; ++i) EXPECT_EQ(v.value(i), values[i]) << i;
    // A float pattern whose bytes all differ.
    const std::string fpath = dir.file("f.mgz");
    write_file(fpath, gzip(mgh_bytes<float>(3, dims, 1, MghGeometry{}, [](int, std::size_t i) {
                   return i == 0 ? -1.5e-7f : 1234.5678f * float(i);
               })));
    const Volume f = warpcubes::read_mgh(fpath);
    EXPECT_EQ(f.value(0), double(-1.5e-7f));
    EXPECT_EQ(f.value(7), double(1234.5678f * 7.0f));
}

TEST(MghReader, WithoutGoodRasTheGridIsFreeSurfersCoronalDefault) {
    TempDir dir;
    const std::array<int, 3> dims{4, 6, 8};
    MghGeometry stored; // written in the file, but not to be used: the flag says the fields are not valid
    stored.good_ras = false;
    stored.delta = {3, 3, 3};
    stored.centre = {50, 50, 50};
    const std::string path = dir.file("default.mgh");
    write_file(path, mgh_bytes<std::uint8_t>(0, dims, 1, stored,
                                             [](int, std::size_t i) { return std::uint8_t(i); }));
    const Volume v = warpcubes::read_mgh(path);
    MghGeometry lia; // x toward the left, y toward inferior, z toward anterior; 1 mm; centred on 0
    lia.cosines = {{{-1, 0, 0}, {0, 0, -1}, {0, 1, 0}}};
    expect_corners_at(v, lia, dims);
    EXPECT_EQ(v.space, AnatomicalSpace::none);
    // World (0, 0, 0) is the point at half the extents: index (2, 3, 4).
    const auto o = v.grid_to_world()({2, 3, 4});
    for (double x : o) EXPECT_NEAR(x, 0.0, 1e-12);
}

TEST(MghReader, VersionWithAnIntentIsRead) {
    TempDir dir;
    const std::array<int, 3> dims{2, 2, 2};
    const std::string path = dir.file("intent.mgz");
    write_file(path,
               gzip(mgh_bytes<float>(
                   3, dims, 1, MghGeometry{}, [](int, std::size_t i) { return float(i); }, (3 << 8) | 1)));
    EXPECT_EQ(warpcubes::read_mgh(path).value(5), 5.0);
}

TEST(MghReader, ReadVolumeKnowsTheExtensions) {
    TempDir dir;
    const std::array<int, 3> dims{2, 3, 2};
    const std::string plain = mgh_bytes<std::uint8_t>(0, dims, 1, MghGeometry{},
                                                      [](int, std::size_t i) { return std::uint8_t(i); });
    for (const char* name : {"a.mgh", "b.MGZ", "c.mgh.gz", "d.mgz"}) {
        const std::string path = dir.file(name);
        // .mgz and .mgh.gz are gzip-compressed; one .mgz here is not, and is read by its magic.
        const bool compressed = std::string(name) != "a.mgh" && std::string(name) != "d.mgz";
        write_file(path, compressed ? gzip(plain) : plain);
        const Volume v = warpcubes::read_volume(path);
        EXPECT_EQ(v.value(11), 11.0) << name;
    }
}

TEST(MghReader, BadFilesAreRefusedWithOneLine) {
    TempDir dir;
    const std::array<int, 3> dims{2, 2, 2};
    auto u8 = [](int, std::size_t i) { return std::uint8_t(i); };
    struct Case {
        std::string name, bytes, fragment;
    };
    std::vector<Case> cases;
    cases.push_back({"version.mgh", mgh_bytes<std::uint8_t>(0, dims, 1, MghGeometry{}, u8, 2),
                     "not an MGH file (version 2"});
    cases.push_back({"short.mgh", std::string(40, '\0'), "truncated header"});
    cases.push_back(
        {"long.mgh", mgh_bytes<std::uint8_t>(2, dims, 1, MghGeometry{}, u8), "unsupported type MRI_LONG"});
    cases.push_back({"tensor.mgh", mgh_bytes<std::uint8_t>(6, dims, 1, MghGeometry{}, u8),
                     "unsupported type MRI_TENSOR"});
    cases.push_back(
        {"type99.mgh", mgh_bytes<std::uint8_t>(99, dims, 1, MghGeometry{}, u8), "unknown type 99"});
    cases.push_back(
        {"zero.mgh", mgh_bytes<std::uint8_t>(0, {2, 0, 2}, 1, MghGeometry{}, u8), "invalid height 0"});
    cases.push_back(
        {"frames.mgh", mgh_bytes<std::uint8_t>(0, dims, 0, MghGeometry{}, u8), "invalid frames 0"});
    cases.push_back({"flat.mgh", mgh_bytes<std::uint8_t>(0, {2, 2, 1}, 1, MghGeometry{}, u8), "at least 2"});
    std::string truncated =
        mgh_bytes<float>(3, dims, 1, MghGeometry{}, [](int, std::size_t) { return 1.0f; });
    truncated.resize(284 + 20);
    cases.push_back({"truncated.mgh", truncated, "truncated"});
    cases.push_back({"truncated.mgz", gzip(truncated), "truncated"});
    cases.push_back(
        {"garbage.mgz", std::string("\x1f\x8b\x08\x00garbage", 11) + std::string(300, 'x'), "gzip"});
    MghGeometry singular;
    singular.cosines = {{{1, 0, 0}, {1, 0, 0}, {0, 0, 1}}};
    cases.push_back({"singular.mgh", mgh_bytes<std::uint8_t>(0, dims, 1, singular, u8), ""});
    MghGeometry zero_size;
    zero_size.delta = {1, 0, 1};
    cases.push_back({"zero_size.mgh", mgh_bytes<std::uint8_t>(0, dims, 1, zero_size, u8), "spacing"});
    MghGeometry nan_centre;
    nan_centre.centre = {0, std::nanf(""), 0};
    cases.push_back({"nan.mgh", mgh_bytes<std::uint8_t>(0, dims, 1, nan_centre, u8), "not finite"});
    for (const Case& c : cases) {
        const std::string path = dir.file(c.name);
        write_file(path, c.bytes);
        EXPECT_INPUT_ERROR(path, warpcubes::read_mgh(path), c.fragment);
    }
    const std::string four = dir.file("four.mgh");
    write_file(four, mgh_bytes<std::uint8_t>(0, dims, 3, MghGeometry{}, u8));
    EXPECT_INPUT_ERROR(four, warpcubes::read_mgh(four),
                       "a 4d file of 3 volumes: choose one with --frame N (0 to 2)");
    EXPECT_INPUT_ERROR(four, warpcubes::read_mgh(four, 3), "--frame 3 is past the last volume");
}

} // namespace
