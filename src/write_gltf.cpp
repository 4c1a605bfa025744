// glTF 2.0 binary (.glb) writer: a 12-byte header, a JSON chunk and a BIN chunk.
//
// BIN holds the positions, then the normals (when written), then the triangle indices as
// UNSIGNED_INT; every part is a multiple of 4 bytes, so each buffer view starts 4-byte aligned.
// The JSON chunk is padded with spaces and the BIN chunk with zeros to a multiple of 4 bytes.
#include <charconv>
#include <cmath>
#include <cstdint>
#include <limits>
#include <string>

#include "file_util.hpp"
#include "write_mesh_detail.hpp"

namespace warpcubes::detail {
namespace {

constexpr std::uint32_t glb_magic = 0x46546C67;  // "glTF"
constexpr std::uint32_t chunk_json = 0x4E4F534A; // "JSON"
constexpr std::uint32_t chunk_bin = 0x004E4942;  // "BIN\0"
constexpr int component_float = 5126;
constexpr int component_uint = 5125;
constexpr int target_array_buffer = 34962;
constexpr int target_element_array_buffer = 34963;

/// The float's exact value as the shortest decimal that reads back as the same double.
std::string exact_number(float v) {
    char buffer[40];
    const auto r = std::to_chars(buffer, buffer + sizeof buffer, static_cast<double>(v));
    return std::string(buffer, r.ptr);
}

void append_vec3(std::string& out, const float* v) {
    for (int c = 0; c < 3; ++c) {
        out += c == 0 ? '[' : ',';
        out += exact_number(v[c]);
    }
    out += ']';
}

std::string buffer_view(std::uint64_t offset, std::uint64_t length, int target) {
    return "{\"buffer\":0,\"byteOffset\":" + std::to_string(offset) +
           ",\"byteLength\":" + std::to_string(length) + ",\"target\":" + std::to_string(target) + "}";
}

std::string accessor(int view, int component, std::uint64_t count, const char* type,
                     const std::string& bounds) {
    return "{\"bufferView\":" + std::to_string(view) + ",\"componentType\":" + std::to_string(component) +
           ",\"count\":" + std::to_string(count) + ",\"type\":\"" + type + "\"" + bounds + "}";
}

std::string glb_json(const Mesh& mesh, bool normals, std::uint64_t bin_length, AnatomicalSpace space) {
    std::string j = "{\"asset\":{\"version\":\"2.0\",\"generator\":\"warpcubes\"";
    if (space != AnatomicalSpace::none)
        j += std::string(",\"extras\":{\"SPACE\":\"") + space_name(space) + "\"}";
    j += "},\"scene\":0";
    if (mesh.triangles.empty()) return j + ",\"scenes\":[{}]}";
    const std::size_t nv = mesh.vertex_count();
    float lo[3], hi[3];
    for (int c = 0; c < 3; ++c) lo[c] = hi[c] = mesh.positions[c];
    for (std::size_t v = 1; v < nv; ++v) {
        for (int c = 0; c < 3; ++c) {
            const float x = mesh.positions[3 * v + c];
            lo[c] = std::min(lo[c], x);
            hi[c] = std::max(hi[c], x);
        }
    }
    const std::uint64_t vec_bytes = 12 * std::uint64_t{nv};
    const std::uint64_t index_bytes = 4 * std::uint64_t{mesh.triangles.size()};
    j += ",\"scenes\":[{\"nodes\":[0]}],\"nodes\":[{\"mesh\":0}]";
    j += ",\"meshes\":[{\"primitives\":[{\"attributes\":{\"POSITION\":0";
    if (normals) j += ",\"NORMAL\":1";
    j += normals ? "},\"indices\":2,\"mode\":4}]}]" : "},\"indices\":1,\"mode\":4}]}]";
    j += ",\"buffers\":[{\"byteLength\":" + std::to_string(bin_length) + "}]";
    j += ",\"bufferViews\":[";
    j += buffer_view(0, vec_bytes, target_array_buffer);
    std::uint64_t offset = vec_bytes;
    if (normals) {
        j += ',';
        j += buffer_view(offset, vec_bytes, target_array_buffer);
        offset += vec_bytes;
    }
    j += ',';
    j += buffer_view(offset, index_bytes, target_element_array_buffer);
    j += ']';
    std::string bounds = ",\"min\":";
    append_vec3(bounds, lo);
    bounds += ",\"max\":";
    append_vec3(bounds, hi);
    j += ",\"accessors\":[";
    j += accessor(0, component_float, nv, "VEC3", bounds);
    if (normals) {
        j += ',';
        j += accessor(1, component_float, nv, "VEC3", "");
    }
    j += ',';
    j += accessor(normals ? 2 : 1, component_uint, mesh.triangles.size(), "SCALAR", "");
    j += "]}";
    return j;
}

char* put_u32(char* p, std::uint32_t v) {
    return put_le(p, v);
}

} // namespace

void write_floats_le(AtomicFileWriter& out, const float* values, std::size_t count) {
    if (host_is_little_endian()) {
        out.write(values, count * sizeof(float));
        return;
    }
    constexpr std::size_t batch = 16384;
    for (std::size_t i0 = 0; i0 < count; i0 += batch) {
        const std::size_t i1 = std::min(count, i0 + batch);
        char* p = out.reserve(4 * batch);
        for (std::size_t i = i0; i < i1; ++i) p = put_le(p, values[i]);
        out.advance(p);
    }
}

void write_glb(const std::string& path, AtomicFileWriter& out, const Mesh& mesh, bool normals,
               AnatomicalSpace space) {
    for (float x : mesh.positions) {
        if (!std::isfinite(x)) throw_input_error(path, "mesh has a non-finite vertex coordinate");
    }
    const bool has_geometry = !mesh.triangles.empty();
    const std::uint64_t vec_bytes = 12 * std::uint64_t{mesh.vertex_count()};
    const std::uint64_t bin_length =
        has_geometry ? vec_bytes * (normals ? 2 : 1) + 4 * std::uint64_t{mesh.triangles.size()} : 0;
    std::string json = glb_json(mesh, normals, bin_length, space);
    while (json.size() % 4 != 0) json += ' ';
    const std::uint64_t total = 12 + 8 + json.size() + (has_geometry ? 8 + bin_length : 0);
    if (total > std::numeric_limits<std::uint32_t>::max())
        throw_input_error(path, "mesh is too large for glb (over 4 GiB)");

    char header[20];
    char* p = put_u32(header, glb_magic);
    p = put_u32(p, 2);
    p = put_u32(p, static_cast<std::uint32_t>(total));
    p = put_u32(p, static_cast<std::uint32_t>(json.size()));
    put_u32(p, chunk_json);
    out.write(header, sizeof header);
    out.write(json);
    if (!has_geometry) return;
    char chunk[8];
    put_u32(put_u32(chunk, static_cast<std::uint32_t>(bin_length)), chunk_bin);
    out.write(chunk, sizeof chunk);
    write_floats_le(out, mesh.positions.data(), mesh.positions.size());
    if (normals) write_floats_le(out, mesh.normals.data(), mesh.normals.size());
    if (host_is_little_endian()) {
        out.write(mesh.triangles.data(), 4 * mesh.triangles.size());
    } else {
        constexpr std::size_t batch = 16384;
        const std::size_t n = mesh.triangles.size();
        for (std::size_t i0 = 0; i0 < n; i0 += batch) {
            const std::size_t i1 = std::min(n, i0 + batch);
            char* q = out.reserve(4 * batch);
            for (std::size_t i = i0; i < i1; ++i) q = put_le(q, mesh.triangles[i]);
            out.advance(q);
        }
    }
}

} // namespace warpcubes::detail
