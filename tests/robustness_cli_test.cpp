// The CLI on hostile data and hostile output targets: NaN and infinite samples through extraction,
// warping and every writer; --iso outside the data range; output folders that are missing, a
// directory in place of the file, a full disk and a file size limit. Every failure must exit 1 with
// one line on stderr and leave no file, complete or partial, behind.
#include <gtest/gtest.h>

#include <signal.h>
#include <sys/mount.h>
#include <sys/resource.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <limits>
#include <sstream>
#include <string>
#include <vector>

#include "cli_process.hpp"
#include "test_files.hpp"

namespace fs = std::filesystem;
using warpcubes::testing::ProcessResult;
using warpcubes::testing::TempDir;

namespace {

ProcessResult cli(const std::vector<std::string>& args, const TempDir& scratch,
                  const std::function<void()>& in_child = {}) {
    return warpcubes::testing::run_process(WARPCUBES_CLI, args, scratch.path().string(), 120, in_child);
}

/// n^3 f32 samples of a ball of radius n/3 (1 inside, 0 outside, linear in between), with NaN, +Inf
/// and -Inf written over every 7th, 11th and 13th sample.
void write_hostile_ball(const std::string& path, int n) {
    std::vector<float> s;
    const double c = (n - 1) / 2.0;
    for (int k = 0; k < n; ++k)
        for (int j = 0; j < n; ++j)
            for (int i = 0; i < n; ++i) {
                const double r = std::sqrt((i - c) * (i - c) + (j - c) * (j - c) + (k - c) * (k - c));
                s.push_back(static_cast<float>(std::clamp(n / 3.0 - r + 0.5, 0.0, 1.0)));
            }
    for (std::size_t m = 0; m < s.size(); m += 7) s[m] = std::numeric_limits<float>::quiet_NaN();
    for (std::size_t m = 3; m < s.size(); m += 11) s[m] = std::numeric_limits<float>::infinity();
    for (std::size_t m = 5; m < s.size(); m += 13) s[m] = -std::numeric_limits<float>::infinity();
    std::FILE* f = std::fopen(path.c_str(), "wb");
    ASSERT_NE(f, nullptr);
    ASSERT_EQ(std::fwrite(s.data(), sizeof(float), s.size(), f), s.size());
    std::fclose(f);
}

/// The numbers on the "v" and "vn" lines of an OBJ, or on the vertex lines of an ASCII PLY
/// (x y z nx ny nz), split into positions and normals.
void vertex_numbers(const std::string& text, bool obj, std::vector<double>& positions,
                    std::vector<double>& normals) {
    std::istringstream in(text);
    std::string line;
    bool in_vertices = false;
    std::size_t vertices_left = 0;
    while (std::getline(in, line)) {
        bool take = false, normal = false;
        if (obj) {
            take = line.rfind("v ", 0) == 0 || line.rfind("vn ", 0) == 0;
            normal = line.rfind("vn ", 0) == 0;
            if (take) line = line.substr(line.find(' ') + 1);
        } else if (line.rfind("element vertex ", 0) == 0) {
            vertices_left = std::stoul(line.substr(15));
        } else if (line == "end_header") {
            in_vertices = true;
            continue;
        } else if (in_vertices && vertices_left > 0) {
            take = true;
            --vertices_left;
        }
        if (!take) continue;
        std::istringstream words(line);
        std::string w;
        for (int n = 0; words >> w; ++n)
            ((normal || n >= 3) ? normals : positions).push_back(std::strtod(w.c_str(), nullptr));
    }
}

std::vector<std::string> entries(const fs::path& dir) {
    std::vector<std::string> names;
    for (const auto& e : fs::directory_iterator(dir)) names.push_back(e.path().filename().string());
    return names;
}

void expect_one_line_failure(const ProcessResult& r, const std::string& fragment) {
    EXPECT_EQ(r.status, 1) << r.err;
    EXPECT_EQ(r.err.find('\n'), r.err.size() - 1) << r.err;
    EXPECT_NE(r.err.find(fragment), std::string::npos) << r.err;
}

} // namespace

