// Warping: the quality bound, topology and accuracy on a corpus of seeded inputs, measured by the
// quality module (independent of the warping code) and by distances computed here.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <map>
#include <numbers>
#include <random>
#include <string>

#include "test_volumes.hpp"
#include "warp_mesh.hpp"
#include "warpcubes/extract.hpp"
#include "warpcubes/fields.hpp"
#include "warpcubes/pipeline.hpp"
#include "warpcubes/quality.hpp"
#include "warpcubes/warp.hpp"

using namespace warpcubes;
using namespace warpcubes::testing;

namespace {

const double min_angle_bound = std::asin(1.0 / 3.0) * 180.0 / std::numbers::pi;

struct Corpus {
    int inputs = 0;
    double worst_b = 0, worst_angle = 180, shortest = 1e9;
};
Corpus corpus;

// Prints what the tests of this process measured over all their inputs (the bounds themselves are
// asserted per input).
class CorpusReport : public ::testing::Environment {
public:
    void TearDown() override {
        if (corpus.inputs == 0) return;
        std::printf("warp corpus: %d inputs, max B %.9g, min angle %.6f deg, shortest edge %.6f\n",
                    corpus.inputs, corpus.worst_b, corpus.worst_angle, corpus.shortest);
    }
};
[[maybe_unused]] ::testing::Environment* const corpus_report =
    ::testing::AddGlobalTestEnvironment(new CorpusReport);

struct Outcome {
    Mesh plain, warped;
    QualityReport before, after;
    WarpStats stats;
};

Outcome extract_and_warp(const Volume& v, double iso, Topology topology = Topology::classic,
                         unsigned threads = 1) {
    ExtractOptions o;
    o.iso = iso;
    o.topology = topology;
    o.threads = threads;
    Outcome r;
    r.plain = marching_cubes(v, o);
    r.warped = r.plain;
    WarpOptions w;
    w.threads = threads;
    warp_mesh(r.warped, v.dims(), w, &r.stats);
    r.before = measure_quality(r.plain, 1);
    r.after = measure_quality(r.warped, 1);
    return r;
}

// A mesh of `points` (on no grid edge) and `triangles` (three vertex ids each), for the tests of one
// change on a configuration cut out of a real mesh.
template <std::size_t N>
Mesh mesh_of(const float (&points)[N][3], const std::vector<std::uint32_t>& triangles) {
    Mesh mesh;
    for (const auto& q : points) {
        for (float c : q) mesh.positions.push_back(c);
        mesh.vertex_grid_edge.push_back(no_grid_edge);
    }
    mesh.triangles.assign(triangles.begin(), triangles.end());
    return mesh;
}

// Everything the warped mesh must satisfy, whatever the input.
void expect_guarantee(const Outcome& r, const std::string& what) {
    const QualityReport& q = r.after;
    ++corpus.inputs;
    if (q.triangles > 0) {
        corpus.worst_b = std::max(corpus.worst_b, q.B_max);
        corpus.worst_angle = std::min(corpus.worst_angle, q.min_angle_deg);
        corpus.shortest = std::min(corpus.shortest, q.shortest_edge);
    }
    EXPECT_LE(q.B_max, 1.5) << what << " at " << q.worst_centroid[0] << "," << q.worst_centroid[1] << ","
                            << q.worst_centroid[2];
    if (q.triangles > 0) {
        EXPECT_GE(q.min_angle_deg, min_angle_bound) << what;
    }
    if (q.triangles > 0) {
        EXPECT_GE(q.shortest_edge, 0.4) << what;
    }
    EXPECT_EQ(q.zero_area, 0u) << what;
    EXPECT_EQ(q.non_manifold_edges, 0u) << what;
    EXPECT_EQ(q.non_manifold_vertices, 0u) << what;
    EXPECT_EQ(q.inconsistently_oriented_edges, 0u) << what;
    if (r.before.boundary_edges == 0) {
        EXPECT_EQ(q.boundary_edges, 0u) << what << ": a closed surface must stay closed";
    }
    EXPECT_EQ(q.euler_characteristic, r.before.euler_characteristic - r.stats.bubbles_euler) << what;
    EXPECT_EQ(q.euler_characteristic, euler_direct(r.warped)) << what;
    if (r.before.boundary_edges == 0 && !r.warped.empty()) {
        EXPECT_GT(signed_volume6(r.warped), 0.0) << what;
    }
}

Volume at_iso_noise(std::uint64_t seed, std::size_t n) {
    Volume v = white_noise(seed, {n, n, n});
    float* s = static_cast<float*>(v.mutable_data());
    for (std::size_t k = 0; k < v.sample_count(); ++k) s[k] = std::round(s[k] * 2.0f) / 2.0f;
    return v;
}

} // namespace

TEST(Warp, SmoothRandomFields) {
    for (std::uint64_t seed = 1; seed <= 400; ++seed) {
        const std::size_t n = 10 + seed % 15;
        Volume v = gaussian_blobs(seed, {n, n + seed % 3, n + 1}, 2 + int(seed % 7));
        if (seed % 2) fill_border(v, -1.0f);
        expect_guarantee(extract_and_warp(v, 0.0), "blobs seed " + std::to_string(seed));
        if (HasFailure()) return;
    }
}

TEST(Warp, WhiteNoise) {
    for (std::uint64_t seed = 1; seed <= 500; ++seed) {
        Volume v = white_noise(seed, {6 + seed % 9, 7 + seed % 5, 8});
        if (seed % 3 == 0) fill_border(v, -1.0f);
        expect_guarantee(extract_and_warp(v, seed % 4 == 0 ? 0.3 : 0.0),
                         "noise seed " + std::to_string(seed));
        if (HasFailure()) return;
    }
}

TEST(Warp, QuantizedAndExactlyAtIso) {
    for (std::uint64_t seed = 1; seed <= 300; ++seed) {
        Volume blobs = gaussian_blobs(seed + 1000, {16, 15, 14}, 5);
        fill_border(blobs, -1.0f);
        const Volume q = quantize_u8(blobs, 40.0, 100.0);
        expect_guarantee(extract_and_warp(q, 100.0), "u8 seed " + std::to_string(seed));
        Volume z = at_iso_noise(seed, 8 + seed % 5);
        if (seed % 2) fill_border(z, -1.0f);
        expect_guarantee(extract_and_warp(z, 0.0), "at-iso seed " + std::to_string(seed));
        if (HasFailure()) return;
    }
}

