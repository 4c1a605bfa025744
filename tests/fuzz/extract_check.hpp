// The extraction check shared by the fuzzer (tests/fuzz/extract_fuzzer.cpp) and the regression test
// over its corpus (tests/fuzz_regression_test.cpp): the bytes become a tiny volume, which is meshed
// with both topologies and warped. A violation is a non-finite position, a surface that cannot reach
// the volume border but is not a closed, consistently oriented 2-manifold, or a warped triangle with
// B = circumradius / shortest edge above 1.5 (measured here, independently of the library).
//
// Byte layout: dims 2 + b[0] % 7, 2 + b[1] % 7, 2 + b[2] % 7; b[3] bit 0: f32 samples (else u8);
// iso: u8 volume b[4], f32 volume the float in b[4..8]; the samples follow, repeated to fill the grid.
// b[3] bit 1: also the label path (--label, --smooth, --min-component): the mask of the samples
// equal to the first sample, blurred by sigma 0.5 + 0.5 * (b[3] >> 2 & 3) when bit 4 is set, meshed
// at 0.5 and warped, then its pieces of fewer than b[5] % 8 triangles dropped.
#pragma once

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <map>
#include <string>
#include <utility>
#include <vector>

#include "warpcubes/extract.hpp"
#include "warpcubes/label_mask.hpp"
#include "warpcubes/remove_small_components.hpp"
#include "warpcubes/smooth_volume.hpp"
#include "warpcubes/volume.hpp"
#include "warpcubes/warp.hpp"

