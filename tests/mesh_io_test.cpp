// Mesh writers and readers: round trips through every format, hand-made files in the forms other
// tools write, malformed input and atomic writing.
#include <gtest/gtest.h>

#include "input_error.hpp"
#include "test_files.hpp"
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cfloat>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <functional>
#include <random>
#include <string>
#include <vector>

#include "warpcubes/error.hpp"
#include "warpcubes/read_mesh.hpp"
#include "warpcubes/write_mesh.hpp"

namespace {

namespace fs = std::filesystem;
using warpcubes::InputError;
using warpcubes::Mesh;
using warpcubes::MeshWriteOptions;
using warpcubes::RuntimeError;

using warpcubes::testing::TempDir;
using warpcubes::testing::write_file;

std::string read_file(const std::string& path) {
    std::ifstream in(path, std::ios::binary);
    return std::string((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
}

std::vector<std::string> folder_entries(const fs::path& folder) {
    std::vector<std::string> names;
    for (const auto& entry : fs::directory_iterator(folder))
        names.push_back(entry.path().filename().string());
    std::sort(names.begin(), names.end());
    return names;
}

/// A unit cube scaled by awkward factors: closed, 8 distinct positions, 12 outward triangles.
Mesh cube_mesh() {
    Mesh m;
    const float sx = 0.1f, sy = 1.0f / 3.0f, sz = 123456.789f;
    for (int k = 0; k < 2; ++k)
        for (int j = 0; j < 2; ++j)
            for (int i = 0; i < 2; ++i) {
                m.positions.push_back(i * sx - 0.05f);
                m.positions.push_back(j * sy + 1e-3f);
                m.positions.push_back(k * sz - 7.25f);
            }
    auto v = [](int i, int j, int k) { return static_cast<std::uint32_t>(i + 2 * j + 4 * k); };
    auto quad = [&](std::uint32_t a, std::uint32_t b, std::uint32_t c, std::uint32_t d) {
        m.triangles.insert(m.triangles.end(), {a, b, c, a, c, d});
    };
    quad(v(0, 0, 0), v(0, 1, 0), v(1, 1, 0), v(1, 0, 0)); // z = 0, facing -z
    quad(v(0, 0, 1), v(1, 0, 1), v(1, 1, 1), v(0, 1, 1)); // z = 1
    quad(v(0, 0, 0), v(1, 0, 0), v(1, 0, 1), v(0, 0, 1)); // y = 0
    quad(v(0, 1, 0), v(0, 1, 1), v(1, 1, 1), v(1, 1, 0)); // y = 1
    quad(v(0, 0, 0), v(0, 0, 1), v(0, 1, 1), v(0, 1, 0)); // x = 0
    quad(v(1, 0, 0), v(1, 1, 0), v(1, 1, 1), v(1, 0, 1)); // x = 1
    return m;
}

/// Many vertices whose floats span the exponent range, including subnormals and signed zero.
Mesh random_mesh(bool with_normals) {
    Mesh m;
    std::mt19937 rng(1234);
    std::uniform_int_distribution<std::uint32_t> bits;
    const std::size_t nv = 3000;
    for (std::size_t i = 0; i < 3 * nv; ++i) {
        float f;
        do {
            const std::uint32_t b = bits(rng);
            std::memcpy(&f, &b, 4);
        } while (!std::isfinite(f));
        m.positions.push_back(f);
    }
    const float specials[] = {0.0f,   -0.0f, FLT_MIN,     -FLT_MAX,   FLT_MAX,
                              1e-45f, 0.1f,  1.0f / 3.0f, 16777217.0f};
    for (std::size_t i = 0; i < sizeof specials / sizeof specials[0]; ++i) m.positions[i] = specials[i];
    std::uniform_int_distribution<std::uint32_t> vertex(0, nv - 1);
    for (std::size_t t = 0; t < 5000; ++t) {
        for (int c = 0; c < 3; ++c) m.triangles.push_back(vertex(rng));
    }
    if (with_normals) {
        std::uniform_real_distribution<float> unit(-1.0f, 1.0f);
        for (std::size_t i = 0; i < 3 * nv; ++i) m.normals.push_back(unit(rng));
    }
    return m;
}

void expect_bit_equal(const warpcubes::MeshArray<float>& a, const warpcubes::MeshArray<float>& b) {
    ASSERT_EQ(a.size(), b.size());
    for (std::size_t i = 0; i < a.size(); ++i) {
        ASSERT_EQ(std::memcmp(&a[i], &b[i], sizeof(float)), 0)
            << "value " << i << ": " << a[i] << " vs " << b[i];
    }
}

class MeshIo : public ::testing::Test {
protected:
    TempDir dir;
};

TEST_F(MeshIo, PlyBinaryRoundTripIsBitExact) {
    for (bool normals : {false, true}) {
        const Mesh mesh = random_mesh(normals);
        const std::string path = dir.file(normals ? "n.ply" : "p.ply");
        warpcubes::write_mesh(path, mesh);
        const Mesh back = warpcubes::read_mesh(path);
        expect_bit_equal(back.positions, mesh.positions);
        EXPECT_EQ(back.triangles, mesh.triangles);
        expect_bit_equal(back.normals, mesh.normals);
        EXPECT_TRUE(back.vertex_grid_edge.empty());
    }
}

TEST_F(MeshIo, PlyAsciiRoundTripIsBitExact) {
    const Mesh mesh = random_mesh(true);
    const std::string path = dir.file("ascii.ply");
    MeshWriteOptions options;
    options.ascii = true;
    warpcubes::write_mesh(path, mesh, options);
    EXPECT_EQ(read_file(path).rfind("ply\nformat ascii 1.0\n", 0), 0u);
    const Mesh back = warpcubes::read_mesh(path);
    expect_bit_equal(back.positions, mesh.positions);
    expect_bit_equal(back.normals, mesh.normals);
    EXPECT_EQ(back.triangles, mesh.triangles);
}

TEST_F(MeshIo, ObjRoundTripIsBitExact) {
    for (bool normals : {false, true}) {
        const Mesh mesh = random_mesh(normals);
        const std::string path = dir.file(normals ? "n.obj" : "p.obj");
        warpcubes::write_mesh(path, mesh);
        const std::string text = read_file(path);
        EXPECT_EQ(text.find("//") != std::string::npos, normals);
        const Mesh back = warpcubes::read_mesh(path);
        expect_bit_equal(back.positions, mesh.positions);
        EXPECT_EQ(back.triangles, mesh.triangles);
        if (normals) {
            // Vertices no face uses have no normal in OBJ; compare the used ones.
            ASSERT_EQ(back.normals.size(), mesh.normals.size());
            for (std::uint32_t v : mesh.triangles) {
                for (int c = 0; c < 3; ++c) ASSERT_EQ(back.normals[3 * v + c], mesh.normals[3 * v + c]);
            }
        } else {
            EXPECT_TRUE(back.normals.empty());
        }
    }
}

TEST_F(MeshIo, OffRoundTripIsBitExact) {
    const Mesh mesh = random_mesh(true);
    const std::string path = dir.file("mesh.off");
    warpcubes::write_mesh(path, mesh);
    const Mesh back = warpcubes::read_mesh(path);
    expect_bit_equal(back.positions, mesh.positions);
    EXPECT_EQ(back.triangles, mesh.triangles);
    EXPECT_TRUE(back.normals.empty());
}

TEST_F(MeshIo, StlRoundTripWeldsClosedMesh) {
    const Mesh mesh = cube_mesh();
    const std::string path = dir.file("cube.stl");
    warpcubes::write_mesh(path, mesh);
    const std::string bytes = read_file(path);
    ASSERT_EQ(bytes.size(), 84u + 50u * 12u);
    EXPECT_NE(bytes.rfind("solid", 0), 0u);
    std::uint32_t count;
    std::memcpy(&count, bytes.data() + 80, 4);
    EXPECT_EQ(count, 12u);
    // The first facet (z = 0, wound to face -z) has normal (0, 0, -1).
    float normal[3];
    std::memcpy(normal, bytes.data() + 84, 12);
    EXPECT_FLOAT_EQ(normal[0], 0.0f);
    EXPECT_FLOAT_EQ(normal[1], 0.0f);
    EXPECT_FLOAT_EQ(normal[2], -1.0f);

    const Mesh back = warpcubes::read_mesh(path);
    EXPECT_EQ(back.vertex_count(), mesh.vertex_count());
    ASSERT_EQ(back.triangle_count(), mesh.triangle_count());
    for (std::size_t c = 0; c < mesh.triangles.size(); ++c) {
        for (int k = 0; k < 3; ++k) {
            EXPECT_EQ(back.positions[3 * back.triangles[c] + k], mesh.positions[3 * mesh.triangles[c] + k]);
        }
    }
}

TEST_F(MeshIo, PlyBinaryHeaderAndLayout) {
    Mesh mesh = cube_mesh();
    const std::string path = dir.file("cube.ply");
    warpcubes::write_mesh(path, mesh);
    const std::string header = "ply\nformat binary_little_endian 1.0\ncomment generated by warpcubes\n"
                               "element vertex 8\nproperty float x\nproperty float y\nproperty float z\n"
                               "element face 12\nproperty list uchar int vertex_indices\nend_header\n";
    const std::string bytes = read_file(path);
    ASSERT_EQ(bytes.substr(0, header.size()), header);
    EXPECT_EQ(bytes.size(), header.size() + 8 * 12 + 12 * 13);

    mesh.normals.assign(mesh.positions.size(), 0.5f);
    warpcubes::write_mesh(path, mesh);
    EXPECT_NE(read_file(path).find("property float x\nproperty float y\nproperty float z\nproperty float nx\n"
                                   "property float ny\nproperty float nz\nelement face 12\n"),
              std::string::npos);
    MeshWriteOptions no_normals;
    no_normals.normals = false;
    warpcubes::write_mesh(path, mesh, no_normals);
    EXPECT_EQ(read_file(path).find("nx"), std::string::npos);
    EXPECT_TRUE(warpcubes::read_mesh(path).normals.empty());
}

TEST_F(MeshIo, EmptyMeshRoundTrips) {
    for (const char* name : {"empty.ply", "empty.obj", "empty.stl", "empty.off"}) {
        const std::string path = dir.file(name);
        warpcubes::write_mesh(path, Mesh{});
        const Mesh back = warpcubes::read_mesh(path);
        EXPECT_EQ(back.vertex_count(), 0u) << name;
        EXPECT_EQ(back.triangle_count(), 0u) << name;
    }
}

TEST_F(MeshIo, ExtensionsAreCaseInsensitive) {
    const Mesh mesh = cube_mesh();
    for (const char* name : {"UPPER.PLY", "Mixed.Obj", "x.STL", "y.OfF"}) {
        const std::string path = dir.file(name);
        warpcubes::write_mesh(path, mesh);
        EXPECT_EQ(warpcubes::read_mesh(path).triangle_count(), 12u) << name;
    }
}

TEST_F(MeshIo, UnknownExtensionIsInputError) {
    const std::string path = dir.file("mesh.vtk");
    EXPECT_INPUT_ERROR(path, warpcubes::write_mesh(path, cube_mesh()), "unknown mesh format");
    EXPECT_FALSE(fs::exists(path));
    write_file(path, "whatever");
    EXPECT_INPUT_ERROR(path, warpcubes::read_mesh(path), "unknown mesh format");
    const std::string none = dir.file("mesh");
    EXPECT_INPUT_ERROR(none, warpcubes::write_mesh(none, cube_mesh()), "unknown mesh format");
}

TEST_F(MeshIo, InconsistentMeshIsRejectedBeforeWriting) {
    Mesh mesh = cube_mesh();
    mesh.triangles.push_back(8);
    mesh.triangles.push_back(0);
    mesh.triangles.push_back(1);
    const std::string path = dir.file("bad.ply");
    EXPECT_INPUT_ERROR(path, warpcubes::write_mesh(path, mesh), "out of range");
    mesh = cube_mesh();
    mesh.normals.assign(9, 0.0f);
    EXPECT_INPUT_ERROR(path, warpcubes::write_mesh(path, mesh), "normals");
    EXPECT_TRUE(folder_entries(dir.path()).empty());
}

TEST_F(MeshIo, AtomicWriteReplacesAndLeavesNoTemporaryFiles) {
    const std::string path = dir.file("mesh.ply");
    write_file(path, "old contents");
    for (const char* name : {"mesh.ply", "mesh.obj", "mesh.stl", "mesh.off"}) {
        warpcubes::write_mesh(dir.file(name), cube_mesh());
    }
    EXPECT_EQ(folder_entries(dir.path()),
              (std::vector<std::string>{"mesh.obj", "mesh.off", "mesh.ply", "mesh.stl"}));
    EXPECT_EQ(warpcubes::read_mesh(path).vertex_count(), 8u);
    // Ordinary permissions (subject to the umask), not mkstemp's 0600.
    struct stat st {};
    ASSERT_EQ(::stat(path.c_str(), &st), 0);
    const mode_t mask = ::umask(0);
    ::umask(mask);
    EXPECT_EQ(st.st_mode & 0777, 0666 & ~mask);
}

TEST_F(MeshIo, AtomicWriteFailsCleanlyInMissingFolder) {
    const std::string path = dir.file("no/such/folder/mesh.ply");
    try {
        warpcubes::write_mesh(path, cube_mesh());
        ADD_FAILURE() << "expected RuntimeError";
    } catch (const RuntimeError& e) {
        EXPECT_EQ(std::string(e.what()), path + ": cannot write: No such file or directory");
    }
    EXPECT_FALSE(fs::exists(path));
    EXPECT_TRUE(folder_entries(dir.path()).empty());

    // A parent that is a regular file.
    write_file(dir.file("plain"), "x");
    const std::string under_file = dir.file("plain/mesh.stl");
    EXPECT_THROW(warpcubes::write_mesh(under_file, cube_mesh()), RuntimeError);
    EXPECT_EQ(folder_entries(dir.path()), (std::vector<std::string>{"plain"}));
}

TEST_F(MeshIo, AtomicWriteFailsCleanlyWhenTargetIsADirectory) {
    fs::create_directories(dir.file("taken.obj"));
    EXPECT_THROW(warpcubes::write_mesh(dir.file("taken.obj"), cube_mesh()), RuntimeError);
    EXPECT_EQ(folder_entries(dir.path()), (std::vector<std::string>{"taken.obj"}));
    EXPECT_TRUE(fs::is_directory(dir.file("taken.obj")));
}

TEST_F(MeshIo, AtomicWriteFailsCleanlyInUnwritableFolder) {
    const fs::path locked = dir.path() / "locked";
    fs::create_directories(locked);
    fs::permissions(locked, fs::perms::owner_read | fs::perms::owner_exec);
    const std::string probe = (locked / "probe").string();
    if (std::ofstream(probe).good()) {
        // Permissions are not enforced for this user (root): use a folder nobody can create files in.
        fs::remove(probe);
        fs::permissions(locked, fs::perms::owner_all);
        if (!fs::is_directory("/proc")) GTEST_SKIP() << "no unwritable folder available";
        const std::string proc_path = "/proc/warpcubes_mesh_io_test.ply";
        try {
            warpcubes::write_mesh(proc_path, cube_mesh());
            ADD_FAILURE() << "expected RuntimeError";
        } catch (const RuntimeError& e) {
            EXPECT_EQ(std::string(e.what()).rfind(proc_path + ": cannot write: ", 0), 0u) << e.what();
        }
        EXPECT_FALSE(fs::exists(proc_path));
        return;
    }
    const std::string path = (locked / "mesh.ply").string();
    try {
        warpcubes::write_mesh(path, cube_mesh());
        ADD_FAILURE() << "expected RuntimeError";
    } catch (const RuntimeError& e) {
        EXPECT_EQ(std::string(e.what()), path + ": cannot write: Permission denied");
    }
    fs::permissions(locked, fs::perms::owner_all);
    EXPECT_TRUE(folder_entries(locked).empty());
}

// ---------------------------------------------------------------------------------------------
// Files in the forms other tools write

template <class T> void put_be(std::string& out, T v) {
    unsigned char b[sizeof(T)];
    std::memcpy(b, &v, sizeof(T));
    for (std::size_t i = sizeof(T); i > 0; --i) out += static_cast<char>(b[i - 1]);
}

TEST_F(MeshIo, ReadsBigEndianPlyWithDoublesExtraPropertiesAndPolygons) {
    std::string ply = "ply\r\nformat binary_big_endian 1.0\r\ncomment made by hand\r\nobj_info test\r\n"
                      "element vertex 5\r\nproperty double x\r\nproperty uchar red\r\nproperty double y\r\n"
                      "property double z\r\nproperty list uchar int tags\r\nproperty float confidence\r\n"
                      "element face 2\r\nproperty int flags\r\nproperty list uint uint vertex_index\r\n"
                      "element edge 1\r\nproperty int vertex1\r\nproperty int vertex2\r\nend_header\r\n";
    const double xyz[5][3] = {{0, 0, 0}, {1.5, 0, 0}, {1.5, 2.25, 0}, {0, 2.25, 0}, {0.75, 1, -3.125}};
    for (int v = 0; v < 5; ++v) {
        put_be(ply, xyz[v][0]);
        put_be(ply, std::uint8_t(200));
        put_be(ply, xyz[v][1]);
        put_be(ply, xyz[v][2]);
        put_be(ply, std::uint8_t(v % 3));
        for (int t = 0; t < v % 3; ++t) put_be(ply, std::int32_t(-t));
        put_be(ply, 0.5f);
    }
    put_be(ply, std::int32_t(7)); // quad
    put_be(ply, std::uint32_t(4));
    for (std::uint32_t i : {0u, 1u, 2u, 3u}) put_be(ply, i);
    put_be(ply, std::int32_t(9)); // triangle
    put_be(ply, std::uint32_t(3));
    for (std::uint32_t i : {0u, 1u, 4u}) put_be(ply, i);
    put_be(ply, std::int32_t(0));
    put_be(ply, std::int32_t(1));
    const std::string path = dir.file("be.ply");
    write_file(path, ply);
    const Mesh m = warpcubes::read_mesh(path);
    ASSERT_EQ(m.vertex_count(), 5u);
    for (int v = 0; v < 5; ++v)
        for (int c = 0; c < 3; ++c) EXPECT_EQ(m.positions[3 * v + c], static_cast<float>(xyz[v][c]));
    EXPECT_EQ(m.triangles, (warpcubes::MeshArray<std::uint32_t>{0, 1, 2, 0, 2, 3, 0, 1, 4}));
    EXPECT_TRUE(m.normals.empty());
}

TEST_F(MeshIo, ReadsBigEndianPlyInCommonLayout) {
    // All-scalar vertices and index-only faces take the reader's fast path.
    const std::string head = "ply\nformat binary_big_endian 1.0\nelement vertex 4\nproperty double x\n"
                             "property double y\nproperty double z\nproperty float nx\nproperty float ny\n"
                             "property float nz\nelement face 2\nproperty list uchar int vertex_indices\n"
                             "end_header\n";
    std::string ply = head;
    const double xyz[4][3] = {{0, 0, 0}, {0.1, 0, 0}, {0.1, 0.2, 0}, {0, 0.2, 1e30}};
    for (const auto& v : xyz) {
        for (double c : v) put_be(ply, c);
        for (float n : {0.0f, -1.0f, 0.5f}) put_be(ply, n);
    }
    put_be(ply, std::uint8_t(4));
    for (std::int32_t i : {0, 1, 2, 3}) put_be(ply, i);
    put_be(ply, std::uint8_t(3));
    for (std::int32_t i : {3, 2, 1}) put_be(ply, i);
    const std::string path = dir.file("be_fast.ply");
    write_file(path, ply);
    const Mesh m = warpcubes::read_mesh(path);
    ASSERT_EQ(m.vertex_count(), 4u);
    for (int v = 0; v < 4; ++v)
        for (int c = 0; c < 3; ++c) EXPECT_EQ(m.positions[3 * v + c], static_cast<float>(xyz[v][c]));
    EXPECT_EQ(m.normals[3], 0.0f);
    EXPECT_EQ(m.normals[4], -1.0f);
    EXPECT_EQ(m.normals[5], 0.5f);
    EXPECT_EQ(m.triangles, (warpcubes::MeshArray<std::uint32_t>{0, 1, 2, 0, 2, 3, 3, 2, 1}));

    std::string negative = ply.substr(0, ply.size() - 12);
    for (std::int32_t i : {3, -2, 1}) put_be(negative, i);
    write_file(path, negative);
    EXPECT_INPUT_ERROR(path, warpcubes::read_mesh(path), "out of range");
    write_file(path, ply.substr(0, ply.size() - 1));
    EXPECT_INPUT_ERROR(path, warpcubes::read_mesh(path), "truncated ply data");
}

TEST_F(MeshIo, ReadsAsciiPly) {
    const std::string path = dir.file("ascii_in.ply");
    write_file(
        path,
        "ply\nformat ascii 1.0\ncomment hi\nelement vertex 4\nproperty float32 x\nproperty float32 y\n"
        "property float32 z\nproperty uchar alpha\nelement face 3\nproperty list uchar int vertex_indices\n"
        "end_header\n0 0 0 255\n1 0 0 255\n+1 1e0 0 255\n0 1 -0.5 255\n4 0 1 2 3\n3 0 1 3\n2 0 1\n");
    const Mesh m = warpcubes::read_mesh(path);
    EXPECT_EQ(m.vertex_count(), 4u);
    EXPECT_EQ(m.positions[11], -0.5f);
    EXPECT_EQ(m.triangles, (warpcubes::MeshArray<std::uint32_t>{0, 1, 2, 0, 2, 3, 0, 1, 3}));
}

TEST_F(MeshIo, ReadsObjVariants) {
    const std::string path = dir.file("variants.obj");
    write_file(path,
               "# comment\nmtllib x.mtl\no thing\nv 0 0 0\nv 1 0 0 1.0\nv 1 1 0\nv 0 1 0\nvt 0 0\nvn 0 0 1\n"
               "g group\nusemtl m\ns off\nf 1 2 3\nf 1/1 3/1 4/1\nf 1/1/1 2/1/1 3/1/1\nf 1//1 3//1 4//1\n"
               "f -4 -3 -2 -1\r\nl 1 2\n");
    const Mesh m = warpcubes::read_mesh(path);
    EXPECT_EQ(m.vertex_count(), 4u);
    EXPECT_EQ(m.triangles,
              (warpcubes::MeshArray<std::uint32_t>{0, 1, 2, 0, 2, 3, 0, 1, 2, 0, 2, 3, 0, 1, 2, 0, 2, 3}));
    EXPECT_TRUE(m.normals.empty()); // some corners have no normal

    const std::string with_normals = dir.file("normals.obj");
    write_file(with_normals, "v 0 0 0\nv 1 0 0\nv 0 1 0\nvn 0 0 1\nvn 0 0 -1\nf 1//1 2//1 3//1\n");
    const Mesh n = warpcubes::read_mesh(with_normals);
    EXPECT_EQ(n.normals, (warpcubes::MeshArray<float>{0, 0, 1, 0, 0, 1, 0, 0, 1}));

    const std::string conflicting = dir.file("conflict.obj");
    write_file(conflicting,
               "v 0 0 0\nv 1 0 0\nv 0 1 0\nvn 0 0 1\nvn 0 0 -1\nf 1//1 2//1 3//1\nf 1//2 3//2 2//2\n");
    EXPECT_TRUE(warpcubes::read_mesh(conflicting).normals.empty());
}

TEST_F(MeshIo, ReadsAsciiStlAndWelds) {
    const std::string path = dir.file("ascii.stl");
    write_file(path, "solid my part\n"
                     "  facet normal 0 0 1\n    outer loop\n      vertex 0 0 0\n      vertex 1 0 0\n"
                     "      vertex 1 1 0\n    endloop\n  endfacet\n"
                     "  facet normal 0 0 1.0e+00\n    outer loop\n      vertex 0 0 0\n      vertex 1 1 0\n"
                     "      vertex 0 1 -0\n    endloop\n  endfacet\n"
                     "endsolid my part\n");
    const Mesh m = warpcubes::read_mesh(path);
    EXPECT_EQ(m.vertex_count(), 4u);
    EXPECT_EQ(m.triangles, (warpcubes::MeshArray<std::uint32_t>{0, 1, 2, 0, 2, 3}));
}

TEST_F(MeshIo, BinaryStlStartingWithSolidIsBinary) {
    const std::string path = dir.file("solid_binary.stl");
    std::string stl = "solid but actually binary";
    stl.resize(80, ' ');
    const std::uint32_t count = 1;
    stl.append(reinterpret_cast<const char*>(&count), 4);
    const float tri[12] = {0, 0, 1, 0, 0, 0, 2, 0, 0, 0, 3, 0};
    stl.append(reinterpret_cast<const char*>(tri), sizeof tri);
    stl.append(2, '\0');
    write_file(path, stl);
    const Mesh m = warpcubes::read_mesh(path);
    EXPECT_EQ(m.vertex_count(), 3u);
    EXPECT_EQ(m.positions[6], 0.0f);
    EXPECT_EQ(m.positions[7], 3.0f);
}

TEST_F(MeshIo, ReadsOffVariants) {
    const std::string path = dir.file("variants.off");
    write_file(path,
               "OFF # magic\n# comment line\n\n5 3 0\n0 0 0\n1 0 0\n1 1 0 # trailing\n0 1 0\n0.5 0.5 1\n"
               "4 0 1 2 3\n3 0 1 4 255 0 0\n3 1 2 4\n");
    const Mesh m = warpcubes::read_mesh(path);
    EXPECT_EQ(m.vertex_count(), 5u);
    EXPECT_EQ(m.triangles, (warpcubes::MeshArray<std::uint32_t>{0, 1, 2, 0, 2, 3, 0, 1, 4, 1, 2, 4}));

    const std::string coff = dir.file("colors.off");
    write_file(coff, "COFF 3 1 0\n0 0 0 255 0 0 255\n1 0 0 0 255 0 255\n0 1 0 0 0 255 255\n3 0 1 2\n");
    EXPECT_EQ(warpcubes::read_mesh(coff).triangle_count(), 1u);
}

TEST_F(MeshIo, RejectsMalformedMeshes) {
    struct Case {
        const char* name;
        std::string bytes;
        const char* fragment;
    };
    const std::string ply_head =
        "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
        "property float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n";
    const std::string bin_head = "ply\nformat binary_little_endian 1.0\nelement vertex 3\nproperty float x\n"
                                 "property float y\nproperty float z\nend_header\n";
    const Case cases[] = {
        {"index.ply", ply_head + "0 0 0\n1 0 0\n0 1 0\n3 0 1 3\n", "out of range"},
        {"negative.ply", ply_head + "0 0 0\n1 0 0\n0 1 0\n3 0 -1 2\n", "out of range"},
        {"short_ascii.ply", ply_head + "0 0 0\n1 0 0\n", "truncated"},
        {"word.ply", ply_head + "0 0 0\n1 zero 0\n0 1 0\n3 0 1 2\n", "invalid ply value 'zero'"},
        {"nan.ply", ply_head + "0 0 0\n1 nan 0\n0 1 0\n3 0 1 2\n", "non-finite"},
        {"short_binary.ply", bin_head + std::string(30, '\0'), "truncated ply data"},
        {"huge.ply",
         "ply\nformat binary_little_endian 1.0\nelement vertex 1000000000000\nproperty float x\n"
         "property float y\nproperty float z\nend_header\n" +
             std::string(64, '\0'),
         "truncated ply data"},
        {"no_end.ply", "ply\nformat ascii 1.0\nelement vertex 0\n", "no end_header"},
        {"no_format.ply", "ply\nelement vertex 0\nend_header\n", "no format"},
        {"format.ply", "ply\nformat binary_middle_endian 1.0\nend_header\n", "unknown ply format"},
        {"type.ply", "ply\nformat ascii 1.0\nelement vertex 1\nproperty quad x\nend_header\n",
         "invalid ply header"},
        {"no_xyz.ply", "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nend_header\n1\n",
         "lacks x"},
        {"magic.ply", "solid nope\n", "not a ply file"},
        {"index.obj", "v 0 0 0\nv 1 0 0\nf 1 2 3\n", "out of range"},
        {"zero.obj", "v 0 0 0\nf 0 1 1\n", "invalid face index"},
        {"relative.obj", "v 0 0 0\nf -1 -2 -1\n", "invalid face index"},
        {"vertex.obj", "v 0 zero 0\n", "invalid vertex on line 1"},
        {"normal.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nvn 0 0 1\nf 1//1 2//1 3//5\n",
         "normal index 5 is out of range"},
        {"short.stl", std::string(100, '\x01'), "truncated binary stl"},
        {"tiny.stl", "abc", "not an stl file"},
        {"loop.stl", "solid x\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\n", "unterminated loop"},
        {"token.stl", "solid x\nfacet normal 0 0 1\nouter loop\nvortex 0 0 0\n", "unexpected 'vortex'"},
        {"short.off", "OFF\n3 1 0\n0 0 0\n1 0 0\n", "missing vertices"},
        {"faces.off", "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n", "missing faces"},
        {"index.off", "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 7\n", "out of range"},
        {"magic.off", "HELLO\n", "not an off file"},
        {"binary.off", "OFF BINARY\n", "binary off"},
        {"counts.off", "OFF\n99999999 1 0\n0 0 0\n", "counts exceed"},
    };
    for (const Case& c : cases) {
        SCOPED_TRACE(c.name);
        const std::string path = dir.file(c.name);
        write_file(path, c.bytes);
        EXPECT_INPUT_ERROR(path, warpcubes::read_mesh(path), c.fragment);
    }
    const std::string missing = dir.file("missing.ply");
    EXPECT_INPUT_ERROR(missing, warpcubes::read_mesh(missing), "cannot open: No such file or directory");
    const std::string folder = dir.file("folder.obj");
    fs::create_directories(folder);
    EXPECT_INPUT_ERROR(folder, warpcubes::read_mesh(folder), "is a directory");
}

} // namespace