TEST(Warp, AnalyticShapesStayOnTheirSurface) {
    std::mt19937_64 rng(99);
    std::uniform_real_distribution<double> shift(-0.5, 0.5);
    double worst_distance = 0, sum2 = 0;
    std::size_t count = 0;
    for (int trial = 0; trial < 40; ++trial) {
        const std::size_t res = 18 + std::size_t(trial) % 23;
        const double c[3] = {(res - 1) / 2.0 + shift(rng), (res - 1) / 2.0 + shift(rng),
                             (res - 1) / 2.0 + shift(rng)};
        const double r = 0.33 * double(res), major = 0.25 * double(res), minor = 0.1 * double(res) + 0.5;
        const bool sphere = trial % 2 == 0;
        auto distance = [&](const float* p) {
            const double x = p[0] - c[0], y = p[1] - c[1], z = p[2] - c[2];
            if (sphere) return std::abs(std::sqrt(x * x + y * y + z * z) - r);
            return std::abs(std::hypot(std::hypot(x, y) - major, z) - minor);
        };
        const Volume v = float_volume({res, res, res}, [&](double x, double y, double z) {
            if (sphere) return r - std::hypot(x - c[0], y - c[1], z - c[2]);
            return minor - std::hypot(std::hypot(x - c[0], y - c[1]) - major, z - c[2]);
        });
        const Outcome o = extract_and_warp(v, 0.0);
        expect_guarantee(o, (sphere ? "sphere " : "torus ") + std::to_string(res));
        EXPECT_EQ(o.after.euler_characteristic, sphere ? 2 : 0);
        for (std::size_t n = 0; n < o.warped.vertex_count(); ++n) {
            const double d = distance(&o.warped.positions[3 * n]);
            worst_distance = std::max(worst_distance, d);
            sum2 += d * d;
            ++count;
        }
    }
    EXPECT_LE(worst_distance, 0.5);
    std::printf("analytic shapes: max distance %.4f voxel, rms %.4f voxel\n", worst_distance,
                std::sqrt(sum2 / count));
}

TEST(Warp, GyroidClippedByABallWithASharpCrease) {
    for (int trial = 0; trial < 10; ++trial) {
        const std::size_t n = 24 + trial * 3;
        const double scale = 0.6 + 0.05 * trial, cx = (n - 1) / 2.0 + 0.1 * trial;
        const Volume v = float_volume({n, n, n}, [&](double x, double y, double z) {
            const double g = std::sin(scale * x) * std::cos(scale * y) +
                             std::sin(scale * y) * std::cos(scale * z) +
                             std::sin(scale * z) * std::cos(scale * x);
            const double ball = 0.4 * double(n) - std::hypot(x - cx, y - cx, z - cx);
            return std::min(g, ball);
        });
        expect_guarantee(extract_and_warp(v, 0.0), "clipped gyroid " + std::to_string(n));
        if (HasFailure()) return;
    }
}

TEST(Warp, EverySingleCubeAndRandomTwoByTwoBlocks) {
    std::mt19937_64 rng(5);
    std::uniform_real_distribution<double> above(0.0, 1.0), below(-1.0, -1e-6);
    for (unsigned mask = 1; mask < 256; ++mask) {
        for (int trial = 0; trial < 8; ++trial) {
            Volume v = float_volume({4, 4, 4}, [&](double x, double y, double z) {
                const bool mid = x >= 1 && x <= 2 && y >= 1 && y <= 2 && z >= 1 && z <= 2;
                const int c = mid ? int(x - 1) | int(y - 1) << 1 | int(z - 1) << 2 : -1;
                if (c < 0 || !((mask >> c) & 1)) return below(rng);
                return trial == 0 ? 0.0 : trial == 1 ? 1e-4 * above(rng) : above(rng);
            });
            expect_guarantee(extract_and_warp(v, 0.0), "cube mask " + std::to_string(mask));
            if (HasFailure()) return;
        }
    }
    // 2x2x2 blocks of cubes: random signs on the 27 samples, random magnitudes, inside a closed border.
    for (int trial = 0; trial < 10000; ++trial) {
        const std::uint32_t signs = static_cast<std::uint32_t>(rng());
        const int style = trial % 3;
        Volume v = float_volume({5, 5, 5}, [&](double x, double y, double z) {
            const bool mid = x >= 1 && x <= 3 && y >= 1 && y <= 3 && z >= 1 && z <= 3;
            if (!mid) return below(rng);
            const int bit = int(x - 1) + 3 * int(y - 1) + 9 * int(z - 1);
            if (!((signs >> bit) & 1)) return below(rng);
            return style == 0 ? 0.0 : style == 1 ? above(rng) * above(rng) * above(rng) : above(rng);
        });
        expect_guarantee(extract_and_warp(v, 0.0), "2x2x2 trial " + std::to_string(trial));
        if (HasFailure()) return;
    }
}

TEST(Warp, BuiltInFieldsBothTopologies) {
    for (Topology t : {Topology::classic, Topology::mc33}) {
        for (const char* name : {"sphere", "torus", "gyroid", "marschner-lobb", "tangle", "blobs"}) {
            const Volume v = make_field(name, 48);
            expect_guarantee(extract_and_warp(v, field_iso(name), t),
                             std::string(name) + (t == Topology::mc33 ? " mc33" : " classic"));
        }
    }
}

// The checks judge positions rounded to the floats the mesh is written with. g++ 12 at -O3 once
// turned that rounding into a copy for two of the three coordinates, and tangle at 128 then came out
// with B = 1.5000016 although every check had passed.
TEST(Warp, ChecksSeeTheFloatPositionsThatAreWritten) {
    volatile double x = 27.979611110783967, y = 1.1, z = 2.2;
    const detail::Vec3 r = detail::to_float_grid({x, y, z});
    EXPECT_EQ(r[0], double(27.979611110783967f));
    EXPECT_EQ(r[1], double(1.1f));
    EXPECT_EQ(r[2], double(2.2f));
    const Volume v = make_field("tangle", 128);
    expect_guarantee(extract_and_warp(v, field_iso("tangle")), "tangle 128");
}

TEST(Warp, SameMeshForEveryThreadCount) {
    const Volume v = make_field("gyroid", 40);
    const Outcome one = extract_and_warp(v, 0.0, Topology::classic, 1);
    for (unsigned threads : {2u, 3u, 4u, 8u}) {
        const Outcome o = extract_and_warp(v, 0.0, Topology::classic, threads);
        EXPECT_EQ(o.warped.positions, one.warped.positions) << threads;
        EXPECT_EQ(o.warped.triangles, one.warped.triangles) << threads;
    }
}

