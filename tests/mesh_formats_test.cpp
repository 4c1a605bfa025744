// The glTF binary and VTK PolyData writers and readers, and the per-triangle quality attribute:
// round trips through our readers (bit-exact positions and normals, equal triangles, B values that
// agree with an independent computation), the GLB container layout, and malformed files.
#include <gtest/gtest.h>

#include <algorithm>
#include <cfloat>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <fstream>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include "input_error.hpp"
#include "test_files.hpp"
#include "warpcubes/error.hpp"
#include "warpcubes/fields.hpp"
#include "warpcubes/pipeline.hpp"
#include "warpcubes/quality.hpp"
#include "warpcubes/read_mesh.hpp"
#include "warpcubes/write_mesh.hpp"

using namespace warpcubes;
using warpcubes::testing::TempDir;
using warpcubes::testing::write_file;

namespace {

/// A warped torus in world coordinates with gradient normals (the kind of mesh the CLI writes).
Mesh torus_mesh(bool warp) {
    PipelineOptions options;
    options.extract.iso = field_iso("torus");
    options.extract.compute_normals = true;
    options.warp = warp;
    options.measure = false;
    return mesh_isosurface(make_field("torus", 20), options).mesh;
}

/// Random finite floats over the whole exponent range, and random triangles.
Mesh random_mesh() {
    Mesh m;
    std::mt19937 rng(99);
    std::uniform_int_distribution<std::uint32_t> bits;
    std::uniform_real_distribution<float> unit(-1.0f, 1.0f);
    const std::size_t nv = 2000;
    for (std::size_t i = 0; i < 3 * nv; ++i) {
        float f;
        do {
            const std::uint32_t b = bits(rng);
            std::memcpy(&f, &b, 4);
        } while (!std::isfinite(f));
        m.positions.push_back(f);
        m.normals.push_back(unit(rng));
    }
    const float specials[] = {0.0f, -0.0f, FLT_MIN, -FLT_MAX, FLT_MAX, 1e-45f, 0.1f};
    std::copy(std::begin(specials), std::end(specials), m.positions.begin());
    std::uniform_int_distribution<std::uint32_t> vertex(0, nv - 1);
    for (std::size_t t = 0; t < 3000; ++t)
        for (int c = 0; c < 3; ++c) m.triangles.push_back(vertex(rng));
    return m;
}

void expect_bit_equal(const MeshArray<float>& a, const MeshArray<float>& b, const char* what) {
    ASSERT_EQ(a.size(), b.size()) << what;
    for (std::size_t i = 0; i < a.size(); ++i)
        ASSERT_EQ(std::memcmp(&a[i], &b[i], 4), 0) << what << " " << i << ": " << a[i] << " vs " << b[i];
}

/// B and the smallest angle from the three edge lengths alone (Kahan's stable Heron formula for
/// the area, the smallest angle from its sine), independently of warpcubes' own code.
struct Reference {
    double B, min_angle_deg;
};
Reference reference_shape(const Mesh& m, std::size_t t) {
    double len[3];
    for (int i = 0; i < 3; ++i) {
        const float* p = &m.positions[3 * std::size_t{m.triangles[3 * t + i]}];
        const float* q = &m.positions[3 * std::size_t{m.triangles[3 * t + (i + 1) % 3]}];
        double s = 0;
        for (int k = 0; k < 3; ++k) s += (double(q[k]) - p[k]) * (double(q[k]) - p[k]);
        len[i] = std::sqrt(s);
    }
    std::sort(len, len + 3);
    const double c = len[0], b = len[1], a = len[2]; // a >= b >= c
    const double area = 0.25 * std::sqrt((a + (b + c)) * (c - (a - b)) * (c + (a - b)) * (a + (b - c)));
    const double R = a * b * c / (4 * area);
    return {R / c, std::asin(std::min(1.0, 2 * area / (a * b))) * 180.0 / M_PI};
}

std::uint32_t u32_at(const std::string& bytes, std::size_t at) {
    std::uint32_t v = 0;
    for (int i = 3; i >= 0; --i) v = (v << 8) | static_cast<unsigned char>(bytes.at(at + i));
    return v;
}

class MeshFormats : public ::testing::Test {
protected:
    TempDir dir;
};

} // namespace

