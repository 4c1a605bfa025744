// Marching Cubes: topology, vertex placement and determinism, checked against properties computed here.
#include <gtest/gtest.h>

#include <cmath>
#include <map>
#include <numbers>
#include <random>
#include <set>

#include "cube_geometry.hpp"
#include "cube_tables.hpp"
#include "test_volumes.hpp"
#include "warpcubes/extract.hpp"
#include "warpcubes/fields.hpp"
#include "warpcubes/quality.hpp"

using namespace warpcubes;
using namespace warpcubes::testing;

namespace {

const Topology both_topologies[] = {Topology::classic, Topology::mc33};

const char* name(Topology t) {
    return t == Topology::mc33 ? "mc33" : "classic";
}

Mesh extract(const Volume& v, double iso, Topology t, unsigned threads = 1) {
    ExtractOptions o;
    o.iso = iso;
    o.topology = t;
    o.threads = threads;
    return marching_cubes(v, o);
}

// A closed, manifold, consistently and outward oriented surface.
void expect_closed_oriented(const Mesh& m, const std::string& what, bool may_be_flat = false) {
    const QualityReport q = measure_quality(m, 1);
    EXPECT_EQ(q.boundary_edges, 0u) << what;
    EXPECT_EQ(q.non_manifold_edges, 0u) << what;
    EXPECT_EQ(q.non_manifold_vertices, 0u) << what;
    EXPECT_EQ(q.inconsistently_oriented_edges, 0u) << what;
    EXPECT_EQ(q.euler_characteristic, euler_direct(m)) << what;
    EXPECT_EQ(q.euler_characteristic % 2, 0) << what;
    EXPECT_LE(q.euler_characteristic, 2 * static_cast<long long>(q.components)) << what;
    // Samples exactly at iso may flatten a piece to zero volume; it must never be negative.
    if (!m.empty() && may_be_flat) {
        EXPECT_GE(signed_volume6(m), 0.0) << what;
    }
    if (!m.empty() && !may_be_flat) {
        EXPECT_GT(signed_volume6(m), 0.0) << what << ": normals must point out of value >= iso";
    }
}

// Each grid edge has at most one vertex, and every vertex equals the interpolation formula.
template <class T> void expect_vertices_on_edges(const Mesh& m, const Volume& v, double iso) {
    const auto d = v.dims();
    std::set<std::uint64_t> keys;
    const T* s = static_cast<const T*>(v.data());
    for (std::size_t n = 0; n < m.vertex_count(); ++n) {
        const std::uint64_t key = m.vertex_grid_edge[n];
        if (key == no_grid_edge) continue;
        EXPECT_TRUE(keys.insert(key).second) << "two vertices on grid edge " << key;
        const unsigned axis = key % 3;
        std::uint64_t lin = key / 3;
        const std::size_t i = lin % d[0], j = (lin / d[0]) % d[1], k = lin / (d[0] * d[1]);
        std::size_t idx[3] = {i, j, k};
        const std::size_t step[3] = {1, d[0], d[0] * d[1]};
        const double a = double(s[lin]), b = double(s[lin + step[axis]]);
        ASSERT_NE(a >= iso, b >= iso) << "vertex on an edge that does not cross iso";
        const double t = (iso - a) / (b - a);
        for (int c = 0; c < 3; ++c) {
            const double expected = double(idx[c]) + (c == int(axis) ? t : 0.0);
            EXPECT_EQ(m.positions[3 * n + c], static_cast<float>(expected));
        }
    }
}

} // namespace

TEST(MarchingCubes, EveryCornerConfigurationClosesInAGrid) {
    std::mt19937_64 rng(2024);
    std::uniform_real_distribution<double> above(0.0, 1.0), below(-1.0, -1e-3);
    for (Topology t : both_topologies) {
        for (unsigned mask = 0; mask < 256; ++mask) {
            for (int trial = 0; trial < 20; ++trial) {
                Volume v = float_volume({4, 4, 4}, [&](double x, double y, double z) {
                    const int c = (x == 1 || x == 2) && (y == 1 || y == 2) && (z == 1 || z == 2)
                                      ? int(x - 1) | int(y - 1) << 1 | int(z - 1) << 2
                                      : -1;
                    if (c < 0) return below(rng);
                    return (mask >> c) & 1 ? (trial == 0 ? 0.0 : above(rng)) : below(rng);
                });
                const Mesh m = extract(v, 0.0, t);
                expect_closed_oriented(m, std::string(name(t)) + " mask " + std::to_string(mask), trial == 0);
                EXPECT_EQ(m.empty(), mask == 0);
                if (HasFailure()) return;
            }
        }
    }
}