// The corner pass finds each slab's vertices from the range of vertex ids its corners hold, which
// Marching Cubes keeps short by numbering vertices layer by layer. Numbered at random, the ranges
// span the whole mesh (and the slabs of a parity then run one after another): every corner must
// still be found, and the result must not depend on the thread count.
TEST(Warp, VerticesNumberedInAnyOrderStillMeetTheBound) {
    const Volume v = make_field("gyroid", 40);
    ExtractOptions o;
    o.iso = 0.0;
    const Mesh plain = marching_cubes(v, o);
    const std::size_t nv = plain.vertex_count();
    std::vector<std::uint32_t> order(nv);
    for (std::size_t i = 0; i < nv; ++i) order[i] = static_cast<std::uint32_t>(i);
    std::mt19937 rng(7);
    std::shuffle(order.begin(), order.end(), rng); // new id i is old vertex order[i]
    std::vector<std::uint32_t> new_id(nv);
    for (std::size_t i = 0; i < nv; ++i) new_id[order[i]] = static_cast<std::uint32_t>(i);
    Mesh shuffled;
    shuffled.positions.resize(3 * nv);
    shuffled.vertex_grid_edge.resize(nv);
    for (std::size_t i = 0; i < nv; ++i) {
        for (int a = 0; a < 3; ++a) shuffled.positions[3 * i + a] = plain.positions[3 * order[i] + a];
        shuffled.vertex_grid_edge[i] = plain.vertex_grid_edge[order[i]];
    }
    shuffled.triangles.resize(plain.triangles.size());
    for (std::size_t i = 0; i < plain.triangles.size(); ++i)
        shuffled.triangles[i] = new_id[plain.triangles[i]];
    Outcome one, three;
    for (auto [threads, out] : {std::pair<unsigned, Outcome*>{1u, &one}, {3u, &three}}) {
        out->plain = shuffled;
        out->warped = shuffled;
        WarpOptions w;
        w.threads = threads;
        warp_mesh(out->warped, v.dims(), w, &out->stats);
        out->before = measure_quality(out->plain, 1);
        out->after = measure_quality(out->warped, 1);
        expect_guarantee(*out, "shuffled gyroid:40 at " + std::to_string(threads) + " threads");
    }
    // Every corner was found: as many clusters as in Marching Cubes' own numbering.
    auto corners = [](const WarpStats& st) {
        std::uint64_t n = st.clusters_refused;
        for (std::uint64_t c : st.clusters) n += c;
        return n;
    };
    Mesh in_order = plain;
    WarpStats ordered;
    warp_mesh(in_order, v.dims(), WarpOptions{}, &ordered);
    EXPECT_GT(corners(ordered), 1000u);
    EXPECT_EQ(corners(one.stats), corners(ordered));
    EXPECT_EQ(three.warped.positions, one.warped.positions);
    EXPECT_EQ(three.warped.triangles, one.warped.triangles);
}

// The passes after the corner pass work in slabs along z, eight edge caps (32 voxels) thick, the
// even ones at once and then the odd ones: volumes taller than that cross slab borders everywhere.
TEST(Warp, TallVolumesAreTheSameForEveryThreadCountAndMeetTheBound) {
    for (std::uint64_t seed = 1; seed <= 36; ++seed) {
        const std::array<std::size_t, 3> dims{7 + seed % 4, 8 + seed % 3, 70 + 9 * (seed % 11)};
        // Noise, smooth blobs, and noise with many samples exactly at iso.
        Volume v = seed % 3 == 1 ? gaussian_blobs(seed, {dims[0] + 8, dims[1] + 8, dims[2]}, 40)
                                 : white_noise(seed, dims);
        if (seed % 3 == 2) {
            float* samples = static_cast<float*>(v.mutable_data());
            for (std::size_t k = 0; k < v.sample_count(); ++k)
                samples[k] = std::round(samples[k] * 2.0f) / 2.0f;
        }
        if (seed % 2) fill_border(v, -1.0f);
        const std::string what = "tall seed " + std::to_string(seed);
        const Outcome one = extract_and_warp(v, 0.0, Topology::classic, 1);
        expect_guarantee(one, what);
        // The surface spans more than two slabs, so slabs of both parities hold some of it.
        float z_lo = 1e30f, z_hi = -1e30f;
        for (std::size_t i = 2; i < one.warped.positions.size(); i += 3)
            z_lo = std::min(z_lo, one.warped.positions[i]), z_hi = std::max(z_hi, one.warped.positions[i]);
        EXPECT_GT(z_hi - z_lo, 64.0f) << what;
        for (unsigned threads : {2u, 3u}) {
            const Outcome o = extract_and_warp(v, 0.0, Topology::classic, threads);
            ASSERT_EQ(o.warped.positions, one.warped.positions) << what << ", " << threads << " threads";
            ASSERT_EQ(o.warped.triangles, one.warped.triangles) << what << ", " << threads << " threads";
        }
        if (HasFailure()) return;
    }
    // A smooth surface through many slabs, as large volumes have.
    const Volume g = float_volume({40, 40, 150}, [](double x, double y, double z) {
        const double s = 0.45;
        return std::sin(s * x) * std::cos(s * y) + std::sin(s * y) * std::cos(s * z) +
               std::sin(s * z) * std::cos(s * x);
    });
    const Outcome one = extract_and_warp(g, 0.0, Topology::classic, 1);
    expect_guarantee(one, "tall gyroid");
    EXPECT_GT(one.stats.altitude_collapses, 0u);
    EXPECT_GT(one.stats.repair_flips, 0u);
    for (unsigned threads : {2u, 4u}) {
        const Outcome o = extract_and_warp(g, 0.0, Topology::classic, threads);
        EXPECT_EQ(o.warped.positions, one.warped.positions) << threads;
        EXPECT_EQ(o.warped.triangles, one.warped.triangles) << threads;
    }
}

TEST(Warp, GyroidStaysWithinHalfAVoxelOfItsSurface) {
    // Distance estimate |f - iso| / |grad f| for a field that is not a distance (design definitions).
    for (double scale : {0.35, 0.5, 0.7}) {
        const std::size_t n = 40;
        auto f = [&](double x, double y, double z) {
            return std::sin(scale * x) * std::cos(scale * y) + std::sin(scale * y) * std::cos(scale * z) +
                   std::sin(scale * z) * std::cos(scale * x);
        };
        const Volume v = float_volume({n, n, n}, f);
        const Outcome o = extract_and_warp(v, 0.0);
        expect_guarantee(o, "gyroid scale " + std::to_string(scale));
        double worst = 0;
        for (std::size_t i = 0; i < o.warped.vertex_count(); ++i) {
            const double x = o.warped.positions[3 * i], y = o.warped.positions[3 * i + 1],
                         z = o.warped.positions[3 * i + 2];
            const double sx = std::sin(scale * x), cx = std::cos(scale * x), sy = std::sin(scale * y);
            const double cy = std::cos(scale * y), sz = std::sin(scale * z), cz = std::cos(scale * z);
            const double gx = scale * (cx * cy - sz * sx), gy = scale * (-sx * sy + cy * cz),
                         gz = scale * (-sy * sz + cz * cx);
            worst = std::max(worst, std::abs(f(x, y, z)) / std::sqrt(gx * gx + gy * gy + gz * gz));
        }
        EXPECT_LE(worst, 0.5) << scale;
        std::printf("gyroid scale %.2f: max distance estimate %.4f voxel\n", scale, worst);
    }
}

