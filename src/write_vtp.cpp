// VTK XML PolyData (.vtp) writer with the arrays in one appended raw block.
//
// header_type UInt64: each array in the appended block is its byte count (8 bytes, little-endian)
// followed by its bytes; an array's offset attribute counts from the byte after the '_' marker.
#include <cstdint>
#include <limits>
#include <string>

#include "file_util.hpp"
#include "warpcubes/quality.hpp"
#include "write_mesh_detail.hpp"

namespace warpcubes::detail {
namespace {

struct ArrayLayout {
    std::uint64_t offset = 0;
    std::uint64_t bytes = 0;
};

std::string data_array(const char* type, const char* name, int components, const ArrayLayout& a) {
    std::string s = "        <DataArray type=\"";
    s += type;
    s += "\" Name=\"";
    s += name;
    s += "\"";
    if (components > 1) s += " NumberOfComponents=\"" + std::to_string(components) + "\"";
    s += " format=\"appended\" offset=\"" + std::to_string(a.offset) + "\"/>\n";
    return s;
}

void put_count(AtomicFileWriter& out, std::uint64_t bytes) {
    char b[8];
    put_le(b, bytes);
    out.write(b, sizeof b);
}

/// Writes one float per triangle: its B (`min_angle` false) or its smallest angle in degrees.
void write_triangle_shapes(AtomicFileWriter& out, const Mesh& mesh, bool min_angle) {
    const std::size_t nt = mesh.triangle_count();
    const float* pos = mesh.positions.data();
    const std::uint32_t* tri = mesh.triangles.data();
    constexpr std::size_t batch = 8192;
    for (std::size_t t0 = 0; t0 < nt; t0 += batch) {
        const std::size_t t1 = std::min(nt, t0 + batch);
        char* p = out.reserve(4 * batch);
        for (std::size_t t = t0; t < t1; ++t) {
            const TriangleShape s =
                triangle_shape(pos + 3 * std::size_t{tri[3 * t]}, pos + 3 * std::size_t{tri[3 * t + 1]},
                               pos + 3 * std::size_t{tri[3 * t + 2]});
            p = put_le(p, static_cast<float>(min_angle ? s.min_angle_deg : s.B));
        }
        out.advance(p);
    }
}

/// Writes the triangles' vertex indices, or (`offsets`) the end of each triangle's list: 3, 6, 9, ...
template <class T> void write_indices(AtomicFileWriter& out, const Mesh& mesh, bool offsets) {
    const std::size_t n = offsets ? mesh.triangle_count() : mesh.triangles.size();
    constexpr std::size_t batch = 8192;
    for (std::size_t i0 = 0; i0 < n; i0 += batch) {
        const std::size_t i1 = std::min(n, i0 + batch);
        char* p = out.reserve(sizeof(T) * batch);
        for (std::size_t i = i0; i < i1; ++i)
            p = put_le(p, static_cast<T>(offsets ? 3 * (std::uint64_t{i} + 1) : mesh.triangles[i]));
        out.advance(p);
    }
}

} // namespace

void write_vtp(AtomicFileWriter& out, const Mesh& mesh, bool normals, bool quality, AnatomicalSpace space) {
    const std::uint64_t nv = mesh.vertex_count();
    const std::uint64_t nt = mesh.triangle_count();
    constexpr std::uint64_t int32_max = std::numeric_limits<std::int32_t>::max();
    const bool wide_connectivity = nv > int32_max;
    const bool wide_offsets = 3 * nt > int32_max;

    ArrayLayout points, nrm, b, angle, connectivity, offsets;
    std::uint64_t offset = 0;
    auto place = [&](ArrayLayout& a, std::uint64_t bytes) {
        a.offset = offset;
        a.bytes = bytes;
        offset += 8 + bytes;
    };
    place(points, 12 * nv);
    if (normals) place(nrm, 12 * nv);
    if (quality) {
        place(b, 4 * nt);
        place(angle, 4 * nt);
    }
    place(connectivity, (wide_connectivity ? 8 : 4) * 3 * nt);
    place(offsets, (wide_offsets ? 8 : 4) * nt);

    std::string x = "<?xml version=\"1.0\"?>\n";
    x += "<VTKFile type=\"PolyData\" version=\"1.0\" byte_order=\"LittleEndian\" header_type=\"UInt64\">\n";
    x += "  <PolyData>\n";
    if (space != AnatomicalSpace::none) {
        // A VTK string array in ascii: each character's code, the string ended by a 0.
        x += "    <FieldData>\n      <Array type=\"String\" Name=\"SPACE\" NumberOfTuples=\"1\" "
             "format=\"ascii\">\n       ";
        for (const char* c = space_name(space); *c; ++c) {
            x += ' ';
            x += std::to_string(int(*c));
        }
        x += " 0\n      </Array>\n    </FieldData>\n";
    }
    x += "    <Piece NumberOfPoints=\"" + std::to_string(nv) +
         "\" NumberOfVerts=\"0\" NumberOfLines=\"0\" NumberOfStrips=\"0\" NumberOfPolys=\"" +
         std::to_string(nt) + "\">\n";
    if (normals) {
        x += "      <PointData Normals=\"Normals\">\n";
        x += data_array("Float32", "Normals", 3, nrm);
        x += "      </PointData>\n";
    }
    if (quality) {
        x += "      <CellData Scalars=\"B\">\n";
        x += data_array("Float32", "B", 1, b);
        x += data_array("Float32", "min_angle_deg", 1, angle);
        x += "      </CellData>\n";
    }
    x += "      <Points>\n";
    x += data_array("Float32", "Points", 3, points);
    x += "      </Points>\n";
    x += "      <Polys>\n";
    x += data_array(wide_connectivity ? "Int64" : "Int32", "connectivity", 1, connectivity);
    x += data_array(wide_offsets ? "Int64" : "Int32", "offsets", 1, offsets);
    x += "      </Polys>\n";
    x += "    </Piece>\n";
    x += "  </PolyData>\n";
    x += "  <AppendedData encoding=\"raw\">\n   _";
    out.write(x);

    put_count(out, points.bytes);
    write_floats_le(out, mesh.positions.data(), mesh.positions.size());
    if (normals) {
        put_count(out, nrm.bytes);
        write_floats_le(out, mesh.normals.data(), mesh.normals.size());
    }
    if (quality) {
        put_count(out, b.bytes);
        write_triangle_shapes(out, mesh, false);
        put_count(out, angle.bytes);
        write_triangle_shapes(out, mesh, true);
    }
    put_count(out, connectivity.bytes);
    if (wide_connectivity)
        write_indices<std::int64_t>(out, mesh, false);
    else
        write_indices<std::int32_t>(out, mesh, false);
    put_count(out, offsets.bytes);
    if (wide_offsets)
        write_indices<std::int64_t>(out, mesh, true);
    else
        write_indices<std::int32_t>(out, mesh, true);
    out.write("\n  </AppendedData>\n</VTKFile>\n");
}

} // namespace warpcubes::detail
