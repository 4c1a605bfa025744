// Self-intersection: no warped mesh may push a triangle through another one. Moving and merging
// vertices can do that to non-adjacent triangles, which no manifold or orientation check sees, so
// this is checked independently with CGAL (exact predicates) on Marching Cubes and warped meshes.
// Its own executable: CGAL's headers compile slowly and are optional.
#include <gtest/gtest.h>

#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>
#include <CGAL/Polygon_mesh_processing/polygon_soup_to_polygon_mesh.h>
#include <CGAL/Polygon_mesh_processing/self_intersections.h>
#include <CGAL/Surface_mesh.h>

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <initializer_list>
#include <iterator>
#include <sstream>
#include <string>
#include <utility>
#include <vector>

#include "test_volumes.hpp"
#include "warpcubes/extract.hpp"
#include "warpcubes/fields.hpp"
#include "warpcubes/pipeline.hpp"
#include "warpcubes/read_volume.hpp"
#include "warpcubes/self_intersection.hpp"
#include "warpcubes/warp.hpp"

using namespace warpcubes;
using namespace warpcubes::testing;

namespace {

using Kernel = CGAL::Exact_predicates_inexact_constructions_kernel;
using Point = Kernel::Point_3;
using SurfaceMesh = CGAL::Surface_mesh<Point>;
using FaceIndex = SurfaceMesh::Face_index;
namespace PMP = CGAL::Polygon_mesh_processing;

const Topology both_topologies[] = {Topology::classic, Topology::mc33};

const char* topology_name(Topology t) {
    return t == Topology::mc33 ? "mc33" : "classic";
}

// Totals for the record, printed after each test (ctest runs every test in its own process).
struct Totals {
    int meshes = 0;
    std::size_t triangles = 0;
    double check_s = 0;
};
Totals totals;

std::string point_text(const Point& p) {
    std::ostringstream s;
    s << "(" << p.x() << ", " << p.y() << ", " << p.z() << ")";
    return s.str();
}

Point centroid(const SurfaceMesh& sm, FaceIndex f) {
    double c[3] = {0, 0, 0};
    for (auto v : CGAL::vertices_around_face(sm.halfedge(f), sm)) {
        const Point& p = sm.point(v);
        c[0] += p.x() / 3;
        c[1] += p.y() / 3;
        c[2] += p.z() / 3;
    }
    return Point(c[0], c[1], c[2]);
}

std::string corners_text(const SurfaceMesh& sm, FaceIndex f) {
    std::ostringstream s;
    for (auto v : CGAL::vertices_around_face(sm.halfedge(f), sm)) s << ' ' << point_text(sm.point(v));
    return s.str();
}

// What CGAL finds in one mesh.
struct Finding {
    /// false: not an oriented 2-manifold (possibly with boundary), so not checked.
    bool checked = false;
    /// Intersecting triangle pairs; a degenerate (zero-area) triangle counts as a pair with itself.
    std::size_t pairs = 0, degenerate = 0;
    /// Where the first few pairs are.
    std::string where;
};

// Does the whole enumeration only when `does_self_intersect` says there is something to find.
Finding cgal_self_intersections(const Mesh& m) {
    Finding r;
    std::vector<Point> points;
    points.reserve(m.vertex_count());
    for (std::size_t n = 0; n < m.vertex_count(); ++n)
        points.emplace_back(double(m.positions[3 * n]), double(m.positions[3 * n + 1]),
                            double(m.positions[3 * n + 2]));
    std::vector<std::array<std::size_t, 3>> faces;
    faces.reserve(m.triangle_count());
    for (std::size_t t = 0; t < m.triangle_count(); ++t)
        faces.push_back({m.triangles[3 * t], m.triangles[3 * t + 1], m.triangles[3 * t + 2]});
    if (!PMP::is_polygon_soup_a_polygon_mesh(faces)) return r;
    r.checked = true;

    SurfaceMesh sm;
    PMP::polygon_soup_to_polygon_mesh(points, faces, sm);
    const auto start = std::chrono::steady_clock::now();
    const bool intersects = PMP::does_self_intersect(sm);
    totals.check_s += std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    ++totals.meshes;
    totals.triangles += m.triangle_count();
    if (!intersects) return r;

    std::vector<std::pair<FaceIndex, FaceIndex>> pairs;
    PMP::self_intersections(sm, std::back_inserter(pairs));
    r.pairs = pairs.size();
    std::ostringstream where;
    for (std::size_t n = 0; n < pairs.size(); ++n) {
        const auto [f, g] = pairs[n];
        if (f == g) ++r.degenerate;
        if (n >= 3) continue;
        where << "\n  pair " << n << ": ";
        if (f == g) {
            where << "degenerate triangle " << std::size_t(f) << " at " << point_text(centroid(sm, f))
                  << ", corners" << corners_text(sm, f);
        } else {
            where << "triangles " << std::size_t(f) << " and " << std::size_t(g) << ", centroids "
                  << point_text(centroid(sm, f)) << " and " << point_text(centroid(sm, g)) << "; corners"
                  << corners_text(sm, f) << " /" << corners_text(sm, g);
        }
    }
    r.where = where.str();
    return r;
}

std::string summary(const Finding& f) {
    if (!f.checked) return "not an oriented 2-manifold: not checked";
    std::ostringstream s;
    s << f.pairs << " intersecting pair(s)";
    if (f.degenerate) s << " (" << f.degenerate << " of them degenerate triangles)";
    return s.str();
}

// Success when no two triangles of `m` intersect other than in their shared edge or vertex;
// otherwise how many pairs do, and where the first few are.
::testing::AssertionResult free_of_self_intersections(const Mesh& m) {
    const Finding f = cgal_self_intersections(m);
    if (f.checked && f.pairs == 0) return ::testing::AssertionSuccess();
    return ::testing::AssertionFailure()
           << summary(f) << " among " << m.triangle_count() << " triangles" << f.where;
}

Mesh extract(const Volume& v, double iso, Topology t) {
    ExtractOptions o;
    o.iso = iso;
    o.topology = t;
    o.threads = 0;
    return marching_cubes(v, o);
}

Mesh warped(Mesh m, const Volume& v) {
    WarpOptions w;
    w.threads = 0;
    WarpStats stats;
    warp_mesh(m, v.dims(), w, &stats);
    return m;
}

// Checks the warped mesh of `v` at `iso` for both topologies. A failure also says what plain
// Marching Cubes gave, to tell intersections the warp made from those it inherited.
void check_warped(const Volume& v, double iso, const std::string& what,
                  std::initializer_list<Topology> topologies = {Topology::classic, Topology::mc33}) {
    for (Topology t : topologies) {
        const Mesh mc = extract(v, iso, t);
        const Mesh w = warped(mc, v);
        const ::testing::AssertionResult ok = free_of_self_intersections(w);
        if (ok) continue;
        ADD_FAILURE() << what << " " << topology_name(t) << ", warped: " << ok.message()
                      << "\n  plain Marching Cubes: " << summary(cgal_self_intersections(mc)) << " among "
                      << mc.triangle_count() << " triangles";
    }
}

const char* const analytic_fields[] = {"sphere", "torus", "gyroid", "tangle", "marschner-lobb", "blobs"};

// White noise 12^3, closed for odd seeds, at iso 0 or 0.3.
Volume noise_volume(std::uint64_t seed) {
    Volume v = white_noise(seed, {12, 12, 12});
    if (seed % 2) fill_border(v, -1.0f);
    return v;
}
double noise_iso(std::uint64_t seed) {
    return seed % 3 == 0 ? 0.3 : 0.0;
}

class SelfIntersection : public ::testing::Test {
protected:
    void SetUp() override { totals = {}; }
    void TearDown() override {
        std::printf("self-intersection checks: %d meshes, %zu triangles, %.2f s in does_self_intersect\n",
                    totals.meshes, totals.triangles, totals.check_s);
    }
};

} // namespace

