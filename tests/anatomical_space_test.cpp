// Anatomical frames (Volume::space, change_space): the change of frame against its definition (which
// world axes change sign), the meshes it gives (the same triangles, turned or mirrored, still facing
// out), and the frame named in every mesh file format, read back by our readers.
#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <cstring>
#include <fstream>
#include <random>
#include <sstream>
#include <string>

#include "test_files.hpp"
#include "warpcubes/error.hpp"
#include "warpcubes/pipeline.hpp"
#include "warpcubes/read_mesh.hpp"
#include "warpcubes/volume.hpp"
#include "warpcubes/write_mesh.hpp"

namespace {

using warpcubes::AnatomicalSpace;
using warpcubes::AxisDirections;
using warpcubes::Mesh;
using warpcubes::Volume;
using Vec = std::array<double, 3>;

constexpr AnatomicalSpace frames[] = {AnatomicalSpace::ras, AnatomicalSpace::las, AnatomicalSpace::lps};

/// Which world axes point toward the subject's right, anterior and superior in each frame, written
/// out from the frames' names: +1 where the axis grows that way, -1 where it grows the other way.
Vec toward_ras(AnatomicalSpace s) {
    const std::string name = warpcubes::space_name(s);
    return {name[0] == 'R' ? 1.0 : -1.0, name[1] == 'A' ? 1.0 : -1.0, name[2] == 'S' ? 1.0 : -1.0};
}

/// World position of grid point p, from the definition.
Vec world_of(const Volume& v, const Vec& p) {
    Vec w = v.origin;
    for (int a = 0; a < 3; ++a)
        for (int r = 0; r < 3; ++r) w[r] += p[a] * v.spacing[a] * v.axes[a][r];
    return w;
}

/// A random placement: spacings of either sign, an origin, and (unless `aligned`) axes turned by a
/// rotation about a random axis.
Volume placed(std::mt19937_64& rng, bool aligned) {
    std::uniform_real_distribution<double> u(-1.0, 1.0);
    Volume v(warpcubes::ScalarType::u8, {2, 2, 2});
    for (int a = 0; a < 3; ++a) {
        v.spacing[a] = (u(rng) < 0 ? -1 : 1) * (0.3 + std::abs(u(rng)));
        v.origin[a] = 100 * u(rng);
    }
    if (!aligned) {
        Vec k{u(rng), u(rng), u(rng)};
        const double len = std::sqrt(k[0] * k[0] + k[1] * k[1] + k[2] * k[2]);
        for (double& c : k) c /= len;
        const double angle = 3 * u(rng), c = std::cos(angle), s = std::sin(angle);
        // Rodrigues: column a is the image of world axis a.
        for (int a = 0; a < 3; ++a)
            for (int r = 0; r < 3; ++r) {
                const double cross = r == a ? 0.0 : (((r - a + 3) % 3 == 1 ? 1.0 : -1.0) * k[3 - a - r]);
                v.axes[a][r] = (r == a ? c : 0.0) + (1 - c) * k[a] * k[r] + s * cross;
            }
    }
    return v;
}

/// A closed, asymmetric shape (an ellipsoid off the grid's centre) sampled as 1 - its implicit
/// function, on a grid in `space`.
Volume ellipsoid(AnatomicalSpace space) {
    const std::size_t n = 20;
    Volume v(warpcubes::ScalarType::f32, {n, n, n});
    float* s = static_cast<float*>(v.mutable_data());
    for (std::size_t k = 0; k < n; ++k)
        for (std::size_t j = 0; j < n; ++j)
            for (std::size_t i = 0; i < n; ++i) {
                const double x = (double(i) - 8.3) / 6.1, y = (double(j) - 10.7) / 4.2,
                             z = (double(k) - 9.1) / 5.3;
                s[i + n * (j + n * k)] = static_cast<float>(1 - (x * x + y * y + z * z));
            }
    v.spacing = {0.9, 1.1, 1.3};
    v.origin = {-12.5, 30.25, 4.0};
    v.space = space;
    return v;
}

Mesh mesh_of(const Volume& v) {
    warpcubes::PipelineOptions options;
    options.extract.iso = 0;
    options.measure = false;
    return warpcubes::mesh_isosurface(v, options).mesh;
}

/// Six times the signed volume the mesh encloses: positive when its triangles face out.
double signed_volume6(const Mesh& m) {
    double sum = 0;
    for (std::size_t t = 0; t < m.triangle_count(); ++t) {
        Vec p[3];
        for (int c = 0; c < 3; ++c)
            for (int r = 0; r < 3; ++r) p[c][r] = m.positions[3 * std::size_t{m.triangles[3 * t + c]} + r];
        sum += p[0][0] * (p[1][1] * p[2][2] - p[1][2] * p[2][1]) -
               p[0][1] * (p[1][0] * p[2][2] - p[1][2] * p[2][0]) +
               p[0][2] * (p[1][0] * p[2][1] - p[1][1] * p[2][0]);
    }
    return sum;
}

} // namespace