TEST(MarchingCubes, RandomFieldsAreClosedManifoldsWithOneVertexPerEdge) {
    for (Topology t : both_topologies) {
        for (std::uint64_t seed = 1; seed <= 12; ++seed) {
            const std::size_t n = 12 + seed % 5;
            Volume blobs = gaussian_blobs(seed, {n, n + 1, n + 2}, 6);
            fill_border(blobs, -1.0f);
            Volume noise = white_noise(seed, {n, n, n});
            fill_border(noise, -1.0f);
            Volume at_iso = white_noise(seed + 100, {n, n, n});
            float* s = static_cast<float*>(at_iso.mutable_data());
            for (std::size_t k = 0; k < at_iso.sample_count(); ++k) s[k] = std::round(s[k] * 2.0f) / 2.0f;
            fill_border(at_iso, -1.0f);
            Volume q = quantize_u8(blobs, 100.0, 100.0);
            for (const Volume* v : {&blobs, &noise, &at_iso}) {
                const Mesh m = extract(*v, 0.0, t);
                expect_closed_oriented(m, std::string(name(t)) + " seed " + std::to_string(seed),
                                       v == &at_iso);
                expect_vertices_on_edges<float>(m, *v, 0.0);
                if (t == Topology::classic) {
                    EXPECT_EQ(m.vertex_count(), count_crossed_edges(*v, 0.0));
                }
            }
            const Mesh mq = extract(q, 100.0, t);
            expect_closed_oriented(mq, std::string(name(t)) + " u8 seed " + std::to_string(seed));
            expect_vertices_on_edges<std::uint8_t>(mq, q, 100.0);
            if (HasFailure()) return;
        }
    }
}

TEST(MarchingCubes, OpenSurfacesAreManifoldWithBoundaryOnlyAtTheBorder) {
    for (Topology t : both_topologies) {
        for (std::uint64_t seed = 1; seed <= 6; ++seed) {
            const Volume v = white_noise(seed, {10, 11, 12});
            const Mesh m = extract(v, 0.1, t);
            const QualityReport q = measure_quality(m, 1);
            EXPECT_EQ(q.non_manifold_edges, 0u);
            EXPECT_EQ(q.non_manifold_vertices, 0u);
            EXPECT_EQ(q.inconsistently_oriented_edges, 0u);
            EXPECT_GT(q.boundary_edges, 0u);
            EXPECT_EQ(q.euler_characteristic, euler_direct(m));
            // Every boundary edge lies in a face of the volume.
            std::map<std::pair<std::uint32_t, std::uint32_t>, int> uses;
            for (std::size_t f = 0; f < m.triangle_count(); ++f)
                for (int e = 0; e < 3; ++e) {
                    std::uint32_t a = m.triangles[3 * f + e], b = m.triangles[3 * f + (e + 1) % 3];
                    uses[{std::min(a, b), std::max(a, b)}]++;
                }
            for (const auto& [edge, count] : uses) {
                if (count != 1) continue;
                const float* a = &m.positions[3 * edge.first];
                const float* b = &m.positions[3 * edge.second];
                bool on_face = false;
                for (int c = 0; c < 3; ++c) {
                    const float hi = float(v.dims()[c] - 1);
                    on_face |= (a[c] == 0 && b[c] == 0) || (a[c] == hi && b[c] == hi);
                }
                EXPECT_TRUE(on_face) << "boundary edge inside the volume";
            }
        }
    }
}

