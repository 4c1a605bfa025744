// The memory estimate behind --max-memory against the measured peak resident memory of real jobs,
// and the size parsing and the refusal through the CLI.
#include <gtest/gtest.h>

#include <cstdio>
#include <random>
#include <string>
#include <vector>

#include "cli_process.hpp"
#include "test_files.hpp"
#include "warpcubes/error.hpp"
#include "warpcubes/extract.hpp"
#include "warpcubes/fields.hpp"
#include "warpcubes/memory_estimate.hpp"
#include "warpcubes/read_volume.hpp"

using namespace warpcubes;
using warpcubes::testing::TempDir;

TEST(MemorySize, ParsesSuffixesAndRejectsGarbage) {
    std::uint64_t b = 1;
    ASSERT_TRUE(parse_memory_size("0", b));
    EXPECT_EQ(b, 0u);
    ASSERT_TRUE(parse_memory_size("100000", b));
    EXPECT_EQ(b, 100000u);
    ASSERT_TRUE(parse_memory_size("512M", b));
    EXPECT_EQ(b, 512ull * 1024 * 1024);
    ASSERT_TRUE(parse_memory_size("8G", b));
    EXPECT_EQ(b, 8ull << 30);
    ASSERT_TRUE(parse_memory_size("1.5GiB", b));
    EXPECT_EQ(b, 3ull << 29);
    ASSERT_TRUE(parse_memory_size("2t", b));
    EXPECT_EQ(b, 2ull << 40);
    ASSERT_TRUE(parse_memory_size("64kb", b));
    EXPECT_EQ(b, 65536u);
    for (const char* bad : {"", "M", "-1G", "12Q", "1..5G", "1G2", "lots", "99999999999999999999G", "1e3"})
        EXPECT_FALSE(parse_memory_size(bad, b)) << bad;
    EXPECT_EQ(format_memory_size(12), "12 bytes");
    EXPECT_EQ(format_memory_size(3ull << 29), "1.5 GiB");
    EXPECT_EQ(format_memory_size(512ull << 20), "512 MiB");
}

namespace {

Volume noise_volume(std::size_t n, unsigned seed) {
    Volume v(ScalarType::f32, {n, n, n});
    std::mt19937 rng(seed);
    std::uniform_real_distribution<float> u(0.0f, 1.0f);
    float* s = static_cast<float*>(v.mutable_data());
    for (std::size_t m = 0; m < v.sample_count(); ++m) s[m] = u(rng);
    return v;
}

} // namespace

TEST(MemoryEstimate, VertexCountIsTheCrossedEdgeCountAndBoundsTheRealMesh) {
    for (const char* spec : {"gyroid:40", "blobs:40", "torus:33", "noise"}) {
        const bool noise = std::string(spec) == "noise";
        const Volume v = noise ? noise_volume(32, 3) : make_field_from_spec(spec, 0);
        PipelineOptions options;
        options.extract.iso = noise ? 0.5 : field_iso(spec);
        const MemoryEstimate e = estimate_memory(v, options);
        const Mesh mesh = marching_cubes(v, options.extract);
        EXPECT_EQ(e.vertices, mesh.vertex_count()) << spec;
        EXPECT_GE(e.triangles, mesh.triangle_count()) << spec;
        EXPECT_EQ(e.volume_bytes, v.byte_size());
        EXPECT_GE(worst_case_memory(v, options), e.total_bytes);
        options.extract.topology = Topology::mc33;
        const MemoryEstimate e33 = estimate_memory(v, options);
        const Mesh mesh33 = marching_cubes(v, options.extract);
        EXPECT_GE(e33.vertices, mesh33.vertex_count()) << spec;
        EXPECT_GE(e33.triangles, mesh33.triangle_count()) << spec;
    }
}

