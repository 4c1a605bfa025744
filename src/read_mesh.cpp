// Mesh readers: PLY (ascii, binary little- and big-endian), OBJ, STL (binary and ascii) and OFF; the
// dispatch also reaches the glTF binary and VTK PolyData readers (read_glb.cpp, read_vtp.cpp).
#include "warpcubes/read_mesh.hpp"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>
#include <string>
#include <string_view>
#include <vector>

#include "file_util.hpp"
#include "read_mesh_detail.hpp"

namespace warpcubes {
namespace {

using detail::quote_text;
using detail::throw_input_error;

// ---------------------------------------------------------------------------------------------
// Shared helpers

bool is_space(char c) {
    return c == ' ' || c == '\t' || c == '\r' || c == '\n' || c == '\f' || c == '\v';
}
bool is_blank(char c) {
    return c == ' ' || c == '\t' || c == '\r' || c == '\f' || c == '\v';
}

/// Parses a number at the start of `s` (a leading '+' is allowed); returns the end or nullptr.
template <class T> const char* parse_number(const char* p, const char* end, T& value) {
    if (p < end && *p == '+') ++p;
    const auto [next, ec] = std::from_chars(p, end, value);
    if (ec != std::errc()) return nullptr;
    return next;
}

/// Whitespace-separated tokens over a text, tracking line numbers for messages.
class TextCursor {
public:
    TextCursor(const char* begin, const char* end) : p_(begin), end_(end) {}

    bool at_end() const { return p_ >= end_; }
    const char* position() const { return p_; }
    void skip_space() {
        while (p_ < end_ && is_space(*p_)) ++p_;
    }
    /// Next token or an empty view at the end.
    std::string_view token() {
        skip_space();
        const char* start = p_;
        while (p_ < end_ && !is_space(*p_)) ++p_;
        return {start, static_cast<std::size_t>(p_ - start)};
    }
    template <class T> bool number(T& value) {
        skip_space();
        const char* next = parse_number(p_, end_, value);
        if (next == nullptr || (next < end_ && !is_space(*next))) return false;
        p_ = next;
        return true;
    }

private:
    const char* p_;
    const char* end_;
};

/// One line at a time, with '#' comments optionally stripped.
class LineReader {
public:
    LineReader(const char* begin, const char* end) : p_(begin), end_(end) {}
    bool next(std::string_view& line) {
        if (p_ >= end_) return false;
        const char* nl = static_cast<const char*>(std::memchr(p_, '\n', static_cast<std::size_t>(end_ - p_)));
        const char* line_end = nl ? nl : end_;
        line = std::string_view(p_, static_cast<std::size_t>(line_end - p_));
        p_ = nl ? nl + 1 : end_;
        ++number_;
        return true;
    }
    std::size_t line_number() const { return number_; }

private:
    const char* p_;
    const char* end_;
    std::size_t number_ = 0;
};

/// Fields of one line.
class LineFields {
public:
    explicit LineFields(std::string_view line) : p_(line.data()), end_(line.data() + line.size()) {}
    std::string_view token() {
        while (p_ < end_ && is_blank(*p_)) ++p_;
        const char* start = p_;
        while (p_ < end_ && !is_blank(*p_)) ++p_;
        return {start, static_cast<std::size_t>(p_ - start)};
    }
    template <class T> bool number(T& value) {
        while (p_ < end_ && is_blank(*p_)) ++p_;
        const char* next = parse_number(p_, end_, value);
        if (next == nullptr || (next < end_ && !is_blank(*next))) return false;
        p_ = next;
        return true;
    }
    bool empty() {
        while (p_ < end_ && is_blank(*p_)) ++p_;
        return p_ >= end_;
    }

private:
    const char* p_;
    const char* end_;
};

std::string_view strip_comment(std::string_view line) {
    const std::size_t hash = line.find('#');
    return hash == std::string_view::npos ? line : line.substr(0, hash);
}

/// Collects vertices and faces, fan-triangulating polygons and validating indices at the end.
class MeshBuilder {
public:
    explicit MeshBuilder(const std::string& path) : path_(path) {}

    void add_position(float x, float y, float z) {
        if (!std::isfinite(x) || !std::isfinite(y) || !std::isfinite(z)) {
            throw_input_error(path_, "non-finite vertex coordinate");
        }
        mesh.positions.push_back(x);
        mesh.positions.push_back(y);
        mesh.positions.push_back(z);
    }
    /// Adds a polygon (fan-triangulated); polygons with fewer than 3 corners are dropped.
    void add_polygon(const std::int64_t* corners, std::size_t n) {
        for (std::size_t i = 0; i < n; ++i) {
            if (corners[i] < 0 || corners[i] > std::numeric_limits<std::uint32_t>::max()) {
                throw_input_error(path_, "face index " + std::to_string(corners[i]) + " is out of range");
            }
        }
        for (std::size_t i = 2; i < n; ++i) {
            mesh.triangles.push_back(static_cast<std::uint32_t>(corners[0]));
            mesh.triangles.push_back(static_cast<std::uint32_t>(corners[i - 1]));
            mesh.triangles.push_back(static_cast<std::uint32_t>(corners[i]));
        }
    }
    Mesh finish() {
        const std::size_t nv = mesh.vertex_count();
        if (nv > std::numeric_limits<std::uint32_t>::max()) throw_input_error(path_, "too many vertices");
        for (std::uint32_t index : mesh.triangles) {
            if (index >= nv) {
                throw_input_error(path_, "face index " + std::to_string(index) + " is out of range for " +
                                             std::to_string(nv) + " vertices");
            }
        }
        return std::move(mesh);
    }

