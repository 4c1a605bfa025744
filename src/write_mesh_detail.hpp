// Private helpers shared by the mesh writers (write_mesh.cpp, write_gltf.cpp, write_vtp.cpp).
#pragma once

#include <cstddef>
#include <cstring>
#include <type_traits>

#include "file_util.hpp"
#include "warpcubes/mesh.hpp"
#include "warpcubes/volume.hpp"

namespace warpcubes::detail {

/// Stores `v` little-endian at `p`; returns the end.
template <class T> inline char* put_le(char* p, T v) {
    static_assert(std::is_trivially_copyable_v<T>);
    if (!host_is_little_endian()) {
        unsigned char bytes[sizeof(T)];
        std::memcpy(bytes, &v, sizeof(T));
        for (std::size_t i = 0; i < sizeof(T); ++i) p[i] = static_cast<char>(bytes[sizeof(T) - 1 - i]);
        return p + sizeof(T);
    }
    std::memcpy(p, &v, sizeof(T));
    return p + sizeof(T);
}

/// Writes `count` floats little-endian, in batches through the writer's buffer.
void write_floats_le(AtomicFileWriter& out, const float* values, std::size_t count);

/// glTF 2.0 binary (.glb): one mesh, one primitive, one node, one scene. `path` names errors. An
/// anatomical `space` is named in the asset's extras ({"SPACE": "RAS"}).
void write_glb(const std::string& path, AtomicFileWriter& out, const Mesh& mesh, bool normals,
               AnatomicalSpace space);

/// VTK XML PolyData (.vtp) with appended raw data; CellData "B" and "min_angle_deg" when `quality`;
/// an anatomical `space` as the string array SPACE of the field data, as 3D Slicer writes it.
void write_vtp(AtomicFileWriter& out, const Mesh& mesh, bool normals, bool quality, AnatomicalSpace space);

} // namespace warpcubes::detail