TEST(AnatomicalSpace, NamesParseAndPrint) {
    AnatomicalSpace s{};
    for (AnatomicalSpace f : frames) {
        ASSERT_TRUE(warpcubes::parse_space(warpcubes::space_name(f), s));
        EXPECT_EQ(s, f);
    }
    EXPECT_TRUE(warpcubes::parse_space("lPs", s));
    EXPECT_EQ(s, AnatomicalSpace::lps);
    for (const char* bad : {"", "none", "RAI", "lpsx", "scanner-xyz"})
        EXPECT_FALSE(warpcubes::parse_space(bad, s)) << bad;
    EXPECT_STREQ(warpcubes::space_name(AnatomicalSpace::none), "none");
}

TEST(AnatomicalSpace, ChangeFlipsTheWorldAxesTheFramesDisagreeOn) {
    std::mt19937_64 rng(2026);
    std::uniform_real_distribution<double> index(-3.0, 40.0);
    for (int trial = 0; trial < 60; ++trial) {
        for (AnatomicalSpace from : frames) {
            for (AnatomicalSpace to : frames) {
                SCOPED_TRACE(std::to_string(trial) + " " + warpcubes::space_name(from) + " -> " +
                             warpcubes::space_name(to));
                Volume v = placed(rng, trial % 2 == 0);
                v.space = from;
                const Volume before = v;
                warpcubes::change_space(v, to);
                EXPECT_EQ(v.space, to);
                const Vec f = toward_ras(from), t = toward_ras(to);
                for (int point = 0; point < 8; ++point) {
                    const Vec p{index(rng), index(rng), index(rng)};
                    const Vec w0 = world_of(before, p), w1 = world_of(v, p);
                    for (int r = 0; r < 3; ++r)
                        EXPECT_NEAR(w1[r], f[r] * t[r] * w0[r], 1e-9 * (1 + std::abs(w0[r])));
                }
                // A change between frames of opposite handedness mirrors; the map says so.
                const bool mirror = f[0] * f[1] * f[2] * t[0] * t[1] * t[2] < 0;
                EXPECT_EQ(v.grid_to_world().mirrors(), before.grid_to_world().mirrors() != mirror);
                // And back, exactly: the change only changes signs.
                warpcubes::change_space(v, from);
                EXPECT_EQ(v.spacing, before.spacing);
                EXPECT_EQ(v.origin, before.origin);
                EXPECT_EQ(v.axes, before.axes);
            }
        }
    }
}

TEST(AnatomicalSpace, AVolumeInNoFrameIsRefused) {
    Volume v(warpcubes::ScalarType::u8, {2, 2, 2});
    for (AnatomicalSpace to : frames) EXPECT_THROW(warpcubes::change_space(v, to), warpcubes::InputError);
    EXPECT_NO_THROW(warpcubes::change_space(v, AnatomicalSpace::none));
    v.space = AnatomicalSpace::ras;
    warpcubes::change_space(v, AnatomicalSpace::none); // forgetting the frame moves nothing
    EXPECT_EQ(v.space, AnatomicalSpace::none);
    EXPECT_EQ(v.spacing, (Vec{1, 1, 1}));
}