    Mesh mesh;

private:
    const std::string& path_;
};

// ---------------------------------------------------------------------------------------------
// PLY

enum class PlyType : std::uint8_t { i8, u8, i16, u16, i32, u32, f32, f64 };

std::size_t ply_size(PlyType t) {
    switch (t) {
    case PlyType::i8:
    case PlyType::u8:
        return 1;
    case PlyType::i16:
    case PlyType::u16:
        return 2;
    case PlyType::i32:
    case PlyType::u32:
    case PlyType::f32:
        return 4;
    case PlyType::f64:
        break;
    }
    return 8;
}

bool ply_type(std::string_view name, PlyType& t) {
    struct Name {
        const char* name;
        PlyType type;
    };
    static const Name names[] = {
        {"char", PlyType::i8},     {"int8", PlyType::i8},     {"uchar", PlyType::u8},
        {"uint8", PlyType::u8},    {"short", PlyType::i16},   {"int16", PlyType::i16},
        {"ushort", PlyType::u16},  {"uint16", PlyType::u16},  {"int", PlyType::i32},
        {"int32", PlyType::i32},   {"uint", PlyType::u32},    {"uint32", PlyType::u32},
        {"float", PlyType::f32},   {"float32", PlyType::f32}, {"double", PlyType::f64},
        {"float64", PlyType::f64},
    };
    for (const Name& n : names) {
        if (name == n.name) {
            t = n.type;
            return true;
        }
    }
    return false;
}

struct PlyProperty {
    std::string name;
    bool is_list = false;
    PlyType type = PlyType::f32;      // value type (list items for lists)
    PlyType count_type = PlyType::u8; // lists only
};

struct PlyElement {
    std::string name;
    std::uint64_t count = 0;
    std::vector<PlyProperty> properties;
};

enum class PlyFormat { ascii, binary_le, binary_be };

/// Reads binary PLY values with bounds checks.
class BinaryCursor {
public:
    BinaryCursor(const std::string& path, const unsigned char* p, const unsigned char* end, bool swap)
        : path_(path), p_(p), end_(end), swap_(swap) {}

    std::size_t remaining() const { return static_cast<std::size_t>(end_ - p_); }
    const unsigned char* data() const { return p_; }
    bool swapped() const { return swap_; }

    template <class T> T load() {
        if (remaining() < sizeof(T)) throw_input_error(path_, "truncated ply data");
        T v;
        if (swap_ && sizeof(T) > 1) {
            unsigned char bytes[sizeof(T)];
            for (std::size_t i = 0; i < sizeof(T); ++i) bytes[i] = p_[sizeof(T) - 1 - i];
            std::memcpy(&v, bytes, sizeof(T));
        } else {
            std::memcpy(&v, p_, sizeof(T));
        }
        p_ += sizeof(T);
        return v;
    }
    double real(PlyType t) {
        switch (t) {
        case PlyType::i8:
            return load<std::int8_t>();
        case PlyType::u8:
            return load<std::uint8_t>();
        case PlyType::i16:
            return load<std::int16_t>();
        case PlyType::u16:
            return load<std::uint16_t>();
        case PlyType::i32:
            return load<std::int32_t>();
        case PlyType::u32:
            return load<std::uint32_t>();
        case PlyType::f32:
            return load<float>();
        case PlyType::f64:
            break;
        }
        return load<double>();
    }
    float coordinate(PlyType t) {
        if (t == PlyType::f32) return load<float>();
        return static_cast<float>(real(t));
    }
    std::int64_t integer(PlyType t) {
        if (t == PlyType::f32 || t == PlyType::f64)
            throw_input_error(path_, "ply list counts and face indices must be integers");
        return static_cast<std::int64_t>(real(t)); // every integer type up to 32 bits is exact in a double
    }
    void skip(std::size_t n) {
        if (remaining() < n) throw_input_error(path_, "truncated ply data");
        p_ += n;
    }

private:
    const std::string& path_;
    const unsigned char* p_;
    const unsigned char* end_;
    bool swap_;
};

/// Reads ASCII PLY values.
class AsciiCursor {
public:
    AsciiCursor(const std::string& path, const char* p, const char* end) : path_(path), text_(p, end) {}