TEST(NonFinite, NanAndInfinitiesGiveOnlyFiniteCoordinatesThroughWarpAndWriters) {
    TempDir dir;
    const int n = 20;
    write_hostile_ball(dir.file("ball.raw"), n);
    const std::string dims = std::to_string(n) + "," + std::to_string(n) + "," + std::to_string(n);
    for (const char* topology : {"classic", "mc33"}) {
        for (const char* name : {"ball.obj", "ball.ply"}) {
            SCOPED_TRACE(std::string(topology) + " " + name);
            const std::string out = dir.file(name);
            const auto r = cli({"extract", dir.file("ball.raw"), "--dims", dims, "--type", "f32", "--iso",
                                "0.5", "--topology", topology, "--normals", "--ascii", "-o", out, "--stats",
                                dir.file("ball.json")},
                               dir);
            ASSERT_EQ(r.status, 0) << r.err;
            EXPECT_NE(r.out.find("bound B <= 1.5: met"), std::string::npos) << r.out;
            std::vector<double> positions, normals;
            vertex_numbers(warpcubes::testing::slurp(out), name[5] == 'o', positions, normals);
            EXPECT_GT(positions.size(), 300u);
            EXPECT_EQ(normals.size(), positions.size());
            for (double x : normals) ASSERT_TRUE(std::isfinite(x)) << "non-finite normal in " << name;
            for (double x : positions) {
                ASSERT_TRUE(std::isfinite(x)) << "non-finite position in " << name;
                // Inside the grid's box.
                EXPECT_GE(x, -1e-6);
                EXPECT_LE(x, n - 1 + 1e-6);
            }
            const std::string json = warpcubes::testing::slurp(dir.file("ball.json"));
            EXPECT_EQ(json.find("nan"), std::string::npos) << json;
            EXPECT_EQ(json.find("inf"), std::string::npos) << json;
        }
    }
}

TEST(NonFinite, ANanSampleIsOutside) {
    // All samples 1 (inside at iso 0.5) except one NaN in the middle: the six grid edges at the NaN
    // sample are the only crossed ones, so plain Marching Cubes gives exactly six vertices.
    TempDir dir;
    std::vector<float> s(5 * 5 * 5, 1.0f);
    s[2 + 5 * (2 + 5 * 2)] = std::numeric_limits<float>::quiet_NaN();
    std::FILE* f = std::fopen(dir.file("v.raw").c_str(), "wb");
    ASSERT_NE(f, nullptr);
    std::fwrite(s.data(), sizeof(float), s.size(), f);
    std::fclose(f);
    const auto r = cli({"extract", dir.file("v.raw"), "--dims", "5,5,5", "--type", "f32", "--iso", "0.5",
                        "--no-warp", "-o", dir.file("v.off"), "--quiet"},
                       dir);
    ASSERT_EQ(r.status, 0) << r.err;
    std::istringstream off(warpcubes::testing::slurp(dir.file("v.off")));
    std::string magic, line;
    std::size_t vertices = 0, faces = 0;
    off >> magic;
    while (off >> std::ws && off.peek() == '#') std::getline(off, line);
    off >> vertices >> faces;
    EXPECT_EQ(vertices, 6u);
    EXPECT_EQ(faces, 8u);
}

