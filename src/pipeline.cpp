#include "warpcubes/pipeline.hpp"

#include <chrono>
#include <functional>

#include "warpcubes/error.hpp"
#include "warpcubes/pad_volume.hpp"

namespace warpcubes {

double seconds_now() {
    using clock = std::chrono::steady_clock;
    return std::chrono::duration<double>(clock::now().time_since_epoch()).count();
}

namespace {

/// Everything after extraction: warp, quality, normals (when `volume` is given), world coordinates.
void finish(PipelineResult& result, const std::array<std::size_t, 3>& dims, const GridToWorld& world,
            const Volume* volume, const PipelineOptions& options,
            const std::function<Mesh()>& extract_again) {
    const ExtractOptions& extract = options.extract;
    auto report = [&](const char* stage, double fraction) {
        if (options.progress) options.progress(stage, fraction);
    };
    double t0 = 0, t1 = seconds_now();
    if (options.warp) {
        if (options.measure) {
            result.quality_before_warp = measure_quality(result.mesh, extract.threads);
            t0 = seconds_now();
            result.timings.emplace_back("quality_before_warp", t0 - t1);
            t1 = t0;
        }
        WarpOptions warp = options.warp_options;
        if (warp.threads == 0) warp.threads = extract.threads;
        if (!warp.progress) warp.progress = options.progress;
        warp_mesh_until_clear(result.mesh, dims, warp, &result.warp, extract_again);
        result.warped = true;
        t0 = seconds_now();
        result.timings.emplace_back("warp", t0 - t1);
        t1 = t0;
    }
    if (options.components.active()) {
        report("components", 0);
        result.components = remove_small_components(result.mesh, options.components, extract.threads);
        t0 = seconds_now();
        result.timings.emplace_back("components", t0 - t1);
        t1 = t0;
    }
    if (options.measure) {
        report("quality", 0);
        result.quality = measure_quality(result.mesh, extract.threads);
        t0 = seconds_now();
        result.timings.emplace_back("quality", t0 - t1);
        t1 = t0;
    }
    report("finish", 0);
    if (options.extract.compute_normals && volume) {
        result.mesh.normals = gradient_normals(*volume, result.mesh.positions,
                                               options.extract.normals_toward_increasing, extract.threads);
    }
    if (options.list_over_bound > 0) {
        const float* pos = result.mesh.positions.data();
        const std::uint32_t* tri = result.mesh.triangles.data();
        for (std::size_t t = 0, n = result.mesh.triangle_count();
             t < n && result.over_bound.size() < options.list_over_bound; ++t) {
            const TriangleShape s =
                triangle_shape(pos + 3 * std::size_t{tri[3 * t]}, pos + 3 * std::size_t{tri[3 * t + 1]},
                               pos + 3 * std::size_t{tri[3 * t + 2]});
            if (s.B > 1.5) result.over_bound.push_back({t, s.B, {}});
        }
    }
    for (const GridBox& b : result.warp.crossings)
        result.crossing_centres.push_back(
            world({0.5 * (b.lo[0] + b.hi[0]), 0.5 * (b.lo[1] + b.hi[1]), 0.5 * (b.lo[2] + b.hi[2])}));
    to_world(result.mesh, world, extract.threads);
    for (OverBoundTriangle& o : result.over_bound) {
        for (int c = 0; c < 3; ++c) {
            double sum = 0;
            for (int k = 0; k < 3; ++k)
                sum += result.mesh.positions[3 * std::size_t{result.mesh.triangles[3 * o.triangle + k]} + c];
            o.centroid[c] = sum / 3.0;
        }
    }
    result.anisotropic = !world.keeps_angles();
    if (options.measure && result.anisotropic)
        result.quality_world = measure_quality(result.mesh, extract.threads);
    result.timings.emplace_back("finish", seconds_now() - t1);
    report("finish", 1);
}

} // namespace

PipelineResult mesh_isosurface(const Volume& volume, const PipelineOptions& options) {
    if (options.close_border) {
        // The padded copy, meshed as any volume (its normals too: across a cap the gradient is the
        // one across the face); the mesh comes out in the same world coordinates.
        const double t0 = seconds_now();
        const Volume padded = pad_with_outside(volume, options.extract.iso, options.extract.threads);
        // Nothing reads the volume itself again: a mapped file's pages need not stay resident.
        volume.release_resident_pages();
        const double pad_s = seconds_now() - t0;
        PipelineOptions inner = options;
        inner.close_border = false;
        PipelineResult result = mesh_isosurface(padded, inner);
        result.timings.insert(result.timings.begin(), {"pad", pad_s});
        // The quality reports' worst triangles in the volume's own grid, not the padded one.
        for (QualityReport* q : {&result.quality, &result.quality_before_warp})
            if (q->triangles > 0)
                for (double& c : q->worst_centroid) c -= 1.0;
        return result;
    }
    PipelineResult result;
    ExtractOptions extract = options.extract;
    extract.compute_normals = false;
    extract.record_grid_edges = options.warp; // only the warp reads them
    // The samples are read again only for normals; a mapped file's layers need not stay resident
    // (Marching Cubes gives them back as it finishes them).
    extract.release_samples = !options.extract.compute_normals;
    if (!extract.progress) extract.progress = options.progress;
    if (options.progress) options.progress("extract", 0);
    const double t0 = seconds_now();
    result.mesh = marching_cubes(volume, extract);
    result.timings.emplace_back("extract", seconds_now() - t0);
    ExtractOptions again = extract;
    again.progress = nullptr;
    finish(result, volume.dims(), volume.grid_to_world(), &volume, options,
           [&] { return marching_cubes(volume, again); });
    return result;
}

PipelineResult mesh_isosurface(const BlockVolume& volume, const PipelineOptions& options,
                               BlockStats* block_stats) {
    if (options.close_border)
        throw InputError("closing the surface at the border is not supported for block volumes (OpenVDB)");
    PipelineResult result;
    if (options.progress) options.progress("extract", 0);
    const double t0 = seconds_now();
    result.mesh = marching_cubes_blocks(volume.source, options.extract, default_block_cubes, block_stats);
    result.timings.emplace_back("extract", seconds_now() - t0);
    ExtractOptions again = options.extract;
    again.progress = nullptr;
    finish(result, volume.source.dims, GridToWorld{volume.spacing, volume.origin, identity_axes}, nullptr,
           options,
           [&] { return marching_cubes_blocks(volume.source, again, default_block_cubes, nullptr); });
    return result;
}

} // namespace warpcubes