// Minimal reproducers of what the paper's procedure alone gets wrong (docs/warping.md).

TEST(Warp, PaperPassesAloneMissTheBoundAndRepairMeetsIt) {
    // Finding 1: after the three passes, triangles with every edge >= epsilon and altitude >= eta
    // remain over the bound (long middle edge).
    const Volume v = make_field("sphere", 40);
    Mesh paper = marching_cubes(v, ExtractOptions{}), repaired = paper;
    WarpOptions no_repair;
    no_repair.repair = false;
    warp_mesh(paper, v.dims(), no_repair);
    warp_mesh(repaired, v.dims());
    EXPECT_GT(measure_quality(paper, 1).B_max, 1.5);
    EXPECT_LE(measure_quality(repaired, 1).B_max, 1.5);
}

TEST(Warp, TwoSheetsThroughOneCornerAreNotPinched) {
    // Finding 2: a 5^3 block of the Colin27 T1 MRI (mricron-data ch2, x 85-89, y 197-201, z 113-117),
    // iso 50; its centre sample is exactly 50 and the surface passes that corner in two sheets.
    const int block[5][5][5] = {{{157, 157, 143, 106, 70},
                                 {150, 120, 86, 58, 51},
                                 {102, 65, 48, 51, 63},
                                 {55, 48, 56, 67, 69},
                                 {50, 62, 70, 65, 47}},
                                {{156, 161, 138, 97, 64},
                                 {150, 125, 87, 57, 51},
                                 {105, 68, 46, 50, 62},
                                 {57, 46, 54, 68, 68},
                                 {48, 59, 69, 65, 48}},
                                {{147, 151, 140, 108, 73},
                                 {147, 120, 89, 64, 54},
                                 {101, 66, 50, 53, 61},
                                 {55, 47, 55, 66, 66},
                                 {48, 60, 69, 66, 48}},
                                {{131, 144, 141, 112, 72},
                                 {141, 117, 87, 60, 51},
                                 {103, 68, 49, 48, 60},
                                 {57, 49, 54, 64, 68},
                                 {48, 59, 69, 66, 50}},
                                {{115, 125, 117, 99, 73},
                                 {130, 104, 78, 58, 52},
                                 {91, 64, 48, 48, 59},
                                 {50, 45, 52, 63, 69},
                                 {47, 59, 68, 67, 53}}};
    Volume v(ScalarType::u8, {7, 7, 7});
    auto* s = static_cast<std::uint8_t*>(v.mutable_data());
    for (int k = 0; k < 7; ++k)
        for (int j = 0; j < 7; ++j)
            for (int i = 0; i < 7; ++i) {
                const bool mid = i > 0 && i < 6 && j > 0 && j < 6 && k > 0 && k < 6;
                s[i + 7 * (j + 7 * k)] = static_cast<std::uint8_t>(mid ? block[i - 1][j - 1][k - 1] : 0);
            }
    const Outcome o = extract_and_warp(v, 50.0);
    expect_guarantee(o, "ch2 block");
    // No two vertices on one point.
    std::vector<std::array<float, 3>> points;
    for (std::size_t n = 0; n < o.warped.vertex_count(); ++n)
        points.push_back(
            {o.warped.positions[3 * n], o.warped.positions[3 * n + 1], o.warped.positions[3 * n + 2]});
    std::sort(points.begin(), points.end());
    EXPECT_EQ(std::adjacent_find(points.begin(), points.end()), points.end());
}

TEST(Warp, BorderVerticesStayOnTheVolumeFaces) {
    // Finding 3: open surfaces keep their boundary on the faces of the volume.
    for (const char* name : {"gyroid", "marschner-lobb"}) {
        const Volume v = make_field(name, 64);
        const Outcome o = extract_and_warp(v, field_iso(name));
        expect_guarantee(o, name);
        std::map<std::pair<std::uint32_t, std::uint32_t>, int> uses;
        for (std::size_t t = 0; t < o.warped.triangle_count(); ++t)
            for (int e = 0; e < 3; ++e) {
                const std::uint32_t a = o.warped.triangles[3 * t + e],
                                    b = o.warped.triangles[3 * t + (e + 1) % 3];
                ++uses[{std::min(a, b), std::max(a, b)}];
            }
        for (const auto& [edge, count] : uses) {
            if (count != 1) continue;
            for (std::uint32_t vtx : {edge.first, edge.second}) {
                bool on_face = false;
                for (int a = 0; a < 3; ++a) {
                    const float p = o.warped.positions[3 * vtx + a];
                    on_face |= p == 0.0f || p == float(v.dims()[a] - 1);
                }
                EXPECT_TRUE(on_face) << name << ": border vertex " << vtx << " left the volume faces";
            }
        }
    }
}

