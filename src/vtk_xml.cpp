#include "vtk_xml.hpp"

#include <algorithm>
#include <charconv>
#include <cstring>
#include <limits>
#include <type_traits>

#include "file_util.hpp"

namespace warpcubes::detail {
namespace {

/// Walks the tags of an XML text, skipping text, comments and declarations.
class XmlScanner {
public:
    XmlScanner(const VtkXmlFile& file, const char* begin, const char* end)
        : file_(file), p_(begin), end_(end) {}

    /// Next tag at or after the cursor; false at the end.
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
                if (at == std::string_view::npos) file_.fail("unterminated markup");
                p_ += at + close.size();
                continue;
            }
            parse_tag(tag);
            return true;
        }
    }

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
            if (!done) file_.fail("unsupported character reference in an attribute");
        }
        return out;
    }

    void parse_tag(XmlTag& tag) {
        tag = XmlTag();
        tag.begin = p_;
        ++p_; // '<'
        if (p_ < end_ && *p_ == '/') {
            tag.closing = true;
            ++p_;
        }
        const char* name = p_;
        while (p_ < end_ && name_char(*p_)) ++p_;
        tag.name = std::string_view(name, static_cast<std::size_t>(p_ - name));
        if (tag.name.empty()) file_.fail("malformed tag");
        for (;;) {
            while (p_ < end_ && space(*p_)) ++p_;
            if (p_ >= end_) file_.fail("unterminated tag <" + std::string(tag.name) + ">");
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
                file_.fail("malformed attribute in <" + std::string(tag.name) + ">");
            ++p_;
            while (p_ < end_ && space(*p_)) ++p_;
            if (p_ >= end_ || (*p_ != '"' && *p_ != '\'')) file_.fail("unquoted attribute value");
            const char quote = *p_++;
            const char* value = p_;
            while (p_ < end_ && *p_ != quote) ++p_;
            if (p_ >= end_) file_.fail("unterminated attribute value");
            tag.attributes.emplace_back(
                k, unescape(std::string_view(value, static_cast<std::size_t>(p_ - value))));
            ++p_;
        }
        tag.end = p_;
    }

    const VtkXmlFile& file_;
    const char* p_;
    const char* end_;
};

/// The bytes of an array, read in order: raw, or decoded from base64 four characters at a time
/// (whitespace skipped; a quad with padding gives fewer bytes, so that separately encoded parts,
/// as VTK writes a header and its data, decode one after the other).
class ByteStream {
public:
    ByteStream(const VtkXmlFile& file, const std::string& name, const char* begin, const char* end,
               bool base64)
        : file_(file), name_(name), p_(begin), end_(end), base64_(base64) {}

    /// At most this many bytes are left (for bounds before allocating).
    std::uint64_t most_left() const {
        const auto chars = std::uint64_t(end_ - p_);
        return base64_ ? chars / 4 * 3 + held_count_ : chars;
    }

    void read(unsigned char* dst, std::uint64_t n) {
        if (n == 0) return; // (dst may then be null: an empty block)
        if (!base64_) {
            if (n > std::uint64_t(end_ - p_)) file_.fail(name_ + " is truncated");
            std::memcpy(dst, p_, static_cast<std::size_t>(n));
            p_ += n;
            return;
        }
        while (n > 0) {
            if (held_at_ == held_count_) decode_quad();
            const std::size_t take = std::min<std::uint64_t>(n, held_count_ - held_at_);
            std::memcpy(dst, held_ + held_at_, take);
            held_at_ += take;
            dst += take;
            n -= take;
        }
    }

    std::uint64_t word(bool wide, bool swap) {
        if (wide) {
            std::uint64_t v = 0;
            read(reinterpret_cast<unsigned char*>(&v), 8);
            if (swap) swap_bytes(&v, 1, 8);
            return v;
        }
        std::uint32_t v = 0;
        read(reinterpret_cast<unsigned char*>(&v), 4);
        if (swap) swap_bytes(&v, 1, 4);
        return v;
    }

private:
    static int sextet(char c) {
        if (c >= 'A' && c <= 'Z') return c - 'A';
        if (c >= 'a' && c <= 'z') return c - 'a' + 26;
        if (c >= '0' && c <= '9') return c - '0' + 52;
        if (c == '+') return 62;
        if (c == '/') return 63;
        return -1;
    }

