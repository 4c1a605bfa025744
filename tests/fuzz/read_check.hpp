// The reader check shared by the reader fuzzers (tests/fuzz/read_fuzzer.cpp) and the regression test
// over their corpora (tests/fuzz_regression_test.cpp). The bytes become one input of a reader and are
// read; rejecting them with InputError is fine. A violation is any other exception, or a result that
// breaks what the reader promises: a volume with an axis under two samples, non-finite or zero spacing,
// a non-finite origin, a mesh index out of range or a non-finite position. Every sample read is touched,
// so that a volume viewing memory it does not own is caught by the sanitizers.
//
// Kinds of harness:
//   volume - the bytes are a file NAME.EXT read with read_volume;
//   mesh   - the bytes are a file read with read_mesh;
//   blocks - the bytes are an OpenVDB file read with read_openvdb, whose candidate blocks are meshed
//            with marching_cubes_blocks at the default iso when there are few enough;
//   series - the bytes are cut at every series_separator into up to max_series_files DICOM files
//            s0.dcm, s1.dcm, ... of one folder, and the folder is read with read_volume.
#pragma once

#include <cmath>
#include <cstdint>
#include <cstring>
#include <exception>
#include <filesystem>
#include <fstream>
#include <string>
#include <string_view>

#include "warpcubes/error.hpp"
#include "warpcubes/mesh_blocks.hpp"
#include "warpcubes/read_mesh.hpp"
#include "warpcubes/read_volume.hpp"