TEST(MemoryEstimate, DroppingComponentsCostsOnlyWhereNothingDearerRuns) {
    const Volume v = make_field_from_spec("blobs:40", 0);
    PipelineOptions plain;
    plain.extract.iso = field_iso("blobs:40");
    plain.warp = false;
    plain.measure = false;
    PipelineOptions filtered = plain;
    filtered.components.largest_only = true;
    const MemoryEstimate a = estimate_memory(v, plain), b = estimate_memory(v, filtered);
    EXPECT_EQ(b.mesh_bytes - a.mesh_bytes,
              static_cast<std::uint64_t>(double(a.vertices) * MemoryCosts::components_bytes_per_vertex));
    // After a warp or beside the quality measurement, its scratch is the smaller.
    for (PipelineOptions* o : {&plain, &filtered}) o->measure = true;
    EXPECT_EQ(estimate_memory(v, plain).total_bytes, estimate_memory(v, filtered).total_bytes);
    for (PipelineOptions* o : {&plain, &filtered}) o->warp = true;
    EXPECT_EQ(estimate_memory(v, plain).total_bytes, estimate_memory(v, filtered).total_bytes);
}

namespace {

#if defined(__SANITIZE_ADDRESS__)
constexpr bool sanitized = true;
#elif defined(__has_feature)
#if __has_feature(address_sanitizer)
constexpr bool sanitized = true;
#else
constexpr bool sanitized = false;
#endif
#else
constexpr bool sanitized = false;
#endif

/// Peak RSS of `warpcubes extract ARGS -o OUT.ply --quiet --threads 2`.
std::uint64_t measured_peak(const std::vector<std::string>& extract_args, const TempDir& dir) {
    std::vector<std::string> args{"extract"};
    args.insert(args.end(), extract_args.begin(), extract_args.end());
    args.insert(args.end(), {"-o", dir.file("out.ply"), "--quiet", "--threads", "2"});
    const auto r = warpcubes::testing::run_process(WARPCUBES_CLI, args, dir.path().string(), 300);
    EXPECT_EQ(r.status, 0) << r.err;
    return r.max_rss_bytes;
}

void write_noise(const std::string& path, std::size_t n, unsigned seed) {
    std::mt19937 rng(seed);
    std::uniform_real_distribution<float> u(0.0f, 1.0f);
    std::vector<float> samples(n * n * n);
    for (float& s : samples) s = u(rng);
    std::FILE* f = std::fopen(path.c_str(), "wb");
    ASSERT_NE(f, nullptr);
    ASSERT_EQ(std::fwrite(samples.data(), sizeof(float), samples.size(), f), samples.size());
    std::fclose(f);
}

} // namespace

// Every kind of job the costs tell apart: warped, plain Marching Cubes, and plain with quality
// measurement (--stats), both topologies, on fields and noise; and one larger field of each kind,
// where the per-element costs outweigh the fixed one.
TEST(MemoryEstimate, CoversTheMeasuredPeakWithinAFactorThree) {
    if (sanitized)
        GTEST_SKIP() << "AddressSanitizer's shadow memory and quarantine inflate the resident size";
    TempDir dir;
    const std::size_t n = 56;
    write_noise(dir.file("noise.raw"), n, 7);
    const std::string dims = std::to_string(n) + "," + std::to_string(n) + "," + std::to_string(n);
    enum Kind { warped, plain, plain_measured };
    struct Job {
        std::string label, spec; // spec: a built-in field, or "" for the noise file
        Topology topology;
        Kind kind;
    };
    const char* const kind_names[] = {"warp", "no-warp", "no-warp+stats"};
    std::vector<Job> jobs;
    for (Kind kind : {warped, plain, plain_measured}) {
        for (Topology t : {Topology::classic, Topology::mc33})
            for (const char* spec : {"gyroid:128", "blobs:128", ""})
                jobs.push_back({std::string(*spec ? spec : "noise") +
                                    (t == Topology::mc33 ? " mc33 " : " classic ") + kind_names[kind],
                                spec, t, kind});
        jobs.push_back(
            {std::string("gyroid:224 classic ") + kind_names[kind], "gyroid:224", Topology::classic, kind});
    }
    for (const Job& job : jobs) {
        const std::string topo = job.topology == Topology::mc33 ? "mc33" : "classic";
        std::vector<std::string> args{"--topology", topo};
        if (job.spec.empty())
            args.insert(args.end(), {dir.file("noise.raw"), "--dims", dims, "--type", "f32", "--iso", "0.5"});
        else
            args.insert(args.end(), {"--field", job.spec});
        if (job.kind != warped) args.push_back("--no-warp");
        if (job.kind == plain_measured) args.insert(args.end(), {"--stats", dir.file("stats.json")});
        // Measured first: a forked child starts with this process's resident size, so no volume may
        // be held here while the job runs.
        const std::uint64_t peak = measured_peak(args, dir);
        RawVolumeOptions raw;
        raw.dims = {n, n, n};
        raw.type = ScalarType::f32;
        const Volume volume =
            job.spec.empty() ? read_raw(dir.file("noise.raw"), raw) : make_field_from_spec(job.spec, 0);
        PipelineOptions options;
        options.extract.iso = job.spec.empty() ? 0.5 : field_iso(job.spec);
        options.extract.topology = job.topology;
        options.warp = job.kind == warped;
        options.measure = job.kind != plain; // --quiet measures nothing unless --stats asks
        const MemoryEstimate e = estimate_memory(volume, options);
        // The estimate the command line uses, from the size Marching Cubes counts.
        const Mesh mesh = marching_cubes(volume, options.extract);
        const MemoryEstimate counted =
            estimate_memory(volume, MeshSize{mesh.vertex_count(), mesh.triangle_count()}, options);
        EXPECT_GE(counted.total_bytes, peak) << job.label;
        EXPECT_LE(counted.total_bytes, e.total_bytes) << job.label;
        // With no options given, the costliest kind of job.
        EXPECT_GE(estimate_memory(volume, MeshSize{mesh.vertex_count(), mesh.triangle_count()}).total_bytes,
                  counted.total_bytes)
            << job.label;
        std::printf("%-28s vertices %9llu  estimate %8.1f MiB  measured peak %8.1f MiB  ratio %.2f\n",
                    job.label.c_str(), static_cast<unsigned long long>(e.vertices), e.total_bytes / 1048576.0,
                    peak / 1048576.0, double(e.total_bytes) / double(peak));
        EXPECT_GE(e.total_bytes, peak) << job.label;
        EXPECT_LE(e.total_bytes, 3 * peak) << job.label;
    }
}

