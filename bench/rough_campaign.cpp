// A campaign over rough random volumes, longer than the test suite runs: white noise, blurred by 0-2
// passes of a 7-point average, then (optionally) rounded to a lattice of levels, which puts many
// samples exactly at iso and vertices on simple grid fractions. Each volume is meshed and warped,
// and the guarantee measured by measure_quality: B <= 1.5, every edge at least epsilon, manifold
// and oriented; with --check-intersections also the pairs of triangles that still meet.
//   warpcubes_rough_campaign [SEEDS [classic|mc33 [--check-intersections] [--no-rewarp]
//                            [--count-crossings] [--dump DIR] [--only L,P,S] [--first-seed F]]]
// (--first-seed: seeds F .. F + SEEDS - 1 of each family instead of 1 .. SEEDS, for a run that adds
// volumes no run before it saw; --only: just the volume of levels L, passes P, seed S; --no-rewarp: the warp
// alone, not checked and warped again where it misses the bound; --count-crossings: the mesh as made without
// the check is searched for triangles that meet (find_self_intersections), and a volume with any counts as
// failing: what a run without --check-intersections hands out.) Prints one line per failing volume (and, with
// --dump, writes it to DIR as .npy) and a summary, with the failing volumes per family.
#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>
#include <vector>

#include "test_volumes.hpp"
#include "warpcubes/extract.hpp"
#include "warpcubes/pipeline.hpp"
#include "warpcubes/quality.hpp"
#include "warpcubes/self_intersection.hpp"
#include "warpcubes/volume.hpp"
#include "warpcubes/warp.hpp"

using namespace warpcubes;

namespace {

void write_npy(const std::string& path, const Volume& v) {
    const auto dims = v.dims();
    std::FILE* f = std::fopen(path.c_str(), "wb");
    if (!f) return;
    char text[128];
    const int length = std::snprintf(text, sizeof text,
                                     "{'descr': '<f4', 'fortran_order': True, 'shape': (%zu, %zu, %zu), }",
                                     dims[0], dims[1], dims[2]);
    std::string header(text, std::size_t(length));
    while ((10 + header.size() + 1) % 64) header += ' ';
    header += '\n';
    const unsigned short header_length = static_cast<unsigned short>(header.size());
    std::fwrite("\x93NUMPY\x01\x00", 1, 8, f);
    std::fwrite(&header_length, 2, 1, f);
    std::fwrite(header.data(), 1, header.size(), f);
    std::fwrite(v.data(), sizeof(float), v.sample_count(), f);
    std::fclose(f);
}

} // namespace

int main(int argc, char** argv) {
    const int seeds = argc > 1 ? std::atoi(argv[1]) : 40;
    const bool mc33 = argc > 2 && std::strcmp(argv[2], "mc33") == 0;
    bool check = false, rewarp = true, count_crossings = false, close_check = true;
    std::string dump;
    int only[3] = {-1, -1, -1};
    int first_seed = 1;
    for (int i = 3; i < argc; ++i) {
        if (std::strcmp(argv[i], "--first-seed") == 0 && i + 1 < argc) first_seed = std::atoi(argv[++i]);
        if (std::strcmp(argv[i], "--check-intersections") == 0) check = true;
        if (std::strcmp(argv[i], "--no-rewarp") == 0) rewarp = false;
        if (std::strcmp(argv[i], "--no-close-sheet-check") == 0) close_check = false;
        if (std::strcmp(argv[i], "--count-crossings") == 0) count_crossings = true;
        if (std::strcmp(argv[i], "--only") == 0 && i + 1 < argc &&
            std::sscanf(argv[++i], "%d,%d,%d", &only[0], &only[1], &only[2]) != 3)
            only[0] = -1;
        if (std::strcmp(argv[i], "--dump") == 0 && i + 1 < argc) dump = argv[++i];
    }
    int total = 0, failing = 0;
    double worst_B = 0, shortest = 1e300;
    std::uint64_t crossings = 0, found_pairs = 0, untangled = 0, parted = 0;
    int crossing_volumes = 0;
    std::string family_lines;
    for (int levels : {0, 2, 3, 4, 5, 6, 8, 10, 12})
        for (int passes : {0, 1, 2}) {
            int family_failing = 0, family_crossing = 0;
            std::uint64_t family_pairs = 0;
            for (int seed = first_seed; seed < first_seed + seeds; ++seed) {
                if (only[0] >= 0 && (levels != only[0] || passes != only[1] || seed != only[2])) continue;
                const Volume volume = testing::rough_lattice_volume(levels, passes, seed);
                const auto dims = volume.dims();
                PipelineOptions o;
                o.extract.topology = mc33 ? Topology::mc33 : Topology::classic;
                o.extract.threads = 2;
                o.warp_options.check_intersections = check;
                o.warp_options.rewarp_over_bound = rewarp;
                o.warp_options.check_close_sheets = close_check;
                const PipelineResult r = mesh_isosurface(volume, o);
                const QualityReport& q = r.quality;
                ++total;
                worst_B = std::max(worst_B, q.B_max);
                shortest = std::min(shortest, q.shortest_edge);
                crossings += r.warp.crossing_pairs;
                untangled += r.warp.untangled;
                parted += r.warp.diagonals_parted;
                // A search of the mesh as it is handed out.
                const std::uint64_t pairs =
                    !count_crossings ? 0 : find_self_intersections(r.mesh, 2, 0).pairs;
                found_pairs += pairs;
                crossing_volumes += pairs > 0;
                family_crossing += pairs > 0;
                family_pairs += pairs;
                const bool bad = !(q.B_max <= 1.5) || !(q.shortest_edge >= 0.4) || !q.manifold ||
                                 !q.oriented || (check && r.warp.crossing_pairs > 0) || pairs > 0;
                if (!bad) continue;
                ++failing;
                ++family_failing;
                std::printf("levels %d passes %d seed %d (%zu x %zu x %zu): max B %.17g, shortest edge %.9g, "
                            "manifold "
                            "%d, oriented %d, crossing pairs %llu\n",
                            levels, passes, seed, dims[0], dims[1], dims[2], q.B_max, q.shortest_edge,
                            int(q.manifold), int(q.oriented),
                            static_cast<unsigned long long>(count_crossings ? pairs : r.warp.crossing_pairs));
                std::fflush(stdout);
                if (!dump.empty())
                    write_npy(dump + "/levels" + std::to_string(levels) + "_passes" + std::to_string(passes) +
                                  "_seed" + std::to_string(seed) + ".npy",
                              volume);
            }
            char line[160];
            std::snprintf(line, sizeof line, "| %d | %d | %d | %d | %llu |\n", levels, passes, family_failing,
                          family_crossing, static_cast<unsigned long long>(family_pairs));
            family_lines += line;
        }
    std::printf("%d volumes, %d failing; max B %.12g, shortest edge %.9g%s\n", total, failing, worst_B,
                shortest, check ? (", crossing pairs left " + std::to_string(crossings)).c_str() : "");
    std::printf("touching face diagonals set apart: %llu%s\n", static_cast<unsigned long long>(parted),
                check ? (", pairs untangled in guarded warps: " + std::to_string(untangled)).c_str() : "");
    if (count_crossings)
        std::printf("without the check: %d volumes with crossings, %llu pairs\n", crossing_volumes,
                    static_cast<unsigned long long>(found_pairs));
    std::printf("\n| levels | passes | failing | with crossings | pairs |\n|---|---|---|---|---|\n%s",
                family_lines.c_str());
    return 0;
}