TEST(IsoOutsideRange, EmptyMeshOneWarningExitZero) {
    TempDir dir;
    for (const char* iso : {"2", "-1", "0"}) {
        // The sphere field lies in [0, 1]-ish; iso 0 puts every sample inside (value >= iso).
        SCOPED_TRACE(iso);
        std::vector<float> s(4 * 4 * 4);
        for (std::size_t m = 0; m < s.size(); ++m) s[m] = float(m % 5) / 4.0f;
        std::FILE* f = std::fopen(dir.file("v.raw").c_str(), "wb");
        ASSERT_NE(f, nullptr);
        std::fwrite(s.data(), sizeof(float), s.size(), f);
        std::fclose(f);
        const std::string out = dir.file("empty.ply");
        const auto r = cli({"extract", dir.file("v.raw"), "--dims", "4,4,4", "--type", "f32", "--iso", iso,
                            "-o", out, "--quiet"},
                           dir);
        EXPECT_EQ(r.status, 0) << r.err;
        EXPECT_EQ(r.err.find('\n'), r.err.size() - 1) << r.err;
        EXPECT_EQ(r.err.rfind("warpcubes: warning: ", 0), 0u) << r.err;
        EXPECT_NE(r.err.find("outside the data range [0, 1]"), std::string::npos) << r.err;
        const std::string ply = warpcubes::testing::slurp(out);
        EXPECT_NE(ply.find("element vertex 0\n"), std::string::npos);
        EXPECT_NE(ply.find("element face 0\n"), std::string::npos);
        fs::remove(out);
    }
    // Inside the range: no warning.
    const auto r =
        cli({"extract", "--field", "sphere:16", "--iso", "0.2", "-o", dir.file("s.ply"), "--quiet"}, dir);
    EXPECT_EQ(r.status, 0);
    EXPECT_EQ(r.err, "");
}

TEST(OutputFailure, MissingFolderAndDirectoryInPlaceOfTheFile) {
    TempDir dir;
    const auto missing =
        cli({"extract", "--field", "sphere:16", "-o", dir.file("no/such/folder/m.ply")}, dir);
    expect_one_line_failure(missing, "cannot write");
    fs::create_directory(dir.file("taken.ply"));
    const auto taken = cli({"extract", "--field", "sphere:16", "-o", dir.file("taken.ply"), "--quiet"}, dir);
    expect_one_line_failure(taken, "taken.ply");
    EXPECT_TRUE(fs::is_directory(dir.file("taken.ply")));
    EXPECT_TRUE(fs::is_empty(dir.file("taken.ply")));
    const auto slash =
        cli({"extract", "--field", "sphere:16", "-o", dir.file("x.ply") + "/", "--quiet"}, dir);
    EXPECT_NE(slash.status, 0);
    // Only the folder made above is left: no temporary file.
    EXPECT_EQ(entries(dir.path()), std::vector<std::string>{"taken.ply"});
}

TEST(OutputFailure, StatsThatCannotBeWrittenLeaveNoMesh) {
    TempDir dir;
    const auto r = cli({"extract", "--field", "sphere:16", "-o", dir.file("m.ply"), "--stats",
                        dir.file("no/such/folder/s.json"), "--quiet"},
                       dir);
    expect_one_line_failure(r, "s.json");
    EXPECT_TRUE(entries(dir.path()).empty());
}

TEST(OutputFailure, FileSizeLimitLeavesNoPartialFile) {
    TempDir dir, out;
    for (const char* name : {"g.ply", "g.obj", "g.stl", "g.off"}) {
        SCOPED_TRACE(name);
        const auto r =
            cli({"extract", "--field", "gyroid:48", "--no-warp", "-o", out.file(name), "--quiet"}, dir, [] {
                ::signal(SIGXFSZ, SIG_IGN); // write() then fails with EFBIG instead of killing the process
                const struct rlimit limit { 65536, 65536 };
                ::setrlimit(RLIMIT_FSIZE, &limit);
            });
        expect_one_line_failure(r, "cannot write");
        EXPECT_TRUE(entries(out.path()).empty());
    }
}

TEST(OutputFailure, FullDiskLeavesNoPartialFile) {
    TempDir dir, disk;
    if (::mount("tmpfs", disk.path().c_str(), "tmpfs", 0, "size=64k") != 0)
        GTEST_SKIP() << "cannot mount a small tmpfs here (needs root)";
    struct Unmount {
        std::string path;
        ~Unmount() { ::umount(path.c_str()); }
    } unmount{disk.path().string()};
    for (const char* name : {"g.ply", "g.obj"}) {
        SCOPED_TRACE(name);
        const auto r =
            cli({"extract", "--field", "gyroid:48", "--no-warp", "-o", disk.file(name), "--quiet"}, dir);
        expect_one_line_failure(r, "No space left on device");
        EXPECT_TRUE(entries(disk.path()).empty());
    }
}