// Where each vertex started is kept exactly, whether it fits beside the grid edge key (small
// volumes), does not (keys too wide for it), or one vertex's coordinate lies outside its edge (then
// none is packed); vertices off grid edges keep theirs whole.
TEST(WarpMesh, WhereVerticesStartedIsKeptExactlyInEveryLayout) {
    struct Layout {
        std::array<std::size_t, 3> dims;
        bool loose_vertex;
    };
    for (const Layout& layout :
         {Layout{{37, 29, 41}, false}, Layout{{37, 29, 41}, true}, Layout{{4096, 4096, 2048}, false}}) {
        const auto [nx, ny, nz] = layout.dims;
        std::mt19937_64 rng(11);
        auto below = [&](std::size_t n) { return static_cast<std::uint64_t>(rng() % (n - 1)); };
        Mesh mesh;
        std::vector<std::uint64_t> expected_edge;
        const std::size_t nv = 3000;
        for (std::size_t v = 0; v < nv; ++v) {
            const std::uint64_t i = below(nx), j = below(ny), k = below(nz);
            const unsigned axis = static_cast<unsigned>(rng() % 3);
            float p[3] = {float(i), float(j), float(k)};
            std::uint64_t key = grid_edge_key(i, j, k, axis, nx, ny);
            const int kind = static_cast<int>(rng() % 10);
            if (kind == 0) {
                p[axis] += 0.0f; // on the edge's first sample
            } else if (kind == 1) {
                p[axis] += 1.0f; // on its last
            } else if (kind == 2) {
                key = no_grid_edge; // off grid edges
                p[axis] += 0.3f, p[(axis + 1) % 3] += 0.7f;
            } else if (kind == 3) {
                p[(axis + 1) % 3] += 0.5f; // names an edge it is not on: taken as off grid edges
            } else {
                p[axis] +=
                    std::ldexp(static_cast<float>(rng() % (1u << 24)), -24) * (kind == 4 ? 1e-6f : 1.0f);
            }
            bool on_edge = key != no_grid_edge && kind != 3;
            if (layout.loose_vertex && v == nv / 2) {
                // On the line of its edge, but past the edge's end.
                p[0] = float(i), p[1] = float(j), p[2] = float(k), p[axis] += 2.5f;
                key = grid_edge_key(i, j, k, axis, nx, ny);
                on_edge = true;
            }
            for (float c : p) mesh.positions.push_back(c);
            mesh.vertex_grid_edge.push_back(key);
            expected_edge.push_back(on_edge ? key : no_grid_edge);
        }
        for (std::uint32_t v = 0; v + 2 < nv; v += 3)
            for (std::uint32_t c : {v, v + 1, v + 2}) mesh.triangles.push_back(c);
        const Mesh input = mesh;
        detail::WarpMesh m(mesh, layout.dims, 2);
        const std::string what = std::to_string(nx) + "x" + std::to_string(ny) + "x" + std::to_string(nz) +
                                 (layout.loose_vertex ? " with a vertex outside its edge" : "");
        for (std::uint32_t v = 0; v < nv; ++v) {
            const detail::Vec3 start = m.original_pos(v);
            for (int a = 0; a < 3; ++a)
                ASSERT_EQ(start[a], input.positions[3 * v + a]) << what << " vertex " << v;
            ASSERT_EQ(m.grid_edge(v), expected_edge[v]) << what << " vertex " << v;
        }
        // Moved off their edges, the vertices still know where they started.
        for (std::uint32_t v = 0; v < nv; v += 2) {
            m.leave_grid_edge(v);
            m.set_pos(v, {0.25, 0.5, 0.75});
        }
        for (std::uint32_t v = 0; v < nv; ++v) {
            const detail::Vec3 start = m.original_pos(v);
            for (int a = 0; a < 3; ++a)
                ASSERT_EQ(start[a], input.positions[3 * v + a]) << what << " vertex " << v;
            ASSERT_EQ(m.grid_edge(v), v % 2 ? expected_edge[v] : no_grid_edge) << what << " vertex " << v;
        }
        // And the mesh written back names the edges of the vertices still on them.
        Mesh out;
        m.write(out, 2);
        ASSERT_EQ(out.vertex_count(), nv - nv % 3);
        for (std::uint32_t v = 0; v < out.vertex_count(); ++v)
            EXPECT_EQ(out.vertex_grid_edge[v], v % 2 ? expected_edge[v] : no_grid_edge) << what;
    }
}

// Flips and flattenings replace two triangles by two, pointing the old list entries at the new
// triangles: afterwards every vertex's star must be exactly the live triangles that name it, each
// once (found here by brute force over all triangles), with merges (collapses) mixed in.
TEST(WarpMesh, StarsStayExactThroughFlipsFlatteningsAndCollapses) {
    const Volume v = make_field("gyroid", 24);
    ExtractOptions o;
    o.iso = 0.0;
    Mesh mesh = marching_cubes(v, o);
    detail::WarpMesh m(mesh, v.dims(), 1);
    std::vector<detail::WarpScratch> scratch(1);
    detail::WarpScratch& s = scratch[0];
    std::mt19937 rng(5);
    std::size_t flips = 0, flattenings = 0, collapses = 0;
    auto midpoint = [](const detail::Vec3& a, const detail::Vec3& b) {
        return detail::Vec3{0.5 * (a[0] + b[0]), 0.5 * (a[1] + b[1]), 0.5 * (a[2] + b[2])};
    };
    auto check_stars = [&](int round) {
        std::vector<std::vector<std::uint32_t>> expected(m.vertex_count());
        for (std::uint32_t t = 0; t < m.triangle_count(); ++t) {
            if (!m.alive(t)) continue;
            for (std::uint32_t x : m.tri(t)) expected[x].push_back(t);
        }
        std::vector<std::uint32_t> got;
        for (std::uint32_t x = 0; x < m.vertex_count(); ++x) {
            m.star(x, got);
            std::sort(got.begin(), got.end());
            ASSERT_EQ(got, expected[x]) << "vertex " << x << " after round " << round;
        }
    };
    for (int round = 0; round < 6; ++round) {
        const auto live = static_cast<std::uint32_t>(m.triangle_count());
        std::vector<detail::TriangleRoom> rooms = m.make_rooms({0}, {400});
        s.room = &rooms[0];
        for (int op = 0; op < 200; ++op) {
            const std::uint32_t t = rng() % live;
            if (!m.alive(t)) continue;
            const int slot = static_cast<int>(rng() % 3);
            const auto tv = m.tri(t);
            if (op % 3 == 0) {
                double before = 0, after = 0;
                if (m.flip_candidate(t, slot, -1.0, 0.4, before, after)) {
                    m.apply_flip(t, slot, s), ++flips;
                    // The new pair takes the old pair's ids: t is one of them, and the mesh does not grow.
                    EXPECT_EQ(s.made[0], t);
                    EXPECT_TRUE(m.alive(t));
                    EXPECT_EQ(m.triangle_count(), live);
                }
            } else if (op % 3 == 1) {
                // The apex onto the middle of the edge across from it.
                const detail::Vec3 foot = midpoint(m.pos(tv[(slot + 1) % 3]), m.pos(tv[(slot + 2) % 3]));
                if (m.try_flatten(t, slot, foot, s)) {
                    ++flattenings;
                    // Inside the mesh (not at its border, where nothing is made) t is the first new one.
                    if (s.made[0] != detail::no_vertex) {
                        EXPECT_EQ(s.made[0], t);
                    }
                    EXPECT_EQ(m.triangle_count(), live);
                }
            } else {
                const std::uint32_t k[2] = {tv[slot], tv[(slot + 1) % 3]};
                const detail::Vec3 mid = midpoint(m.pos(k[0]), m.pos(k[1]));
                if (m.check_collapse(k, 2, mid, s) == detail::WarpMesh::CollapseCheck::ok)
                    m.apply_collapse(k, 2, mid, s), ++collapses;
            }
        }
        s.room = nullptr;
        check_stars(round);
        if (HasFailure()) return;
    }
    // The operations did happen, many times over.
    EXPECT_GT(flips, 50u);
    EXPECT_GT(flattenings, 50u);
    EXPECT_GT(collapses, 50u);
}