TEST(MarchingCubes, SphereAndTorusHaveTheirEulerCharacteristic) {
    std::mt19937_64 rng(7);
    std::uniform_real_distribution<double> shift(-0.5, 0.5);
    for (Topology t : both_topologies) {
        for (std::size_t res : {16, 23, 40, 64}) {
            for (int trial = 0; trial < 3; ++trial) {
                const double c[3] = {double(res - 1) / 2 + shift(rng), double(res - 1) / 2 + shift(rng),
                                     double(res - 1) / 2 + shift(rng)};
                const double r = 0.35 * double(res);
                const Volume sphere = float_volume({res, res, res}, [&](double x, double y, double z) {
                    return r - std::hypot(x - c[0], y - c[1], z - c[2]);
                });
                const Volume torus = float_volume({res, res, res}, [&](double x, double y, double z) {
                    const double q = std::hypot(x - c[0], y - c[1]) - 0.25 * double(res);
                    return 0.1 * double(res) - std::hypot(q, z - c[2]);
                });
                const Mesh ms = extract(sphere, 0.0, t), mt = extract(torus, 0.0, t);
                expect_closed_oriented(ms, "sphere");
                expect_closed_oriented(mt, "torus");
                EXPECT_EQ(measure_quality(ms, 1).euler_characteristic, 2) << res;
                EXPECT_EQ(measure_quality(mt, 1).euler_characteristic, 0) << res;
                // The enclosed volume approaches the ball's.
                const double ball = 4.0 / 3.0 * std::numbers::pi * r * r * r;
                EXPECT_NEAR(signed_volume6(ms) / 6.0, ball, 0.05 * ball);
            }
        }
    }
}

namespace {

using Triangle3 = std::array<std::array<float, 3>, 3>;

// A triangle's corners rotated so that the smallest comes first (the winding is kept).
Triangle3 canonical(Triangle3 t) {
    int first = 0;
    for (int c = 1; c < 3; ++c)
        if (t[c] < t[first]) first = c;
    return {t[first], t[(first + 1) % 3], t[(first + 2) % 3]};
}

// Every cube's triangles straight from the classic table, one cube at a time, with vertex positions
// by the interpolation formula: no layer, row or run is skipped.
std::vector<Triangle3> cube_by_cube(const Volume& v, double iso) {
    const auto d = v.dims();
    std::vector<Triangle3> out;
    for (std::size_t k = 0; k + 1 < d[2]; ++k)
        for (std::size_t j = 0; j + 1 < d[1]; ++j)
            for (std::size_t i = 0; i + 1 < d[0]; ++i) {
                double value[8];
                unsigned mask = 0;
                for (int c = 0; c < 8; ++c) {
                    value[c] = v.value(i + cube::corner_bit(c, 0), j + cube::corner_bit(c, 1),
                                       k + cube::corner_bit(c, 2));
                    mask |= unsigned(value[c] >= iso) << c;
                }
                const cube::CubeTriangulation& t = cube::classic_triangulation(mask);
                for (int n = 0; n < t.triangle_count; ++n) {
                    Triangle3 tri;
                    for (int c = 0; c < 3; ++c) {
                        const int e = t.vertices[3 * n + c];
                        const int lo = cube::edge_lower_corner(e), hi = cube::edge_upper_corner(e);
                        const int axis = cube::edge_axis(e);
                        const double a = value[lo], b = value[hi];
                        const double at = (iso - a) / (b - a);
                        const std::size_t base[3] = {i + cube::corner_bit(lo, 0), j + cube::corner_bit(lo, 1),
                                                     k + cube::corner_bit(lo, 2)};
                        for (int x = 0; x < 3; ++x)
                            tri[c][x] = static_cast<float>(double(base[x]) + (x == axis ? at : 0.0));
                    }
                    out.push_back(canonical(tri));
                }
            }
    std::sort(out.begin(), out.end());
    return out;
}

std::vector<Triangle3> mesh_triangles(const Mesh& m) {
    std::vector<Triangle3> out;
    for (std::size_t t = 0; t < m.triangle_count(); ++t) {
        Triangle3 tri;
        for (int c = 0; c < 3; ++c)
            for (int x = 0; x < 3; ++x) tri[c][x] = m.positions[3 * m.triangles[3 * t + c] + x];
        out.push_back(canonical(tri));
    }
    std::sort(out.begin(), out.end());
    return out;
}

} // namespace

