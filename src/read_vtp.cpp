// VTK XML PolyData (.vtp) reader: one piece's Points, Polys (fan-triangulated), PointData "Normals"
// and CellData "B" / "min_angle_deg". Data arrays may be ascii or appended raw, uncompressed; every
// count is checked against the bytes actually present before anything is allocated.
#include <charconv>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>
#include <string>
#include <string_view>
#include <type_traits>
#include <vector>

#include "read_mesh_detail.hpp"

namespace warpcubes::detail {
namespace {

struct XmlTag {
    std::string_view name;
    bool closing = false;      // </name>
    bool self_closing = false; // <name ... />
    std::vector<std::pair<std::string_view, std::string>> attributes;
    const char* end = nullptr; // just after '>'

    const std::string* attribute(std::string_view key) const {
        for (const auto& [k, v] : attributes) {
            if (k == key) return &v;
        }
        return nullptr;
    }
};

struct DataArray {
    std::string section; // Points, PointData, CellData, Polys, ...
    std::string name, type, format;
    std::uint64_t components = 1;
    std::uint64_t offset = 0;
    std::string_view text; // ascii content
};

class VtpParser {
public:
    VtpParser(const std::string& path, const char* begin, const char* end)
        : path_(path), begin_(begin), p_(begin), end_(end) {}

    [[noreturn]] void fail(const std::string& what) const {
        throw_input_error(path_, "invalid vtp: " + what);
    }

    /// Next tag at or after the cursor, skipping text, comments, declarations; false at the end.
    bool next_tag(XmlTag& tag) {
        for (;;) {
            const void* lt = std::memchr(p_, '<', static_cast<std::size_t>(end_ - p_));
            if (lt == nullptr) return false;
            p_ = static_cast<const char*>(lt);
            const std::string_view rest(p_, static_cast<std::size_t>(end_ - p_));
            if (rest.starts_with("<?") || rest.starts_with("<!--") || rest.starts_with("<!")) {
                const std::string_view close = rest.starts_with("<?")     ? "?>"
                                               : rest.starts_with("<!--") ? "-->"
                                                                          : ">";
                const std::size_t at = rest.find(close);
                if (at == std::string_view::npos) fail("unterminated markup");
                p_ += at + close.size();
                continue;
            }
            parse_tag(tag);
            return true;
        }
    }

