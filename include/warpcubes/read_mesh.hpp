// Reading triangle meshes from PLY, OBJ, STL, OFF, glTF binary (.glb) or VTK PolyData (.vtp) files.
#pragma once

#include <string>
#include <vector>

#include "warpcubes/mesh.hpp"

namespace warpcubes {

/// Per-triangle attributes that some files carry (see MeshWriteOptions::triangle_quality).
struct MeshAttributes {
    /// B per triangle: PLY face property "quality", VTP CellData "B" (empty when absent).
    std::vector<float> triangle_B;
    /// Smallest angle per triangle in degrees: VTP CellData "min_angle_deg" (empty when absent).
    std::vector<float> triangle_min_angle_deg;
};

/// Reads a mesh in the format named by the extension of `path` (.ply, .obj, .stl, .off, .glb, .vtp;
/// case-insensitive). Polygons are fan-triangulated; faces with fewer than 3 vertices are dropped. PLY
/// (ascii and both binary byte orders) reads vertex x, y, z (and nx, ny, nz into Mesh::normals when all
/// three are present); OBJ fills Mesh::normals only when every face corner names the same normal for
/// a vertex. STL vertices are welded by exact position so the result is indexed. Throws InputError
/// ("PATH: description") for anything malformed or unsupported.
/// GLB reads every triangle primitive of every mesh (node transforms are not applied; positions and
/// normals FLOAT VEC3, indices of any unsigned type). VTP reads one piece's Points, Polys and PointData
/// "Normals" (data arrays in ascii or as appended raw data, uncompressed).
Mesh read_mesh(const std::string& path);
/// Same, also filling `attributes` (a face's value is repeated for each triangle it is split into).
Mesh read_mesh(const std::string& path, MeshAttributes& attributes);

} // namespace warpcubes