// Sparse volumes: rows, cube rows and whole layers all inside or all outside, which extraction
// skips, around a few samples of the other kind (some exactly at iso, some on the border). Half the
// volumes are steps: each row changes from one side to the other at its own place, or not at all, so
// that rows begin and end on different sides, and neighbouring uniform rows differ.
TEST(MarchingCubes, SparseVolumesGiveEveryCubesTrianglesAndNoOthers) {
    std::mt19937_64 rng(11);
    const std::array<std::size_t, 3> shapes[] = {{5, 7, 9}, {16, 3, 11}, {33, 17, 4}, {2, 2, 2},
                                                 {9, 9, 2}, {64, 5, 5},  {41, 6, 5},  {3, 8, 8}};
    int cases = 0;
    for (const auto& dims : shapes) {
        for (int round = 0; round < 8; ++round) {
            Volume v(ScalarType::f32, dims);
            float* s = static_cast<float*>(v.mutable_data());
            const bool mostly_inside = round % 2 == 1, steps = round % 4 >= 2;
            for (std::size_t n = 0; n < v.sample_count(); ++n) s[n] = mostly_inside ? 1.0f : -1.0f;
            if (steps)
                for (std::size_t row = 0; row < dims[1] * dims[2]; ++row) {
                    // Where the row crosses over (0: all the other side; nx: none), most rows near one place.
                    const std::size_t cut = rng() % 4 == 0 ? rng() % (dims[0] + 1) : dims[0] / 2;
                    for (std::size_t i = 0; i < cut; ++i) s[dims[0] * row + i] = -s[dims[0] * row + i];
                }
            const std::size_t specks = 1 + rng() % 6;
            for (std::size_t n = 0; n < specks; ++n) {
                // A run of one to nine samples along x, somewhere (borders included).
                const std::size_t at = rng() % v.sample_count(), length = 1 + rng() % 9;
                for (std::size_t m = at; m < std::min(at + length, v.sample_count()); ++m)
                    s[m] = rng() % 3 == 0 ? 0.0f : (mostly_inside ? -0.5f : 0.5f) * float(1 + rng() % 3);
            }
            const std::vector<Triangle3> expected = cube_by_cube(v, 0.0);
            for (unsigned threads : {1u, 3u}) {
                const Mesh m = extract(v, 0.0, Topology::classic, threads);
                EXPECT_EQ(m.vertex_count(), count_crossed_edges(v, 0.0));
                EXPECT_TRUE(mesh_triangles(m) == expected)
                    << dims[0] << "x" << dims[1] << "x" << dims[2] << " round " << round << " threads "
                    << threads << ": " << m.triangle_count() << " triangles, " << expected.size()
                    << " expected";
            }
            cases += !expected.empty();
        }
    }
    EXPECT_GT(cases, 40); // the volumes are not all empty
}

TEST(MarchingCubes, GridEdgesCanBeLeftOutAndNothingElseChanges) {
    const Volume v = make_field("tangle", 41);
    for (Topology t : both_topologies) {
        ExtractOptions o;
        o.topology = t;
        const Mesh with = marching_cubes(v, o);
        o.record_grid_edges = false;
        const Mesh without = marching_cubes(v, o);
        ASSERT_FALSE(with.empty());
        EXPECT_EQ(with.vertex_grid_edge.size(), with.vertex_count());
        EXPECT_TRUE(without.vertex_grid_edge.empty());
        EXPECT_EQ(with.positions, without.positions);
        EXPECT_EQ(with.triangles, without.triangles);
    }
}

TEST(MarchingCubes, MeshIsIdenticalForEveryThreadCount) {
    const Volume v = make_field("gyroid", 37);
    for (Topology t : both_topologies) {
        const Mesh one = extract(v, 0.0, t, 1);
        ASSERT_FALSE(one.empty());
        for (unsigned threads : {2u, 3u, 4u, 8u}) {
            const Mesh m = extract(v, 0.0, t, threads);
            EXPECT_EQ(m.positions, one.positions) << threads;
            EXPECT_EQ(m.triangles, one.triangles) << threads;
            EXPECT_EQ(m.vertex_grid_edge, one.vertex_grid_edge) << threads;
        }
    }
}

