// VTK XML PolyData (.vtp) reader: one piece's Points, Polys (fan-triangulated), PointData "Normals"
// and CellData "B" / "min_angle_deg", in any of VTK's array encodings (vtk_xml.hpp); every count is
// checked against the bytes actually present before anything is allocated.
#include <cmath>
#include <cstdint>
#include <limits>
#include <string>
#include <string_view>
#include <vector>

#include "read_mesh_detail.hpp"
#include "vtk_xml.hpp"

namespace warpcubes::detail {

Mesh read_vtp(const std::string& path, const FileBytes& file, MeshAttributes& attributes) {
    const char* begin = reinterpret_cast<const char*>(file.data.get());
    const VtkXmlFile vtp(path, begin, begin + file.size, "PolyData", "vtp");
    const XmlTag& piece = vtp.piece();
    const std::uint64_t points = parse_count(vtp, piece, "NumberOfPoints", 0),
                        verts = parse_count(vtp, piece, "NumberOfVerts", 0),
                        lines = parse_count(vtp, piece, "NumberOfLines", 0),
                        strips = parse_count(vtp, piece, "NumberOfStrips", 0),
                        polys = parse_count(vtp, piece, "NumberOfPolys", 0);
    if (strips > 0) vtp.fail("triangle strips are not supported");
    Mesh mesh;
    if (points > std::numeric_limits<std::uint32_t>::max()) vtp.fail("too many points");
    // (Compressed arrays inflate at most max_deflate_ratio times.)
    const std::uint64_t most = std::uint64_t(file.size) * max_deflate_ratio;
    if (points > most || polys > most) vtp.fail("counts exceed what the file can hold");
    if (points > 0) {
        const VtkDataArray* p = vtp.find("Points", "");
        if (p == nullptr) vtp.fail("no Points array");
        if (p->components != 3) vtp.fail("Points do not have 3 components");
        const std::vector<double> xyz = vtp.values<double>(*p, 3 * points);
        mesh.positions.resize(xyz.size());
        for (std::size_t i = 0; i < xyz.size(); ++i) {
            mesh.positions[i] = static_cast<float>(xyz[i]);
            if (!std::isfinite(mesh.positions[i])) throw_input_error(path, "non-finite vertex coordinate");
        }
        if (const VtkDataArray* n = vtp.find("PointData", "Normals"); n != nullptr && n->components == 3) {
            const std::vector<double> nrm = vtp.values<double>(*n, 3 * points);
            mesh.normals.assign(nrm.begin(), nrm.end());
        }
    }
    if (polys > 0) {
        const VtkDataArray* connectivity = vtp.find("Polys", "connectivity");
        const VtkDataArray* offsets = vtp.find("Polys", "offsets");
        if (connectivity == nullptr || offsets == nullptr) vtp.fail("Polys lack connectivity or offsets");
        const std::vector<std::int64_t> ends = vtp.values<std::int64_t>(*offsets, polys);
        const std::uint64_t total = static_cast<std::uint64_t>(std::max<std::int64_t>(0, ends.back()));
        if (total > most) vtp.fail("offsets exceed what the file can hold");
        const std::vector<std::int64_t> ids = vtp.values<std::int64_t>(*connectivity, total);
        const std::size_t first_cell = static_cast<std::size_t>(verts + lines);
        const std::uint64_t cells = verts + lines + polys;
        std::vector<double> b, angle;
        if (const VtkDataArray* a = vtp.find("CellData", "B")) b = vtp.values<double>(*a, cells);
        if (const VtkDataArray* a = vtp.find("CellData", "min_angle_deg"))
            angle = vtp.values<double>(*a, cells);
        std::int64_t start = 0;
        for (std::size_t f = 0; f < ends.size(); ++f) {
            const std::int64_t end = ends[f];
            if (end < start || static_cast<std::uint64_t>(end) > total)
                vtp.fail("offsets are not increasing");
            for (std::int64_t k = start; k < end; ++k) {
                if (ids[k] < 0 || static_cast<std::uint64_t>(ids[k]) >= points)
                    throw_input_error(path, "face index " + std::to_string(ids[k]) + " is out of range for " +
                                                std::to_string(points) + " vertices");
            }
            for (std::int64_t k = start + 2; k < end; ++k) {
                mesh.triangles.push_back(static_cast<std::uint32_t>(ids[start]));
                mesh.triangles.push_back(static_cast<std::uint32_t>(ids[k - 1]));
                mesh.triangles.push_back(static_cast<std::uint32_t>(ids[k]));
                if (!b.empty()) attributes.triangle_B.push_back(static_cast<float>(b[first_cell + f]));
                if (!angle.empty())
                    attributes.triangle_min_angle_deg.push_back(static_cast<float>(angle[first_cell + f]));
            }
            start = end;
        }
    }
    return mesh;
}

} // namespace warpcubes::detail