    float coordinate(PlyType t) {
        if (t == PlyType::f32) {
            float v;
            if (!text_.number(v)) bad();
            return v;
        }
        return static_cast<float>(real(t));
    }
    double real(PlyType) {
        double v;
        if (!text_.number(v)) bad();
        return v;
    }
    std::int64_t integer(PlyType t) {
        if (t == PlyType::f32 || t == PlyType::f64) {
            throw_input_error(path_, "ply list counts and face indices must be integers");
        }
        long long v;
        if (!text_.number(v)) bad();
        return v;
    }
    void skip_value() {
        if (text_.token().empty()) bad();
    }

private:
    [[noreturn]] void bad() {
        if (text_.at_end()) throw_input_error(path_, "truncated ply data");
        throw_input_error(path_, "invalid ply value " + quote_text(text_.token()));
    }
    const std::string& path_;
    TextCursor text_;
};

template <class T> T load_as(const unsigned char* p, bool swap) {
    T v;
    if (swap && sizeof(T) > 1) {
        unsigned char bytes[sizeof(T)];
        for (std::size_t i = 0; i < sizeof(T); ++i) bytes[i] = p[sizeof(T) - 1 - i];
        std::memcpy(&v, bytes, sizeof(T));
    } else {
        std::memcpy(&v, p, sizeof(T));
    }
    return v;
}

float decode_float(const unsigned char* p, PlyType t, bool swap) {
    switch (t) {
    case PlyType::i8:
        return load_as<std::int8_t>(p, swap);
    case PlyType::u8:
        return load_as<std::uint8_t>(p, swap);
    case PlyType::i16:
        return load_as<std::int16_t>(p, swap);
    case PlyType::u16:
        return load_as<std::uint16_t>(p, swap);
    case PlyType::i32:
        return static_cast<float>(load_as<std::int32_t>(p, swap));
    case PlyType::u32:
        return static_cast<float>(load_as<std::uint32_t>(p, swap));
    case PlyType::f32:
        return load_as<float>(p, swap);
    case PlyType::f64:
        break;
    }
    return static_cast<float>(load_as<double>(p, swap));
}

std::int64_t decode_integer(const unsigned char* p, PlyType t, bool swap) {
    switch (t) {
    case PlyType::i8:
        return load_as<std::int8_t>(p, swap);
    case PlyType::u8:
        return load_as<std::uint8_t>(p, swap);
    case PlyType::i16:
        return load_as<std::int16_t>(p, swap);
    case PlyType::u16:
        return load_as<std::uint16_t>(p, swap);
    case PlyType::i32:
        return load_as<std::int32_t>(p, swap);
    case PlyType::u32:
        return load_as<std::uint32_t>(p, swap);
    case PlyType::f32:
    case PlyType::f64:
        break;
    }
    return -1;
}

/// Binary elements in their most common layouts, read without per-value dispatch: vertices whose
/// properties are all scalars, and faces holding only an index list of 32-bit integers. Returns false
/// when the element has another layout (the general reader then handles it).
bool read_binary_element_fast(const std::string& path, const PlyElement& element, BinaryCursor& in,
                              MeshBuilder& builder) {
    const bool swap = in.swapped();
    if (element.name == "vertex") {
        static const char* const names[6] = {"x", "y", "z", "nx", "ny", "nz"};
        std::size_t offset[6] = {0, 0, 0, 0, 0, 0};
        PlyType type[6] = {};
        bool found[6] = {false, false, false, false, false, false};
        std::size_t stride = 0;
        for (const PlyProperty& prop : element.properties) {
            if (prop.is_list) return false;
            for (int c = 0; c < 6; ++c) {
                if (prop.name == names[c]) {
                    offset[c] = stride;
                    type[c] = prop.type;
                    found[c] = true;
                }
            }
            stride += ply_size(prop.type);
        }
        if (!found[0] || !found[1] || !found[2]) return false;
        const bool normals = found[3] && found[4] && found[5];
        if (element.count > in.remaining() / stride) throw_input_error(path, "truncated ply data");
        const std::size_t count = static_cast<std::size_t>(element.count);
        auto& pos = builder.mesh.positions;
        auto& nrm = builder.mesh.normals;
        const std::size_t base = pos.size();
        pos.resize(base + 3 * count);
        if (normals) nrm.resize(base + 3 * count);
        const unsigned char* p = in.data();
        const bool plain =
            !swap && type[0] == PlyType::f32 && type[1] == PlyType::f32 && type[2] == PlyType::f32;
        for (std::size_t v = 0; v < count; ++v, p += stride) {
            float* out = pos.data() + base + 3 * v;
            if (plain) {
                std::memcpy(out, p + offset[0], 4);
                std::memcpy(out + 1, p + offset[1], 4);
                std::memcpy(out + 2, p + offset[2], 4);
            } else {
                for (int c = 0; c < 3; ++c) out[c] = decode_float(p + offset[c], type[c], swap);
            }
            if (normals) {
                float* n = nrm.data() + base + 3 * v;
                for (int c = 0; c < 3; ++c) n[c] = decode_float(p + offset[3 + c], type[3 + c], swap);
            }
        }
        bool finite = true;
        for (std::size_t i = base; i < pos.size(); ++i) finite &= std::isfinite(pos[i]);
        if (!finite) throw_input_error(path, "non-finite vertex coordinate");
        in.skip(count * stride);
        return true;
    }
    if (element.name == "face" && element.properties.size() == 1) {
        const PlyProperty& prop = element.properties[0];
        if (!prop.is_list || (prop.name != "vertex_indices" && prop.name != "vertex_index")) return false;
        if (prop.type != PlyType::i32 && prop.type != PlyType::u32) return false;
        if (prop.count_type == PlyType::f32 || prop.count_type == PlyType::f64) return false;
        const bool is_signed = prop.type == PlyType::i32;
        const std::size_t count_size = ply_size(prop.count_type);
        auto& tri = builder.mesh.triangles;
        // The count was checked against the file size, so this reservation is bounded by it.
        tri.reserve(tri.size() + 3 * static_cast<std::size_t>(element.count));
        std::vector<std::int64_t> corners;
        const unsigned char* p = in.data();
        const unsigned char* end = p + in.remaining();
        for (std::uint64_t f = 0; f < element.count; ++f) {
            if (static_cast<std::size_t>(end - p) < count_size) throw_input_error(path, "truncated ply data");
            const std::int64_t n = decode_integer(p, prop.count_type, swap);
            p += count_size;
            if (n < 0) throw_input_error(path, "negative ply list length");
            if (static_cast<std::uint64_t>(end - p) / 4 < static_cast<std::uint64_t>(n)) {
                throw_input_error(path, "truncated ply data");
            }
            if (n == 3) {
                std::uint32_t idx[3];
                for (int c = 0; c < 3; ++c) idx[c] = load_as<std::uint32_t>(p + 4 * c, swap);
                if (is_signed && ((idx[0] | idx[1] | idx[2]) & 0x80000000u)) {
                    throw_input_error(path, "face index is out of range");
                }
                tri.insert(tri.end(), idx, idx + 3);
            } else {
                corners.resize(static_cast<std::size_t>(n));
                for (std::int64_t c = 0; c < n; ++c) {
                    const std::uint32_t u = load_as<std::uint32_t>(p + 4 * c, swap);
                    corners[c] = is_signed ? std::int64_t{static_cast<std::int32_t>(u)} : std::int64_t{u};
                }
                builder.add_polygon(corners.data(), corners.size());
            }
            p += 4 * n;
        }
        in.skip(static_cast<std::size_t>(p - in.data()));
        return true;
    }
    return false;
}

template <class Cursor>
void read_ply_elements(const std::string& path, const std::vector<PlyElement>& elements, Cursor& in,
                       MeshBuilder& builder, std::vector<float>& face_quality) {
    std::vector<std::int64_t> corners;
    for (const PlyElement& element : elements) {
        if constexpr (std::is_same_v<Cursor, BinaryCursor>) {
            if (read_binary_element_fast(path, element, in, builder)) continue;
        }
        const bool is_vertex = element.name == "vertex";
        const bool is_face = element.name == "face";
        int xyz[3] = {-1, -1, -1};
        int nxyz[3] = {-1, -1, -1};
        int face_list = -1;
        int quality = -1;
        for (std::size_t i = 0; i < element.properties.size(); ++i) {
            const PlyProperty& prop = element.properties[i];
            if (is_vertex && !prop.is_list) {
                static const char* const names[6] = {"x", "y", "z", "nx", "ny", "nz"};
                for (int c = 0; c < 6; ++c) {
                    if (prop.name == names[c]) (c < 3 ? xyz[c] : nxyz[c - 3]) = static_cast<int>(i);
                }
            }
            if (is_face && prop.is_list && (prop.name == "vertex_indices" || prop.name == "vertex_index")) {
                face_list = static_cast<int>(i);
            }
            if (is_face && !prop.is_list && prop.name == "quality") quality = static_cast<int>(i);
        }
        if (is_vertex && (xyz[0] < 0 || xyz[1] < 0 || xyz[2] < 0)) {
            throw_input_error(path, "ply vertex element lacks x, y or z");
        }
        if (is_face && face_list < 0) throw_input_error(path, "ply face element lacks vertex_indices");
        const bool with_normals = is_vertex && nxyz[0] >= 0 && nxyz[1] >= 0 && nxyz[2] >= 0;

        if (is_vertex) {
            builder.mesh.positions.reserve(3 * element.count);
            if (with_normals) builder.mesh.normals.reserve(3 * element.count);
        }
        if (is_face) builder.mesh.triangles.reserve(3 * element.count);
        // An element without properties holds no bytes, whatever its count (which the size check
        // above cannot bound): nothing to read, and no loop over 10^13 empty items.
        if (element.properties.empty()) continue;
        float values[6] = {0, 0, 0, 0, 0, 0};
        for (std::uint64_t item = 0; item < element.count; ++item) {
            const std::size_t triangles_before = builder.mesh.triangles.size();
            float face_value = 0;
            for (std::size_t i = 0; i < element.properties.size(); ++i) {
                const PlyProperty& prop = element.properties[i];
                const int index = static_cast<int>(i);
                if (prop.is_list) {
                    const std::int64_t n = in.integer(prop.count_type);
                    if (n < 0) throw_input_error(path, "negative ply list length");
                    if (index == face_list) {
                        if (n > (1 << 20)) throw_input_error(path, "ply face has too many vertices");
                        corners.resize(static_cast<std::size_t>(n));
                        for (std::int64_t k = 0; k < n; ++k) corners[k] = in.integer(prop.type);
                        builder.add_polygon(corners.data(), corners.size());
                    } else if constexpr (std::is_same_v<Cursor, BinaryCursor>) {
                        const std::uint64_t bytes = static_cast<std::uint64_t>(n) * ply_size(prop.type);
                        in.skip(static_cast<std::size_t>(std::min<std::uint64_t>(bytes, SIZE_MAX)));
                    } else {
                        for (std::int64_t k = 0; k < n; ++k) in.skip_value();
                    }
                    continue;
                }
                int slot = -1;
                if (is_vertex) {
                    for (int c = 0; c < 3; ++c) {
                        if (index == xyz[c]) slot = c;
                        if (with_normals && index == nxyz[c]) slot = 3 + c;
                    }
                }
                if (slot >= 0) {
                    values[slot] = in.coordinate(prop.type);
                } else if (index == quality) {
                    face_value = static_cast<float>(in.real(prop.type));
                } else if constexpr (std::is_same_v<Cursor, BinaryCursor>) {
                    in.skip(ply_size(prop.type));
                } else {
                    in.skip_value();
                }
            }
            if (is_vertex) {
                builder.add_position(values[0], values[1], values[2]);
                if (with_normals) {
                    builder.mesh.normals.push_back(values[3]);
                    builder.mesh.normals.push_back(values[4]);
                    builder.mesh.normals.push_back(values[5]);
                }
            }
            if (quality >= 0) {
                // One value per triangle the face was split into.
                const std::size_t added = (builder.mesh.triangles.size() - triangles_before) / 3;
                face_quality.insert(face_quality.end(), added, face_value);
            }
        }
    }
}

Mesh read_ply(const std::string& path, const detail::FileBytes& file, MeshAttributes& attributes) {
    const char* begin = reinterpret_cast<const char*>(file.data.get());
    const char* end = begin + file.size;
    LineReader lines(begin, end);
    std::string_view line;
    auto trimmed = [](std::string_view s) {
        while (!s.empty() && is_space(s.back())) s.remove_suffix(1);
        while (!s.empty() && is_space(s.front())) s.remove_prefix(1);
        return s;
    };
    if (!lines.next(line) || trimmed(line) != "ply")
        throw_input_error(path, "not a ply file (missing 'ply' magic)");

    PlyFormat format = PlyFormat::ascii;
    bool has_format = false;
    bool ended = false;
    std::vector<PlyElement> elements;
    const char* data = end;
    while (lines.next(line)) {
        LineFields fields(line);
        const std::string_view keyword = fields.token();
        auto bad = [&]() {
            throw_input_error(path, "invalid ply header line " + std::to_string(lines.line_number()) + ": " +
                                        quote_text(trimmed(line)));
        };
        if (keyword.empty() || keyword == "comment" || keyword == "obj_info") continue;
        if (keyword == "end_header") {
            ended = true;
            data = line.data() + line.size() + (line.data() + line.size() < end ? 1 : 0);
            break;
        }
        if (keyword == "format") {
            const std::string_view name = fields.token();
            if (name == "ascii") {
                format = PlyFormat::ascii;
            } else if (name == "binary_little_endian") {
                format = PlyFormat::binary_le;
            } else if (name == "binary_big_endian") {
                format = PlyFormat::binary_be;
            } else {
                throw_input_error(path, "unknown ply format " + quote_text(name));
            }
            has_format = true;
        } else if (keyword == "element") {
            PlyElement element;
            element.name = std::string(fields.token());
            unsigned long long count = 0;
            if (element.name.empty() || !fields.number(count)) bad();
            element.count = count;
            elements.push_back(std::move(element));
        } else if (keyword == "property") {
            if (elements.empty()) bad();
            PlyProperty prop;
            std::string_view type_name = fields.token();
            if (type_name == "list") {
                prop.is_list = true;
                if (!ply_type(fields.token(), prop.count_type)) bad();
                type_name = fields.token();
            }
            if (!ply_type(type_name, prop.type)) bad();
            prop.name = std::string(fields.token());
            if (prop.name.empty()) bad();
            elements.back().properties.push_back(std::move(prop));
        } else {
            bad();
        }
        if (lines.line_number() > 100000) throw_input_error(path, "ply header is too long");
    }
    if (!ended) throw_input_error(path, "ply header has no end_header");
    if (!has_format) throw_input_error(path, "ply header has no format line");

    // Element counts must be plausible for the file size before anything is allocated.
    const std::uint64_t data_bytes = static_cast<std::uint64_t>(end - data);
    for (const PlyElement& element : elements) {
        std::uint64_t min_item = 0;
        for (const PlyProperty& p : element.properties) {
            min_item += format == PlyFormat::ascii ? 2 : ply_size(p.is_list ? p.count_type : p.type);
        }
        if (min_item > 0 && element.count > data_bytes / min_item + 1) {
            throw_input_error(path, "truncated ply data: " + std::to_string(element.count) + " " +
                                        element.name + " elements cannot fit in " +
                                        std::to_string(data_bytes) + " bytes");
        }
    }

    MeshBuilder builder(path);
    if (format == PlyFormat::ascii) {
        AsciiCursor in(path, data, end);
        read_ply_elements(path, elements, in, builder, attributes.triangle_B);
    } else {
        const bool file_little = format == PlyFormat::binary_le;
        BinaryCursor in(path, reinterpret_cast<const unsigned char*>(data),
                        reinterpret_cast<const unsigned char*>(end),
                        file_little != detail::host_is_little_endian());
        read_ply_elements(path, elements, in, builder, attributes.triangle_B);
    }
    return builder.finish();
}

// ---------------------------------------------------------------------------------------------
// OBJ

Mesh read_obj(const std::string& path, const detail::FileBytes& file) {
    const char* begin = reinterpret_cast<const char*>(file.data.get());
    LineReader lines(begin, begin + file.size);
    MeshBuilder builder(path);
    std::vector<float> normals;                // vn entries
    std::vector<std::uint64_t> corner_normals; // per triangle corner, as triangulated
    bool all_corners_have_normals = true;
    std::vector<std::int64_t> corners;
    std::vector<std::int64_t> corner_vn;
    constexpr std::uint64_t none = ~std::uint64_t{0};
    std::string_view line;
    while (lines.next(line)) {
        LineFields fields(line);
        const std::string_view keyword = fields.token();
        auto bad = [&](const char* what) {
            throw_input_error(path, std::string(what) + " on line " + std::to_string(lines.line_number()));
        };
        if (keyword == "v" || keyword == "vn") {
            float xyz[3];
            for (float& c : xyz) {
                if (!fields.number(c)) bad(keyword == "v" ? "invalid vertex" : "invalid normal");
            }
            if (keyword == "v") {
                builder.add_position(xyz[0], xyz[1], xyz[2]);
            } else {
                normals.insert(normals.end(), xyz, xyz + 3);
            }
        } else if (keyword == "f") {
            corners.clear();
            corner_vn.clear();
            const std::int64_t nv = static_cast<std::int64_t>(builder.mesh.vertex_count());
            const std::int64_t nn = static_cast<std::int64_t>(normals.size() / 3);
            for (std::string_view corner = fields.token(); !corner.empty(); corner = fields.token()) {
                const char* p = corner.data();
                const char* e = p + corner.size();
                long long v = 0;
                const char* next = std::from_chars(p, e, v).ptr;
                if (next == p || v == 0) bad("invalid face index");
                std::int64_t vn = -1;
                if (next < e && *next == '/') {
                    ++next;
                    const char* slash = std::find(next, e, '/');
                    if (slash < e) {
                        long long n = 0;
                        const char* after = std::from_chars(slash + 1, e, n).ptr;
                        if (after != e || n == 0) bad("invalid face normal index");
                        vn = n < 0 ? nn + n : n - 1;
                        if (vn < 0) bad("invalid face normal index");
                    }
                } else if (next != e) {
                    bad("invalid face index");
                }
                const std::int64_t resolved = v < 0 ? nv + v : v - 1;
                if (resolved < 0) bad("invalid face index");
                corners.push_back(resolved);
                corner_vn.push_back(vn);
            }
            if (all_corners_have_normals) {
                for (std::size_t i = 2; i < corners.size() && all_corners_have_normals; ++i) {
                    for (std::size_t k : {std::size_t{0}, i - 1, i}) {
                        if (corner_vn[k] < 0) all_corners_have_normals = false;
                        corner_normals.push_back(static_cast<std::uint64_t>(corner_vn[k]));
                    }
                }
                if (!all_corners_have_normals) std::vector<std::uint64_t>().swap(corner_normals);
            }
            builder.add_polygon(corners.data(), corners.size());
        }
        // vt, vp, o, g, s, usemtl, mtllib, l, p, comments and anything else carry no geometry we use.
    }
    Mesh mesh = builder.finish();

    // Per-vertex normals only when every corner of a vertex names the same normal.
    if (all_corners_have_normals && !normals.empty() && !mesh.triangles.empty()) {
        const std::size_t nn = normals.size() / 3;
        std::vector<std::uint64_t> vertex_normal(mesh.vertex_count(), none);
        bool consistent = true;
        for (std::size_t c = 0; c < mesh.triangles.size() && consistent; ++c) {
            const std::uint64_t n = corner_normals[c];
            if (n >= nn)
                throw_input_error(path, "face normal index " + std::to_string(n + 1) + " is out of range");
            std::uint64_t& slot = vertex_normal[mesh.triangles[c]];
            if (slot == none) {
                slot = n;
            } else if (slot != n &&
                       std::memcmp(&normals[3 * slot], &normals[3 * n], 3 * sizeof(float)) != 0) {
                consistent = false;
            }
        }
        if (consistent) {
            mesh.normals.assign(mesh.positions.size(), 0.0f);
            for (std::size_t v = 0; v < vertex_normal.size(); ++v) {
                if (vertex_normal[v] == none) continue;
                std::memcpy(&mesh.normals[3 * v], &normals[3 * vertex_normal[v]], 3 * sizeof(float));
            }
        }
    }
    return mesh;
}

// ---------------------------------------------------------------------------------------------
// STL

/// Welds vertices with exactly equal positions (+0 and -0 are equal).
class Welder {
public:
    Welder(const std::string& path, MeshBuilder& builder, std::size_t expected_vertices)
        : path_(path), builder_(builder) {
        std::size_t capacity = 16;
        while (capacity < 2 * expected_vertices + 16) capacity *= 2;
        table_.assign(capacity, empty);
        builder_.mesh.positions.reserve(3 * expected_vertices);
    }