namespace warpcubes::fuzz {

enum class ReadKind { volume, mesh, blocks, series };

struct ReadHarness {
    const char* name;      // the harness is fuzz_read_NAME, its corpus tests/fuzz/corpus/read_NAME
    const char* extension; // of the file written
    ReadKind kind;
};

/// Every reader harness; tests/fuzz/CMakeLists.txt builds one per entry.
inline constexpr ReadHarness read_harnesses[] = {
    {"nrrd", ".nrrd", ReadKind::volume},    {"nhdr", ".nhdr", ReadKind::volume},
    {"npy", ".npy", ReadKind::volume},      {"ply", ".ply", ReadKind::mesh},
    {"obj", ".obj", ReadKind::mesh},        {"stl", ".stl", ReadKind::mesh},
    {"off", ".off", ReadKind::mesh},        {"nii", ".nii", ReadKind::volume},
    {"niigz", ".nii.gz", ReadKind::volume}, {"mha", ".mha", ReadKind::volume},
    {"vtk", ".vtk", ReadKind::volume},      {"glb", ".glb", ReadKind::mesh},
    {"vtp", ".vtp", ReadKind::mesh},        {"tif", ".tif", ReadKind::volume},
    {"dcm", ".dcm", ReadKind::volume},      {"dcmdir", ".dcm", ReadKind::series},
    {"vdb", ".vdb", ReadKind::blocks},      {"vti", ".vti", ReadKind::volume},
    {"mgh", ".mgh", ReadKind::volume},      {"mgz", ".mgz", ReadKind::volume},
};

inline const ReadHarness* find_read_harness(std::string_view name) {
    for (const ReadHarness& h : read_harnesses)
        if (name == h.name) return &h;
    return nullptr;
}

/// Separates the files of a series input.
inline constexpr std::string_view series_separator = "\n--next-slice--\n";
inline constexpr int max_series_files = 8;
/// Samples meshed at most by a blocks harness (candidate blocks times their samples).
inline constexpr std::uint64_t max_block_samples = std::uint64_t(1) << 22;

namespace detail {

inline void write_bytes(const std::filesystem::path& path, std::string_view bytes) {
    std::ofstream out(path, std::ios::binary | std::ios::trunc);
    out.write(bytes.data(), std::streamsize(bytes.size()));
    if (!out) throw std::runtime_error("cannot write " + path.string());
}

inline std::string check_volume(const Volume& volume) {
    const auto& d = volume.dims();
    if (d[0] < 2 || d[1] < 2 || d[2] < 2) return "a volume with an axis under two samples";
    volatile double sum = 0;
    double s = 0;
    for (std::size_t n = 0, count = volume.sample_count(); n < count; ++n) s += volume.value(n);
    sum = s;
    (void)sum;
    for (int a = 0; a < 3; ++a)
        if (!std::isfinite(volume.spacing[a]) || volume.spacing[a] == 0 || !std::isfinite(volume.origin[a]))
            return "non-finite or zero spacing, or a non-finite origin";
    return {};
}

inline std::string check_mesh(const Mesh& mesh) {
    const std::size_t nv = mesh.vertex_count();
    if (mesh.positions.size() != 3 * nv || mesh.triangles.size() % 3 != 0) return "mesh arrays of bad sizes";
    if (!mesh.normals.empty() && mesh.normals.size() != 3 * nv) return "a normal array of a bad size";
    for (std::uint32_t v : mesh.triangles)
        if (v >= nv) return "a triangle index out of range";
    for (float p : mesh.positions)
        if (!std::isfinite(p)) return "a non-finite position";
    return {};
}

inline std::string check_blocks(const BlockVolume& volume) {
    const auto& d = volume.source.dims;
    if (d[0] < 2 || d[1] < 2 || d[2] < 2) return "a block volume with an axis under two samples";
    for (int a = 0; a < 3; ++a)
        if (!std::isfinite(volume.spacing[a]) || volume.spacing[a] == 0 || !std::isfinite(volume.origin[a]))
            return "non-finite or zero spacing, or a non-finite origin";
    if (!std::isfinite(volume.default_iso)) return "a non-finite default iso";
    constexpr std::size_t b = default_block_cubes;
    const auto blocks = volume.source.candidate_blocks(b, volume.default_iso);
    for (const auto& c : blocks)
        for (int a = 0; a < 3; ++a)
            if (c[a] * b >= d[a] - 1) return "a candidate block outside the grid";
    if (std::uint64_t(blocks.size()) * (b + 1) * (b + 1) * (b + 1) > max_block_samples) return {};
    ExtractOptions options;
    options.iso = volume.default_iso;
    options.threads = 1;
    const Mesh mesh = marching_cubes_blocks(volume.source, options, b);
    return check_mesh(mesh);
}

} // namespace detail

/// Writes the input under `dir` (an existing folder used only by this check) and reads it; returns
/// what went wrong, or an empty string. `accepted`, when given, tells whether the reader took the input.
inline std::string check_read_input(const ReadHarness& harness, const std::filesystem::path& dir,
                                    const std::uint8_t* data, std::size_t size, bool* accepted = nullptr) {
    const std::string_view bytes(reinterpret_cast<const char*>(data), size);
    if (accepted) *accepted = true; // until the reader throws
    try {
        switch (harness.kind) {
        case ReadKind::volume: {
            const auto path = dir / (std::string("input") + harness.extension);
            detail::write_bytes(path, bytes);
            try {
                return detail::check_volume(read_volume(path.string()));
            } catch (const InputError& e) {
                // A file of several volumes (NIfTI, NRRD): its second, gathered from the others.
                if (std::string_view(e.what()).find("choose one with --frame") == std::string_view::npos)
                    throw;
            }
            VolumeReadOptions second;
            second.frame = 1;
            return detail::check_volume(read_volume(path.string(), second));
        }
        case ReadKind::mesh: {
            const auto path = dir / (std::string("input") + harness.extension);
            detail::write_bytes(path, bytes);
            return detail::check_mesh(read_mesh(path.string()));
        }
        case ReadKind::blocks: {
            const auto path = dir / (std::string("input") + harness.extension);
            detail::write_bytes(path, bytes);
            return detail::check_blocks(read_openvdb(path.string()));
        }
        case ReadKind::series: {
            const auto folder = dir / "series";
            std::filesystem::remove_all(folder);
            std::filesystem::create_directories(folder);
            std::size_t start = 0;
            for (int n = 0; n < max_series_files && start <= bytes.size(); ++n) {
                std::size_t end = bytes.find(series_separator, start);
                if (end == std::string_view::npos || n + 1 == max_series_files) end = bytes.size();
                std::string file = "s";
                file.append(std::to_string(n)).append(harness.extension);
                detail::write_bytes(folder / file, bytes.substr(start, end - start));
                start = end + series_separator.size();
            }
            return detail::check_volume(read_volume(folder.string()));
        }
        }
    } catch (const InputError&) {
        // A rejected input: the expected outcome for most fuzzed bytes.
        if (accepted) *accepted = false;
    } catch (const std::exception& e) {
        if (accepted) *accepted = false;
        return std::string("unexpected exception: ") + e.what();
    }
    return {};
}

} // namespace warpcubes::fuzz