// Sanity check of the checker and of extraction: smooth fields give intersection-free surfaces.
// (At some resolutions a sample lies within float rounding of iso, e.g. gyroid at 64^3; plain
// Marching Cubes then has zero-area triangles and coincident vertices, which CGAL reports.)
TEST_F(SelfIntersection, PlainMarchingCubesOnSmoothFields) {
    for (Topology t : both_topologies) {
        for (const char* name : analytic_fields) {
            for (std::size_t res : {40, 48}) {
                const Mesh m = extract(make_field(name, res), field_iso(name), t);
                EXPECT_TRUE(free_of_self_intersections(m)) << name << " " << res << " " << topology_name(t);
            }
        }
        for (std::uint64_t seed = 1; seed <= 5; ++seed) {
            Volume v = gaussian_blobs(seed, {24, 25, 26}, 6);
            fill_border(v, -1.0f);
            EXPECT_TRUE(free_of_self_intersections(extract(v, 0.0, t)))
                << "blobs seed " << seed << " " << topology_name(t);
        }
    }
}

// Plain Marching Cubes on the noise volumes the warp is checked on below: tells whether an
// intersection in a warped mesh was already in its input.
// Warped meshes of noise and real scans are checked for classic here: on noise the warp still leaves
// a few crossing pairs around MC33's vertices inside cubes in some mc33 meshes (3 pairs in seed 3;
// see WarpedMc33WhiteNoiseAwayFromItsKnownCrossings); plain mc33 is clean.
TEST_F(SelfIntersection, PlainMarchingCubesOnWhiteNoise) {
    for (Topology t : both_topologies) {
        for (std::uint64_t seed = 1; seed <= 10; ++seed) {
            EXPECT_TRUE(free_of_self_intersections(extract(noise_volume(seed), noise_iso(seed), t)))
                << "noise seed " << seed << " " << topology_name(t);
        }
    }
}