TEST_F(MeshFormats, EveryWriterRoundTripsThroughOurReader) {
    const Mesh mesh = torus_mesh(true);
    ASSERT_FALSE(mesh.normals.empty());
    for (const char* name : {"m.ply", "m.obj", "m.off", "m.stl", "m.glb", "m.vtp"}) {
        SCOPED_TRACE(name);
        const std::string path = dir.file(name);
        write_mesh(path, mesh);
        const Mesh back = read_mesh(path);
        if (std::string(name) == "m.stl") {
            // STL is a triangle soup welded on reading: compare corner positions.
            ASSERT_EQ(back.triangle_count(), mesh.triangle_count());
            for (std::size_t i = 0; i < mesh.triangles.size(); ++i)
                for (int k = 0; k < 3; ++k)
                    ASSERT_EQ(back.positions[3 * back.triangles[i] + k],
                              mesh.positions[3 * mesh.triangles[i] + k]);
            continue;
        }
        expect_bit_equal(back.positions, mesh.positions, "positions");
        EXPECT_EQ(back.triangles, mesh.triangles);
        if (std::string(name) != "m.off") expect_bit_equal(back.normals, mesh.normals, "normals");
    }
}

TEST_F(MeshFormats, GlbAndVtpAreBitExactOverTheWholeFloatRange) {
    const Mesh mesh = random_mesh();
    for (const char* name : {"r.glb", "r.vtp"}) {
        SCOPED_TRACE(name);
        write_mesh(dir.file(name), mesh);
        const Mesh back = read_mesh(dir.file(name));
        expect_bit_equal(back.positions, mesh.positions, "positions");
        expect_bit_equal(back.normals, mesh.normals, "normals");
        EXPECT_EQ(back.triangles, mesh.triangles);
        MeshWriteOptions no_normals;
        no_normals.normals = false;
        write_mesh(dir.file(name), mesh, no_normals);
        EXPECT_TRUE(read_mesh(dir.file(name)).normals.empty());
    }
}

TEST_F(MeshFormats, EmptyMeshRoundTrips) {
    for (const char* name : {"e.glb", "e.vtp"}) {
        write_mesh(dir.file(name), Mesh{});
        const Mesh back = read_mesh(dir.file(name));
        EXPECT_TRUE(back.positions.empty()) << name;
        EXPECT_TRUE(back.triangles.empty()) << name;
    }
}

TEST_F(MeshFormats, GlbContainerFollowsTheSpec) {
    const Mesh mesh = torus_mesh(false);
    write_mesh(dir.file("t.glb"), mesh);
    const std::string bytes = warpcubes::testing::read_file(dir.file("t.glb"));
    ASSERT_GE(bytes.size(), 28u);
    EXPECT_EQ(bytes.substr(0, 4), "glTF");
    EXPECT_EQ(u32_at(bytes, 4), 2u);
    EXPECT_EQ(u32_at(bytes, 8), bytes.size());
    const std::uint32_t json_length = u32_at(bytes, 12);
    EXPECT_EQ(bytes.substr(16, 4), "JSON");
    EXPECT_EQ(json_length % 4, 0u);
    const std::string json = bytes.substr(20, json_length);
    EXPECT_EQ(json.front(), '{');
    EXPECT_EQ(json.find_last_not_of(' '), json.rfind('}')); // padded with spaces only
    const std::size_t bin = 20 + json_length;
    const std::uint32_t bin_length = u32_at(bytes, bin);
    EXPECT_EQ(bytes.substr(bin + 4, 4), std::string("BIN\0", 4));
    EXPECT_EQ(bin_length % 4, 0u);
    EXPECT_EQ(bin + 8 + bin_length, bytes.size());
    // Positions, normals and indices, nothing else.
    EXPECT_EQ(bin_length, 12 * mesh.vertex_count() * 2 + 4 * mesh.triangles.size());
    EXPECT_NE(json.find("\"componentType\":5125"), std::string::npos);
    EXPECT_NE(json.find("\"NORMAL\":1"), std::string::npos);
    // The accessor bounds are the exact float extremes.
    float lo = mesh.positions[0], hi = mesh.positions[0];
    for (std::size_t v = 0; v < mesh.vertex_count(); ++v) {
        lo = std::min(lo, mesh.positions[3 * v]);
        hi = std::max(hi, mesh.positions[3 * v]);
    }
    const std::size_t min_at = json.find("\"min\":[");
    const std::size_t max_at = json.find("\"max\":[");
    ASSERT_NE(min_at, std::string::npos);
    ASSERT_NE(max_at, std::string::npos);
    EXPECT_EQ(std::stod(json.substr(min_at + 7)), static_cast<double>(lo));
    EXPECT_EQ(std::stod(json.substr(max_at + 7)), static_cast<double>(hi));
}