    void decode_quad() {
        char quad[4];
        int got = 0;
        while (got < 4) {
            if (p_ >= end_) file_.fail(name_ + " is truncated");
            const char c = *p_++;
            if (c == ' ' || c == '\t' || c == '\n' || c == '\r') continue;
            quad[got++] = c;
        }
        int v[4];
        for (int i = 0; i < 4; ++i) {
            v[i] = quad[i] == '=' && i >= 2 ? 0 : sextet(quad[i]);
            if (v[i] < 0) file_.fail(name_ + " holds a character that is not base64");
        }
        const int pads = (quad[3] == '=') + (quad[2] == '=');
        if (quad[2] == '=' && quad[3] != '=') file_.fail(name_ + " holds misplaced base64 padding");
        const std::uint32_t bits = std::uint32_t(v[0]) << 18 | std::uint32_t(v[1]) << 12 |
                                   std::uint32_t(v[2]) << 6 | std::uint32_t(v[3]);
        held_[0] = static_cast<unsigned char>(bits >> 16);
        held_[1] = static_cast<unsigned char>(bits >> 8);
        held_[2] = static_cast<unsigned char>(bits);
        held_count_ = std::size_t(3 - pads);
        held_at_ = 0;
    }

    const VtkXmlFile& file_;
    const std::string& name_;
    const char* p_;
    const char* end_;
    bool base64_;
    unsigned char held_[3]{};
    std::size_t held_count_ = 0, held_at_ = 0;
};

bool is_space(char c) {
    return c == ' ' || c == '\t' || c == '\n' || c == '\r';
}

template <class S> S load(const unsigned char* p) {
    S v;
    std::memcpy(&v, p, sizeof(S));
    return v;
}

/// One value of VTK type `type` at p (host byte order) as T.
template <class T> T decode(std::string_view type, const unsigned char* p) {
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

} // namespace

std::size_t vtk_type_size(std::string_view type) {
    if (type == "Int8" || type == "UInt8") return 1;
    if (type == "Int16" || type == "UInt16") return 2;
    if (type == "Int32" || type == "UInt32" || type == "Float32") return 4;
    if (type == "Int64" || type == "UInt64" || type == "Float64") return 8;
    return 0;
}

std::uint64_t parse_count(const VtkXmlFile& file, const XmlTag& tag, std::string_view key,
                          std::uint64_t fallback) {
    const std::string* v = tag.attribute(key);
    if (v == nullptr) return fallback;
    std::uint64_t n = 0;
    const auto r = std::from_chars(v->data(), v->data() + v->size(), n);
    if (r.ec != std::errc() || r.ptr != v->data() + v->size())
        file.fail("attribute " + std::string(key) + " is not a non-negative integer");
    return n;
}

void VtkXmlFile::fail(const std::string& what) const {
    throw_input_error(path_, "invalid " + kind_ + ": " + what);
}