namespace warpcubes::fuzz {

/// What went wrong with one input, or empty.
struct Violation {
    std::string what;
    explicit operator bool() const { return !what.empty(); }
};

namespace detail {

using warpcubes::Mesh;

double triangle_b(const float* p, const float* q, const float* r) {
    double e[3][3];
    for (int a = 0; a < 3; ++a) {
        e[0][a] = double(q[a]) - double(p[a]);
        e[1][a] = double(r[a]) - double(q[a]);
        e[2][a] = double(p[a]) - double(r[a]);
    }
    double len[3];
    for (int i = 0; i < 3; ++i) len[i] = std::sqrt(e[i][0] * e[i][0] + e[i][1] * e[i][1] + e[i][2] * e[i][2]);
    const double cx = e[0][1] * e[2][2] - e[0][2] * e[2][1];
    const double cy = e[0][2] * e[2][0] - e[0][0] * e[2][2];
    const double cz = e[0][0] * e[2][1] - e[0][1] * e[2][0];
    const double twice_area = std::sqrt(cx * cx + cy * cy + cz * cz);
    const double shortest = std::min({len[0], len[1], len[2]});
    if (!(twice_area > 0) || !(shortest > 0)) return INFINITY;
    const double circumradius = len[0] * len[1] * len[2] / (2 * twice_area);
    return circumradius / shortest;
}

/// Every edge used exactly twice, in opposite directions, and no triangle repeating a vertex.
bool closed_oriented(const Mesh& m) {
    std::map<std::pair<std::uint32_t, std::uint32_t>, int> directed;
    for (std::size_t t = 0; t < m.triangle_count(); ++t) {
        const std::uint32_t* v = &m.triangles[3 * t];
        if (v[0] == v[1] || v[1] == v[2] || v[2] == v[0]) return false;
        for (int i = 0; i < 3; ++i)
            if (++directed[{v[i], v[(i + 1) % 3]}] > 1) return false;
    }
    for (const auto& [edge, count] : directed)
        if (directed.find({edge.second, edge.first}) == directed.end()) return false;
    return true;
}

Violation check_mesh(const Mesh& m, const std::string& stage, bool closed_expected, bool warped) {
    const std::size_t nv = m.vertex_count();
    for (float p : m.positions)
        if (!std::isfinite(p)) return {"non-finite vertex position after " + stage};
    for (std::uint32_t v : m.triangles)
        if (v >= nv) return {"triangle index out of range after " + stage};
    if (closed_expected && !closed_oriented(m)) return {"surface not closed and oriented after " + stage};
    if (warped) {
        for (std::size_t t = 0; t < m.triangle_count(); ++t) {
            const std::uint32_t* v = &m.triangles[3 * t];
            const double b =
                triangle_b(&m.positions[3 * v[0]], &m.positions[3 * v[1]], &m.positions[3 * v[2]]);
            if (!(b <= 1.5 + 1e-6)) {
                char text[160];
                std::snprintf(text, sizeof text, "triangle %zu has B = %.9g > 1.5 after %s", t, b,
                              stage.c_str());
                return {text};
            }
        }
    }
    return {};
}

/// Whether some sample on the volume's border is inside for iso (value >= iso; NaN is outside).
bool inside_on_border(const warpcubes::Volume& volume, double iso) {
    const auto& d = volume.dims();
    for (std::size_t k = 0; k < d[2]; ++k)
        for (std::size_t j = 0; j < d[1]; ++j)
            for (std::size_t i = 0; i < d[0]; ++i) {
                const bool border =
                    i == 0 || j == 0 || k == 0 || i + 1 == d[0] || j + 1 == d[1] || k + 1 == d[2];
                if (border && volume.value(i, j, k) >= iso) return true;
            }
    return false;
}

/// The label path: mask, blur, mesh, warp, drop small pieces.
Violation check_label_path(const warpcubes::Volume& volume, std::uint8_t flags, std::uint8_t min_triangles) {
    const double label = volume.value(0);
    if (!std::isfinite(label)) return {};
    const double labels[1] = {label};
    warpcubes::Volume field = warpcubes::label_mask(volume, labels, 1).volume;
    if (flags & 16) field = warpcubes::smooth_volume(field, 0.5 + 0.5 * double((flags >> 2) & 3), 1);
    warpcubes::ExtractOptions options;
    options.iso = warpcubes::label_mask_iso;
    options.threads = 1;
    Mesh mesh = warpcubes::marching_cubes(field, options);
    const bool closed = !inside_on_border(field, options.iso);
    if (Violation v = check_mesh(mesh, "label mask", closed, false)) return v;
    warpcubes::WarpOptions warp;
    warp.threads = 1;
    warpcubes::warp_mesh(mesh, field.dims(), warp);
    if (Violation v = check_mesh(mesh, "label mask + warp", closed, true)) return v;
    warpcubes::ComponentFilter filter;
    filter.min_triangles = min_triangles % 8;
    const std::size_t before = mesh.triangle_count();
    const warpcubes::ComponentCounts c = warpcubes::remove_small_components(mesh, filter, 1);
    if (mesh.triangle_count() + c.triangles_removed != before) return {"components: triangles lost"};
    if (Violation v = check_mesh(mesh, "label mask + warp + components", closed, true)) return v;
    // Every vertex left is used.
    std::vector<bool> used(mesh.vertex_count(), false);
    for (std::uint32_t v : mesh.triangles) used[v] = true;
    if (std::find(used.begin(), used.end(), false) != used.end())
        return {"components: an unused vertex is left"};
    return {};
}

} // namespace detail

/// Builds the volume the bytes describe, meshes it with both topologies and warps it; returns the
/// first violation found. `mc33_bound`: also hold warped mc33 meshes to B <= 1.5 (off in the
/// fuzzer by default: the warp does not yet meet the bound on every mc33 mesh of extreme-valued
/// noise, see docs/robustness.md).
inline Violation check_extract_input(const std::uint8_t* data, std::size_t size, bool mc33_bound = true) {
    using namespace detail;
    if (size < 9) return {};
    const std::array<std::size_t, 3> dims{2u + data[0] % 7u, 2u + data[1] % 7u, 2u + data[2] % 7u};
    const bool f32 = (data[3] & 1) != 0;
    const std::uint8_t* samples = data + 8;
    const std::size_t sample_bytes = size - 8;
    warpcubes::Volume volume(f32 ? warpcubes::ScalarType::f32 : warpcubes::ScalarType::u8, dims);
    const std::size_t count = volume.sample_count();
    double iso;
    if (f32) {
        float value;
        std::memcpy(&value, data + 4, 4);
        iso = value;
        if (!std::isfinite(iso)) return {}; // the CLI rejects a non-finite --iso
        float* out = static_cast<float*>(volume.mutable_data());
        for (std::size_t n = 0; n < count; ++n) {
            std::uint8_t b[4];
            for (int i = 0; i < 4; ++i) b[i] = samples[(4 * n + i) % sample_bytes];
            std::memcpy(&out[n], b, 4);
        }
    } else {
        iso = data[4];
        std::uint8_t* out = static_cast<std::uint8_t*>(volume.mutable_data());
        for (std::size_t n = 0; n < count; ++n) out[n] = samples[n % sample_bytes];
    }
    // Closed when no inside sample (value >= iso; NaN is outside) lies on the volume border.
    bool border_inside = false;
    for (std::size_t k = 0; k < dims[2]; ++k)
        for (std::size_t j = 0; j < dims[1]; ++j)
            for (std::size_t i = 0; i < dims[0]; ++i) {
                const bool border =
                    i == 0 || j == 0 || k == 0 || i + 1 == dims[0] || j + 1 == dims[1] || k + 1 == dims[2];
                if (border && volume.value(i, j, k) >= iso) border_inside = true;
            }

    for (warpcubes::Topology topology : {warpcubes::Topology::classic, warpcubes::Topology::mc33}) {
        warpcubes::ExtractOptions options;
        options.iso = iso;
        options.topology = topology;
        options.threads = 1;
        const std::string name = topology == warpcubes::Topology::classic ? "classic" : "mc33";
        Mesh mesh = warpcubes::marching_cubes(volume, options);
        if (Violation v = check_mesh(mesh, name, !border_inside, false)) return v;
        warpcubes::WarpOptions warp;
        warp.threads = 1;
        warpcubes::warp_mesh(mesh, dims, warp);
        const bool bound = topology == warpcubes::Topology::classic || mc33_bound;
        if (Violation v = check_mesh(mesh, name + " + warp", !border_inside, bound)) return v;
    }
    if (data[3] & 2) return check_label_path(volume, data[3], data[5]);
    return {};
}

} // namespace warpcubes::fuzz
