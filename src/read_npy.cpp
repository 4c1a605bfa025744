// NumPy .npy volumes.
//
// Array axis k is volume axis k (as scikit-image does): element [i][j][k] is sample (i, j, k). A
// Fortran-ordered array is therefore already x-fastest and is viewed as it is; a C-ordered array is
// transposed into the volume.
#include <algorithm>
#include <cstring>
#include <memory>
#include <string_view>
#include <vector>

#include "file_util.hpp"
#include "warpcubes/read_volume.hpp"

namespace warpcubes {
namespace {

using detail::throw_input_error;

struct NpyHeader {
    std::string descr;
    bool fortran_order = false;
    std::vector<std::size_t> shape;
    bool has_descr = false;
    bool has_order = false;
    bool has_shape = false;
};

/// Parses the Python dict literal of an .npy header.
class HeaderParser {
public:
    HeaderParser(const std::string& path, std::string_view text) : path_(path), text_(text) {}

    NpyHeader parse() {
        NpyHeader header;
        skip_space();
        expect('{');
        for (;;) {
            skip_space();
            if (peek() == '}') {
                ++pos_;
                break;
            }
            const std::string key = parse_string();
            skip_space();
            expect(':');
            skip_space();
            if (key == "descr") {
                if (peek() != '\'' && peek() != '"') {
                    throw_input_error(path_, "unsupported dtype: structured arrays are not supported");
                }
                header.descr = parse_string();
                header.has_descr = true;
            } else if (key == "fortran_order") {
                header.fortran_order = parse_bool();
                header.has_order = true;
            } else if (key == "shape") {
                header.shape = parse_shape();
                header.has_shape = true;
            } else {
                skip_value(0);
            }
            skip_space();
            if (peek() == ',') {
                ++pos_;
            } else if (peek() != '}') {
                fail("expected ',' or '}'");
            }
        }
        skip_space();
        if (pos_ != text_.size()) fail("unexpected text after the dictionary");
        if (!header.has_descr) fail("missing 'descr'");
        if (!header.has_order) fail("missing 'fortran_order'");
        if (!header.has_shape) fail("missing 'shape'");
        return header;
    }

private:
    [[noreturn]] void fail(const std::string& what) const {
        throw_input_error(path_, "invalid npy header: " + what);
    }
    char peek() const { return pos_ < text_.size() ? text_[pos_] : '\0'; }
    void skip_space() {
        while (pos_ < text_.size() &&
               (text_[pos_] == ' ' || text_[pos_] == '\t' || text_[pos_] == '\n' || text_[pos_] == '\r')) {
            ++pos_;
        }
    }
    void expect(char c) {
        if (peek() != c) fail(std::string("expected '") + c + "'");
        ++pos_;
    }
    std::string parse_string() {
        const char q = peek();
        if (q != '\'' && q != '"') fail("expected a quoted string");
        ++pos_;
        const std::size_t end = text_.find(q, pos_);
        if (end == std::string_view::npos) fail("unterminated string");
        std::string s(text_.substr(pos_, end - pos_));
        pos_ = end + 1;
        return s;
    }
    bool match_word(std::string_view word) {
        if (text_.substr(pos_, word.size()) != word) return false;
        pos_ += word.size();
        return true;
    }
    bool parse_bool() {
        if (match_word("True")) return true;
        if (match_word("False")) return false;
        fail("'fortran_order' must be True or False");
    }
    std::size_t parse_integer() {
        const std::size_t start = pos_;
        std::size_t value = 0;
        while (pos_ < text_.size() && text_[pos_] >= '0' && text_[pos_] <= '9') {
            const std::size_t digit = static_cast<std::size_t>(text_[pos_] - '0');
            if (!detail::checked_mul(value, 10, value) || !detail::checked_add(value, digit, value)) {
                fail("shape value is too large");
            }
            ++pos_;
        }
        if (pos_ == start) fail("expected a non-negative integer in 'shape'");
        if (peek() == 'L') ++pos_; // Python 2 long literal
        return value;
    }
    std::vector<std::size_t> parse_shape() {
        expect('(');
        std::vector<std::size_t> shape;
        for (;;) {
            skip_space();
            if (peek() == ')') {
                ++pos_;
                return shape;
            }
            if (shape.size() >= 64) fail("too many dimensions in 'shape'");
            shape.push_back(parse_integer());
            skip_space();
            if (peek() == ',') {
                ++pos_;
            } else if (peek() != ')') {
                fail("expected ',' or ')' in 'shape'");
            }
        }
    }
    void skip_value(int depth) {
        if (depth > 32) fail("nesting too deep");
        const char c = peek();
        if (c == '\'' || c == '"') {
            parse_string();
            return;
        }
        if (c == '(' || c == '[' || c == '{') {
            const char close = c == '(' ? ')' : c == '[' ? ']' : '}';
            ++pos_;
            for (;;) {
                skip_space();
                if (peek() == close) {
                    ++pos_;
                    return;
                }
                skip_value(depth + 1);
                skip_space();
                if (peek() == ':' || peek() == ',')
                    ++pos_;
                else if (peek() != close)
                    fail("malformed value");
            }
        }
        const std::size_t start = pos_;
        while (pos_ < text_.size() &&
               std::string_view(" \t\r\n,:)]}").find(text_[pos_]) == std::string_view::npos) {
            ++pos_;
        }
        if (pos_ == start) fail("malformed value");
    }

