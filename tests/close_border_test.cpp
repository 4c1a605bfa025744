// Closing the surface at the volume's border (PipelineOptions::close_border, --close-border): the
// padded volume itself, and meshes that must come out closed, manifold, oriented and within the
// bound wherever the surface meets the border, capped half a sample outside the faces.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <random>
#include <string>

#include "test_volumes.hpp"
#include "warpcubes/error.hpp"
#include "warpcubes/extract.hpp"
#include "warpcubes/memory_estimate.hpp"
#include "warpcubes/pad_volume.hpp"
#include "warpcubes/pipeline.hpp"
#include "warpcubes/quality.hpp"

namespace warpcubes {
namespace {

using testing::euler_direct;
using testing::float_volume;
using testing::signed_volume6;

// The checks of a mesh that must be closed: by measure_quality, and its Euler characteristic and
// enclosed volume counted here.
void expect_closed(const Mesh& mesh, const std::string& what, bool bound) {
    const QualityReport q = measure_quality(mesh, 1);
    ASSERT_GT(q.triangles, 0u) << what;
    EXPECT_EQ(q.boundary_edges, 0u) << what;
    EXPECT_EQ(q.non_manifold_edges, 0u) << what;
    EXPECT_EQ(q.non_manifold_vertices, 0u) << what;
    EXPECT_EQ(q.inconsistently_oriented_edges, 0u) << what;
    EXPECT_EQ(q.euler_characteristic, euler_direct(mesh)) << what;
    EXPECT_EQ(q.euler_characteristic % 2, 0) << what << ": a closed orientable surface";
    EXPECT_GT(signed_volume6(mesh), 0.0) << what << ": normals out of the region inside";
    if (bound) {
        EXPECT_LE(q.B_max, 1.5) << what;
        EXPECT_GE(q.shortest_edge, 0.4) << what;
        EXPECT_EQ(q.zero_area, 0u) << what;
    }
}

TEST(CloseBorder, ThePaddedVolumeKeepsEverySampleAndCrossesHalfWayBesideTheFaces) {
    std::mt19937_64 rng(11);
    const std::array<std::size_t, 3> d{7, 5, 6};
    Volume v(ScalarType::u8, d);
    auto* s = static_cast<std::uint8_t*>(v.mutable_data());
    for (std::size_t i = 0; i < v.sample_count(); ++i) s[i] = static_cast<std::uint8_t>(rng() % 256);
    v.spacing = {0.5, 2.0, 1.25};
    v.origin = {10.0, -3.0, 7.5};
    const double iso = 100.5;
    const Volume p = pad_with_outside(v, iso, 2);
    ASSERT_EQ(p.type(), ScalarType::f32);
    ASSERT_EQ(p.dims(), (std::array<std::size_t, 3>{9, 7, 8}));
    EXPECT_EQ(p.spacing, v.spacing);
    for (int a = 0; a < 3; ++a) EXPECT_EQ(p.origin[a], v.origin[a] - v.spacing[a]);
    std::size_t beside_inside = 0;
    for (std::size_t k = 0; k < 8; ++k)
        for (std::size_t j = 0; j < 7; ++j)
            for (std::size_t i = 0; i < 9; ++i) {
                const bool pad = i == 0 || j == 0 || k == 0 || i == 8 || j == 6 || k == 7;
                const double x = p.value(i, j, k);
                if (!pad) {
                    EXPECT_EQ(x, v.value(i - 1, j - 1, k - 1));
                    continue;
                }
                EXPECT_LT(x, iso) << i << "," << j << "," << k;
                // Beside exactly one face: the sample it pads, crossed half-way when inside.
                const int faces = (i == 0 || i == 8) + (j == 0 || j == 6) + (k == 0 || k == 7);
                if (faces != 1) continue;
                const std::size_t si = std::clamp<std::size_t>(i, 1, 7) - 1,
                                  sj = std::clamp<std::size_t>(j, 1, 5) - 1,
                                  sk = std::clamp<std::size_t>(k, 1, 6) - 1;
                const double inner = v.value(si, sj, sk);
                if (inner >= iso) {
                    EXPECT_EQ(0.5 * (inner + x), iso) << i << "," << j << "," << k;
                    ++beside_inside;
                } else {
                    EXPECT_EQ(x, inner);
                }
            }
    EXPECT_GT(beside_inside, 20u);
    // 32-bit integers and doubles pad into doubles; a sample exactly at iso gets one just below it.
    Volume w(ScalarType::i32, {2, 2, 2});
    auto* t = static_cast<std::int32_t*>(w.mutable_data());
    for (int n = 0; n < 8; ++n) t[n] = 7;
    const Volume q = pad_with_outside(w, 7.0);
    ASSERT_EQ(q.type(), ScalarType::f64);
    EXPECT_EQ(q.value(1, 1, 1), 7.0);
    EXPECT_EQ(q.value(0, 1, 1), std::nextafter(7.0, 0.0));
    EXPECT_EQ(q.value(0, 0, 0), std::nextafter(7.0, 0.0));
    EXPECT_THROW(pad_with_outside(w, std::nan("")), InputError);
}

TEST(CloseBorder, ABallCutByTwoFacesIsClosedWithFlatCapsHalfASampleOutside) {
    // A ball whose centre is near the corner x = y = 0: the faces x = 0 and y = 0 cut it.
    Volume v = float_volume({20, 22, 24}, [](double x, double y, double z) {
        return 9.0 - std::sqrt((x - 3.3) * (x - 3.3) + (y - 4.1) * (y - 4.1) + (z - 11.7) * (z - 11.7));
    });
    v.spacing = {1.0, 1.0, 1.0};
    for (bool warp : {false, true}) {
        PipelineOptions o;
        o.extract.iso = 0.0;
        o.extract.threads = 2;
        o.warp = warp;
        const PipelineResult open = mesh_isosurface(v, o);
        EXPECT_GT(open.quality.boundary_edges, 0u) << "without: open where the faces cut it";
        o.close_border = true;
        const PipelineResult r = mesh_isosurface(v, o);
        const std::string what = warp ? "warped" : "plain";
        expect_closed(r.mesh, what, warp);
        EXPECT_EQ(r.quality.euler_characteristic, 2) << what;
        EXPECT_EQ(r.quality.components, 1u) << what;
        // Every plain vertex within half a sample of the volume (a warped one within the padded
        // grid: the repair pass may step a vertex along an axis); the caps at x = -0.5 and y = -0.5:
        // the plain mesh's cap vertices on those planes exactly.
        const float margin = warp ? 1.0f : 0.5f;
        std::size_t on_cap = 0;
        for (std::size_t n = 0; n < r.mesh.vertex_count(); ++n) {
            const float* p = &r.mesh.positions[3 * n];
            for (int a = 0; a < 3; ++a) {
                EXPECT_GE(p[a], -margin) << what;
                EXPECT_LE(p[a], float(v.dims()[a] - 1) + margin) << what;
            }
            if (p[0] < -0.25f) {
                ++on_cap;
                if (!warp) {
                    EXPECT_EQ(p[0], -0.5f);
                }
            }
        }
        EXPECT_GT(on_cap, 20u) << what;
    }
}

TEST(CloseBorder, ASurfaceThatDoesNotReachTheBorderIsTheSame) {
    // A bumpy ball, two samples or more from every face.
    Volume v = float_volume({18, 17, 19}, [](double x, double y, double z) {
        const double r = std::sqrt((x - 8.7) * (x - 8.7) + (y - 8.2) * (y - 8.2) + (z - 9.4) * (z - 9.4));
        return 5.5 + 0.8 * std::sin(1.3 * x) * std::cos(0.9 * y + z) - r;
    });
    PipelineOptions o;
    o.extract.iso = 0.0;
    o.warp = false;
    const PipelineResult plain = mesh_isosurface(v, o);
    o.close_border = true;
    const PipelineResult padded = mesh_isosurface(v, o);
    ASSERT_GT(plain.mesh.triangle_count(), 0u);
    EXPECT_EQ(plain.mesh.triangles, padded.mesh.triangles);
    // The same positions, to the rounding of a float position one sample further along.
    ASSERT_EQ(plain.mesh.positions.size(), padded.mesh.positions.size());
    for (std::size_t n = 0; n < plain.mesh.positions.size(); ++n)
        ASSERT_NEAR(plain.mesh.positions[n], padded.mesh.positions[n], 4e-6) << n;
    EXPECT_EQ(plain.quality.euler_characteristic, padded.quality.euler_characteristic);
    for (int a = 0; a < 3; ++a)
        EXPECT_NEAR(plain.quality.worst_centroid[a], padded.quality.worst_centroid[a], 1e-5)
            << "in the volume's own grid";
    // With the warp, the same shape and guarantee (the slabs of the padded grid may order its
    // changes otherwise).
    o.warp = true;
    const PipelineResult warped = mesh_isosurface(v, o);
    expect_closed(warped.mesh, "warped blobs", true);
    EXPECT_EQ(warped.quality.euler_characteristic, plain.quality.euler_characteristic);
}

TEST(CloseBorder, RoughRandomVolumesCloseWithinTheBound) {
    // White noise, blurred, rounded to lattices of levels (many samples at iso), meshed at 0 so that
    // the surface meets every face; and the same as u8.
    int volumes = 0;
    for (int levels : {0, 3, 8})
        for (int passes : {0, 1, 2})
            for (int seed = 1; seed <= 2; ++seed) {
                Volume v = testing::rough_lattice_volume(levels, passes, seed);
                const std::string what = "levels " + std::to_string(levels) + " passes " +
                                         std::to_string(passes) + " seed " + std::to_string(seed);
                for (Topology topology : {Topology::classic, Topology::mc33}) {
                    // MC33 only on the noise not rounded to levels: on those it mostly misses the
                    // bound anyway and its guarded rounds take seconds (docs/warping.md, Finding 7).
                    if (topology == Topology::mc33 && levels > 0) continue;
                    PipelineOptions o;
                    o.extract.iso = 0.0;
                    o.extract.threads = 2;
                    o.extract.topology = topology;
                    o.close_border = true;
                    const PipelineResult r = mesh_isosurface(v, o);
                    // MC33 on white noise may miss the bound too; it must close.
                    expect_closed(r.mesh, what + (topology == Topology::mc33 ? " mc33" : ""),
                                  topology == Topology::classic);
                    ++volumes;
                }
                const Volume u = testing::quantize_u8(v, 100.0, 128.0);
                PipelineOptions o;
                o.extract.iso = 127.5;
                o.close_border = true;
                const PipelineResult r = mesh_isosurface(u, o);
                expect_closed(r.mesh, what + " u8", true);
                ++volumes;
            }
    EXPECT_EQ(volumes, 42);
}

TEST(CloseBorder, CapNormalsPointOutOfTheVolume) {
    // A slab filling the volume across x: inside everywhere for x < 6, so the faces y, z = 0 and
    // y, z = last cap it; the caps' normals from the padded field point out of the volume.
    Volume v = float_volume({10, 8, 9}, [](double x, double, double) { return 6.0 - x; });
    PipelineOptions o;
    o.extract.iso = 0.0;
    o.extract.compute_normals = true;
    o.close_border = true;
    const PipelineResult r = mesh_isosurface(v, o);
    expect_closed(r.mesh, "slab", true);
    ASSERT_EQ(r.mesh.normals.size(), r.mesh.positions.size());
    std::size_t checked = 0;
    for (std::size_t n = 0; n < r.mesh.vertex_count(); ++n) {
        const float* p = &r.mesh.positions[3 * n];
        const float* nm = &r.mesh.normals[3 * n];
        // Off the edges of the box, on the cap at y = -0.5: the normal is -y.
        if (p[1] < -0.4f && p[0] > 1.0f && p[0] < 4.0f && p[2] > 1.0f && p[2] < 7.0f) {
            EXPECT_LT(nm[1], -0.99f) << p[0] << "," << p[1] << "," << p[2];
            ++checked;
        }
    }
    EXPECT_GT(checked, 3u);
}

TEST(CloseBorder, TheMemoryEstimateCountsThePaddedCopy) {
    const Volume v(ScalarType::u8, {40, 30, 20});
    PipelineOptions o;
    const std::uint64_t without = worst_case_memory(v, o);
    o.close_border = true;
    EXPECT_EQ(worst_case_memory(v, o) - without, std::uint64_t{42} * 32 * 22 * 4);
    const Volume w(ScalarType::f64, {40, 30, 20});
    PipelineOptions p;
    const std::uint64_t plain = worst_case_memory(w, p);
    p.close_border = true;
    EXPECT_EQ(worst_case_memory(w, p) - plain, std::uint64_t{42} * 32 * 22 * 8);
}

} // namespace
} // namespace warpcubes
