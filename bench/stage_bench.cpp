// Per-stage times of the pipeline on built-in fields, side by side: Marching Cubes against the
// warping phase (and its passes) and the self-intersection check of the warped mesh
// (find_self_intersections, what --check-intersections adds), for each thread count. Prints a
// Markdown table.
//   warpcubes_stage_bench [RES [REPEATS [FIELD [THREADS]]]]
// (default 256, best of 3, gyroid and blobs, 1 and 2 threads). One field and one thread count is what
// an instruction count wants (bench/README.md, "Counting instructions").
#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <string>
#include <vector>

#include "warpcubes/extract.hpp"
#include "warpcubes/fields.hpp"
#include "warpcubes/pipeline.hpp"
#include "warpcubes/quality.hpp"
#include "warpcubes/self_intersection.hpp"
#include "warpcubes/warp.hpp"

using namespace warpcubes;

namespace {

void run(int argc, char** argv) {
    const std::size_t res = argc > 1 ? std::strtoul(argv[1], nullptr, 10) : 256;
    const int repeats = argc > 2 ? std::atoi(argv[2]) : 3;
    std::vector<std::string> fields = {"gyroid", "blobs"};
    if (argc > 3) fields = {argv[3]};
    std::vector<unsigned> thread_counts = {1u, 2u};
    if (argc > 4) thread_counts = {static_cast<unsigned>(std::strtoul(argv[4], nullptr, 10))};
    std::printf(
        "| field | threads | triangles MC | MC s | warp s | warp / MC | passes: corners, altitudes, final, "
        "repair s | triangles warped | max B | check s | check / warp | pairs |\n"
        "|---|---|---|---|---|---|---|---|---|---|---|---|\n");
    for (const std::string& field : fields) {
        const char* name = field.c_str();
        const Volume volume = make_field(name, res);
        for (unsigned threads : thread_counts) {
            double best_mc = 1e300, best_warp = 1e300, best_check = 1e300;
            std::uint64_t pairs = 0;
            Mesh plain, warped;
            WarpStats best_stats;
            for (int r = 0; r < repeats; ++r) {
                ExtractOptions o;
                o.iso = field_iso(name);
                o.threads = threads;
                double t0 = seconds_now();
                plain = marching_cubes(volume, o);
                double t1 = seconds_now();
                warped = plain;
                WarpOptions w;
                w.threads = threads;
                WarpStats stats;
                const double t2 = seconds_now();
                warp_mesh(warped, volume.dims(), w, &stats);
                const double t3 = seconds_now();
                best_mc = std::min(best_mc, t1 - t0);
                if (t3 - t2 < best_warp) best_warp = t3 - t2, best_stats = stats;
                pairs = find_self_intersections(warped, threads).pairs;
                best_check = std::min(best_check, seconds_now() - t3);
            }
            const QualityReport q = measure_quality(warped, threads);
            std::printf("| %s %zu^3 | %u | %zu | %.3f | %.3f | %.2f | %.3f, %.3f, %.3f, %.3f | %zu | %.9g | "
                        "%.3f | %.2f | "
                        "%llu |\n",
                        name, res, threads, plain.triangle_count(), best_mc, best_warp, best_warp / best_mc,
                        best_stats.short_edges_s, best_stats.altitudes_s, best_stats.final_short_edges_s,
                        best_stats.repair_s, warped.triangle_count(), q.B_max, best_check,
                        best_check / best_warp, static_cast<unsigned long long>(pairs));
        }
    }
}

} // namespace

int main(int argc, char** argv) {
    try {
        run(argc, argv);
    } catch (const std::exception& e) {
        std::fprintf(stderr, "warpcubes_stage_bench: %s\n", e.what());
        return 2;
    }
}