    const std::string& path_;
    std::string_view text_;
    std::size_t pos_ = 0;
};

struct DType {
    ScalarType type;
    bool big_endian;
};

DType parse_descr(const std::string& path, const std::string& descr) {
    std::string_view code = descr;
    bool big = !detail::host_is_little_endian();
    if (!code.empty() && (code[0] == '<' || code[0] == '>' || code[0] == '|' || code[0] == '=')) {
        if (code[0] == '<') big = false;
        if (code[0] == '>') big = true;
        code.remove_prefix(1);
    }
    struct Code {
        const char* name;
        ScalarType type;
    };
    static const Code codes[] = {
        {"u1", ScalarType::u8},  {"b1", ScalarType::u8},  {"i1", ScalarType::i8},
        {"u2", ScalarType::u16}, {"i2", ScalarType::i16}, {"u4", ScalarType::u32},
        {"i4", ScalarType::i32}, {"f4", ScalarType::f32}, {"f8", ScalarType::f64},
    };
    for (const Code& c : codes) {
        if (code == c.name) return {c.type, big};
    }
    throw_input_error(path, "unsupported dtype " + detail::quote_text(descr));
}

std::string shape_text(const std::vector<std::size_t>& shape) {
    std::string s = "(";
    for (std::size_t i = 0; i < shape.size(); ++i) {
        if (i > 0) s += ", ";
        s += std::to_string(shape[i]);
    }
    if (shape.size() == 1) s += ",";
    return s + ")";
}

template <class U, bool Swap> U load(const unsigned char* p) {
    U v;
    std::memcpy(&v, p, sizeof(U));
    if constexpr (Swap) {
        if constexpr (sizeof(U) == 2) {
            v = static_cast<U>(__builtin_bswap16(v));
        } else if constexpr (sizeof(U) == 4) {
            v = __builtin_bswap32(v);
        } else if constexpr (sizeof(U) == 8) {
            v = __builtin_bswap64(v);
        }
    }
    return v;
}

/// Copies a C-ordered (A, B, C) array into x-fastest order:
/// src[(i * B + j) * C + k] -> dst[i + A * (j + B * k)].
/// For each j this is a transpose of an A x C matrix. Rows of both matrices are often a power of two
/// apart, so they would collide in the same cache sets; each tile is therefore copied through a small
/// local buffer, reading whole source row segments and writing whole destination row segments.
template <class U, bool Swap>
void transpose_c_order(const unsigned char* src, void* dst_bytes, std::size_t a, std::size_t b,
                       std::size_t c) {
    constexpr std::size_t tile = 128 / sizeof(U); // 128 bytes of each row per tile
    U buffer[tile][tile];
    U* dst = static_cast<U*>(dst_bytes);
    const std::size_t plane = a * b;
    for (std::size_t j = 0; j < b; ++j) {
        for (std::size_t i0 = 0; i0 < a; i0 += tile) {
            const std::size_t ni = std::min(tile, a - i0);
            for (std::size_t k0 = 0; k0 < c; k0 += tile) {
                const std::size_t nk = std::min(tile, c - k0);
                for (std::size_t ii = 0; ii < ni; ++ii) {
                    const unsigned char* row = src + (((i0 + ii) * b + j) * c + k0) * sizeof(U);
                    for (std::size_t kk = 0; kk < nk; ++kk)
                        buffer[kk][ii] = load<U, Swap>(row + kk * sizeof(U));
                }
                for (std::size_t kk = 0; kk < nk; ++kk) {
                    U* out = dst + i0 + a * j + plane * (k0 + kk);
                    for (std::size_t ii = 0; ii < ni; ++ii) out[ii] = buffer[kk][ii];
                }
            }
        }
    }
}

} // namespace

Volume read_npy(const std::string& path) {
    using namespace detail;
    InputFile file(path);
    unsigned char prefix[12];
    const std::size_t got = file.read_some(0, prefix, sizeof prefix);
    static const unsigned char magic[6] = {0x93, 'N', 'U', 'M', 'P', 'Y'};
    if (got < 10 || std::memcmp(prefix, magic, sizeof magic) != 0) {
        throw_input_error(path, "not an npy file (missing \\x93NUMPY magic)");
    }
    const unsigned major = prefix[6];
    const unsigned minor = prefix[7];
    std::size_t header_len = 0;
    std::size_t header_start = 0;
    if (major == 1) {
        header_len = prefix[8] | (std::size_t{prefix[9]} << 8);
        header_start = 10;
    } else if (major == 2 || major == 3) {
        if (got < 12) throw_input_error(path, "truncated npy header");
        header_len = prefix[8] | (std::size_t{prefix[9]} << 8) | (std::size_t{prefix[10]} << 16) |
                     (std::size_t{prefix[11]} << 24);
        header_start = 12;
    } else {
        throw_input_error(path,
                          "unsupported npy version " + std::to_string(major) + "." + std::to_string(minor));
    }
    if (header_start + header_len > file.size()) throw_input_error(path, "truncated npy header");
    if (header_len > (std::size_t{1} << 24)) throw_input_error(path, "npy header is too long");
    std::string header_text(header_len, '\0');
    file.read_exact(header_start, header_text.data(), header_len);

    const NpyHeader header = HeaderParser(path, header_text).parse();
    const DType dtype = parse_descr(path, header.descr);
    if (header.shape.size() != 3) {
        throw_input_error(path, "expected a 3d array, got shape " + shape_text(header.shape));
    }
    const std::array<std::size_t, 3> dims{header.shape[0], header.shape[1], header.shape[2]};
    const std::size_t sample_size = scalar_size(dtype.type);
    const std::size_t bytes = checked_volume_bytes(path, dims, sample_size);

    const std::uint64_t data_start = header_start + header_len;
    const std::uint64_t available = file.size() - data_start;
    if (available < bytes) {
        throw_input_error(path, "truncated: expected " + std::to_string(bytes) + " bytes of data, found " +
                                    std::to_string(available));
    }
    if (available > bytes) {
        throw_input_error(path, "file has " + std::to_string(available - bytes) + " trailing bytes");
    }

    const bool swap = sample_size > 1 && dtype.big_endian == host_is_little_endian();
    // A large block is mapped instead of read: viewed in place when Fortran-ordered and in host byte
    // order, otherwise transposed (or swapped) straight from the mapping.
    const void* mapped = nullptr;
    std::shared_ptr<const void> mapping;
    if (worth_mapping(data_start, bytes, sample_size, swap && header.fortran_order))
        mapping = file.map(data_start, bytes, mapped);
    Volume volume;
    if (header.fortran_order && mapping && !swap) {
        volume = Volume::view(dtype.type, dims, mapped, std::move(mapping), true);
    } else if (header.fortran_order) {
        FileBytes data = read_range(file, data_start, bytes);
        if (swap) swap_bytes(data.data.get(), bytes / sample_size, sample_size);
        const void* samples = data.data.get();
        volume = Volume::view(dtype.type, dims, samples, std::shared_ptr<const void>(data.data, samples));
    } else {
        FileBytes data;
        if (!mapping) data = read_range(file, data_start, bytes);
        volume = Volume(dtype.type, dims);
        const unsigned char* src = mapping ? static_cast<const unsigned char*>(mapped) : data.data.get();
        void* dst = volume.mutable_data();
        auto run = [&](auto tag) {
            using U = decltype(tag);
            if (swap) {
                transpose_c_order<U, true>(src, dst, dims[0], dims[1], dims[2]);
            } else {
                transpose_c_order<U, false>(src, dst, dims[0], dims[1], dims[2]);
            }
        };
        switch (sample_size) {
        case 1:
            run(std::uint8_t{});
            break;
        case 2:
            run(std::uint16_t{});
            break;
        case 4:
            run(std::uint32_t{});
            break;
        default:
            run(std::uint64_t{});
            break;
        }
    }
    volume.description = path;
    return volume;
}

} // namespace warpcubes
