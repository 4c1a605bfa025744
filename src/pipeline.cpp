#include "warpcubes/pipeline.hpp"

#include <chrono>

namespace warpcubes {

double seconds_now() {
    using clock = std::chrono::steady_clock;
    return std::chrono::duration<double>(clock::now().time_since_epoch()).count();
}

PipelineResult mesh_isosurface(const Volume& volume, const PipelineOptions& options) {
    PipelineResult result;
    ExtractOptions extract = options.extract;
    extract.compute_normals = false;
    if (!extract.progress) extract.progress = options.progress;
    auto report = [&](const char* stage, double fraction) {
        if (options.progress) options.progress(stage, fraction);
    };
    report("extract", 0);
    double t0 = seconds_now();
    result.mesh = marching_cubes(volume, extract);
    double t1 = seconds_now();
    result.timings.emplace_back("extract", t1 - t0);
    if (options.warp) {
        if (options.measure) {
            result.quality_before_warp = measure_quality(result.mesh, extract.threads);
            t1 = seconds_now();
        }
        WarpOptions warp = options.warp_options;
        if (warp.threads == 0) warp.threads = extract.threads;
        if (!warp.progress) warp.progress = options.progress;
        warp_mesh(result.mesh, volume.dims(), warp, &result.warp);
        result.warped = true;
        t0 = seconds_now();
        result.timings.emplace_back("warp", t0 - t1);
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
    if (options.extract.compute_normals) {
        result.mesh.normals = gradient_normals(volume, result.mesh.positions,
                                               options.extract.normals_toward_increasing, extract.threads);
    }
    to_world(result.mesh, volume);
    const auto& h = volume.spacing;
    result.anisotropic = h[0] != h[1] || h[1] != h[2];
    if (options.measure && result.anisotropic)
        result.quality_world = measure_quality(result.mesh, extract.threads);
    result.timings.emplace_back("finish", seconds_now() - t1);
    report("finish", 1);
    return result;
}

} // namespace warpcubes