// check_collapse decides most collapses of two or three vertices from their link alone
// (link_is_runs); the general test must agree with it on every edge and triangle of meshes full of
// what makes a collapse wrong: vertices of valence three, neighbours shared beyond the cluster's
// triangles (noise, and meshes after many collapses), tetrahedra and other small closed pieces, and
// the volume's border.
TEST(WarpMesh, TheLinkShortcutDecidesAsTheGeneralTest) {
    using Check = detail::WarpMesh::CollapseCheck;
    detail::WarpScratch with, without;
    without.link_shortcut = false;
    std::uint64_t shortcuts[4] = {}, general_ok = 0, general_refused[4] = {};
    // Both checks of cluster k (2 or 3 vertices) at `target`; returns the general one's verdict.
    auto compare = [&](const detail::WarpMesh& m, const std::uint32_t* k, int count,
                       const detail::Vec3& target, const char* what) {
        const std::uint64_t before = with.link_shortcuts;
        const Check fast = m.check_collapse(k, count, target, with);
        const Check general = m.check_collapse(k, count, target, without);
        EXPECT_EQ(int(fast), int(general)) << what << ": cluster " << k[0] << " " << k[1] << " of " << count;
        if (general == Check::topology) ++general_refused[count];
        if (with.link_shortcuts != before) {
            ++shortcuts[count];
            // The same link, with the same first entry (which the fold test starts from).
            auto sorted = with.link;
            std::sort(sorted.begin(), sorted.end());
            EXPECT_EQ(sorted, without.link) << what;
            EXPECT_EQ(with.link[0], without.link[0]) << what;
        }
        return general;
    };
    auto mean = [](std::initializer_list<detail::Vec3> points) {
        detail::Vec3 sum{0, 0, 0};
        for (const auto& p : points)
            for (int a = 0; a < 3; ++a) sum[a] += p[a] / double(points.size());
        return sum;
    };
    struct Input {
        const char* name;
        Volume volume;
    };
    std::vector<Input> inputs;
    for (std::uint64_t seed = 1; seed <= 2; ++seed)
        inputs.push_back({"noise", white_noise(seed, {10, 10, 10})});
    inputs.push_back({"gyroid", make_field("gyroid", 14)});
    inputs.push_back({"blobs", gaussian_blobs(4, {20, 20, 20}, 6)});
    for (const Input& input : inputs) {
        ExtractOptions o;
        o.iso = 0.0;
        Mesh mesh = marching_cubes(input.volume, o);
        detail::WarpMesh m(mesh, input.volume.dims(), 1);
        std::mt19937 rng(11);
        for (int round = 0; round < 3 && !HasFailure(); ++round) {
            for (std::uint32_t t = 0; t < m.triangle_count(); ++t) {
                if (!m.alive(t)) continue;
                const auto tv = m.tri(t);
                const std::uint32_t k3[3] = {tv[0], tv[1], tv[2]};
                compare(m, k3, 3, mean({m.pos(tv[0]), m.pos(tv[1]), m.pos(tv[2])}), input.name);
                for (int slot = 0; slot < 3 && m.alive(t); ++slot) {
                    const std::uint32_t k[2] = {tv[slot], tv[(slot + 1) % 3]};
                    const detail::Vec3 mid = mean({m.pos(k[0]), m.pos(k[1])});
                    compare(m, k, 2, m.pos(k[0]), input.name);
                    // Collapse some edges as the checks allow, so later rounds meet lower valences
                    // and more shared neighbours.
                    if (compare(m, k, 2, mid, input.name) == Check::ok) {
                        ++general_ok;
                        if (rng() % 4 == 0) m.apply_collapse(k, 2, mid, without);
                    }
                }
            }
        }
    }
    // Both ways were taken, many times over, for pairs and for triangles.
    EXPECT_GT(shortcuts[2], 5000u);
    EXPECT_GT(shortcuts[3], 1000u);
    EXPECT_GT(general_ok, 5000u);
    EXPECT_GT(general_refused[2], 5000u);
    EXPECT_GT(general_refused[3], 1000u);

    // A vertex no collapse above meets: two octahedra sharing one vertex, a. Every edge is used
    // twice, and the runs around a between the cluster's triangles close up, but a's other cone is
    // left over: merging a with a neighbour, or with the two others of a triangle, must be refused,
    // and not by the shortcut.
    Mesh pinched;
    auto octahedron = [&](double cx, std::uint32_t shared, bool share_minus_x) {
        std::uint32_t id[6]; // +x, -x, +y, -y, +z, -z
        for (int n = 0; n < 6; ++n) {
            if (n == 1 && share_minus_x) {
                id[n] = shared;
                continue;
            }
            const int axis = n / 2;
            double p[3] = {cx, 2, 2};
            p[axis] += n % 2 ? -1 : 1;
            id[n] = static_cast<std::uint32_t>(pinched.vertex_count());
            for (double c : p) pinched.positions.push_back(static_cast<float>(c));
            pinched.vertex_grid_edge.push_back(no_grid_edge);
        }
        for (int sx = 0; sx < 2; ++sx)
            for (int sy = 0; sy < 2; ++sy)
                for (int sz = 0; sz < 2; ++sz) {
                    const std::uint32_t x = id[sx], y = id[2 + sy], z = id[4 + sz];
                    const bool outward = (sx + sy + sz) % 2 == 0;
                    for (std::uint32_t v : {x, outward ? y : z, outward ? z : y})
                        pinched.triangles.push_back(v);
                }
        return id[0];
    };
    const std::uint32_t a = octahedron(2, 0, false); // vertices 0-5
    octahedron(4, a, true);                          // vertices 6-10 and a
    detail::WarpMesh m(pinched, {8, 8, 8}, 1);
    const std::uint32_t at_a2[2] = {a, 2}, at_a3[3] = {a, 2, 4}; // with the first one's +y and +z
    const std::uint64_t before = with.link_shortcuts;
    EXPECT_EQ(int(compare(m, at_a2, 2, mean({m.pos(a), m.pos(2)}), "pinched")), int(Check::topology));
    EXPECT_EQ(int(compare(m, at_a3, 3, mean({m.pos(a), m.pos(2), m.pos(4)}), "pinched")),
              int(Check::topology));
    EXPECT_EQ(with.link_shortcuts, before);
    // An edge and a triangle of the second octahedron away from a are ordinary collapses, and take
    // the shortcut.
    const std::uint32_t far2[2] = {7, 9}, far3[3] = {6, 7, 9}; // its +y and +z, and its +x
    compare(m, far2, 2, m.pos(9), "far pair");
    compare(m, far3, 3, mean({m.pos(6), m.pos(7), m.pos(9)}), "far triangle");
    EXPECT_EQ(with.link_shortcuts, before + 2);
}

