// libFuzzer harness for one file reader: the bytes become a file with the extension given by
// WARPCUBES_FUZZ_EXTENSION and are read with read_volume (or read_mesh when WARPCUBES_FUZZ_MESH is
// 1). Rejecting the input with InputError is fine; any other exception aborts, and so do the
// sanitizers on any memory or undefined-behaviour error. Every sample read is touched so that a
// volume viewing memory it does not own is caught.
#include <unistd.h>

#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <string>

#include "warpcubes/error.hpp"
#include "warpcubes/read_mesh.hpp"
#include "warpcubes/read_volume.hpp"

#ifndef WARPCUBES_FUZZ_EXTENSION
#error "define WARPCUBES_FUZZ_EXTENSION, e.g. \".nrrd\""
#endif
#ifndef WARPCUBES_FUZZ_MESH
#define WARPCUBES_FUZZ_MESH 0
#endif

namespace {

const std::string& input_path() {
    static const std::string path = [] {
        const auto dir =
            std::filesystem::temp_directory_path() / ("warpcubes_fuzz_" + std::to_string(::getpid()));
        std::filesystem::create_directories(dir);
        return (dir / ("input" WARPCUBES_FUZZ_EXTENSION)).string();
    }();
    return path;
}

void write_input(const std::uint8_t* data, std::size_t size) {
    std::FILE* f = std::fopen(input_path().c_str(), "wb");
    if (f == nullptr) std::abort();
    if (size > 0 && std::fwrite(data, 1, size, f) != size) std::abort();
    if (std::fclose(f) != 0) std::abort();
}

#if !WARPCUBES_FUZZ_MESH
volatile double sink;
#endif

} // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
    write_input(data, size);
    try {
#if WARPCUBES_FUZZ_MESH
        const warpcubes::Mesh mesh = warpcubes::read_mesh(input_path());
        const std::size_t nv = mesh.vertex_count();
        if (mesh.positions.size() != 3 * nv || mesh.triangles.size() % 3 != 0) std::abort();
        if (!mesh.normals.empty() && mesh.normals.size() != 3 * nv) std::abort();
        for (std::uint32_t v : mesh.triangles)
            if (v >= nv) std::abort();
        for (float p : mesh.positions)
            if (!std::isfinite(p)) std::abort();
#else
        const warpcubes::Volume volume = warpcubes::read_volume(input_path());
        const auto& d = volume.dims();
        if (d[0] < 2 || d[1] < 2 || d[2] < 2) std::abort();
        double sum = 0;
        for (std::size_t n = 0, count = volume.sample_count(); n < count; ++n) sum += volume.value(n);
        sink = sum;
        for (int a = 0; a < 3; ++a)
            if (!std::isfinite(volume.spacing[a]) || volume.spacing[a] == 0 ||
                !std::isfinite(volume.origin[a]))
                std::abort();
#endif
    } catch (const warpcubes::InputError&) {
        // A rejected input: the expected outcome for most fuzzed bytes.
    } catch (const std::exception& e) {
        std::fprintf(stderr, "unexpected exception: %s\n", e.what());
        std::abort();
    }
    return 0;
}