TEST(MarchingCubes, FlipReversesWindingAndNormalsFollowTheGradient) {
    const Volume v = make_field("sphere", 24);
    ExtractOptions o;
    o.compute_normals = true;
    const Mesh out = marching_cubes(v, o);
    o.normals_toward_increasing = true;
    const Mesh in = marching_cubes(v, o);
    ASSERT_EQ(out.triangles.size(), in.triangles.size());
    EXPECT_GT(signed_volume6(out), 0.0);
    EXPECT_LT(signed_volume6(in), 0.0);
    // The sphere field decreases outward: outward normals point away from the centre (index 11.5).
    for (std::size_t n = 0; n < out.vertex_count(); ++n) {
        double radial[3], dot = 0;
        for (int a = 0; a < 3; ++a) radial[a] = out.positions[3 * n + a] - 11.5;
        for (int a = 0; a < 3; ++a) dot += radial[a] * out.normals[3 * n + a];
        EXPECT_GT(dot, 0.0);
        EXPECT_NEAR(std::hypot(out.normals[3 * n], out.normals[3 * n + 1], out.normals[3 * n + 2]), 1.0,
                    1e-5);
        EXPECT_EQ(in.normals[3 * n], -out.normals[3 * n]);
    }
}

TEST(MarchingCubes, WorldCoordinatesFollowSpacingAndOrigin) {
    Volume v = make_field("sphere", 20);
    v.spacing = {0.5, 2.0, 3.0};
    v.origin = {10.0, -4.0, 1.0};
    ExtractOptions o;
    Mesh m = marching_cubes(v, o);
    const MeshArray<float> index = m.positions;
    to_world(m, v);
    for (std::size_t n = 0; n < m.vertex_count(); ++n)
        for (int a = 0; a < 3; ++a)
            EXPECT_FLOAT_EQ(m.positions[3 * n + a], float(v.origin[a] + index[3 * n + a] * v.spacing[a]));
    // Large meshes are mapped on several threads: the same floats.
    Volume big = make_field("gyroid", 96);
    big.spacing = v.spacing;
    big.origin = v.origin;
    Mesh one = marching_cubes(big, o);
    ASSERT_GT(one.vertex_count(), 70000u);
    Mesh three = one;
    to_world(one, big, 1);
    to_world(three, big, 3);
    EXPECT_EQ(one.positions, three.positions);
}

TEST(MarchingCubes, MirroredSpacingKeepsTheSurfaceOutwardInWorldSpace) {
    for (const std::array<double, 3>& spacing :
         {std::array<double, 3>{-1.0, 1.0, 1.0}, {-1.0, -2.0, 1.0}, {0.5, 1.0, -3.0}, {-1.0, -1.0, -1.0}}) {
        Volume v = make_field("sphere", 20);
        v.spacing = spacing;
        Mesh m = marching_cubes(v, ExtractOptions{});
        to_world(m, v);
        EXPECT_GT(signed_volume6(m), 0.0) << spacing[0] << "," << spacing[1] << "," << spacing[2];
    }
}

TEST(MarchingCubes, NanIsOutsideAndInfinitiesGiveFiniteVertices) {
    Volume v = gaussian_blobs(3, {12, 12, 12}, 5);
    fill_border(v, -1.0f);
    float* s = static_cast<float*>(v.mutable_data());
    for (std::size_t n = 0; n < v.sample_count(); n += 7) s[n] = std::numeric_limits<float>::quiet_NaN();
    for (std::size_t n = 3; n < v.sample_count(); n += 11) s[n] = std::numeric_limits<float>::infinity();
    for (std::size_t n = 5; n < v.sample_count(); n += 13) s[n] = -std::numeric_limits<float>::infinity();
    fill_border(v, -1.0f);
    for (Topology t : both_topologies) {
        const Mesh m = extract(v, 0.0, t);
        for (float p : m.positions) EXPECT_TRUE(std::isfinite(p));
        expect_closed_oriented(m, "nan/inf");
    }
}