VtkXmlFile::VtkXmlFile(const std::string& path, const char* begin, const char* end, std::string_view dataset,
                       std::string_view kind, bool several_pieces)
    : path_(path), kind_(kind), begin_(begin), end_(end) {
    XmlScanner scanner(*this, begin, end);
    XmlTag tag;
    bool have_file = false, have_dataset = false, in_piece = false;
    int pieces = 0;
    std::string section;
    while (scanner.next_tag(tag)) {
        if (!have_file) {
            if (tag.name != "VTKFile" || tag.closing) fail("the root element is not VTKFile");
            const std::string* type = tag.attribute("type");
            if (type == nullptr || *type != dataset) fail("VTKFile type is not " + std::string(dataset));
            if (const std::string* compressor = tag.attribute("compressor")) {
                if (*compressor != "vtkZLibDataCompressor")
                    fail("compressor '" + *compressor + "' is not supported (only vtkZLibDataCompressor)");
                zlib_ = true;
            }
            const std::string* order = tag.attribute("byte_order");
            swap_ = (order != nullptr && *order == "BigEndian") == host_is_little_endian();
            const std::string* header = tag.attribute("header_type");
            if (header != nullptr && *header != "UInt32" && *header != "UInt64")
                fail("unsupported header_type '" + *header + "'");
            header64_ = header != nullptr && *header == "UInt64";
            have_file = true;
            continue;
        }
        if (tag.name == dataset && !tag.closing && !have_dataset) {
            dataset_ = tag;
            have_dataset = true;
            continue;
        }
        if (tag.name == "Piece") {
            if (tag.closing) {
                in_piece = false;
                continue;
            }
            if (++pieces > 1 && !several_pieces) fail("more than one piece is not supported");
            if (pieces == 1) piece_ = tag;
            pieces_.push_back(tag);
            in_piece = !tag.self_closing;
            continue;
        }
        if (tag.name == "AppendedData" && !tag.closing) {
            const std::string* encoding = tag.attribute("encoding");
            if (encoding == nullptr || (*encoding != "raw" && *encoding != "base64"))
                fail("AppendedData encoding must be raw or base64");
            appended_base64_ = *encoding == "base64";
            const char* p = tag.end;
            while (p < end_ && *p != '_') {
                if (!is_space(*p)) fail("AppendedData lacks its '_' marker");
                ++p;
            }
            if (p >= end_) fail("AppendedData lacks its '_' marker");
            appended_ = p + 1;
            break; // raw bytes may follow: no more markup to read
        }
        if (!in_piece) continue;
        if (tag.name == "DataArray") {
            if (tag.closing) continue;
            VtkDataArray a;
            a.section = section;
            if (const std::string* v = tag.attribute("Name")) a.name = *v;
            if (const std::string* v = tag.attribute("type")) a.type = *v;
            a.format = tag.attribute("format") ? *tag.attribute("format") : "ascii";
            a.components = parse_count(*this, tag, "NumberOfComponents", 1);
            a.offset = parse_count(*this, tag, "offset", 0);
            if (!tag.self_closing) {
                // The values are the text directly inside, outside the elements nested there (VTK 9
                // writes InformationKey elements after them): the first stretch of it that is not
                // blank.
                const char* text = tag.end;
                int depth = 0;
                XmlTag inner;
                for (;;) {
                    if (!scanner.next_tag(inner)) fail("DataArray " + a.name + " is not closed");
                    if (depth == 0 && a.text.empty()) {
                        const std::string_view stretch(text, static_cast<std::size_t>(inner.begin - text));
                        if (std::any_of(stretch.begin(), stretch.end(), [](char c) { return !is_space(c); }))
                            a.text = stretch;
                    }
                    if (inner.name == "DataArray") {
                        if (!inner.closing || depth != 0) fail("DataArray " + a.name + " is not closed");
                        break;
                    }
                    if (inner.closing) {
                        if (--depth < 0) fail("DataArray " + a.name + " is not closed");
                    } else if (!inner.self_closing) {
                        ++depth;
                    }
                    text = inner.end;
                }
            }
            arrays_.push_back(std::move(a));
            continue;
        }
        if (tag.closing) {
            section.clear();
        } else if (!tag.self_closing) {
            section = std::string(tag.name);
            elements_.push_back(tag);
        }
    }
    if (!have_file) fail("no VTKFile element");
    if (!have_dataset) fail("no " + std::string(dataset) + " element");
}

std::uint64_t VtkXmlFile::most_value_bytes() const {
    return zlib_ ? file_size() * max_deflate_ratio : file_size();
}

const XmlTag* VtkXmlFile::element(std::string_view name) const {
    for (const XmlTag& t : elements_)
        if (t.name == name) return &t;
    return nullptr;
}

const VtkDataArray* VtkXmlFile::find(std::string_view section, std::string_view name) const {
    for (const VtkDataArray& a : arrays_)
        if (a.section == section && (name.empty() || a.name == name)) return &a;
    return nullptr;
}