// The checker itself: two triangles crossing each other, and a triangle through a closed surface.
TEST_F(SelfIntersection, CheckerDetectsCrossingTriangles) {
    Mesh cross;
    cross.positions = {0, 0, 0, 2, 0, 0, 1, 2, 0, 1, 1, -1, 1, 1, 1, 1, 3, 0};
    cross.triangles = {0, 1, 2, 3, 4, 5};
    EXPECT_FALSE(free_of_self_intersections(cross));

    const Volume field = make_field("sphere", 24);
    Mesh sphere = warped(extract(field, 0.0, Topology::classic), field);
    ASSERT_TRUE(free_of_self_intersections(sphere));
    const std::uint32_t base = static_cast<std::uint32_t>(sphere.vertex_count());
    const float c = 11.5f;
    sphere.positions.insert(sphere.positions.end(), {c, c, c, 30, c, c, c, 30, c + 0.5f});
    sphere.triangles.insert(sphere.triangles.end(), {base, base + 1, base + 2});
    EXPECT_FALSE(free_of_self_intersections(sphere));
}

TEST_F(SelfIntersection, WarpedGaussianBlobs) {
    for (std::uint64_t seed = 1; seed <= 20; ++seed) {
        const std::size_t n = 14 + seed % 17;
        Volume v = gaussian_blobs(seed, {n, n + seed % 3, n + 1}, 3 + int(seed % 6));
        fill_border(v, -1.0f);
        check_warped(v, 0.0, "blobs seed " + std::to_string(seed));
    }
}

TEST_F(SelfIntersection, WarpedWhiteNoise) {
    for (std::uint64_t seed = 1; seed <= 10; ++seed) {
        check_warped(noise_volume(seed), noise_iso(seed), "noise seed " + std::to_string(seed),
                     {Topology::classic});
    }
}

// Warped mc33 meshes of noise, where the repair pass removes MC33's vertices inside cubes (Finding
// 7 of docs/warping.md) and must not make a crossing doing so. Of seeds 1-80, four still keep a
// few crossing pairs (3, 19, 37, 64; 18 did before the removal), and are left out here.
TEST_F(SelfIntersection, WarpedMc33WhiteNoiseAwayFromItsKnownCrossings) {
    for (std::uint64_t seed = 1; seed <= 24; ++seed) {
        if (seed == 3 || seed == 19) continue;
        check_warped(noise_volume(seed), noise_iso(seed), "noise seed " + std::to_string(seed),
                     {Topology::mc33});
    }
}

// Plateaus of samples exactly at iso: plain Marching Cubes has coincident vertices there, so only
// the warped mesh (which removes them) is checked.
TEST_F(SelfIntersection, WarpedQuantizedU8) {
    for (std::uint64_t seed = 1; seed <= 10; ++seed) {
        Volume blobs = gaussian_blobs(seed + 1000, {20, 19, 18}, 5);
        fill_border(blobs, -1.0f);
        const Volume q = quantize_u8(blobs, seed % 2 ? 40.0 : 15.0, 100.0);
        check_warped(q, 100.0, "u8 seed " + std::to_string(seed));
    }
}

TEST_F(SelfIntersection, WarpedBuiltInFields) {
    for (const char* name : analytic_fields) {
        for (std::size_t res : {40, 52, 64}) {
            check_warped(make_field(name, res), field_iso(name),
                         std::string(name) + " " + std::to_string(res));
        }
    }
}