TEST_F(MeshFormats, QualityAttributeMatchesAnIndependentComputation) {
    Mesh mesh = torus_mesh(false); // plain Marching Cubes: slivers included
    // Plus one zero-area triangle (a repeated vertex): B is +inf.
    mesh.triangles.insert(mesh.triangles.end(), {0, 0, 1});
    MeshWriteOptions options;
    options.triangle_quality = true;
    std::size_t checked = 0;
    for (bool ascii : {false, true}) {
        for (const char* name : {"q.ply", "q.vtp"}) {
            if (ascii && std::string(name) == "q.vtp") continue;
            SCOPED_TRACE(std::string(name) + (ascii ? " ascii" : ""));
            options.ascii = ascii;
            write_mesh(dir.file(name), mesh, options);
            MeshAttributes attributes;
            const Mesh back = read_mesh(dir.file(name), attributes);
            expect_bit_equal(back.positions, mesh.positions, "positions");
            expect_bit_equal(back.normals, mesh.normals, "normals");
            ASSERT_EQ(back.triangles, mesh.triangles);
            ASSERT_EQ(attributes.triangle_B.size(), mesh.triangle_count());
            const bool vtp = std::string(name) == "q.vtp";
            ASSERT_EQ(attributes.triangle_min_angle_deg.size(), vtp ? mesh.triangle_count() : 0u);
            for (std::size_t t = 0; t + 1 < mesh.triangle_count(); ++t) {
                const Reference ref = reference_shape(mesh, t);
                if (ref.B > 1e3) continue; // the reference formula itself loses digits on needles
                ASSERT_NEAR(attributes.triangle_B[t], ref.B, 1e-5 * ref.B) << "triangle " << t;
                if (vtp) {
                    ASSERT_NEAR(attributes.triangle_min_angle_deg[t], ref.min_angle_deg, 1e-4) << t;
                }
                ++checked;
            }
            EXPECT_TRUE(std::isinf(attributes.triangle_B.back()));
            if (vtp) {
                EXPECT_EQ(attributes.triangle_min_angle_deg.back(), 0.0f);
            }
        }
    }
    EXPECT_GT(checked, 3 * 1000u);
    // Without the option the files carry no attribute.
    write_mesh(dir.file("plain.ply"), mesh);
    MeshAttributes none;
    read_mesh(dir.file("plain.ply"), none);
    EXPECT_TRUE(none.triangle_B.empty());
}

TEST_F(MeshFormats, TriangleShapeAgreesWithMeasureQuality) {
    for (bool warp : {false, true}) {
        const Mesh mesh = torus_mesh(warp);
        const QualityReport q = measure_quality(mesh, 1);
        double max_b = 0, min_angle = 180;
        std::uint64_t over = 0;
        for (std::size_t t = 0; t < mesh.triangle_count(); ++t) {
            const std::uint32_t* tri = &mesh.triangles[3 * t];
            const TriangleShape s = triangle_shape(&mesh.positions[3 * std::size_t{tri[0]}],
                                                   &mesh.positions[3 * std::size_t{tri[1]}],
                                                   &mesh.positions[3 * std::size_t{tri[2]}]);
            max_b = std::max(max_b, s.B);
            min_angle = std::min(min_angle, s.min_angle_deg);
            over += s.B > 1.5;
        }
        EXPECT_EQ(max_b, q.B_max);
        EXPECT_EQ(min_angle, q.min_angle_deg);
        EXPECT_EQ(over, q.B_over_1_5);
        if (!warp) {
            EXPECT_GT(over, 0u);
        }
    }
    const float a[3] = {0, 0, 0}, b[3] = {1, 0, 0}, c[3] = {0.5f, std::sqrt(3.0f) / 2, 0};
    EXPECT_NEAR(triangle_shape(a, b, c).B, 1 / std::sqrt(3.0), 1e-6);
    EXPECT_NEAR(triangle_shape(a, b, c).min_angle_deg, 60.0, 1e-4);
    EXPECT_TRUE(std::isinf(triangle_shape(a, b, b).B));
}

