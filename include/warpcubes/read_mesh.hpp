// Reading triangle meshes from PLY, OBJ, STL or OFF files.
#pragma once

#include <string>

#include "warpcubes/mesh.hpp"

namespace warpcubes {

/// Reads a mesh in the format named by the extension of `path` (.ply, .obj, .stl, .off; case-
/// insensitive). Polygons are fan-triangulated; faces with fewer than 3 vertices are dropped. PLY
/// (ascii and both binary byte orders) reads vertex x, y, z (and nx, ny, nz into Mesh::normals when all
/// three are present); OBJ fills Mesh::normals only when every face corner names the same normal for
/// a vertex. STL vertices are welded by exact position so the result is indexed. Throws InputError
/// ("PATH: description") for anything malformed or unsupported.
Mesh read_mesh(const std::string& path);

} // namespace warpcubes