// Finding 8 (docs/warping.md): on the volume's border, the two border edges of a vertex and an edge
// of another triangle can enclose a gap in the surface. Moving the vertex onto that edge's line
// closes the gap: no triangle turns, but the border edges then lie along the other edge, and the
// triangles meet there. The fold test must refuse that move, and still allow one that keeps the gap.
TEST(WarpMesh, ABorderVertexMayNotCloseAGapOnTheVolumeFace) {
    // p, n and v on the face y = 0; x and w inside.
    const float points[5][3] = {{1, 0, 1}, {3, 0, 1}, {2, 0, 1.5f}, {2, 1, 1.4f}, {2, 1, 0.5f}};
    const std::uint32_t p = 0, n = 1, v = 2, x = 3, w = 4;
    // v's fan (v, p, x), (n, v, x); the other triangle (p, n, w) holds the edge p -> n.
    Mesh mesh = mesh_of(points, {v, p, x, n, v, x, p, n, w});
    detail::WarpMesh m(mesh, {4, 4, 4}, 1);
    detail::WarpScratch s;
    EXPECT_TRUE(m.folds(v, {2, 0, 1}, detail::no_vertex, s)) << "onto the line p-n";
    EXPECT_TRUE(m.folds(v, {2, 0, 0.8}, detail::no_vertex, s)) << "past it";
    EXPECT_FALSE(m.folds(v, {2, 0, 1.3}, detail::no_vertex, s)) << "the gap kept";
}

// Finding 6 (docs/warping.md), from ch2 at iso 50: a surface lying in the grid plane z = 1 (samples at
// iso) folds back on itself there, and an apex v just above it spans its fan over a triangle of the
// other side like a tent. Flattening v onto the plane lays two of its triangles flat onto that
// triangle, one ring out, where no test of v's own fan sees them; the flattening must be refused,
// and made when that triangle is not there.
TEST(WarpMesh, AFlatteningMayNotLayTheApexFanOntoATriangleBeyondIt) {
    for (const bool covered : {true, false}) {
        const float points[8][3] = {{1, 1, 1.0909f}, {1.4f, 1, 1},     {1, 0.5f, 1},      {2, 0, 0},
                                    {0.5f, 1, 1},    {1 / 3.0f, 2, 1}, {1, 16 / 7.0f, 1}, {1.4f, 2, 1}};
        const std::uint32_t v = 0, a = 1, b = 2;
        // v's fan (t = (v, a, b) first), the triangle across a-b, and (when covered) the triangle
        // under the tent, facing the other way.
        std::vector<std::uint32_t> triangles = {v, a, b, v, b, 4, v, 4, 5, v, 5,
                                                6, v, 6, 7, v, 7, a, b, a, 3};
        if (covered) triangles.insert(triangles.end(), {6, 5, 4});
        Mesh mesh = mesh_of(points, triangles);
        detail::WarpMesh m(mesh, {4, 4, 4}, 1);
        detail::WarpScratch s;
        std::vector<detail::TriangleRoom> rooms = m.make_rooms({0}, {4});
        s.room = &rooms[0];
        // The foot of v's altitude onto a-b, in the plane.
        const detail::Vec3 pv = m.pos(v), pa = m.pos(a), pb = m.pos(b), ab = detail::operator-(pa, pb);
        const double along = detail::dot(detail::operator-(pv, pb), ab) / detail::dot(ab, ab);
        const detail::Vec3 foot = detail::operator+(pb, detail::operator*(along, ab));
        EXPECT_EQ(m.try_flatten(0, 0, foot, s), !covered)
            << (covered ? "onto the triangle" : "nothing beyond");
        s.room = nullptr;
    }
}

// The same for a flip of the repair pass (docs/warping.md, Finding 6), cut out of a rough u8 volume:
// flipping a-b in the quad (a, b, v, o) makes (v, a, o), which lies in the grid plane x = 22 with
// the triangle beyond its edge a-o, on the same side: folded flat onto it. The flip is refused, and
// allowed when that triangle is not there.
TEST(WarpMesh, AFlipMayNotFoldANewTriangleOntoTheTriangleBeyondIt) {
    for (const bool beyond : {true, false}) {
        const float points[5][3] = {
            {22, 6.76064f, 34}, {22.5741f, 8, 34}, {22, 7, 34.3879f}, {22, 7, 33.4079f}, {22, 8, 33.2955f}};
        const std::uint32_t a = 0, b = 1, v = 2, o = 3, x = 4;
        // t = (a, b, v), the triangle across a-b, and (when there) the one beyond a-o.
        std::vector<std::uint32_t> triangles = {a, b, v, b, a, o};
        if (beyond) triangles.insert(triangles.end(), {a, x, o});
        Mesh mesh = mesh_of(points, triangles);
        detail::WarpMesh m(mesh, {40, 40, 40}, 1);
        double before = 0, after = 0;
        EXPECT_TRUE(m.flip_candidate(0, 0, -1.0, 0.4, before, after)) << "the quad itself";
        EXPECT_EQ(m.flip_folds_beyond(0, 0), beyond)
            << (beyond ? "folded onto the triangle beyond" : "nothing beyond");
    }
}

// Finding 7 (docs/warping.md): MC33 puts a vertex inside some cubes, on no grid edge, and on white
// noise such a vertex can sit in a tunnel narrower than epsilon, joined to vertices that already
// make a triangle. No collapse there keeps the topology, and every move folds a triangle; the repair
// pass removes the vertex and fills its link polygon instead. These inputs (from a campaign over
// seeds the other tests do not use) missed the bound before that; warped mc33 meshes of noise still
// miss it on some inputs (1.2% of a campaign of 13 500), which is why the tests above hold only
// classic meshes of noise to it.
TEST(Warp, Mc33VerticesInNarrowTunnelsAreRemoved) {
    std::uint64_t removals = 0;
    for (std::uint64_t seed : {571u,  590u,  610u,  637u,  638u,  818u,  829u,  844u,  845u,  977u, 995u,
                               1099u, 1163u, 1271u, 1301u, 1325u, 1327u, 1367u, 1378u, 1445u, 1493u}) {
        Volume v = white_noise(seed, {6 + seed % 11, 7 + seed % 7, 8 + seed % 3});
        if (seed % 3 == 0) fill_border(v, -1.0f);
        const Outcome o = extract_and_warp(v, seed % 4 == 0 ? 0.3 : 0.0, Topology::mc33);
        expect_guarantee(o, "mc33 noise seed " + std::to_string(seed));
        removals += o.stats.repair_removals;
    }
    Volume blobs = gaussian_blobs(1245 + 1000, {16, 15, 14}, 5);
    fill_border(blobs, -1.0f);
    const Outcome u8 = extract_and_warp(quantize_u8(blobs, 40.0, 100.0), 100.0, Topology::mc33);
    expect_guarantee(u8, "mc33 u8 seed 1245");
    removals += u8.stats.repair_removals;
    EXPECT_GE(removals, 22u);
}