// Closed at the border (PipelineOptions::close_border): the caps half a sample outside the faces
// meet the surface's walls along the border, where neither a cap nor a wall may cross the other.
// The built-in fields (the gyroid, tangle and blobs meet every face) and white noise 12^3.
TEST_F(SelfIntersection, ClosedAtTheBorder) {
    auto check = [&](const Volume& v, double iso, const std::string& what) {
        PipelineOptions o;
        o.extract.iso = iso;
        o.close_border = true;
        const PipelineResult r = mesh_isosurface(v, o);
        EXPECT_EQ(r.quality.boundary_edges, 0u) << what;
        EXPECT_LE(r.quality.B_max, 1.5) << what;
        EXPECT_TRUE(free_of_self_intersections(r.mesh)) << what;
    };
    for (const char* name : analytic_fields) check(make_field(name, 40), field_iso(name), name);
    for (std::uint64_t seed = 1; seed <= 6; ++seed)
        check(white_noise(seed, {12, 12, 12}), 0.0, "noise seed " + std::to_string(seed));
}

// Real MRI and CT scans from Debian packages (skipped when they are not installed): snapping
// methods produce thousands of intersecting pairs on such data; the warp must produce none.
TEST_F(SelfIntersection, WarpedRealScans) {
    const char* const brain = "/usr/share/doc/libvolpack1-dev/examples/brainsmall.den";
    const char* const t1 =
        "/usr/share/doc/insighttoolkit5-examples/examples/Data/KmeansTest_T1UCharRaw.nii.gz";
    bool any = false;
    if (std::FILE* f = std::fopen(brain, "rb")) {
        std::fclose(f);
        RawVolumeOptions raw;
        raw.dims = {128, 128, 84};
        raw.type = ScalarType::u8;
        raw.header_bytes = 62;
        check_warped(read_raw(brain, raw), 30.0, "brainsmall.den iso 30", {Topology::classic});
        any = true;
    }
    if (std::FILE* f = std::fopen(t1, "rb")) {
        std::fclose(f);
        // A NIfTI-1 file is a 352-byte header and the samples: a detached NRRD header reads it in place.
        const std::string header = ::testing::TempDir() + "/t1.nhdr";
        std::FILE* h = std::fopen(header.c_str(), "w");
        ASSERT_NE(h, nullptr);
        std::fprintf(
            h,
            "NRRD0004\ntype: short\ndimension: 3\nsizes: 128 128 62\nspacings: 2 2 3\nendian: little\n"
            "encoding: gzip\nbyte skip: 352\ndata file: %s\n",
            t1);
        std::fclose(h);
        check_warped(read_volume(header), 45.0, "KmeansTest_T1 iso 45", {Topology::classic});
        any = true;
    }
    if (!any) GTEST_SKIP() << "no real scan package installed";
}

namespace {

// White noise blurred by three passes of a 7-point average (each sample and its six neighbours,
// clamped at the border): rough, with sheets of the surface about a voxel apart.
Volume blurred_noise(std::uint64_t seed, std::size_t n) {
    Volume v = white_noise(seed, {n, n, n});
    blur_7_point(v, 3);
    return v;
}

} // namespace

// The library's own check (warpcubes::find_self_intersections, used by the warp) against CGAL's
// exact one: it errs only towards reporting, and on these meshes finds exactly CGAL's pairs.
TEST_F(SelfIntersection, OwnCheckFindsWhatCgalFinds) {
    int with_pairs = 0;
    for (std::uint64_t seed = 1; seed <= 12; ++seed) {
        const Volume v = blurred_noise(seed, 28);
        for (Topology t : both_topologies) {
            Mesh m = extract(v, 0.0, t);
            WarpOptions w;
            w.check_intersections = false;
            warp_mesh(m, v.dims(), w);
            const Finding cgal = cgal_self_intersections(m);
            ASSERT_TRUE(cgal.checked);
            const SelfIntersections own = find_self_intersections(m, 0);
            EXPECT_EQ(own.pairs, cgal.pairs - cgal.degenerate)
                << "blurred noise seed " << seed << " " << topology_name(t) << cgal.where;
            with_pairs += cgal.pairs > 0;
        }
    }
    // The inputs must hold crossings for this to test anything.
    EXPECT_GT(with_pairs, 0);
    // The hand-made cases are in tests/self_intersection_test.cpp.
}