    const char* position() const { return p_; }
    void seek(const char* p) { p_ = p; }
    const char* begin() const { return begin_; }
    const char* end() const { return end_; }

private:
    static bool name_char(char c) {
        return (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') || c == '_' ||
               c == '-' || c == ':' || c == '.';
    }
    static bool space(char c) { return c == ' ' || c == '\t' || c == '\n' || c == '\r'; }

    std::string unescape(std::string_view v) const {
        std::string out;
        for (std::size_t i = 0; i < v.size(); ++i) {
            if (v[i] != '&') {
                out += v[i];
                continue;
            }
            static const std::pair<std::string_view, char> entities[] = {
                {"&amp;", '&'}, {"&lt;", '<'}, {"&gt;", '>'}, {"&quot;", '"'}, {"&apos;", '\''}};
            bool done = false;
            for (const auto& [text, c] : entities) {
                if (v.substr(i).starts_with(text)) {
                    out += c;
                    i += text.size() - 1;
                    done = true;
                    break;
                }
            }
            if (!done) fail("unsupported character reference in an attribute");
        }
        return out;
    }

    void parse_tag(XmlTag& tag) {
        tag = XmlTag();
        ++p_; // '<'
        if (p_ < end_ && *p_ == '/') {
            tag.closing = true;
            ++p_;
        }
        const char* name = p_;
        while (p_ < end_ && name_char(*p_)) ++p_;
        tag.name = std::string_view(name, static_cast<std::size_t>(p_ - name));
        if (tag.name.empty()) fail("malformed tag");
        for (;;) {
            while (p_ < end_ && space(*p_)) ++p_;
            if (p_ >= end_) fail("unterminated tag <" + std::string(tag.name) + ">");
            if (*p_ == '>') {
                ++p_;
                break;
            }
            if (*p_ == '/' && p_ + 1 < end_ && p_[1] == '>') {
                tag.self_closing = true;
                p_ += 2;
                break;
            }
            const char* key = p_;
            while (p_ < end_ && name_char(*p_)) ++p_;
            const std::string_view k(key, static_cast<std::size_t>(p_ - key));
            while (p_ < end_ && space(*p_)) ++p_;
            if (k.empty() || p_ >= end_ || *p_ != '=')
                fail("malformed attribute in <" + std::string(tag.name) + ">");
            ++p_;
            while (p_ < end_ && space(*p_)) ++p_;
            if (p_ >= end_ || (*p_ != '"' && *p_ != '\'')) fail("unquoted attribute value");
            const char quote = *p_++;
            const char* value = p_;
            while (p_ < end_ && *p_ != quote) ++p_;
            if (p_ >= end_) fail("unterminated attribute value");
            tag.attributes.emplace_back(
                k, unescape(std::string_view(value, static_cast<std::size_t>(p_ - value))));
            ++p_;
        }
        tag.end = p_;
    }

    const std::string& path_;
    const char* begin_;
    const char* p_;
    const char* end_;
};

std::uint64_t parse_count(const VtpParser& parser, const XmlTag& tag, std::string_view key,
                          std::uint64_t fallback) {
    const std::string* v = tag.attribute(key);
    if (v == nullptr) return fallback;
    std::uint64_t n = 0;
    const auto r = std::from_chars(v->data(), v->data() + v->size(), n);
    if (r.ec != std::errc() || r.ptr != v->data() + v->size())
        parser.fail("attribute " + std::string(key) + " is not a non-negative integer");
    return n;
}

std::size_t type_size(std::string_view type) {
    if (type == "Int8" || type == "UInt8") return 1;
    if (type == "Int16" || type == "UInt16") return 2;
    if (type == "Int32" || type == "UInt32" || type == "Float32") return 4;
    if (type == "Int64" || type == "UInt64" || type == "Float64") return 8;
    return 0;
}

/// Decodes values of a data array to T (double or std::int64_t).
class ArrayDecoder {
public:
    ArrayDecoder(const VtpParser& parser, bool big_endian, bool header64, const char* appended)
        : parser_(parser), swap_(big_endian == host_is_little_endian()), header64_(header64),
          appended_(appended) {}

    /// Exactly `count` values of `array` as T; throws when the array holds another number.
    template <class T> std::vector<T> values(const DataArray& array, std::uint64_t count) const {
        const std::size_t size = type_size(array.type);
        if (size == 0) parser_.fail("unsupported data type '" + array.type + "' of " + array.name);
        if constexpr (std::is_integral_v<T>) {
            if (array.type.starts_with("Float")) parser_.fail(array.name + " must hold integers");
        }
        std::vector<T> out;
        if (array.format == "ascii") {
            const char* p = array.text.data();
            const char* end = p + array.text.size();
            if (count > array.text.size()) parser_.fail(array.name + " has fewer values than expected");
            out.reserve(static_cast<std::size_t>(count));
            while (true) {
                while (p < end && (*p == ' ' || *p == '\t' || *p == '\n' || *p == '\r')) ++p;
                if (p >= end) break;
                T v{};
                const auto r = std::from_chars(p, end, v);
                if (r.ec != std::errc()) parser_.fail("invalid ascii value in " + array.name);
                p = r.ptr;
                out.push_back(v);
            }
            if (out.size() != count)
                parser_.fail(array.name + " holds " + std::to_string(out.size()) + " values, expected " +
                             std::to_string(count));
            return out;
        }
        if (array.format != "appended")
            parser_.fail("data array format '" + array.format +
                         "' is not supported (use ascii or appended raw)");
        if (appended_ == nullptr) parser_.fail("appended data array without AppendedData");
        const std::size_t available = static_cast<std::size_t>(parser_.end() - appended_);
        const std::size_t header = header64_ ? 8 : 4;
        if (array.offset > available || available - array.offset < header)
            parser_.fail(array.name + " is truncated (it starts past the end of the file)");
        const unsigned char* p = reinterpret_cast<const unsigned char*>(appended_ + array.offset);
        std::uint64_t bytes = 0;
        if (header64_) {
            std::memcpy(&bytes, p, 8);
            if (swap_) swap_bytes(&bytes, 1, 8);
        } else {
            std::uint32_t b32;
            std::memcpy(&b32, p, 4);
            if (swap_) swap_bytes(&b32, 1, 4);
            bytes = b32;
        }
        p += header;
        if (bytes > available - array.offset - header) parser_.fail(array.name + " is truncated");
        if (bytes % size != 0 || bytes / size != count)
            parser_.fail(array.name + " holds " + std::to_string(bytes / size) + " values, expected " +
                         std::to_string(count));
        out.resize(static_cast<std::size_t>(count));
        for (std::size_t i = 0; i < out.size(); ++i, p += size) out[i] = decode<T>(array.type, p);
        return out;
    }

private:
    template <class S> S load(const unsigned char* p) const {
        S v;
        std::memcpy(&v, p, sizeof(S));
        if (swap_) swap_bytes(&v, 1, sizeof(S));
        return v;
    }
    template <class T> T decode(std::string_view type, const unsigned char* p) const {
        if (type == "Float32") return static_cast<T>(load<float>(p));
        if (type == "Float64") return static_cast<T>(load<double>(p));
        if (type == "Int8") return static_cast<T>(load<std::int8_t>(p));
        if (type == "UInt8") return static_cast<T>(load<std::uint8_t>(p));
        if (type == "Int16") return static_cast<T>(load<std::int16_t>(p));
        if (type == "UInt16") return static_cast<T>(load<std::uint16_t>(p));
        if (type == "Int32") return static_cast<T>(load<std::int32_t>(p));
        if (type == "UInt32") return static_cast<T>(load<std::uint32_t>(p));
        if (type == "Int64") return static_cast<T>(load<std::int64_t>(p));
        const std::uint64_t u = load<std::uint64_t>(p);
        if constexpr (std::is_integral_v<T>) {
            if (u > static_cast<std::uint64_t>(std::numeric_limits<std::int64_t>::max())) return -1;
        }
        return static_cast<T>(u);
    }

