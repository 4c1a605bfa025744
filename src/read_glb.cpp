// glTF 2.0 binary (.glb) reader: the triangle primitives of every mesh, positions, normals, indices.
//
// Every offset and count in the JSON chunk is checked against the BIN chunk before anything is
// allocated, so the memory used is bounded by the file size.
#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>
#include <string>
#include <string_view>

#include "json_value.hpp"
#include "read_mesh_detail.hpp"

namespace warpcubes::detail {
namespace {

constexpr std::uint32_t glb_magic = 0x46546C67;  // "glTF"
constexpr std::uint32_t chunk_json = 0x4E4F534A; // "JSON"
constexpr std::uint32_t chunk_bin = 0x004E4942;  // "BIN\0"

std::uint32_t load_u32(const unsigned char* p) {
    std::uint32_t v;
    std::memcpy(&v, p, 4);
    if (!host_is_little_endian()) swap_bytes(&v, 1, 4);
    return v;
}

class GlbReader {
public:
    GlbReader(const std::string& path, const JsonValue& root, const unsigned char* bin, std::size_t bin_size)
        : path_(path), root_(root), bin_(bin), bin_size_(bin_size) {}

    Mesh read() {
        Mesh mesh;
        const JsonValue* meshes = root_.find("meshes");
        if (meshes == nullptr) return mesh;
        if (!meshes->is_array()) fail("'meshes' is not an array");
        bool all_normals = true;
        for (const JsonValue& m : meshes->items) {
            const JsonValue* primitives = m.find("primitives");
            if (primitives == nullptr || !primitives->is_array()) fail("a mesh lacks its 'primitives' array");
            for (const JsonValue& primitive : primitives->items)
                all_normals &= add_primitive(primitive, mesh);
        }
        if (!all_normals) mesh.normals.clear();
        return mesh;
    }

private:
    [[noreturn]] void fail(const std::string& what) const {
        throw_input_error(path_, "invalid glb: " + what);
    }

    std::uint64_t integer(const JsonValue* v, const char* what) const {
        if (v == nullptr || !v->is_number() || !(v->number >= 0) || v->number > 9007199254740992.0 ||
            std::floor(v->number) != v->number) {
            fail(std::string("'") + what + "' is not a non-negative integer");
        }
        return static_cast<std::uint64_t>(v->number);
    }
    std::uint64_t integer_or(const JsonValue& object, const char* key, std::uint64_t fallback) const {
        const JsonValue* v = object.find(key);
        return v == nullptr ? fallback : integer(v, key);
    }
    const JsonValue& element(const char* array, std::uint64_t index) const {
        const JsonValue* a = root_.find(array);
        if (a == nullptr || !a->is_array() || index >= a->items.size())
            fail(std::string("index ") + std::to_string(index) + " into '" + array + "' is out of range");
        return a->items[static_cast<std::size_t>(index)];
    }

    /// Bytes of one accessor: start in BIN, element stride, element count.
    struct View {
        const unsigned char* data = nullptr;
        std::size_t stride = 0;
        std::size_t count = 0;
        std::uint64_t component = 0;
    };

    View accessor(std::uint64_t index, const char* type, std::size_t components, const char* role) const {
        const JsonValue& a = element("accessors", index);
        if (a.find("sparse") != nullptr) fail(std::string(role) + " accessor is sparse (not supported)");
        const JsonValue* t = a.find("type");
        if (t == nullptr || t->kind != JsonValue::Kind::string || t->string != type)
            fail(std::string(role) + " accessor type is not " + type);
        View view;
        view.component = integer(a.find("componentType"), "componentType");
        std::size_t component_size = 0;
        switch (view.component) {
        case 5121:
            component_size = 1;
            break;
        case 5123:
            component_size = 2;
            break;
        case 5125:
        case 5126:
            component_size = 4;
            break;
        default:
            fail(std::string(role) + " accessor has unsupported componentType " +
                 std::to_string(view.component));
        }
        const std::uint64_t count = integer(a.find("count"), "count");
        const std::uint64_t offset = integer_or(a, "byteOffset", 0);
        const JsonValue* view_index = a.find("bufferView");
        if (view_index == nullptr) fail(std::string(role) + " accessor has no bufferView");
        const JsonValue& bv = element("bufferViews", integer(view_index, "bufferView"));
        if (integer(bv.find("buffer"), "buffer") != 0) fail("only buffer 0 (the BIN chunk) is supported");
        const std::uint64_t view_offset = integer_or(bv, "byteOffset", 0);
        const std::uint64_t view_length = integer(bv.find("byteLength"), "byteLength");
        const std::uint64_t element_size = component_size * components;
        const std::uint64_t stride = integer_or(bv, "byteStride", element_size);
        if (stride < element_size) fail("byteStride is smaller than an element");
        if (view_offset > bin_size_ || view_length > bin_size_ - view_offset)
            fail("a bufferView reaches past the end of the BIN chunk");
        if (count > 0) {
            if (offset > view_length || (count - 1) > (view_length - offset) / stride ||
                (count - 1) * stride + element_size > view_length - offset) {
                fail(std::string(role) + " accessor reaches past the end of its bufferView");
            }
        }
        view.data = bin_ + view_offset + offset;
        view.stride = static_cast<std::size_t>(stride);
        view.count = static_cast<std::size_t>(count);
        return view;
    }

    static float load_float(const unsigned char* p) {
        float v;
        std::memcpy(&v, p, 4);
        if (!host_is_little_endian()) swap_bytes(&v, 1, 4);
        return v;
    }