void VtkXmlFile::raw_values(const VtkDataArray& array, std::uint64_t count, void* dst) const {
    const std::size_t size = vtk_type_size(array.type);
    if (size == 0) fail("unsupported data type '" + array.type + "' of " + array.name);
    const char* from = nullptr;
    const char* to = nullptr;
    bool base64 = false;
    if (array.format == "binary") {
        from = array.text.data(), to = array.text.data() + array.text.size(), base64 = true;
    } else if (array.format == "appended") {
        if (appended_ == nullptr) fail("appended data array without AppendedData");
        if (array.offset > std::uint64_t(end_ - appended_))
            fail(array.name + " is truncated (it starts past the end of the file)");
        from = appended_ + array.offset, to = end_, base64 = appended_base64_;
    } else {
        fail("data array format '" + array.format + "' is not supported");
    }
    ByteStream in(*this, array.name, from, to, base64);
    // The values' bytes, checked against what can be there before they are read or inflated.
    if (count > std::numeric_limits<std::uint64_t>::max() / size) fail(array.name + " is too large");
    const std::uint64_t bytes = count * size;
    auto* out = static_cast<unsigned char*>(dst);
    if (!zlib_) {
        const std::uint64_t stored = in.word(header64_, swap_);
        if (stored % size != 0 || stored / size != count)
            fail(array.name + " holds " + std::to_string(stored / size) + " values, expected " +
                 std::to_string(count));
        if (bytes > in.most_left()) fail(array.name + " is truncated");
        in.read(out, bytes);
    } else {
        // Blocks: their number, the size of each but the last, the last's (0: a full one), then
        // the compressed size of each, then the blocks.
        const std::uint64_t blocks = in.word(header64_, swap_), block = in.word(header64_, swap_),
                            last = in.word(header64_, swap_);
        const std::uint64_t last_size = last == 0 ? block : last;
        const bool sizes_fit = blocks == 0 ? bytes == 0
                                           : block > 0 && last_size <= block && blocks - 1 <= bytes / block &&
                                                 (blocks - 1) * block + last_size == bytes;
        if (!sizes_fit)
            fail(array.name + ": the compressed blocks do not hold " + std::to_string(count) + " values");
        if (blocks > in.most_left() / (header64_ ? 8 : 4)) fail(array.name + " is truncated");
        std::vector<std::uint64_t> compressed(static_cast<std::size_t>(blocks));
        for (std::uint64_t& c : compressed) c = in.word(header64_, swap_);
        std::vector<unsigned char> buffer;
        for (std::uint64_t b = 0; b < blocks; ++b) {
            const std::uint64_t c = compressed[std::size_t(b)];
            if (c > in.most_left()) fail(array.name + " is truncated");
            buffer.resize(static_cast<std::size_t>(c));
            in.read(buffer.data(), c);
            const std::uint64_t n = b + 1 == blocks ? last_size : block;
            inflate_exact(path_ + ": " + array.name, buffer.data(), buffer.size(), 0, out + b * block,
                          static_cast<std::size_t>(n));
        }
    }
    if (swap_ && size > 1) swap_bytes(dst, static_cast<std::size_t>(count), size);
}

template <class T> std::vector<T> VtkXmlFile::values(const VtkDataArray& array, std::uint64_t count) const {
    const std::size_t size = vtk_type_size(array.type);
    if (size == 0) fail("unsupported data type '" + array.type + "' of " + array.name);
    if constexpr (std::is_integral_v<T>) {
        if (array.type.starts_with("Float")) fail(array.name + " must hold integers");
    }
    std::vector<T> out;
    if (array.format == "ascii") {
        const char* p = array.text.data();
        const char* end = p + array.text.size();
        if (count > array.text.size()) fail(array.name + " has fewer values than expected");
        out.reserve(static_cast<std::size_t>(count));
        while (true) {
            while (p < end && is_space(*p)) ++p;
            if (p >= end) break;
            T v{};
            const auto r = std::from_chars(p, end, v);
            if (r.ec != std::errc()) fail("invalid ascii value in " + array.name);
            p = r.ptr;
            out.push_back(v);
        }
        if (out.size() != count)
            fail(array.name + " holds " + std::to_string(out.size()) + " values, expected " +
                 std::to_string(count));
        return out;
    }
    // Raw values first (bounded by what the file can hold).
    if (count > most_value_bytes() / size) fail(array.name + " is truncated");
    std::vector<unsigned char> raw(static_cast<std::size_t>(count * size));
    raw_values(array, count, raw.data());
    out.resize(static_cast<std::size_t>(count));
    for (std::size_t i = 0; i < out.size(); ++i) out[i] = decode<T>(array.type, raw.data() + i * size);
    return out;
}

template std::vector<double> VtkXmlFile::values<double>(const VtkDataArray&, std::uint64_t) const;
template std::vector<std::int64_t> VtkXmlFile::values<std::int64_t>(const VtkDataArray&, std::uint64_t) const;

} // namespace warpcubes::detail