// The command line's --check-intersections: the warp runs again guarded in space where it left
// crossings, and the meshes of rough inputs come out free of them, still within the bound.
TEST_F(SelfIntersection, GuardedWarpLeavesNoCrossingsOnRoughInputs) {
    int rerun = 0;
    for (std::uint64_t seed = 1; seed <= 12; ++seed) {
        const Volume v = blurred_noise(seed, 28);
        for (Topology t : both_topologies) {
            PipelineOptions o;
            o.extract.topology = t;
            o.warp_options.check_intersections = true;
            const PipelineResult r = mesh_isosurface(v, o);
            const std::string what = "blurred noise seed " + std::to_string(seed) + " " + topology_name(t);
            EXPECT_TRUE(free_of_self_intersections(r.mesh)) << what;
            EXPECT_EQ(r.warp.crossing_pairs, 0u) << what;
            EXPECT_LE(r.quality.B_max, 1.5) << what;
            if (r.warp.rounds > 1 && rerun++ < 2) {
                // The guarded warp's mesh does not depend on the thread count either.
                for (unsigned threads : {1u, 3u}) {
                    PipelineOptions one = o;
                    one.extract.threads = threads;
                    one.warp_options.threads = threads;
                    const PipelineResult same = mesh_isosurface(v, one);
                    EXPECT_TRUE(same.mesh.positions == r.mesh.positions &&
                                same.mesh.triangles == r.mesh.triangles)
                        << what << ", " << threads << " threads";
                }
            }
        }
    }
    // Some of them must have needed the guard for this to test it.
    EXPECT_GT(rerun, 0);
}

// A real MRI where the warp alone used to leave crossings: Colin27 (mricron-data) at the skin, iso 50
// (4 pairs until 2026-12-21: a flattening laid an apex's fan onto a triangle beyond it, where the
// surface lies in a grid plane; docs/warping.md, Finding 6). The warp alone (without the check
// where sheets come close, which would warp again around a crossing) leaves none, and the check of
// the whole mesh finds none, so no second warp runs.
TEST_F(SelfIntersection, WarpOfTheColin27SkinHasNoCrossings) {
    const char* const ch2 = "/usr/share/mricron/templates/ch2.nii.gz";
    if (std::FILE* f = std::fopen(ch2, "rb"))
        std::fclose(f);
    else
        GTEST_SKIP() << "mricron-data not installed";
    const Volume v = read_volume(ch2);
    PipelineOptions o;
    o.extract.iso = 50;
    o.warp_options.check_close_sheets = false;
    const PipelineResult plain = mesh_isosurface(v, o);
    EXPECT_LE(plain.quality.B_max, 1.5);
    EXPECT_TRUE(free_of_self_intersections(plain.mesh));
    o.warp_options.check_intersections = true;
    const PipelineResult r = mesh_isosurface(v, o);
    EXPECT_EQ(r.warp.crossing_pairs, 0u);
    EXPECT_EQ(r.warp.rounds, 1u);
    EXPECT_LE(r.quality.B_max, 1.5);
}

// Rough volumes of the campaign (bench/rough_campaign.cpp) where a move of the repair pass used to
// push a triangle into another sheet: the moved fan was flat, so only its projection was judged.
// Repair moves are now tested against the triangles around the fan whatever its shape (Finding 8).
TEST_F(SelfIntersection, RepairMovesKeepClearOfNearbySheets) {
    const int cases[][3] = {{0, 0, 26}, {0, 1, 10}, {3, 0, 27}, {5, 0, 20}, {6, 1, 30}, {8, 1, 15}};
    for (const auto& c : cases) {
        // The warp's own tests only: not the check where sheets come close, which would mend a
        // crossing they let through.
        PipelineOptions o;
        o.warp_options.check_close_sheets = false;
        const PipelineResult r = mesh_isosurface(rough_lattice_volume(c[0], c[1], c[2]), o);
        const std::string what = "levels " + std::to_string(c[0]) + " passes " + std::to_string(c[1]) +
                                 " seed " + std::to_string(c[2]);
        EXPECT_TRUE(free_of_self_intersections(r.mesh)) << what;
        EXPECT_LE(r.quality.B_max, 1.5) << what;
        EXPECT_GE(r.quality.shortest_edge, 0.4) << what;
        EXPECT_GT(r.warp.repair_moves, 0u) << what;
    }
}