TEST_F(MeshFormats, PipelineListsTheTrianglesOverTheBound) {
    PipelineOptions options;
    options.extract.iso = field_iso("torus");
    options.warp = false;
    options.list_over_bound = 25;
    const Volume volume = make_field("torus", 20);
    const PipelineResult r = mesh_isosurface(volume, options);
    ASSERT_GT(r.quality.B_over_1_5, 25u);
    ASSERT_EQ(r.over_bound.size(), 25u);
    for (std::size_t i = 0; i < r.over_bound.size(); ++i) {
        const OverBoundTriangle& o = r.over_bound[i];
        if (i > 0) {
            EXPECT_GT(o.triangle, r.over_bound[i - 1].triangle);
        }
        EXPECT_GT(o.B, 1.5);
        // The world-space centroid is the mean of the triangle's (world) corners.
        for (int c = 0; c < 3; ++c) {
            double sum = 0;
            for (int k = 0; k < 3; ++k) sum += r.mesh.positions[3 * r.mesh.triangles[3 * o.triangle + k] + c];
            EXPECT_NEAR(o.centroid[c], sum / 3, 1e-9);
        }
    }
    options.list_over_bound = 1000000;
    EXPECT_EQ(mesh_isosurface(volume, options).over_bound.size(), r.quality.B_over_1_5);
    options.warp = true;
    EXPECT_TRUE(mesh_isosurface(volume, options).over_bound.empty());
}

TEST_F(MeshFormats, QualityAttributeDoesNotChangeTheOtherFormats) {
    const Mesh mesh = torus_mesh(true);
    MeshWriteOptions options;
    for (const char* name : {"a.obj", "a.stl", "a.off", "a.glb"}) {
        write_mesh(dir.file(std::string("plain_") + name), mesh, options);
        options.triangle_quality = true;
        write_mesh(dir.file(std::string("quality_") + name), mesh, options);
        options.triangle_quality = false;
        EXPECT_EQ(warpcubes::testing::read_file(dir.file(std::string("plain_") + name)),
                  warpcubes::testing::read_file(dir.file(std::string("quality_") + name)))
            << name;
    }
}

TEST_F(MeshFormats, MalformedGlbIsInputError) {
    Mesh mesh = torus_mesh(false);
    mesh.normals.clear();
    write_mesh(dir.file("good.glb"), mesh);
    const std::string good = warpcubes::testing::read_file(dir.file("good.glb"));
    const std::uint32_t json_length = u32_at(good, 12);
    const std::string json = good.substr(20, json_length);
    auto with_json = [&](std::string j) {
        while (j.size() % 4) j += ' ';
        std::string b = good.substr(0, 12);
        auto put = [&](std::size_t at, std::uint32_t v) {
            for (int i = 0; i < 4; ++i) b[at + i] = static_cast<char>(v >> (8 * i));
        };
        b += std::string(8, '\0') + j + good.substr(20 + json_length);
        put(12, static_cast<std::uint32_t>(j.size()));
        b.replace(16, 4, "JSON");
        put(8, static_cast<std::uint32_t>(b.size()));
        return b;
    };
    auto replaced = [&](const std::string& from, const std::string& to) {
        std::string j = json;
        const std::size_t at = j.find(from);
        EXPECT_NE(at, std::string::npos) << from;
        return with_json(j.replace(at, from.size(), to));
    };
    const std::string path = dir.file("bad.glb");
    struct Case {
        std::string bytes, fragment;
    };
    std::string bad_magic = good;
    bad_magic[0] = 'x';
    std::string bad_version = good;
    bad_version[4] = 3;
    const std::string big_count = "\"count\":" + std::to_string(mesh.vertex_count());
    const Case cases[] = {
        {good.substr(0, 10), "too short"},
        {bad_magic, "bad magic"},
        {bad_version, "version 3"},
        {good.substr(0, good.size() - 4), "header length"},
        {with_json("{\"asset\":"), "invalid json"},
        {replaced(big_count, "\"count\":" + std::to_string(mesh.vertex_count() * 50)), "past the end"},
        {replaced("\"mode\":4", "\"mode\":1"), "mode 4"},
        {replaced("\"componentType\":5125", "\"componentType\":5126"), "unsigned integer"},
        {replaced("\"byteLength\":", "\"uri\":\"x.bin\",\"byteLength\":"), "external buffers"},
        {replaced("\"POSITION\":0", "\"POSITION\":7"), "out of range"},
        {replaced("{\"buffer\":0,\"byteOffset\":0", "{\"buffer\":0,\"byteOffset\":4000000000"),
         "past the end"},
    };
    for (const Case& c : cases) {
        write_file(path, c.bytes);
        EXPECT_INPUT_ERROR(path, read_mesh(path), c.fragment);
    }
    // An index past the vertex count.
    std::string bad_index = good;
    const std::size_t indices_at = good.size() - 4 * mesh.triangles.size();
    bad_index.replace(indices_at, 4, std::string("\xff\xff\x00\x00", 4));
    write_file(path, bad_index);
    EXPECT_INPUT_ERROR(path, read_mesh(path), "out of range");
}