TEST(AnatomicalSpace, MeshesInAnotherFrameAreTheSameTrianglesFacingOut) {
    const Volume ras = ellipsoid(AnatomicalSpace::ras);
    const Mesh base = mesh_of(ras);
    ASSERT_GT(base.triangle_count(), 500u);
    const double volume6 = signed_volume6(base);
    EXPECT_GT(volume6, 0);
    for (AnatomicalSpace to : {AnatomicalSpace::lps, AnatomicalSpace::las}) {
        SCOPED_TRACE(warpcubes::space_name(to));
        Volume v = ras;
        warpcubes::change_space(v, to);
        const Mesh m = mesh_of(v);
        ASSERT_EQ(m.vertex_count(), base.vertex_count());
        ASSERT_EQ(m.triangle_count(), base.triangle_count());
        // Every vertex where the definition puts it: the sign of x (and, for LPS, y) changed, to the bit.
        const Vec t = toward_ras(to);
        for (std::size_t i = 0; i < base.positions.size(); ++i)
            ASSERT_EQ(m.positions[i], static_cast<float>(t[i % 3]) * base.positions[i]) << i;
        // The same triangles; a mirror (LAS) reverses each, so that the surface still faces out.
        const bool mirror = t[0] * t[1] * t[2] < 0;
        for (std::size_t k = 0; k < base.triangle_count(); ++k) {
            const std::uint32_t* a = &base.triangles[3 * k];
            const std::uint32_t* b = &m.triangles[3 * k];
            if (mirror)
                ASSERT_TRUE((b[0] == a[0] && b[1] == a[2] && b[2] == a[1]) ||
                            (b[0] == a[1] && b[1] == a[0] && b[2] == a[2]) ||
                            (b[0] == a[2] && b[1] == a[1] && b[2] == a[0]))
                    << k;
            else
                ASSERT_TRUE(b[0] == a[0] && b[1] == a[1] && b[2] == a[2]) << k;
        }
        EXPECT_NEAR(signed_volume6(m), volume6, 1e-9 * volume6);
    }
}

TEST(AnatomicalSpace, EveryMeshFormatNamesTheFrameAndReadsBack) {
    warpcubes::testing::TempDir dir;
    const Mesh mesh = mesh_of(ellipsoid(AnatomicalSpace::lps));
    for (const char* name : {"m.ply", "m.obj", "m.off", "m.stl", "m.glb", "m.vtp"}) {
        SCOPED_TRACE(name);
        const std::string ext = std::string(name).substr(1);
        warpcubes::MeshWriteOptions options;
        const std::string plain = dir.file(std::string("plain") + ext);
        warpcubes::write_mesh(plain, mesh, options);
        EXPECT_EQ(warpcubes::testing::read_file(plain).find("SPACE"), std::string::npos);
        for (AnatomicalSpace f : {AnatomicalSpace::lps, AnatomicalSpace::ras}) {
            options.space = f;
            const std::string path = dir.file(name);
            warpcubes::write_mesh(path, mesh, options);
            const std::string bytes = warpcubes::testing::read_file(path);
            const std::string frame = warpcubes::space_name(f);
            std::string expected = ext == ".ply"                    ? "\ncomment SPACE="
                                   : ext == ".obj" || ext == ".off" ? "\n# SPACE="
                                   : ext == ".glb"                  ? "\"extras\":{\"SPACE\":\""
                                                                    : "SPACE=";
            expected += frame;
            if (ext == ".vtp") expected = "Name=\"SPACE\"";
            EXPECT_NE(bytes.find(expected), std::string::npos) << frame;
            if (ext == ".stl") {
                EXPECT_LT(bytes.find(expected), 80u); // in the 80-byte header
                EXPECT_NE(bytes.compare(0, 5, "solid"), 0);
            }
            if (ext == ".vtp") {
                // The string's character codes, then its terminating 0 (VTK's ascii string arrays).
                std::string codes;
                for (char c : frame) {
                    codes += ' ';
                    codes += std::to_string(int(c));
                }
                codes += " 0\n";
                EXPECT_NE(bytes.find(codes), std::string::npos);
            }
            // The tag changes nothing else: the mesh reads back as the untagged file does.
            const Mesh a = warpcubes::read_mesh(path), b = warpcubes::read_mesh(plain);
            EXPECT_EQ(a.triangles, b.triangles);
            ASSERT_EQ(a.positions.size(), b.positions.size());
            EXPECT_EQ(std::memcmp(a.positions.data(), b.positions.data(), 4 * a.positions.size()), 0);
        }
    }
}