    std::uint32_t index(float x, float y, float z) {
        if (!std::isfinite(x) || !std::isfinite(y) || !std::isfinite(z)) {
            throw_input_error(path_, "non-finite vertex coordinate");
        }
        // Canonical zero so that -0 and +0 weld.
        if (x == 0.0f) x = 0.0f;
        if (y == 0.0f) y = 0.0f;
        if (z == 0.0f) z = 0.0f;
        std::uint32_t bits[3];
        std::memcpy(&bits[0], &x, 4);
        std::memcpy(&bits[1], &y, 4);
        std::memcpy(&bits[2], &z, 4);
        std::uint64_t h = bits[0] * 0x9E3779B97F4A7C15ull;
        h ^= (h >> 29) + bits[1] * 0xC2B2AE3D27D4EB4Full;
        h ^= (h >> 31) + bits[2] * 0x165667B19E3779F9ull;
        h ^= h >> 32;
        const std::size_t mask = table_.size() - 1;
        const float* pos = builder_.mesh.positions.data();
        for (std::size_t slot = h & mask;; slot = (slot + 1) & mask) {
            const std::uint32_t v = table_[slot];
            if (v == empty) {
                const std::size_t count = builder_.mesh.vertex_count();
                if (count >= std::numeric_limits<std::uint32_t>::max() - 1)
                    throw_input_error(path_, "too many vertices");
                builder_.add_position(x, y, z);
                table_[slot] = static_cast<std::uint32_t>(count);
                if (2 * (count + 1) > table_.size()) grow();
                return static_cast<std::uint32_t>(count);
            }
            if (pos[3 * v] == x && pos[3 * v + 1] == y && pos[3 * v + 2] == z) return v;
        }
    }

private:
    static constexpr std::uint32_t empty = std::numeric_limits<std::uint32_t>::max();

