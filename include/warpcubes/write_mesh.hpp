// Writing triangle meshes as PLY, OBJ, STL, OFF, glTF binary (.glb) or VTK PolyData (.vtp).
#pragma once

#include <string>
#include <string_view>

#include "warpcubes/mesh.hpp"
#include "warpcubes/volume.hpp"

namespace warpcubes {

struct MeshWriteOptions {
    /// PLY only: write ASCII instead of binary little-endian.
    bool ascii = false;
    /// Write Mesh::normals when present (PLY, OBJ, GLB and VTP; STL always gets per-facet normals).
    bool normals = true;
    /// PLY and VTP: add each triangle's B = circumradius / shortest edge, measured in the mesh's own
    /// coordinates (PLY: face property `float quality`; VTP: CellData "B" and "min_angle_deg").
    bool triangle_quality = false;
    /// The anatomical frame the positions are in, named in the file the way 3D Slicer reads it:
    /// "SPACE=RAS" or "SPACE=LPS" in a PLY comment, an OBJ or OFF comment line and the STL header; a
    /// string array SPACE in VTP field data; asset.extras.SPACE in glTF. Nothing for none.
    AnatomicalSpace space = AnatomicalSpace::none;
};

/// Writes `mesh` in the format named by the extension of `path` (.ply, .obj, .stl, .off, .glb, .vtp;
/// case-insensitive); an unknown extension or an inconsistent mesh throws InputError. The file is written to
/// a temporary file in the same folder and renamed into place only when complete; on failure no file
/// is left behind and RuntimeError("PATH: cannot write: REASON") is thrown. ASCII formats use the
/// shortest decimal form of each float, which reads back bit-exactly.
void write_mesh(const std::string& path, const Mesh& mesh, const MeshWriteOptions& options = {});

/// Whether write_mesh knows the format `path`'s extension names (to refuse a job before its work).
bool is_mesh_output_format(const std::string& path);

/// Writes `text` to `path` the same way: through a uniquely named temporary file in the same folder,
/// renamed into place when complete, nothing left behind on failure (RuntimeError).
void write_text_file(const std::string& path, std::string_view text);

} // namespace warpcubes