    /// Appends one primitive; returns whether it had normals.
    bool add_primitive(const JsonValue& primitive, Mesh& mesh) {
        if (integer_or(primitive, "mode", 4) != 4) fail("only triangle primitives (mode 4) are supported");
        const JsonValue* attributes = primitive.find("attributes");
        if (attributes == nullptr || !attributes->is_object()) fail("a primitive lacks 'attributes'");
        const View pos = accessor(integer(attributes->find("POSITION"), "POSITION"), "VEC3", 3, "POSITION");
        if (pos.component != 5126) fail("POSITION is not FLOAT");
        const std::size_t base = mesh.vertex_count();
        if (pos.count > std::numeric_limits<std::uint32_t>::max() - base) fail("too many vertices");
        mesh.positions.reserve(mesh.positions.size() + 3 * pos.count);
        for (std::size_t v = 0; v < pos.count; ++v) {
            for (int c = 0; c < 3; ++c) {
                const float x = load_float(pos.data + v * pos.stride + 4 * c);
                if (!std::isfinite(x)) throw_input_error(path_, "non-finite vertex coordinate");
                mesh.positions.push_back(x);
            }
        }
        bool normals = false;
        if (const JsonValue* n = attributes->find("NORMAL")) {
            const View nrm = accessor(integer(n, "NORMAL"), "VEC3", 3, "NORMAL");
            if (nrm.component != 5126) fail("NORMAL is not FLOAT");
            if (nrm.count != pos.count) fail("NORMAL and POSITION counts differ");
            // Normals of earlier primitives without them are zero-filled; all are dropped at the end.
            mesh.normals.resize(3 * base, 0.0f);
            for (std::size_t v = 0; v < nrm.count; ++v)
                for (int c = 0; c < 3; ++c)
                    mesh.normals.push_back(load_float(nrm.data + v * nrm.stride + 4 * c));
            normals = true;
        }
        if (const JsonValue* indices = primitive.find("indices")) {
            const View idx = accessor(integer(indices, "indices"), "SCALAR", 1, "indices");
            if (idx.component == 5126) fail("indices are not an unsigned integer type");
            if (idx.count % 3 != 0) fail("index count is not a multiple of 3");
            mesh.triangles.reserve(mesh.triangles.size() + idx.count);
            for (std::size_t i = 0; i < idx.count; ++i) {
                const unsigned char* p = idx.data + i * idx.stride;
                std::uint32_t index = 0;
                if (idx.component == 5121) {
                    index = p[0];
                } else if (idx.component == 5123) {
                    std::uint16_t s;
                    std::memcpy(&s, p, 2);
                    if (!host_is_little_endian()) swap_bytes(&s, 1, 2);
                    index = s;
                } else {
                    index = load_u32(p);
                }
                if (index >= pos.count)
                    throw_input_error(path_, "face index " + std::to_string(index) + " is out of range for " +
                                                 std::to_string(pos.count) + " vertices");
                mesh.triangles.push_back(static_cast<std::uint32_t>(base + index));
            }
        } else {
            if (pos.count % 3 != 0) fail("non-indexed vertex count is not a multiple of 3");
            for (std::size_t v = 0; v < pos.count; ++v)
                mesh.triangles.push_back(static_cast<std::uint32_t>(base + v));
        }
        return normals;
    }

    const std::string& path_;
    const JsonValue& root_;
    const unsigned char* bin_;
    std::size_t bin_size_;
};

} // namespace

Mesh read_glb(const std::string& path, const FileBytes& file) {
    const unsigned char* data = file.data.get();
    if (file.size < 20) throw_input_error(path, "not a glb file (too short)");
    if (load_u32(data) != glb_magic) throw_input_error(path, "not a glb file (bad magic)");
    const std::uint32_t version = load_u32(data + 4);
    if (version != 2) throw_input_error(path, "unsupported glb version " + std::to_string(version));
    const std::uint32_t length = load_u32(data + 8);
    if (length != file.size) {
        throw_input_error(path, "invalid glb: header length " + std::to_string(length) +
                                    " but the file has " + std::to_string(file.size) + " bytes");
    }
    const std::uint32_t json_length = load_u32(data + 12);
    if (load_u32(data + 16) != chunk_json) throw_input_error(path, "invalid glb: first chunk is not JSON");
    if (json_length > file.size - 20) throw_input_error(path, "invalid glb: JSON chunk is truncated");
    const std::string_view json(reinterpret_cast<const char*>(data + 20), json_length);
    std::size_t at = 20 + std::size_t{json_length};
    const unsigned char* bin = nullptr;
    std::size_t bin_size = 0;
    if (file.size - at >= 8) {
        const std::uint32_t bin_length = load_u32(data + at);
        if (load_u32(data + at + 4) == chunk_bin) {
            if (bin_length > file.size - at - 8)
                throw_input_error(path, "invalid glb: BIN chunk is truncated");
            bin = data + at + 8;
            bin_size = bin_length;
        }
    } else if (file.size != at) {
        throw_input_error(path, "invalid glb: truncated chunk header");
    }
    const JsonValue root = parse_json(path, json);
    if (!root.is_object()) throw_input_error(path, "invalid glb: the JSON chunk is not an object");
    if (const JsonValue* buffers = root.find("buffers"); buffers != nullptr && buffers->is_array()) {
        if (!buffers->items.empty()) {
            const JsonValue& b = buffers->items[0];
            if (b.find("uri") != nullptr)
                throw_input_error(path, "invalid glb: external buffers are not supported");
            const JsonValue* n = b.find("byteLength");
            if (n == nullptr || !n->is_number() || n->number > static_cast<double>(bin_size))
                throw_input_error(path, "invalid glb: buffer 0 is longer than the BIN chunk");
        }
    }
    return GlbReader(path, root, bin, bin_size).read();
}

} // namespace warpcubes::detail