TEST_F(MeshFormats, MalformedVtpIsInputError) {
    Mesh mesh = torus_mesh(false);
    MeshWriteOptions options;
    options.triangle_quality = true;
    write_mesh(dir.file("good.vtp"), mesh, options);
    const std::string good = warpcubes::testing::read_file(dir.file("good.vtp"));
    auto replaced = [&](const std::string& from, const std::string& to) {
        std::string s = good;
        const std::size_t at = s.find(from);
        EXPECT_NE(at, std::string::npos) << from;
        return s.replace(at, from.size(), to);
    };
    const std::string points = "NumberOfPoints=\"" + std::to_string(mesh.vertex_count()) + "\"";
    struct Case {
        std::string bytes, fragment;
    };
    const Case cases[] = {
        {"", "no VTKFile"},
        {"<?xml version=\"1.0\"?>\n<Other/>", "root element"},
        {replaced("type=\"PolyData\"", "type=\"UnstructuredGrid\""), "not PolyData"},
        {replaced("header_type=\"UInt64\"", "header_type=\"UInt64\" compressor=\"vtkZLibDataCompressor\""),
         "compressed"},
        {replaced(points, "NumberOfPoints=\"999999999\""), "exceed what the file can hold"},
        {replaced(points, "NumberOfPoints=\"" + std::to_string(mesh.vertex_count() + 1) + "\""), "expected"},
        {replaced("encoding=\"raw\"", "encoding=\"base64\""), "not base64"},
        {good.substr(0, good.size() / 2), "truncated"},
        {replaced("Name=\"offsets\"", "Name=\"offsetz\""), "connectivity or offsets"},
        {replaced("type=\"Int32\" Name=\"connectivity\"", "type=\"Float32\" Name=\"connectivity\""),
         "must hold integers"},
        {replaced("NumberOfStrips=\"0\"", "NumberOfStrips=\"1\""), "strips"},
        {replaced("<Piece ", "<Piece"), "malformed"},
    };
    const std::string path = dir.file("bad.vtp");
    for (const Case& c : cases) {
        write_file(path, c.bytes);
        EXPECT_INPUT_ERROR(path, read_mesh(path), c.fragment);
    }
}

TEST_F(MeshFormats, ReadsAsciiVtpWithPolygons) {
    const std::string text = R"(<?xml version="1.0"?>
<VTKFile type="PolyData" version="0.1" byte_order="LittleEndian">
  <PolyData>
    <Piece NumberOfPoints="5" NumberOfVerts="1" NumberOfLines="0" NumberOfStrips="0" NumberOfPolys="2">
      <!-- a comment -->
      <Points>
        <DataArray type="Float64" NumberOfComponents="3" format="ascii">
          0 0 0  1 0 0  1 1 0  0 1 0  0.5 0.5 1
        </DataArray>
      </Points>
      <CellData Scalars="B">
        <DataArray type="Float32" Name="B" format="ascii">9 2 3</DataArray>
      </CellData>
      <Verts>
        <DataArray type="Int32" Name="connectivity" format="ascii">4</DataArray>
        <DataArray type="Int32" Name="offsets" format="ascii">1</DataArray>
      </Verts>
      <Polys>
        <DataArray type="Int64" Name="connectivity" format="ascii">0 1 2 3 0 1 4</DataArray>
        <DataArray type="Int64" Name="offsets" format="ascii">4 7</DataArray>
      </Polys>
    </Piece>
  </PolyData>
</VTKFile>
)";
    write_file(dir.file("a.vtp"), text);
    MeshAttributes attributes;
    const Mesh m = read_mesh(dir.file("a.vtp"), attributes);
    EXPECT_EQ(m.vertex_count(), 5u);
    EXPECT_EQ(m.triangles, (MeshArray<std::uint32_t>{0, 1, 2, 0, 2, 3, 0, 1, 4}));
    // The Verts cell comes first in CellData; the quad's value repeats for both its triangles.
    EXPECT_EQ(attributes.triangle_B, (std::vector<float>{2, 2, 3}));
}