// Volumes of the rough campaign (noise rounded to a lattice) where the warp, unchecked, made a
// crossing early and then could not repair the triangles around it (docs/warping.md, Finding 9):
// the four of 10 800 such volumes (400 seeds) where the plain warp missed the bound. Since repair
// moves are tested against the triangles around them however flat their fan (Finding 8), the plain
// warp meets the bound on all four, once and unchecked (with the moves judged as before, it misses
// on all four again). The
// second look itself is shown on an mc33 noise volume whose first warp still misses: the warp sees
// the triangles it left over the bound and checks for crossings, and the pipeline warps again
// guarded around them, which meets it.
TEST(Warp, AWarpThatMissesTheBoundRunsAgainWithTheCheck) {
    for (const auto [levels, passes, seed] :
         {std::array<int, 3>{3, 1, 169}, std::array<int, 3>{3, 2, 252}, std::array<int, 3>{4, 2, 259},
          std::array<int, 3>{12, 1, 138}}) {
        const Volume v = rough_lattice_volume(levels, passes, seed);
        const Outcome plain = extract_and_warp(v, 0.0);
        EXPECT_LE(plain.after.B_max, 1.5) << "seed " << seed;
        EXPECT_GE(plain.after.shortest_edge, 0.4) << "seed " << seed;
        EXPECT_EQ(plain.stats.over_bound_left, 0u) << "seed " << seed;
        const PipelineResult r = mesh_isosurface(v, PipelineOptions{});
        EXPECT_FALSE(r.warp.checked_for_bound) << "seed " << seed;
        EXPECT_EQ(r.warp.rounds, 1u) << "seed " << seed;
        EXPECT_TRUE(r.quality.manifold && r.quality.oriented) << "seed " << seed;
    }
    {
        const Volume noise = white_noise(1427, {14, 13, 10});
        const Outcome plain = extract_and_warp(noise, 0.0, Topology::mc33);
        EXPECT_TRUE(plain.after.B_max > 1.5 || plain.after.shortest_edge < 0.4); // needs the rerun
        EXPECT_GT(plain.stats.over_bound_left, 0u);
        EXPECT_TRUE(plain.stats.checked_for_bound);
        PipelineOptions o;
        o.extract.topology = Topology::mc33;
        const PipelineResult r = mesh_isosurface(noise, o);
        EXPECT_TRUE(r.warp.checked_for_bound);
        EXPECT_TRUE(r.warp.intersections_checked);
        EXPECT_GE(r.warp.rounds, 2u);
        EXPECT_EQ(r.warp.over_bound_left, 0u);
        EXPECT_EQ(r.warp.crossing_pairs, 0u);
        EXPECT_LE(r.quality.B_max, 1.5);
        EXPECT_GE(r.quality.shortest_edge, 0.4);
        EXPECT_TRUE(r.quality.manifold && r.quality.oriented);
    }
    // The other volume of Finding 9 (levels 6, passes 2, seed 64) now meets the bound with the plain
    // warp, since a flattening keeps clear of the triangles beyond its apex's fan (Finding 6). It
    // still has crossings (5 pairs), which only the check finds.
    const Outcome seed64 = extract_and_warp(rough_lattice_volume(6, 2, 64), 0.0);
    EXPECT_LE(seed64.after.B_max, 1.5);
    EXPECT_GE(seed64.after.shortest_edge, 0.4);
    EXPECT_EQ(seed64.stats.over_bound_left, 0u);
    // What sets it off, the repair pass's count of triangles left over the bound, against the
    // measured quality, on mc33 meshes of noise (of which about 3% miss the bound).
    int missed = 0;
    for (std::uint64_t seed = 1400; seed < 1500; ++seed) {
        const Volume noise = white_noise(seed, {14, 13, 10});
        ExtractOptions mc33;
        mc33.topology = Topology::mc33;
        mc33.record_grid_edges = true;
        Mesh m = marching_cubes(noise, mc33);
        WarpStats st;
        warp_mesh(m, noise.dims(), WarpOptions{}, &st);
        const QualityReport q = measure_quality(m);
        const bool miss = q.B_max > 1.5 || q.shortest_edge < 0.4;
        EXPECT_EQ(st.over_bound_left > 0, miss) << "seed " << seed;
        EXPECT_EQ(st.checked_for_bound, miss) << "seed " << seed;
        missed += miss;
    }
    EXPECT_GT(missed, 0);
    // A warp within the bound runs once, unchecked.
    const PipelineResult smooth = mesh_isosurface(rough_lattice_volume(0, 2, 3), PipelineOptions{});
    EXPECT_FALSE(smooth.warp.checked_for_bound);
    EXPECT_FALSE(smooth.warp.intersections_checked);
    EXPECT_EQ(smooth.warp.rounds, 1u);
    EXPECT_EQ(smooth.warp.over_bound_left, 0u);
}

// Noise blurred once and rounded to sixths: positions on simple fractions of the grid, where a
// triangle can end at B = 1.5 exactly by the warp's arithmetic. The warp works to 1.5 less a relative
// 1e-12, so that measure_quality's own arithmetic finds it within the bound too: seeds 31, 32 and 47
// measured 1.5000000000000002 when the passes worked to 1.5 itself.
TEST(Warp, TrianglesAtTheBoundStayWithinItHoweverBIsMeasured) {
    for (int seed : {31, 32, 47, 5, 6, 7}) {
        const std::size_t n = 20 + seed % 17;
        Volume v = white_noise(seed, {n, n + seed % 3, n + 1});
        blur_7_point(v, 1, 6);
        ExtractOptions o;
        o.record_grid_edges = true;
        Mesh m = marching_cubes(v, o);
        warp_mesh(m, v.dims());
        const QualityReport q = measure_quality(m);
        EXPECT_LE(q.B_max, 1.5) << "seed " << seed;
        EXPECT_GE(q.shortest_edge, 0.4) << "seed " << seed;
    }
}
