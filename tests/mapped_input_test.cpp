// Memory-mapped input: large raw, NRRD-raw and Fortran-ordered .npy files are viewed in place (the
// samples live in a read-only mapping of the file, not on the heap), and give the same samples and
// the same mesh as a copy in memory; layouts that cannot be viewed (misaligned, other byte order,
// gzip, C order, small) are read as before.
#include <gtest/gtest.h>

#include "test_files.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

#include "warpcubes/extract.hpp"
#include "warpcubes/read_volume.hpp"

namespace {

using warpcubes::ScalarType;
using warpcubes::Volume;
using warpcubes::testing::TempDir;
using warpcubes::testing::write_file;

/// True when `p` lies in a mapping of the file at `path`, per /proc/self/maps.
bool in_file_mapping(const void* p, const std::string& path) {
    const std::string target = std::filesystem::canonical(path).string();
    const auto address = reinterpret_cast<std::uintptr_t>(p);
    std::ifstream maps("/proc/self/maps");
    std::string line;
    while (std::getline(maps, line)) {
        std::istringstream fields(line);
        std::string range, perms, offset, device, inode, name;
        fields >> range >> perms >> offset >> device >> inode;
        std::getline(fields >> std::ws, name);
        const std::size_t dash = range.find('-');
        const std::uintptr_t lo = std::stoull(range.substr(0, dash), nullptr, 16);
        const std::uintptr_t hi = std::stoull(range.substr(dash + 1), nullptr, 16);
        if (address >= lo && address < hi) return name == target;
    }
    return false;
}

/// True when any mapping of the file at `path` exists in this process.
bool file_is_mapped(const std::string& path) {
    const std::string target = std::filesystem::canonical(path).string();
    std::ifstream maps("/proc/self/maps");
    std::string line;
    while (std::getline(maps, line)) {
        if (line.size() >= target.size() &&
            line.compare(line.size() - target.size(), target.size(), target) == 0)
            return true;
    }
    return false;
}

/// Resident kilobytes of the mapping holding `p`, per /proc/self/smaps (-1 when not found).
long resident_kib(const void* p) {
    const auto address = reinterpret_cast<std::uintptr_t>(p);
    std::ifstream smaps("/proc/self/smaps");
    std::string line;
    bool inside = false;
    while (std::getline(smaps, line)) {
        const std::size_t dash = line.find('-');
        if (dash != std::string::npos && dash > 0 && line.find(' ') > dash &&
            line.find_first_not_of("0123456789abcdef") == dash) {
            const std::uintptr_t lo = std::stoull(line.substr(0, dash), nullptr, 16);
            const std::uintptr_t hi = std::stoull(line.substr(dash + 1), nullptr, 16);
            inside = address >= lo && address < hi;
        } else if (inside && line.rfind("Rss:", 0) == 0) {
            return std::stol(line.substr(4));
        }
    }
    return -1;
}

constexpr std::size_t nx = 256, ny = 256, nz = 272; // 17.8 MB of u8: above the 16 MiB threshold

/// u8 samples of a ball of radius 100 around the centre, falling off linearly: x fastest.
std::string ball_u8() {
    std::string bytes(nx * ny * nz, '\0');
    for (std::size_t k = 0; k < nz; ++k)
        for (std::size_t j = 0; j < ny; ++j)
            for (std::size_t i = 0; i < nx; ++i) {
                const double r = std::hypot(double(i) - 127.3, double(j) - 128.6, double(k) - 135.1);
                const double v = std::clamp(228.0 - r, 0.0, 255.0);
                bytes[i + nx * (j + ny * k)] = static_cast<char>(static_cast<unsigned char>(v));
            }
    return bytes;
}

/// A copy of `bytes` in a fresh owning volume: the reference the mapped volume must agree with.
Volume copy_volume(ScalarType type, std::array<std::size_t, 3> dims, const std::string& bytes) {
    Volume v(type, dims);
    EXPECT_EQ(v.byte_size(), bytes.size());
    std::memcpy(v.mutable_data(), bytes.data(), bytes.size());
    return v;
}

void expect_same_samples(const Volume& v, const std::string& bytes) {
    ASSERT_EQ(v.byte_size(), bytes.size());
    EXPECT_EQ(std::memcmp(v.data(), bytes.data(), bytes.size()), 0);
}

void expect_same_mesh(const Volume& a, const Volume& b, double iso) {
    warpcubes::ExtractOptions o;
    o.iso = iso;
    o.threads = 2;
    const warpcubes::Mesh ma = warpcubes::marching_cubes(a, o);
    const warpcubes::Mesh mb = warpcubes::marching_cubes(b, o);
    EXPECT_GT(ma.triangle_count(), 10000u);
    EXPECT_EQ(ma.positions, mb.positions);
    EXPECT_EQ(ma.triangles, mb.triangles);
}

std::string nrrd_header(const char* type, const std::string& data_file, const std::string& comment) {
    std::string h = "NRRD0004\n# " + comment + "\ntype: " + type +
                    "\ndimension: 3\nsizes: " + std::to_string(nx) + " " + std::to_string(ny) + " " +
                    std::to_string(nz) + "\nencoding: raw\nendian: little\n";
    if (!data_file.empty()) h += "data file: " + data_file + "\n";
    return h + "\n";
}

/// The ball as a raw u8 file of `dir`, large enough to be mapped; returns its path.
std::string write_ball_raw(const TempDir& dir, const std::string& bytes) {
    const std::string path = dir.file("ball.raw");
    write_file(path, bytes);
    return path;
}

Volume read_ball_raw(const std::string& path) {
    warpcubes::RawVolumeOptions o;
    o.dims = {nx, ny, nz};
    o.type = ScalarType::u8;
    return warpcubes::read_raw(path, o);
}

TEST(MappedInput, LargeRawIsMappedAndMeshesLikeACopy) {
    TempDir dir;
    const std::string bytes = ball_u8();
    const std::string path = write_ball_raw(dir, bytes);
    {
        const Volume v = read_ball_raw(path);
        EXPECT_TRUE(in_file_mapping(v.data(), path));
        expect_same_samples(v, bytes);
        expect_same_mesh(v, copy_volume(ScalarType::u8, {nx, ny, nz}, bytes), 100.5);
    }
    // The mapping goes with the last copy of the volume.
    EXPECT_FALSE(file_is_mapped(path));
}

TEST(MappedInput, RawThatCannotBeViewedIsRead) {
    TempDir dir;
    // u16 samples after one header byte: misaligned, so read.
    std::string samples(2 * nx * ny * 130, '\0');
    for (std::size_t n = 0; n < samples.size() / 2; ++n) {
        samples[2 * n] = static_cast<char>(n & 0xff);
        samples[2 * n + 1] = static_cast<char>((n >> 8) & 0xff);
    }
    const std::string misaligned = dir.file("misaligned.raw");
    write_file(misaligned, "H" + samples);
    warpcubes::RawVolumeOptions o;
    o.dims = {nx, ny, 130};
    o.type = ScalarType::u16;
    o.header_bytes = 1;
    const Volume a = warpcubes::read_raw(misaligned, o);
    EXPECT_FALSE(in_file_mapping(a.data(), misaligned));
    EXPECT_EQ(a.value(1000, 3, 7), double((1000 + nx * (3 + ny * 7)) & 0xffff));

    // The same samples stored big-endian: swapped, so read.
    std::string swapped = samples;
    for (std::size_t n = 0; n < swapped.size(); n += 2) std::swap(swapped[n], swapped[n + 1]);
    const std::string big = dir.file("big.raw");
    write_file(big, swapped);
    o.header_bytes = 0;
    o.big_endian = true;
    const Volume b = warpcubes::read_raw(big, o);
    EXPECT_FALSE(in_file_mapping(b.data(), big));
    expect_same_samples(b, samples);

    // A small file is read too.
    const std::string small = dir.file("small.raw");
    write_file(small, samples.substr(0, 2 * 8 * 8 * 8));
    o.dims = {8, 8, 8};
    o.big_endian = false;
    const Volume c = warpcubes::read_raw(small, o);
    EXPECT_FALSE(in_file_mapping(c.data(), small));
}

TEST(MappedInput, NrrdRawAttachedAndDetachedAreMapped) {
    TempDir dir;
    const std::string bytes = ball_u8();
    const Volume reference = copy_volume(ScalarType::u8, {nx, ny, nz}, bytes);

    const std::string attached = dir.file("ball.nrrd");
    write_file(attached, nrrd_header("uchar", "", "attached") + bytes);
    const Volume a = warpcubes::read_nrrd(attached);
    EXPECT_TRUE(in_file_mapping(a.data(), attached));
    expect_same_samples(a, bytes);
    expect_same_mesh(a, reference, 100.5);

    const std::string header = dir.file("ball.nhdr");
    write_file(header, nrrd_header("uchar", "ball.data", "detached"));
    write_file(dir.file("ball.data"), bytes);
    const Volume d = warpcubes::read_nrrd(header);
    EXPECT_TRUE(in_file_mapping(d.data(), dir.file("ball.data")));
    expect_same_samples(d, bytes);
}

TEST(MappedInput, NrrdFloatIsMappedOnlyWhenAligned) {
    TempDir dir;
    std::string floats(4 * nx * ny * 80, '\0');
    for (std::size_t n = 0; n < floats.size() / 4; ++n) {
        const float f = static_cast<float>(n % 1000) * 0.5f;
        std::memcpy(&floats[4 * n], &f, 4);
    }
    auto header = [&](const std::string& comment) {
        return "NRRD0004\n# " + comment + "\ntype: float\ndimension: 3\nsizes: " + std::to_string(nx) + " " +
               std::to_string(ny) + " 80\nencoding: raw\nendian: little\n\n";
    };
    // Pad the comment so that the data start at a multiple of 4, then at 4k + 2.
    std::string comment = "x";
    while (header(comment).size() % 4 != 0) comment += 'x';
    const std::string aligned = dir.file("aligned.nrrd");
    write_file(aligned, header(comment) + floats);
    const Volume a = warpcubes::read_nrrd(aligned);
    EXPECT_TRUE(in_file_mapping(a.data(), aligned));
    expect_same_samples(a, floats);

    const std::string misaligned = dir.file("misaligned.nrrd");
    write_file(misaligned, header(comment + "xx") + floats);
    const Volume m = warpcubes::read_nrrd(misaligned);
    EXPECT_FALSE(in_file_mapping(m.data(), misaligned));
    expect_same_samples(m, floats);
}

/// A version 1.0 .npy file of `descr` with the given shape.
std::string npy(const std::string& descr, bool fortran, std::array<std::size_t, 3> shape,
                const std::string& data) {
    std::string dict = "{'descr': '" + descr + "', 'fortran_order': " + (fortran ? "True" : "False") +
                       ", 'shape': (" + std::to_string(shape[0]) + ", " + std::to_string(shape[1]) + ", " +
                       std::to_string(shape[2]) + "), }";
    while ((10 + dict.size() + 1) % 64 != 0) dict += ' ';
    dict += '\n';
    std::string out = "\x93NUMPY";
    out += '\x01';
    out += '\x00';
    out += static_cast<char>(dict.size() & 0xff);
    out += static_cast<char>(dict.size() >> 8);
    return out + dict + data;
}

TEST(MappedInput, FortranNpyIsMappedCOrderIsTransposed) {
    TempDir dir;
    const std::string bytes = ball_u8();
    const std::string fortran = dir.file("fortran.npy");
    write_file(fortran, npy("|u1", true, {nx, ny, nz}, bytes));
    const Volume f = warpcubes::read_npy(fortran);
    EXPECT_TRUE(in_file_mapping(f.data(), fortran));
    expect_same_samples(f, bytes);
    expect_same_mesh(f, copy_volume(ScalarType::u8, {nx, ny, nz}, bytes), 100.5);

    // The same array in C order: element [i][j][k] at (i * ny + j) * nz + k.
    std::string c_order(bytes.size(), '\0');
    for (std::size_t i = 0; i < nx; ++i)
        for (std::size_t j = 0; j < ny; ++j)
            for (std::size_t k = 0; k < nz; ++k)
                c_order[(i * ny + j) * nz + k] = bytes[i + nx * (j + ny * k)];
    const std::string c_path = dir.file("c_order.npy");
    write_file(c_path, npy("|u1", false, {nx, ny, nz}, c_order));
    const Volume c = warpcubes::read_npy(c_path);
    EXPECT_FALSE(in_file_mapping(c.data(), c_path));
    expect_same_samples(c, bytes);
    EXPECT_FALSE(file_is_mapped(c_path)); // the transposition's source mapping is gone
}

TEST(MappedInput, ReleasedPagesLeaveTheProcessAndReadBackTheSame) {
    TempDir dir;
    const std::string bytes = ball_u8();
    const std::string path = write_ball_raw(dir, bytes);
    const Volume v = read_ball_raw(path);
    ASSERT_TRUE(in_file_mapping(v.data(), path));
    expect_same_samples(v, bytes); // touches every page
    const long before = resident_kib(v.data());
    EXPECT_GT(before, long(bytes.size() / 1024) * 9 / 10);
    v.release_resident_pages();
    const long after = resident_kib(v.data());
    EXPECT_LT(after, 64) << "resident before " << before << " KiB";
    expect_same_samples(v, bytes); // read from the file again
    // Half the layers, then the rest.
    v.release_resident_pages(0, nz / 2);
    const long half = resident_kib(v.data());
    EXPECT_GT(half, long(bytes.size() / 1024) * 4 / 10);
    EXPECT_LT(half, long(bytes.size() / 1024) * 6 / 10);
    v.release_resident_pages(nz / 2, nz);
    EXPECT_LT(resident_kib(v.data()), 64);
    expect_same_samples(v, bytes);
    // A volume in memory is left alone.
    const Volume copy = copy_volume(ScalarType::u8, {nx, ny, nz}, bytes);
    copy.release_resident_pages();
    expect_same_samples(copy, bytes);
}

TEST(MappedInput, MarchingCubesGivesBackTheLayersItIsDoneWithAndTheMeshIsTheSame) {
    TempDir dir;
    const std::string bytes = ball_u8();
    const std::string path = write_ball_raw(dir, bytes);
    const Volume v = read_ball_raw(path);
    ASSERT_TRUE(in_file_mapping(v.data(), path));
    const Volume copy = copy_volume(ScalarType::u8, {nx, ny, nz}, bytes);
    for (unsigned threads : {1u, 3u}) {
        warpcubes::ExtractOptions o;
        o.iso = 100.5;
        o.threads = threads;
        const warpcubes::Mesh expected = warpcubes::marching_cubes(copy, o);
        o.release_samples = true;
        expect_same_samples(v, bytes); // every page resident again
        const warpcubes::Mesh m = warpcubes::marching_cubes(v, o);
        EXPECT_LT(resident_kib(v.data()), 64 + long(threads) * long(nx * ny / 1024) * 2) << threads;
        EXPECT_EQ(m.positions, expected.positions) << threads;
        EXPECT_EQ(m.triangles, expected.triangles) << threads;
    }
}

} // namespace
