#include "surface.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>
#include <utility>

#include "warpcubes/error.hpp"
#include "warpcubes/pad_volume.hpp"
#include "warpcubes/warp.hpp"

namespace warpcubes::python {
namespace {

std::size_t find_root(std::vector<std::size_t>& parent, std::size_t v) {
    while (parent[v] != v) {
        parent[v] = parent[parent[v]];
        v = parent[v];
    }
    return v;
}

bool same_position(const MeshArray<float>& p, std::uint32_t a, std::uint32_t b) {
    return p[3 * a] == p[3 * b] && p[3 * a + 1] == p[3 * b + 1] && p[3 * a + 2] == p[3 * b + 2];
}

} // namespace

void remove_degenerate_faces(MeshArray<float>& positions, MeshArray<std::uint32_t>& triangles) {
    const std::size_t n = positions.size() / 3;
    std::vector<std::size_t> parent(n);
    std::iota(parent.begin(), parent.end(), std::size_t{0});
    auto join = [&](std::uint32_t a, std::uint32_t b) {
        const std::size_t ra = find_root(parent, a), rb = find_root(parent, b);
        // The smaller index represents the merged vertex, as in scikit-image.
        if (ra != rb) parent[std::max(ra, rb)] = std::min(ra, rb);
    };
    for (std::size_t t = 0; t < triangles.size(); t += 3) {
        const std::uint32_t a = triangles[t], b = triangles[t + 1], c = triangles[t + 2];
        if (same_position(positions, a, b)) join(a, b);
        if (same_position(positions, a, c)) join(a, c);
        if (same_position(positions, b, c)) join(b, c);
    }
    std::vector<std::uint32_t> new_index(n);
    std::vector<std::size_t> keep;
    for (std::size_t v = 0; v < n; ++v) {
        if (find_root(parent, v) != v) continue;
        new_index[v] = static_cast<std::uint32_t>(keep.size());
        keep.push_back(v);
    }
    MeshArray<float> kept_positions(3 * keep.size());
    for (std::size_t i = 0; i < keep.size(); ++i)
        for (int a = 0; a < 3; ++a) kept_positions[3 * i + a] = positions[3 * keep[i] + a];
    std::size_t out = 0;
    for (std::size_t t = 0; t < triangles.size(); t += 3) {
        std::uint32_t v[3];
        for (int c = 0; c < 3; ++c) v[c] = new_index[find_root(parent, triangles[t + c])];
        if (v[0] == v[1] || v[0] == v[2] || v[1] == v[2]) continue;
        for (int c = 0; c < 3; ++c) triangles[out++] = v[c];
    }
    triangles.resize(out);
    positions = std::move(kept_positions);
}

MeshArray<float> interpolate_values(const Volume& volume, const MeshArray<float>& index_positions) {
    const auto& d = volume.dims();
    const std::size_t n = index_positions.size() / 3;
    MeshArray<float> values(n);
    visit_samples(volume, [&](const auto* s) {
        for (std::size_t v = 0; v < n; ++v) {
            std::size_t cell[3];
            double frac[3];
            for (int a = 0; a < 3; ++a) {
                const double p = std::clamp<double>(index_positions[3 * v + a], 0.0, double(d[a] - 1));
                cell[a] = std::min<std::size_t>(static_cast<std::size_t>(p), d[a] - 2);
                frac[a] = p - double(cell[a]);
            }
            double sum = 0.0;
            for (int c = 0; c < 8; ++c) {
                const std::size_t di = c & 1, dj = (c >> 1) & 1, dk = (c >> 2) & 1;
                const double w = (di ? frac[0] : 1.0 - frac[0]) * (dj ? frac[1] : 1.0 - frac[1]) *
                                 (dk ? frac[2] : 1.0 - frac[2]);
                if (w == 0.0) continue; // keeps an infinite corner of weight 0 out of the sum
                sum +=
                    w * static_cast<double>(s[cell[0] + di + d[0] * (cell[1] + dj + d[1] * (cell[2] + dk))]);
            }
            values[v] = static_cast<float>(sum);
        }
    });
    return values;
}

void reverse_coordinates(MeshArray<float>& xyz) {
    for (std::size_t i = 0; i + 2 < xyz.size(); i += 3) std::swap(xyz[i], xyz[i + 2]);
}

Surface extract_surface(const Volume& input, const SurfaceOptions& options) {
    // With close_border, everything below reads the padded copy, whose sample (i, j, k) is the
    // input's (i - 1, j - 1, k - 1): the positions are shifted back at the end.
    const Volume padded =
        options.close_border ? pad_with_outside(input, options.level, options.threads) : Volume();
    const Volume& volume = options.close_border ? padded : input;
    const double shift = options.close_border ? 1.0 : 0.0;
    ExtractOptions extract;
    extract.iso = options.level;
    extract.topology = options.topology;
    extract.threads = options.threads;
    Mesh mesh = marching_cubes(volume, extract);
    Surface surface;
    surface.no_crossing = mesh.empty();
    if (options.warp && !mesh.empty()) {
        WarpOptions warp;
        warp.epsilon = options.epsilon;
        warp.eta = options.eta;
        warp.threads = options.threads;
        warp.check_intersections = options.check_intersections;
        warp.check_close_sheets = options.check_close_sheets;
        WarpStats stats;
        warp_mesh_until_clear(mesh, volume.dims(), warp, &stats,
                              [&] { return marching_cubes(volume, extract); });
        surface.crossing_pairs = stats.crossing_pairs;
        surface.rounds = stats.rounds;
    }
    if (options.components.active()) remove_small_components(mesh, options.components, options.threads);
    if (mesh.vertex_count() > std::size_t(std::numeric_limits<std::int32_t>::max()))
        throw RuntimeError("the mesh has more vertices than int32 faces can index");
    if (!options.allow_degenerate) remove_degenerate_faces(mesh.positions, mesh.triangles);
    Volume scaled = volume; // a view of the same samples, for world-space gradients
    scaled.spacing = options.spacing;
    surface.normals = gradient_normals(scaled, mesh.positions, options.ascent, options.threads);
    surface.values = interpolate_values(volume, mesh.positions);
    // The library winds counter-clockwise seen from the side of decreasing values; scikit-image's
    // 'descent' is the other way round.
    surface.faces.resize(mesh.triangles.size());
    const bool reverse = !options.ascent;
    for (std::size_t t = 0; t < mesh.triangles.size(); t += 3) {
        surface.faces[t] = static_cast<std::int32_t>(mesh.triangles[t]);
        surface.faces[t + 1] = static_cast<std::int32_t>(mesh.triangles[reverse ? t + 2 : t + 1]);
        surface.faces[t + 2] = static_cast<std::int32_t>(mesh.triangles[reverse ? t + 1 : t + 2]);
    }
    surface.verts = std::move(mesh.positions);
    for (std::size_t i = 0; i < surface.verts.size(); ++i)
        surface.verts[i] = static_cast<float>((double(surface.verts[i]) - shift) * options.spacing[i % 3]);
    return surface;
}

} // namespace warpcubes::python