TEST(MemoryEstimate, CountedHookSeesTheMeshSizeBeforeItIsAllocatedAndCanStopIt) {
    const Volume v = make_field("blobs", 40);
    ExtractOptions options;
    options.iso = field_iso("blobs");
    std::vector<MeshSize> seen;
    options.counted = [&](const MeshSize& size) { seen.push_back(size); };
    const Mesh mesh = marching_cubes(v, options);
    ASSERT_EQ(seen.size(), 1u);
    EXPECT_EQ(seen[0].vertices, mesh.vertex_count());
    EXPECT_EQ(seen[0].triangles, mesh.triangle_count());
    options.counted = [](const MeshSize&) { throw InputError("too big"); };
    EXPECT_THROW(marching_cubes(v, options), InputError);
}

TEST(MemoryEstimate, CliRefusesAJobOverTheLimitAndRunsItWithoutOne) {
    TempDir dir;
    const auto refused = warpcubes::testing::run_process(
        WARPCUBES_CLI,
        {"extract", "--field", "gyroid:64", "--max-memory", "20M", "-o", dir.file("g.ply"), "--quiet"},
        dir.path().string(), 60);
    EXPECT_EQ(refused.status, 2);
    EXPECT_NE(refused.err.find("needs about"), std::string::npos) << refused.err;
    EXPECT_NE(refused.err.find("more than --max-memory 20 MiB"), std::string::npos) << refused.err;
    EXPECT_EQ(refused.err.find('\n'), refused.err.size() - 1) << refused.err;
    EXPECT_FALSE(std::filesystem::exists(dir.file("g.ply")));
    const auto unlimited = warpcubes::testing::run_process(
        WARPCUBES_CLI,
        {"extract", "--field", "gyroid:64", "--max-memory", "0", "-o", dir.file("g.ply"), "--quiet"},
        dir.path().string(), 60);
    EXPECT_EQ(unlimited.status, 0) << unlimited.err;
    EXPECT_TRUE(std::filesystem::exists(dir.file("g.ply")));
    // A built-in field is checked before its samples are generated: 4096^3 floats are 256 GiB.
    const auto field = warpcubes::testing::run_process(
        WARPCUBES_CLI, {"extract", "--field", "sphere:4096", "--max-memory", "8G", "--quiet"},
        dir.path().string(), 60);
    EXPECT_EQ(field.status, 2) << field.err;
    EXPECT_NE(field.err.find("needs about 256 GiB, more than --max-memory 8.0 GiB"), std::string::npos)
        << field.err;
}