    const VtpParser& parser_;
    bool swap_;
    bool header64_;
    const char* appended_;
};

} // namespace

Mesh read_vtp(const std::string& path, const FileBytes& file, MeshAttributes& attributes) {
    const char* begin = reinterpret_cast<const char*>(file.data.get());
    VtpParser parser(path, begin, begin + file.size);
    XmlTag tag;
    bool have_file = false, in_piece = false, big_endian = false, header64 = false;
    int pieces = 0;
    std::uint64_t points = 0, verts = 0, lines = 0, strips = 0, polys = 0;
    std::string section;
    std::vector<DataArray> arrays;
    const char* appended = nullptr;
    while (parser.next_tag(tag)) {
        if (!have_file) {
            if (tag.name != "VTKFile" || tag.closing) parser.fail("the root element is not VTKFile");
            const std::string* type = tag.attribute("type");
            if (type == nullptr || *type != "PolyData") parser.fail("VTKFile type is not PolyData");
            if (tag.attribute("compressor") != nullptr) parser.fail("compressed data is not supported");
            const std::string* order = tag.attribute("byte_order");
            big_endian = order != nullptr && *order == "BigEndian";
            const std::string* header = tag.attribute("header_type");
            if (header != nullptr && *header != "UInt32" && *header != "UInt64")
                parser.fail("unsupported header_type '" + *header + "'");
            header64 = header != nullptr && *header == "UInt64";
            have_file = true;
            continue;
        }
        if (tag.name == "Piece") {
            if (tag.closing) {
                in_piece = false;
                continue;
            }
            if (++pieces > 1) parser.fail("more than one piece is not supported");
            points = parse_count(parser, tag, "NumberOfPoints", 0);
            verts = parse_count(parser, tag, "NumberOfVerts", 0);
            lines = parse_count(parser, tag, "NumberOfLines", 0);
            strips = parse_count(parser, tag, "NumberOfStrips", 0);
            polys = parse_count(parser, tag, "NumberOfPolys", 0);
            if (strips > 0) parser.fail("triangle strips are not supported");
            in_piece = !tag.self_closing;
            continue;
        }
        if (tag.name == "AppendedData" && !tag.closing) {
            const std::string* encoding = tag.attribute("encoding");
            if (encoding == nullptr || *encoding != "raw") parser.fail("only raw appended data is supported");
            const char* p = tag.end;
            while (p < parser.end() && *p != '_') {
                if (*p != ' ' && *p != '\t' && *p != '\n' && *p != '\r')
                    parser.fail("AppendedData lacks its '_' marker");
                ++p;
            }
            if (p >= parser.end()) parser.fail("AppendedData lacks its '_' marker");
            appended = p + 1;
            break; // raw bytes follow: no more markup to read
        }
        if (!in_piece) continue;
        if (tag.name == "DataArray") {
            if (tag.closing) continue;
            DataArray a;
            a.section = section;
            if (const std::string* v = tag.attribute("Name")) a.name = *v;
            if (const std::string* v = tag.attribute("type")) a.type = *v;
            a.format = tag.attribute("format") ? *tag.attribute("format") : "ascii";
            a.components = parse_count(parser, tag, "NumberOfComponents", 1);
            a.offset = parse_count(parser, tag, "offset", 0);
            if (!tag.self_closing) {
                const char* text = tag.end;
                XmlTag close;
                if (!parser.next_tag(close) || close.name != "DataArray" || !close.closing)
                    parser.fail("DataArray " + a.name + " is not closed");
                // The closing tag starts where the text ends.
                const std::string_view rest(text, static_cast<std::size_t>(close.end - text));
                a.text = rest.substr(0, rest.rfind("</"));
            }
            arrays.push_back(std::move(a));
            continue;
        }
        if (tag.closing)
            section.clear();
        else if (!tag.self_closing)
            section = std::string(tag.name);
    }
    if (!have_file) parser.fail("no VTKFile element");

    const ArrayDecoder decoder(parser, big_endian, header64, appended);
    auto find = [&](std::string_view sec, std::string_view name) -> const DataArray* {
        for (const DataArray& a : arrays) {
            if (a.section == sec && (name.empty() || a.name == name)) return &a;
        }
        return nullptr;
    };
    Mesh mesh;
    if (points > std::numeric_limits<std::uint32_t>::max()) parser.fail("too many points");
    if (points > file.size || polys > file.size) parser.fail("counts exceed the file size");
    if (points > 0) {
        const DataArray* p = find("Points", "");
        if (p == nullptr) parser.fail("no Points array");
        if (p->components != 3) parser.fail("Points do not have 3 components");
        const std::vector<double> xyz = decoder.values<double>(*p, 3 * points);
        mesh.positions.resize(xyz.size());
        for (std::size_t i = 0; i < xyz.size(); ++i) {
            mesh.positions[i] = static_cast<float>(xyz[i]);
            if (!std::isfinite(mesh.positions[i])) throw_input_error(path, "non-finite vertex coordinate");
        }
        if (const DataArray* n = find("PointData", "Normals"); n != nullptr && n->components == 3) {
            const std::vector<double> nrm = decoder.values<double>(*n, 3 * points);
            mesh.normals.assign(nrm.begin(), nrm.end());
        }
    }
    if (polys > 0) {
        const DataArray* connectivity = find("Polys", "connectivity");
        const DataArray* offsets = find("Polys", "offsets");
        if (connectivity == nullptr || offsets == nullptr) parser.fail("Polys lack connectivity or offsets");
        const std::vector<std::int64_t> ends = decoder.values<std::int64_t>(*offsets, polys);
        const std::uint64_t total = static_cast<std::uint64_t>(std::max<std::int64_t>(0, ends.back()));
        if (total > file.size) parser.fail("offsets exceed the file size");
        const std::vector<std::int64_t> ids = decoder.values<std::int64_t>(*connectivity, total);
        const std::size_t first_cell = static_cast<std::size_t>(verts + lines);
        const std::uint64_t cells = verts + lines + polys;
        std::vector<double> b, angle;
        if (const DataArray* a = find("CellData", "B")) b = decoder.values<double>(*a, cells);
        if (const DataArray* a = find("CellData", "min_angle_deg")) angle = decoder.values<double>(*a, cells);
        std::int64_t start = 0;
        for (std::size_t f = 0; f < ends.size(); ++f) {
            const std::int64_t end = ends[f];
            if (end < start || static_cast<std::uint64_t>(end) > total)
                parser.fail("offsets are not increasing");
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
