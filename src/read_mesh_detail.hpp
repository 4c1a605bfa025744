// Private: the glTF binary and VTK PolyData mesh readers, called by read_mesh().
#pragma once

#include <string>

#include "file_util.hpp"
#include "warpcubes/mesh.hpp"
#include "warpcubes/read_mesh.hpp"

namespace warpcubes::detail {

Mesh read_glb(const std::string& path, const FileBytes& file);
Mesh read_vtp(const std::string& path, const FileBytes& file, MeshAttributes& attributes);

} // namespace warpcubes::detail