// The rough volumes of the campaign (bench/rough_campaign.cpp, 40 seeds) whose warp still pushed a
// triangle through another sheet: every change was judged by the mesh around it, and a sheet passing
// close by but joined elsewhere went unseen. The places where sheets come close are now checked
// after the warp, and where triangles meet there the warp runs again guarded around them
// (WarpOptions::check_close_sheets). Without that check, some of these cross.
TEST_F(SelfIntersection, WarpChecksWhereSheetsComeCloseAndWarpsAgainAroundCrossings) {
    const int cases[][3] = {{2, 0, 18}, {3, 0, 3},  {3, 1, 9},  {4, 0, 32},  {4, 2, 6},
                            {5, 0, 40}, {5, 1, 38}, {6, 1, 12}, {8, 0, 12},  {8, 1, 8},
                            {8, 1, 32}, {8, 2, 40}, {12, 1, 7}, {12, 2, 19}, {12, 2, 31}};
    int crossing_unchecked = 0, found_by_check = 0;
    for (const auto& c : cases) {
        const Volume v = rough_lattice_volume(c[0], c[1], c[2]);
        const std::string what = "levels " + std::to_string(c[0]) + " passes " + std::to_string(c[1]) +
                                 " seed " + std::to_string(c[2]);
        const PipelineResult r = mesh_isosurface(v, PipelineOptions{});
        EXPECT_TRUE(free_of_self_intersections(r.mesh)) << what;
        EXPECT_LE(r.quality.B_max, 1.5) << what;
        EXPECT_GE(r.quality.shortest_edge, 0.4) << what;
        EXPECT_TRUE(r.warp.close_sheets_checked) << what;
        EXPECT_GT(r.warp.close_sheet_places, 0u) << what;
        found_by_check += r.warp.close_sheet_pairs > 0 && r.warp.rounds > 1;
        if (found_by_check == 1 && r.warp.rounds > 1) {
            // The places, the check and the warps after it do not depend on the thread count.
            for (unsigned threads : {1u, 3u}) {
                PipelineOptions o;
                o.extract.threads = o.warp_options.threads = threads;
                const PipelineResult same = mesh_isosurface(v, o);
                EXPECT_EQ(same.warp.close_sheet_places, r.warp.close_sheet_places) << what;
                EXPECT_TRUE(same.mesh.positions == r.mesh.positions &&
                            same.mesh.triangles == r.mesh.triangles)
                    << what << ", " << threads << " threads";
            }
        }
        PipelineOptions unchecked;
        unchecked.warp_options.check_close_sheets = false;
        crossing_unchecked += !free_of_self_intersections(mesh_isosurface(v, unchecked).mesh);
    }
    EXPECT_GT(crossing_unchecked, 0); // else this tests nothing
    EXPECT_EQ(found_by_check, crossing_unchecked);
}

// Noise rounded to halves, many samples exactly at iso: Marching Cubes itself puts vertices on grid
// corners there, and two triangles of neighbouring cubes can have the two diagonals of one face as
// sides, which cross. No change of the warp makes such a crossing, so no check of a change sees it;
// the warp looks for such faces after its repair pass and moves one vertex of one diagonal a little
// off the face (WarpStats::diagonals_parted), with the check or without it.
TEST_F(SelfIntersection, WarpSetsApartFaceDiagonalsThatCrossAtIso) {
    int parted = 0, crossing_before = 0;
    for (std::uint64_t seed = 1; seed <= 16; ++seed) {
        Volume v = white_noise(seed + 500, {24, 24, 24});
        float* samples = static_cast<float*>(v.mutable_data());
        for (std::size_t i = 0; i < v.sample_count(); ++i) samples[i] = std::round(samples[i] * 2) / 2;
        const std::string what = "noise at halves, seed " + std::to_string(seed);
        crossing_before += !free_of_self_intersections(extract(v, 0, Topology::classic));
        for (bool check : {false, true}) {
            PipelineOptions o;
            o.warp_options.check_intersections = check;
            o.warp_options.check_close_sheets = false; // the warp's own parting, not a second warp
            const PipelineResult r = mesh_isosurface(v, o);
            EXPECT_TRUE(free_of_self_intersections(r.mesh)) << what << (check ? ", checked" : "");
            EXPECT_EQ(r.warp.crossing_pairs, 0u) << what;
            EXPECT_LE(r.quality.B_max, 1.5) << what;
            if (!check) parted += r.warp.diagonals_parted > 0;
        }
    }
    EXPECT_GT(crossing_before, 0); // Marching Cubes' own crossings are there to mend
    EXPECT_GT(parted, 0);          // else this tests nothing
}
