// Binary PLY and STL write throughput against one write() of the same number of bytes.
//   warpcubes_write_bench DIR [DIR...] [--triangles N]      (default 20 M triangles)
// The mesh is a wavy height field on a square grid (two triangles per cell), built in memory first.
// Each file is written 3 times and the best time kept; "one write()" writes a buffer of the same
// size with one write() call into a new file. None of the times includes fsync: they measure the
// page cache, which is what a user waiting for the command sees; the README gives the disk's own
// O_DIRECT speed next to them.
#include <fcntl.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <memory>
#include <string>
#include <vector>

#include "warpcubes/pipeline.hpp"
#include "warpcubes/write_mesh.hpp"

using namespace warpcubes;

namespace {

Mesh height_field(std::size_t triangles) {
    const std::size_t n = static_cast<std::size_t>(std::sqrt(double(triangles) / 2)) + 1; // vertices per side
    Mesh m;
    m.positions.resize(3 * n * n);
    for (std::size_t j = 0; j < n; ++j)
        for (std::size_t i = 0; i < n; ++i) {
            float* p = &m.positions[3 * (i + n * j)];
            p[0] = static_cast<float>(i) * 0.37f;
            p[1] = static_cast<float>(j) * 0.37f;
            p[2] = static_cast<float>(std::sin(0.01 * double(i)) * std::cos(0.013 * double(j)) * 40.0);
        }
    m.triangles.reserve(6 * (n - 1) * (n - 1));
    for (std::size_t j = 0; j + 1 < n; ++j)
        for (std::size_t i = 0; i + 1 < n; ++i) {
            const auto a = static_cast<std::uint32_t>(i + n * j), b = a + 1,
                       c = a + static_cast<std::uint32_t>(n), d = c + 1;
            m.triangles.insert(m.triangles.end(), {a, b, d, a, d, c});
        }
    return m;
}

double raw_write(const std::string& path, const char* data, std::size_t n) {
    const double t0 = seconds_now();
    const int fd = ::open(path.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
    if (fd < 0) return -1;
    std::size_t done = 0;
    while (done < n) {
        const ssize_t put = ::write(fd, data + done, n - done);
        if (put <= 0) break;
        done += static_cast<std::size_t>(put);
    }
    ::close(fd);
    return seconds_now() - t0;
}

} // namespace

int main(int argc, char** argv) {
    std::vector<std::string> dirs;
    std::size_t triangles = 20'000'000;
    for (int i = 1; i < argc; ++i) {
        const std::string a = argv[i];
        if (a == "--triangles" && i + 1 < argc)
            triangles = std::strtoull(argv[++i], nullptr, 10);
        else
            dirs.push_back(a);
    }
    if (dirs.empty()) dirs = {"/dev/shm", "."};
    const Mesh mesh = height_field(triangles);
    std::printf("mesh: %zu vertices, %zu triangles\n\n", mesh.vertex_count(), mesh.triangle_count());
    std::printf("| folder | what | MB | best s | MB/s |\n|---|---|---|---|---|\n");
    for (const std::string& dir : dirs) {
        const std::string base = dir + "/warpcubes_write_bench_" + std::to_string(::getpid());
        for (const char* ext : {".ply", ".stl"}) {
            const std::string path = base + ext;
            double best = 1e300;
            for (int r = 0; r < 3; ++r) {
                std::filesystem::remove(path);
                const double t0 = seconds_now();
                write_mesh(path, mesh);
                best = std::min(best, seconds_now() - t0);
            }
            const std::size_t bytes = std::filesystem::file_size(path);
            std::filesystem::remove(path);
            std::printf("| %s | binary %s | %.0f | %.3f | %.0f |\n", dir.c_str(), ext + 1, bytes / 1e6, best,
                        bytes / 1e6 / best);
            std::fflush(stdout);
            // The same number of bytes in one write() call.
            const std::unique_ptr<char[]> buffer(new char[bytes]);
            std::fill(buffer.get(), buffer.get() + bytes, 'x');
            best = 1e300;
            for (int r = 0; r < 3; ++r) {
                std::filesystem::remove(base + ".raw");
                best = std::min(best, raw_write(base + ".raw", buffer.get(), bytes));
            }
            std::filesystem::remove(base + ".raw");
            std::printf("| %s | one write() of the %s's size | %.0f | %.3f | %.0f |\n", dir.c_str(), ext + 1,
                        bytes / 1e6, best, bytes / 1e6 / best);
            std::fflush(stdout);
        }
    }
}