    void grow() {
        std::vector<std::uint32_t> old(table_.size() * 2, empty);
        old.swap(table_);
        const std::size_t count = builder_.mesh.vertex_count();
        const float* pos = builder_.mesh.positions.data();
        const std::size_t mask = table_.size() - 1;
        for (std::size_t v = 0; v < count; ++v) {
            std::uint32_t bits[3];
            std::memcpy(bits, pos + 3 * v, 12);
            std::uint64_t h = bits[0] * 0x9E3779B97F4A7C15ull;
            h ^= (h >> 29) + bits[1] * 0xC2B2AE3D27D4EB4Full;
            h ^= (h >> 31) + bits[2] * 0x165667B19E3779F9ull;
            h ^= h >> 32;
            std::size_t slot = h & mask;
            while (table_[slot] != empty) slot = (slot + 1) & mask;
            table_[slot] = static_cast<std::uint32_t>(v);
        }
    }

    const std::string& path_;
    MeshBuilder& builder_;
    std::vector<std::uint32_t> table_;
};

Mesh read_stl_binary(const std::string& path, const detail::FileBytes& file, std::uint32_t count) {
    MeshBuilder builder(path);
    Welder welder(path, builder, count / 2 + 16);
    builder.mesh.triangles.reserve(3 * std::size_t{count});
    const unsigned char* p = file.data.get() + 84;
    const bool swap = !detail::host_is_little_endian();
    for (std::uint32_t t = 0; t < count; ++t, p += 50) {
        float f[9];
        std::memcpy(f, p + 12, sizeof f);
        if (swap) detail::swap_bytes(f, 9, 4);
        std::int64_t corners[3];
        for (int c = 0; c < 3; ++c) corners[c] = welder.index(f[3 * c], f[3 * c + 1], f[3 * c + 2]);
        builder.add_polygon(corners, 3);
    }
    return builder.finish();
}

Mesh read_stl_ascii(const std::string& path, const detail::FileBytes& file) {
    const char* begin = reinterpret_cast<const char*>(file.data.get());
    const char* end = begin + file.size;
    MeshBuilder builder(path);
    Welder welder(path, builder, file.size / 256 + 16);
    TextCursor in(begin, end);
    std::vector<std::int64_t> loop;
    bool in_loop = false;
    bool ended = false;
    auto rest_of_line = [&]() {
        // Names after "solid" and "endsolid" may hold anything.
        const char* p = in.position();
        while (p < end && *p != '\n') ++p;
        in = TextCursor(p, end);
    };
    auto bad = [&](std::string_view what) {
        throw_input_error(path, "invalid ascii stl: " + std::string(what));
    };
    for (;;) {
        const std::string_view word = in.token();
        if (word.empty()) break;
        if (word == "solid" || word == "endsolid") {
            ended = word == "endsolid";
            rest_of_line();
        } else if (word == "facet") {
            if (in.token() != "normal") bad("expected 'normal' after 'facet'");
            float n;
            for (int c = 0; c < 3; ++c) {
                if (!in.number(n)) bad("invalid facet normal");
            }
        } else if (word == "outer") {
            if (in.token() != "loop") bad("expected 'loop' after 'outer'");
            loop.clear();
            in_loop = true;
        } else if (word == "vertex") {
            if (!in_loop) bad("vertex outside a loop");
            float xyz[3];
            for (float& c : xyz) {
                if (!in.number(c)) bad("invalid vertex");
            }
            loop.push_back(welder.index(xyz[0], xyz[1], xyz[2]));
        } else if (word == "endloop") {
            if (!in_loop) bad("endloop without loop");
            builder.add_polygon(loop.data(), loop.size());
            in_loop = false;
        } else if (word == "endfacet") {
            // nothing to do
        } else {
            bad("unexpected " + quote_text(word));
        }
    }
    if (in_loop) bad("truncated: unterminated loop");
    if (!ended) bad("truncated: no 'endsolid'");
    return builder.finish();
}

Mesh read_stl(const std::string& path, const detail::FileBytes& file) {
    if (file.size >= 84) {
        std::uint32_t count;
        std::memcpy(&count, file.data.get() + 80, 4);
        if (!detail::host_is_little_endian()) detail::swap_bytes(&count, 1, 4);
        if (file.size == 84 + 50 * std::uint64_t{count}) return read_stl_binary(path, file, count);
    }
    std::size_t i = 0;
    while (i < file.size && is_space(static_cast<char>(file.data[i]))) ++i;
    if (file.size - i >= 5 && std::memcmp(file.data.get() + i, "solid", 5) == 0)
        return read_stl_ascii(path, file);
    if (file.size < 84) throw_input_error(path, "not an stl file (too short)");
    std::uint32_t count;
    std::memcpy(&count, file.data.get() + 80, 4);
    if (!detail::host_is_little_endian()) detail::swap_bytes(&count, 1, 4);
    throw_input_error(path, "truncated binary stl: " + std::to_string(count) + " triangles need " +
                                std::to_string(84 + 50 * std::uint64_t{count}) + " bytes, file has " +
                                std::to_string(file.size));
}

// ---------------------------------------------------------------------------------------------
// OFF

Mesh read_off(const std::string& path, const detail::FileBytes& file) {
    const char* begin = reinterpret_cast<const char*>(file.data.get());
    LineReader lines(begin, begin + file.size);
    std::string_view line;
    // Next line with content, comments stripped.
    auto next_content = [&](std::string_view& out) {
        while (lines.next(line)) {
            out = strip_comment(line);
            LineFields probe(out);
            if (!probe.empty()) return true;
        }
        return false;
    };
    std::string_view content;
    if (!next_content(content)) throw_input_error(path, "not an off file (empty)");
    LineFields header(content);
    std::string_view magic = header.token();
    unsigned long long counts[3] = {0, 0, 0};
    int have = 0;
    auto read_counts = [&](LineFields& fields) {
        while (have < 3 && !fields.empty()) {
            if (!fields.number(counts[have])) throw_input_error(path, "invalid off counts");
            ++have;
        }
    };
    if (magic.size() >= 3 && magic.substr(magic.size() - 3) == "OFF") {
        const std::string_view prefix = magic.substr(0, magic.size() - 3);
        for (char c : prefix) {
            if (c == '4' || c == 'n') throw_input_error(path, "unsupported off variant " + quote_text(magic));
            if (c != 'S' && c != 'T' && c != 'C' && c != 'N') {
                throw_input_error(path, "not an off file (bad magic " + quote_text(magic) + ")");
            }
        }
        LineFields rest = header;
        if (!rest.empty()) {
            LineFields peek = rest;
            if (peek.token() == "BINARY") throw_input_error(path, "binary off is not supported");
        }
        read_counts(rest);
    } else {
        // The magic line is optional; the counts come first.
        LineFields probe(content);
        unsigned long long first;
        if (!probe.number(first)) throw_input_error(path, "not an off file (missing OFF magic)");
        LineFields again(content);
        read_counts(again);
    }
    while (have < 2) {
        if (!next_content(content)) throw_input_error(path, "truncated off file: missing counts");
        LineFields fields(content);
        read_counts(fields);
    }
    const unsigned long long nv = counts[0];
    const unsigned long long nf = counts[1];
    if (nv > file.size / 2 || nf > file.size / 2) {
        throw_input_error(path, "truncated off file: counts exceed the file size");
    }
    MeshBuilder builder(path);
    builder.mesh.positions.reserve(3 * nv);
    builder.mesh.triangles.reserve(3 * nf);
    for (unsigned long long v = 0; v < nv; ++v) {
        if (!next_content(content)) throw_input_error(path, "truncated off file: missing vertices");
        LineFields fields(content);
        float xyz[3];
        for (float& c : xyz) {
            if (!fields.number(c)) {
                throw_input_error(path, "invalid off vertex on line " + std::to_string(lines.line_number()));
            }
        }
        builder.add_position(xyz[0], xyz[1], xyz[2]);
    }
    std::vector<std::int64_t> corners;
    for (unsigned long long f = 0; f < nf; ++f) {
        if (!next_content(content)) throw_input_error(path, "truncated off file: missing faces");
        LineFields fields(content);
        unsigned long long n;
        if (!fields.number(n) || n > (1u << 20)) {
            throw_input_error(path, "invalid off face on line " + std::to_string(lines.line_number()));
        }
        corners.resize(n);
        for (auto& c : corners) {
            long long index;
            if (!fields.number(index)) {
                throw_input_error(path, "invalid off face on line " + std::to_string(lines.line_number()));
            }
            c = index;
        }
        builder.add_polygon(corners.data(), corners.size());
    }
    return builder.finish();
}

} // namespace

Mesh read_mesh(const std::string& path, MeshAttributes& attributes) {
    attributes = MeshAttributes();
    const std::string ext = detail::lowercase_extension(path);
    if (ext != ".ply" && ext != ".obj" && ext != ".stl" && ext != ".off" && ext != ".glb" && ext != ".vtp") {
        throw_input_error(path, "unknown mesh format (use .ply, .obj, .stl, .off, .glb or .vtp)");
    }
    const detail::InputFile input(path);
    const detail::FileBytes file = detail::read_all(input);
    if (ext == ".ply") return read_ply(path, file, attributes);
    if (ext == ".obj") return read_obj(path, file);
    if (ext == ".stl") return read_stl(path, file);
    if (ext == ".glb") return detail::read_glb(path, file);
    if (ext == ".vtp") return detail::read_vtp(path, file, attributes);
    return read_off(path, file);
}

Mesh read_mesh(const std::string& path) {
    MeshAttributes ignored;
    return read_mesh(path, ignored);
}

} // namespace warpcubes
