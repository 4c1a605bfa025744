// The memory estimate of a meshing job and memory size parsing and printing.
#include "warpcubes/memory_estimate.hpp"

#include <algorithm>
#include <cctype>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <limits>

#include "warpcubes/extract.hpp"
#include "warpcubes/pad_volume.hpp"

namespace warpcubes {

namespace {

MemoryEstimate estimate_for(const Volume& volume, const PipelineOptions& options, double vertices,
                            double triangles) {
    using C = MemoryCosts;
    MemoryEstimate e;
    e.volume_bytes = volume.byte_size();
    if (options.close_border) {
        // The padded copy the job meshes (pad_with_outside): f32, or f64 for 32-bit integers and f64.
        const auto& d = volume.dims();
        const double sample = double(scalar_size(padded_type(volume.type())));
        e.volume_bytes +=
            static_cast<std::uint64_t>(double(d[0] + 2) * double(d[1] + 2) * double(d[2] + 2) * sample);
    }
    e.vertices = static_cast<std::uint64_t>(std::ceil(vertices));
    e.triangles = static_cast<std::uint64_t>(std::ceil(triangles));
    // The costs were measured with about 2 triangles per vertex: fewer are not counted as cheaper.
    triangles = std::max(triangles, vertices * C::min_triangles_per_vertex);
    double bytes = options.warp
                       ? vertices * C::warp_bytes_per_vertex + triangles * C::warp_bytes_per_triangle
                       : vertices * C::mesh_bytes_per_vertex + triangles * C::mesh_bytes_per_triangle;
    if (!options.warp && options.measure)
        bytes += vertices * C::quality_bytes_per_vertex + triangles * C::quality_bytes_per_triangle;
    if (!options.warp && !options.measure && options.components.active())
        bytes += vertices * C::components_bytes_per_vertex;
    if (options.extract.compute_normals) bytes += vertices * C::normals_bytes_per_vertex;
    e.mesh_bytes = static_cast<std::uint64_t>(bytes);
    e.total_bytes = e.volume_bytes + e.mesh_bytes + static_cast<std::uint64_t>(C::fixed_bytes);
    return e;
}

MemoryEstimate estimate_from_crossed(const Volume& volume, const PipelineOptions& options, double crossed) {
    const double vertices =
        crossed * (options.extract.topology == Topology::mc33 ? 1.0 + MemoryCosts::mc33_extra_vertices : 1.0);
    return estimate_for(volume, options, vertices, vertices * MemoryCosts::triangles_per_vertex);
}

} // namespace

MemoryEstimate estimate_memory(const Volume& volume, const PipelineOptions& options) {
    return estimate_from_crossed(volume, options,
                                 static_cast<double>(count_crossed_edges(volume, options.extract.iso)));
}

MemoryEstimate estimate_memory(const Volume& volume, const MeshSize& size, const PipelineOptions& options) {
    return estimate_for(volume, options, static_cast<double>(size.vertices),
                        static_cast<double>(size.triangles));
}

std::uint64_t worst_case_memory(const Volume& volume, const PipelineOptions& options) {
    const auto& d = volume.dims();
    double edges = 0;
    for (int a = 0; a < 3; ++a) {
        double n = 1;
        for (int b = 0; b < 3; ++b) n *= a == b ? double(d[b] > 0 ? d[b] - 1 : 0) : double(d[b]);
        edges += n;
    }
    return estimate_from_crossed(volume, options, edges).total_bytes;
}

std::uint64_t estimate_volume_memory(std::uint64_t samples, std::size_t sample_size) {
    const double bytes = double(samples) * double(sample_size) + MemoryCosts::fixed_bytes;
    return bytes >= 1.8e19 ? std::numeric_limits<std::uint64_t>::max() : static_cast<std::uint64_t>(bytes);
}

std::uint64_t available_memory() {
    std::ifstream in("/proc/meminfo");
    std::string key;
    std::uint64_t kib = 0;
    std::string unit;
    while (in >> key >> kib) {
        std::getline(in, unit);
        if (key == "MemAvailable:") return kib * 1024;
    }
    return 0;
}

bool parse_memory_size(const std::string& text, std::uint64_t& bytes) {
    std::size_t n = 0;
    while (n < text.size() && (std::isdigit(static_cast<unsigned char>(text[n])) || text[n] == '.')) ++n;
    if (n == 0) return false;
    double value = 0;
    const auto r = std::from_chars(text.data(), text.data() + n, value);
    if (r.ec != std::errc() || r.ptr != text.data() + n || !std::isfinite(value) || value < 0) return false;
    std::string suffix;
    for (std::size_t i = n; i < text.size(); ++i)
        suffix += static_cast<char>(std::toupper(static_cast<unsigned char>(text[i])));
    double scale = 1;
    if (!suffix.empty() && suffix != "B") {
        const char* const units = "KMGT";
        const char* u = nullptr;
        for (const char* p = units; *p != 0; ++p)
            if (suffix[0] == *p) u = p;
        const std::string tail = suffix.substr(1);
        if (u == nullptr || !(tail.empty() || tail == "B" || tail == "IB")) return false;
        scale = std::pow(1024.0, double(u - units + 1));
    }
    const double result = std::round(value * scale);
    if (result >= 1.8e19) return false;
    bytes = static_cast<std::uint64_t>(result);
    return true;
}

std::string format_memory_size(std::uint64_t bytes) {
    static const char* const units[] = {"bytes", "KiB", "MiB", "GiB", "TiB", "PiB", "EiB"};
    double value = static_cast<double>(bytes);
    int u = 0;
    while (value >= 1024 && u < 6) {
        value /= 1024;
        ++u;
    }
    char text[32];
    if (u == 0)
        std::snprintf(text, sizeof text, "%llu bytes", static_cast<unsigned long long>(bytes));
    else
        std::snprintf(text, sizeof text, value < 10 ? "%.1f %s" : "%.0f %s", value, units[u]);
    return text;
}

} // namespace warpcubes
