// NRRD volumes (teem formats NRRD0001 to NRRD0005): attached (.nrrd) and detached (.nhdr) headers,
// raw and gzip encodings. A large raw block in host byte order is memory-mapped, not read.
#include <charconv>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <limits>
#include <memory>
#include <optional>
#include <string_view>
#include <vector>

#include "file_util.hpp"
#include "reader_util.hpp"
#include "warpcubes/read_volume.hpp"

namespace warpcubes {
namespace {

using detail::InputFile;
using detail::quote_text;
using detail::throw_input_error;

std::string_view trim(std::string_view s) {
    while (!s.empty() && (s.front() == ' ' || s.front() == '\t' || s.front() == '\r')) s.remove_prefix(1);
    while (!s.empty() && (s.back() == ' ' || s.back() == '\t' || s.back() == '\r')) s.remove_suffix(1);
    return s;
}

std::vector<std::string_view> split_words(std::string_view s) {
    std::vector<std::string_view> words;
    std::size_t i = 0;
    while (i < s.size()) {
        while (i < s.size() && (s[i] == ' ' || s[i] == '\t')) ++i;
        const std::size_t start = i;
        while (i < s.size() && s[i] != ' ' && s[i] != '\t') ++i;
        if (i > start) words.push_back(s.substr(start, i - start));
    }
    return words;
}

bool parse_double(std::string_view s, double& value) {
    s = trim(s);
    if (!s.empty() && s.front() == '+') s.remove_prefix(1);
    if (s.empty()) return false;
    const auto [end, ec] = std::from_chars(s.data(), s.data() + s.size(), value);
    return ec == std::errc() && end == s.data() + s.size();
}

bool parse_int(std::string_view s, long long& value) {
    s = trim(s);
    if (!s.empty() && s.front() == '+') s.remove_prefix(1);
    if (s.empty()) return false;
    const auto [end, ec] = std::from_chars(s.data(), s.data() + s.size(), value);
    return ec == std::errc() && end == s.data() + s.size();
}

/// Maps every NRRD spelling of a type to a ScalarType; returns false for unknown or unsupported ones
/// (`known` tells which).
bool nrrd_type(const std::string& spelling, ScalarType& type, bool& known) {
    struct Spelling {
        const char* name;
        ScalarType type;
    };
    static const Spelling spellings[] = {
        {"signed char", ScalarType::i8},
        {"int8", ScalarType::i8},
        {"int8_t", ScalarType::i8},
        {"char", ScalarType::i8},
        {"uchar", ScalarType::u8},
        {"unsigned char", ScalarType::u8},
        {"uint8", ScalarType::u8},
        {"uint8_t", ScalarType::u8},
        {"short", ScalarType::i16},
        {"short int", ScalarType::i16},
        {"signed short", ScalarType::i16},
        {"signed short int", ScalarType::i16},
        {"int16", ScalarType::i16},
        {"int16_t", ScalarType::i16},
        {"ushort", ScalarType::u16},
        {"unsigned short", ScalarType::u16},
        {"unsigned short int", ScalarType::u16},
        {"uint16", ScalarType::u16},
        {"uint16_t", ScalarType::u16},
        {"int", ScalarType::i32},
        {"signed int", ScalarType::i32},
        {"int32", ScalarType::i32},
        {"int32_t", ScalarType::i32},
        {"uint", ScalarType::u32},
        {"unsigned int", ScalarType::u32},
        {"uint32", ScalarType::u32},
        {"uint32_t", ScalarType::u32},
        {"float", ScalarType::f32},
        {"double", ScalarType::f64},
    };
    static const char* const unsupported[] = {
        "longlong", "long long", "long long int", "signed long long",   "signed long long int",
        "int64",    "int64_t",   "ulonglong",     "unsigned long long", "unsigned long long int",
        "uint64",   "uint64_t",  "block",
    };
    for (const Spelling& s : spellings) {
        if (spelling == s.name) {
            type = s.type;
            known = true;
            return true;
        }
    }
    known = false;
    for (const char* name : unsupported) {
        if (spelling == name) known = true;
    }
    return false;
}

/// Lowercases and collapses runs of blanks to one space.
std::string normalize_words(std::string_view s) {
    std::string out;
    for (std::string_view w : split_words(s)) {
        if (!out.empty()) out += ' ';
        out += detail::to_lower(w);
    }
    return out;
}

struct Header {
    int version = 0;
    std::optional<std::string> type;
    std::optional<long long> dimension;
    std::optional<std::vector<std::size_t>> sizes;
    std::optional<std::string> encoding;
    std::optional<std::string> endian;
    std::optional<std::vector<double>> spacings;
    /// One entry per axis; empty vector for "none".
    std::optional<std::vector<std::vector<double>>> directions;
    /// One per axis: "domain", "space", "list", "vector", "time", ... (lowercase).
    std::optional<std::vector<std::string>> kinds;
    std::optional<std::vector<double>> origin;
    /// From the "space" field: the anatomical frame of space directions and origin.
    AnatomicalSpace space = AnatomicalSpace::none;
    long long line_skip = 0;
    long long byte_skip = 0;
    std::optional<std::string> data_file;
    std::vector<std::string> data_file_list;
    bool data_file_is_list = false;
};

/// The header text and where attached data begins.
struct HeaderText {
    std::string text;
    std::uint64_t data_offset = 0;
    bool has_blank_line = false;
};

HeaderText read_header_text(const InputFile& file) {
    constexpr std::size_t chunk = 65536;
    constexpr std::size_t max_header = std::size_t{64} << 20;
    HeaderText h;
    char magic[8];
    const std::size_t got = file.read_some(0, magic, sizeof magic);
    if (got < 8 || std::string_view(magic, 7) != "NRRD000" || magic[7] < '0' || magic[7] > '9') {
        file.fail("not a nrrd file (missing NRRD000X magic)");
    }
    std::size_t scanned = 0; // start of the first line not yet checked for being blank
    for (;;) {
        const std::size_t old = h.text.size();
        if (old >= max_header) file.fail("nrrd header is too long (no blank line before the data?)");
        h.text.resize(old + chunk);
        const std::size_t n = file.read_some(old, h.text.data() + old, chunk);
        h.text.resize(old + n);
        std::size_t nl;
        while ((nl = h.text.find('\n', scanned)) != std::string::npos) {
            std::string_view line(h.text.data() + scanned, nl - scanned);
            if (!line.empty() && line.back() == '\r') line.remove_suffix(1);
            if (line.empty()) {
                h.data_offset = nl + 1;
                h.has_blank_line = true;
                h.text.resize(scanned);
                return h;
            }
            scanned = nl + 1;
        }
        if (n < chunk) break;
    }
    h.data_offset = file.size();
    return h;
}

Header parse_header(const std::string& path, const std::string& text) {
    Header h;
    std::size_t pos = 0;
    std::size_t line_number = 0;
    bool in_list = false;
    while (pos < text.size()) {
        std::size_t nl = text.find('\n', pos);
        if (nl == std::string::npos) nl = text.size();
        std::string_view raw(text.data() + pos, nl - pos);
        pos = nl + 1;
        if (!raw.empty() && raw.back() == '\r') raw.remove_suffix(1);
        ++line_number;
        for (char c : raw) {
            if (c == '\0')
                throw_input_error(path, "invalid nrrd header: binary data in header line " +
                                            std::to_string(line_number));
        }
        if (line_number == 1) {
            h.version = raw.size() == 8 ? raw[7] - '0' : 0;
            if (raw.size() != 8 || h.version < 1 || h.version > 5) {
                throw_input_error(path, "unsupported nrrd version " + quote_text(raw));
            }
            continue;
        }
        if (in_list) {
            const std::string_view name = trim(raw);
            if (!name.empty()) h.data_file_list.emplace_back(name);
            continue;
        }
        if (raw.empty() || raw.front() == '#') continue;
        const std::size_t colon = raw.find(':');
        if (colon == std::string_view::npos) {
            throw_input_error(path, "invalid nrrd header line " + std::to_string(line_number) + ": " +
                                        quote_text(raw));
        }
        if (colon + 1 < raw.size() && raw[colon + 1] == '=') continue; // key:=value pairs are not used
        const std::string field = normalize_words(raw.substr(0, colon));
        const std::string_view value = trim(raw.substr(colon + 1));
        auto bad_value = [&]() {
            throw_input_error(path, "invalid value for '" + field + "': " + quote_text(value));
        };
        auto doubles = [&](std::string_view v) {
            std::vector<double> out;
            for (std::string_view w : split_words(v)) {
                double d;
                if (!parse_double(w, d)) bad_value();
                out.push_back(d);
            }
            return out;
        };
        auto vector_list = [&](std::string_view v) {
            // "(a,b,c) (d,e,f) none ..."
            std::vector<std::vector<double>> out;
            std::size_t i = 0;
            while (i < v.size()) {
                if (v[i] == ' ' || v[i] == '\t') {
                    ++i;
                    continue;
                }
                if (v[i] == '(') {
                    const std::size_t close = v.find(')', i);
                    if (close == std::string_view::npos) bad_value();
                    std::vector<double> vec;
                    std::string_view inner = v.substr(i + 1, close - i - 1);
                    while (true) {
                        const std::size_t comma = inner.find(',');
                        double d;
                        if (!parse_double(inner.substr(0, comma), d)) bad_value();
                        vec.push_back(d);
                        if (comma == std::string_view::npos) break;
                        inner.remove_prefix(comma + 1);
                    }
                    out.push_back(std::move(vec));
                    i = close + 1;
                } else if (detail::to_lower(v.substr(i, 4)) == "none") {
                    out.emplace_back();
                    i += 4;
                } else {
                    bad_value();
                }
            }
            return out;
        };

        if (field == "type") {
            h.type = normalize_words(value);
        } else if (field == "dimension") {
            long long d;
            if (!parse_int(value, d)) bad_value();
            h.dimension = d;
        } else if (field == "sizes") {
            std::vector<std::size_t> sizes;
            for (std::string_view w : split_words(value)) {
                long long s;
                if (!parse_int(w, s) || s < 0) bad_value();
                sizes.push_back(static_cast<std::size_t>(s));
            }
            h.sizes = std::move(sizes);
        } else if (field == "encoding") {
            h.encoding = detail::to_lower(value);
        } else if (field == "endian") {
            h.endian = detail::to_lower(value);
        } else if (field == "spacings") {
            h.spacings = doubles(value);
        } else if (field == "space") {
            // The 3D anatomical spaces, by name or abbreviation; scanner-xyz, 3D-right-handed and the
            // like name no anatomical frame.
            const std::string name = detail::to_lower(value);
            if (name == "right-anterior-superior" || name == "ras")
                h.space = AnatomicalSpace::ras;
            else if (name == "left-anterior-superior" || name == "las")
                h.space = AnatomicalSpace::las;
            else if (name == "left-posterior-superior" || name == "lps")
                h.space = AnatomicalSpace::lps;
        } else if (field == "space directions") {
            h.directions = vector_list(value);
        } else if (field == "kinds") {
            std::vector<std::string> kinds;
            for (const auto& word : split_words(value)) kinds.push_back(detail::to_lower(std::string(word)));
            h.kinds = std::move(kinds);
        } else if (field == "space origin") {
            const auto vectors = vector_list(value);
            if (vectors.size() != 1 || vectors[0].empty()) bad_value();
            h.origin = vectors[0];
        } else if (field == "line skip" || field == "lineskip") {
            if (!parse_int(value, h.line_skip) || h.line_skip < 0) bad_value();
        } else if (field == "byte skip" || field == "byteskip") {
            if (!parse_int(value, h.byte_skip) || h.byte_skip < -1) bad_value();
        } else if (field == "data file" || field == "datafile") {
            const auto words = split_words(value);
            if (words.empty()) bad_value();
            if (words[0] == "LIST" || words[0] == "list") {
                h.data_file_is_list = true;
                h.data_file = std::string(value);
                in_list = true;
            } else {
                h.data_file = std::string(value);
            }
        }
        // Everything else (space dimension, centers, units, labels, content, min, max,
        // thicknesses, measurement frame, ...) does not affect the samples or the axis-aligned geometry.
    }
    return h;
}

/// One file holding part of the samples.
struct Piece {
    std::string path;   // path to open
    std::string prefix; // error prefix
    bool attached = false;
};

/// Where the bytes of one piece are and how they are encoded.
struct PieceLocation {
    std::uint64_t start = 0;  // first byte of the (raw or compressed) data
    std::uint64_t length = 0; // raw: bytes of samples; gzip: compressed bytes to end of file
};

std::uint64_t skip_lines(const InputFile& file, std::uint64_t start, long long lines) {
    char buffer[65536];
    std::uint64_t pos = start;
    while (lines > 0) {
        const std::size_t n = file.read_some(pos, buffer, sizeof buffer);
        if (n == 0) file.fail("line skip " + std::to_string(lines) + " goes past the end of the file");
        std::size_t i = 0;
        for (; i < n && lines > 0; ++i) {
            if (buffer[i] == '\n') --lines;
        }
        pos += i;
    }
    return pos;
}

PieceLocation locate(const InputFile& file, std::uint64_t start, const Header& h, bool gzip,
                     std::size_t piece_bytes) {
    PieceLocation loc;
    std::uint64_t pos = skip_lines(file, start, h.line_skip);
    const std::uint64_t size = file.size();
    if (gzip) {
        // For gzip, byte skip counts inflated bytes; it is applied while inflating.
        loc.start = pos;
        loc.length = size > pos ? size - pos : 0;
        const std::uint64_t expected = piece_bytes + static_cast<std::uint64_t>(h.byte_skip);
        if (expected / detail::max_deflate_ratio > loc.length + 64) {
            file.fail("truncated: expected " + std::to_string(piece_bytes) + " bytes of data, but " +
                      std::to_string(loc.length) + " bytes of gzip data cannot hold them");
        }
        return loc;
    }
    if (h.byte_skip == -1) {
        // The data are the last bytes of the file.
        if (size < pos || size - pos < piece_bytes) {
            file.fail("truncated: expected " + std::to_string(piece_bytes) + " bytes of data, found " +
                      std::to_string(size > pos ? size - pos : 0));
        }
        loc.start = size - piece_bytes;
    } else {
        loc.start = pos + static_cast<std::uint64_t>(h.byte_skip);
        const std::uint64_t available = size > loc.start ? size - loc.start : 0;
        if (available < piece_bytes) {
            file.fail("truncated: expected " + std::to_string(piece_bytes) + " bytes of data, found " +
                      std::to_string(available));
        }
    }
    loc.length = piece_bytes;
    return loc;
}

} // namespace

Volume read_nrrd(const std::string& path, std::optional<std::size_t> frame) {
    using namespace detail;
    InputFile header_file(path);
    const HeaderText header_text = read_header_text(header_file);
    const Header h = parse_header(path, header_text.text);

    auto missing = [&](const char* field) {
        throw_input_error(path, std::string("missing required field '") + field + "'");
    };
    if (!h.type) missing("type");
    if (!h.dimension) missing("dimension");
    if (!h.sizes) missing("sizes");
    if (!h.encoding) missing("encoding");

    ScalarType type{};
    bool known = false;
    if (!nrrd_type(*h.type, type, known)) {
        throw_input_error(path,
                          std::string(known ? "unsupported type " : "unknown type ") + quote_text(*h.type));
    }
    const std::size_t sample_size = scalar_size(type);

    const long long dimension = *h.dimension;
    if (static_cast<long long>(h.sizes->size()) != dimension) {
        throw_input_error(path, "'sizes' has " + std::to_string(h.sizes->size()) +
                                    " values but dimension is " + std::to_string(dimension));
    }
    // A 4D file holds several 3D volumes along its one axis that is not in space: the axis whose
    // space direction is none, else the one whose kind is not domain or space (list, vector, time,
    // ... as in diffusion and time series), else a first axis of a single sample.
    if (dimension != 3 && dimension != 4)
        throw_input_error(path, "only 3d volumes are supported (and 4d files of several), got dimension " +
                                    std::to_string(dimension));
    int list_axis = -1;
    if (dimension == 4) {
        std::vector<int> candidates;
        if (h.directions && static_cast<long long>(h.directions->size()) == dimension) {
            for (int axis = 0; axis < 4; ++axis)
                if ((*h.directions)[static_cast<std::size_t>(axis)].empty()) candidates.push_back(axis);
        } else if (h.kinds && static_cast<long long>(h.kinds->size()) == dimension) {
            for (int axis = 0; axis < 4; ++axis) {
                const std::string& kind = (*h.kinds)[static_cast<std::size_t>(axis)];
                if (kind != "domain" && kind != "space") candidates.push_back(axis);
            }
        } else if ((*h.sizes)[0] == 1) {
            candidates.push_back(0);
        }
        if (candidates.size() != 1)
            throw_input_error(path, "a 4d file needs exactly one axis that is not in space (a 'none' space "
                                    "direction, or a kind other than domain), found " +
                                        std::to_string(candidates.size()));
        list_axis = candidates[0];
    }
    // The three axes in space, in file order.
    std::array<std::size_t, 3> spatial{0, 1, 2};
    for (std::size_t axis = 0, n = 0; axis < static_cast<std::size_t>(dimension); ++axis)
        if (static_cast<int>(axis) != list_axis) spatial[n++] = axis;
    const std::array<std::size_t, 3> dims{(*h.sizes)[spatial[0]], (*h.sizes)[spatial[1]],
                                          (*h.sizes)[spatial[2]]};
    const std::size_t frame_bytes = checked_volume_bytes(path, dims, sample_size);
    const std::size_t frames = list_axis < 0 ? 1 : (*h.sizes)[static_cast<std::size_t>(list_axis)];
    const std::size_t frame_index =
        chosen_frame(path, frames, frame, "a 4d file of " + std::to_string(frames) + " volumes");
    if (frames > 1 && frame_bytes > std::numeric_limits<std::size_t>::max() / 2 / frames)
        throw_input_error(path, "volume is too large");
    // All the file's samples; one volume of them is kept.
    const std::size_t bytes = frame_bytes * frames;

    const std::string& encoding = *h.encoding;
    bool gzip = false;
    if (encoding == "gzip" || encoding == "gz") {
        gzip = true;
    } else if (encoding != "raw") {
        throw_input_error(path, "unsupported encoding " + quote_text(encoding));
    }
    if (gzip && h.byte_skip == -1) throw_input_error(path, "byte skip -1 is only allowed with raw encoding");

    bool big_endian = false;
    if (h.endian) {
        if (*h.endian == "big") {
            big_endian = true;
        } else if (*h.endian != "little") {
            throw_input_error(path, "unknown endian " + quote_text(*h.endian));
        }
    }

    std::array<double, 3> spacing{1.0, 1.0, 1.0};
    std::array<double, 3> origin{0.0, 0.0, 0.0};
    AxisDirections axes = identity_axes;
    if (h.directions) {
        const auto& dirs = *h.directions;
        double columns[3][3];
        if (static_cast<long long>(dirs.size()) != dimension) {
            throw_input_error(path, "'space directions' has " + std::to_string(dirs.size()) +
                                        " entries but dimension is " + std::to_string(dimension));
        }
        for (std::size_t axis = 0; axis < 3; ++axis) {
            const std::vector<double>& v = dirs[spatial[axis]];
            if (v.empty()) {
                throw_input_error(path,
                                  "space direction of axis " + std::to_string(spatial[axis]) + " is none");
            }
            if (v.size() != 3) throw_input_error(path, "only 3d spaces are supported in 'space directions'");
            bool zero = true;
            for (std::size_t row = 0; row < 3; ++row) {
                if (!std::isfinite(v[row])) throw_input_error(path, "space directions must be finite");
                zero &= v[row] == 0.0;
                columns[axis][row] = v[row];
            }
            if (zero)
                throw_input_error(path, "space directions: the direction of axis " +
                                            std::to_string(spatial[axis]) + " is the zero vector");
        }
        const detail::GridAxes grid = detail::grid_axes(path, columns);
        spacing = grid.spacing;
        axes = grid.axes;
    } else if (h.spacings) {
        const auto& sp = *h.spacings;
        if (static_cast<long long>(sp.size()) != dimension) {
            throw_input_error(path, "'spacings' has " + std::to_string(sp.size()) +
                                        " values but dimension is " + std::to_string(dimension));
        }
        for (std::size_t axis = 0; axis < 3; ++axis) spacing[axis] = sp[spatial[axis]];
    }
    if (h.origin) {
        if (h.origin->size() != 3) throw_input_error(path, "only 3d spaces are supported in 'space origin'");
        for (std::size_t axis = 0; axis < 3; ++axis) origin[axis] = (*h.origin)[axis];
    }
    // A negative space direction is an axis pointing the other way (common in LPS scans): checked by
    // its length, kept with its sign.
    const std::array<double, 3> lengths{std::abs(spacing[0]), std::abs(spacing[1]), std::abs(spacing[2])};
    check_geometry(path, h.directions ? lengths : spacing, origin);

    // Which files hold the samples.
    std::vector<Piece> pieces;
    std::optional<long long> subdim;
    if (!h.data_file) {
        if (!header_text.has_blank_line) {
            throw_input_error(path, "no data: the header has neither a 'data file' field nor attached data");
        }
        pieces.push_back({path, path, true});
    } else if (h.data_file_is_list) {
        const auto words = split_words(*h.data_file);
        if (words.size() > 2)
            throw_input_error(path, "invalid value for 'data file': " + quote_text(*h.data_file));
        if (words.size() == 2) {
            long long s;
            if (!parse_int(words[1], s)) {
                throw_input_error(path, "invalid value for 'data file': " + quote_text(*h.data_file));
            }
            subdim = s;
        }
        if (h.data_file_list.empty()) throw_input_error(path, "'data file: LIST' names no files");
        for (const std::string& name : h.data_file_list) {
            pieces.push_back({detail::resolve_beside(path, name), path + ": data file " + name, false});
        }
    } else {
        const std::string& value = *h.data_file;
        const auto words = split_words(value);
        long long first, last, step;
        if (value.find('%') != std::string::npos && (words.size() == 4 || words.size() == 5) &&
            parse_int(words[1], first) && parse_int(words[2], last) && parse_int(words[3], step)) {
            if (words.size() == 5) {
                long long s;
                if (!parse_int(words[4], s)) {
                    throw_input_error(path, "invalid value for 'data file': " + quote_text(value));
                }
                subdim = s;
            }
            if (step == 0 || (step > 0 && first > last) || (step < 0 && first < last)) {
                throw_input_error(path, "invalid file number range in 'data file': " + quote_text(value));
            }
            const long long count = (last - first) / step + 1;
            if (count > 1000000) throw_input_error(path, "too many data files");
            for (long long n = 0; n < count; ++n) {
                std::string name;
                if (!detail::format_pattern(words[0], first + n * step, name)) {
                    throw_input_error(path, "unsupported data file pattern " + quote_text(words[0]));
                }
                pieces.push_back({detail::resolve_beside(path, name), path + ": data file " + name, false});
            }
        } else {
            pieces.push_back({detail::resolve_beside(path, value), path + ": data file " + value, false});
        }
    }
    if (bytes % pieces.size() != 0) {
        throw_input_error(path, std::to_string(pieces.size()) + " data files cannot split " +
                                    std::to_string(bytes) + " bytes of samples evenly");
    }
    const std::size_t piece_bytes = bytes / pieces.size();
    if (subdim) {
        if (*subdim < 1 || *subdim > dimension)
            throw_input_error(path, "invalid subdimension in 'data file'");
        std::size_t per_file = sample_size;
        for (long long axis = 0; axis < *subdim; ++axis)
            per_file *= (*h.sizes)[static_cast<std::size_t>(axis)];
        if (per_file != piece_bytes) {
            throw_input_error(path, "number of data files does not match 'sizes' and the subdimension");
        }
    }

    // Validate every piece before allocating the samples.
    for (const Piece& piece : pieces) {
        if (piece.attached) {
            locate(header_file, header_text.data_offset, h, gzip, piece_bytes);
        } else {
            InputFile data(piece.path, piece.prefix);
            locate(data, 0, h, gzip, piece_bytes);
        }
    }

    const bool swap = sample_size > 1 && big_endian == host_is_little_endian();
    // A volume of several that is one block of a single piece (the axis of volumes is the slowest,
    // as in a time series): that block alone is read, from `block_offset` on.
    const bool one_block = frames > 1 && pieces.size() == 1 && list_axis == static_cast<int>(dimension) - 1;
    const std::size_t block_offset = one_block ? frame_index * frame_bytes : 0;
    const std::size_t piece_read = one_block ? frame_bytes : piece_bytes;
    if (!gzip && pieces.size() == 1 && (frames == 1 || one_block)) {
        // One raw block in host byte order: viewed in place when large.
        std::unique_ptr<InputFile> opened;
        if (!pieces[0].attached) opened = std::make_unique<InputFile>(pieces[0].path, pieces[0].prefix);
        const InputFile& file = pieces[0].attached ? header_file : *opened;
        const PieceLocation loc =
            locate(file, pieces[0].attached ? header_text.data_offset : 0, h, false, piece_bytes);
        const void* mapped = nullptr;
        std::shared_ptr<const void> mapping;
        if (worth_mapping(loc.start + block_offset, frame_bytes, sample_size, swap))
            mapping = file.map(loc.start + block_offset, frame_bytes, mapped);
        if (mapping) {
            Volume volume = Volume::view(type, dims, mapped, std::move(mapping), true);
            volume.spacing = spacing;
            volume.origin = origin;
            volume.axes = axes;
            volume.space = h.space;
            volume.description = path;
            volume.file_volumes = frames;
            return volume;
        }
    }

    Volume volume(type, dims);
    // Otherwise several volumes are read whole, then the one asked for is gathered.
    const bool gather = frames > 1 && !one_block;
    std::unique_ptr<unsigned char[]> all;
    if (gather) all.reset(new unsigned char[bytes]);
    unsigned char* out = gather ? all.get() : static_cast<unsigned char*>(volume.mutable_data());
    for (const Piece& piece : pieces) {
        std::unique_ptr<InputFile> opened;
        if (!piece.attached) opened = std::make_unique<InputFile>(piece.path, piece.prefix);
        const InputFile& file = piece.attached ? header_file : *opened;
        const PieceLocation loc =
            locate(file, piece.attached ? header_text.data_offset : 0, h, gzip, piece_bytes);
        if (gzip) {
            if (loc.length > (std::numeric_limits<std::size_t>::max() >> 2)) file.fail("file is too large");
            const FileBytes compressed = read_range(file, loc.start, static_cast<std::size_t>(loc.length));
            inflate_exact(file.error_prefix(), compressed.data.get(), compressed.size,
                          static_cast<std::uint64_t>(h.byte_skip) + block_offset, out, piece_read,
                          one_block && frame_index + 1 < frames);
        } else {
            file.read_exact(loc.start + block_offset, out, piece_read);
        }
        out += piece_read;
    }
    if (gather) {
        // Samples of the file are x-fastest over its four axes: the list axis has stride `inner`
        // samples (the product of the sizes before it), and one volume's samples come in runs of
        // `inner`, `frames * inner` apart.
        std::size_t inner = 1;
        for (int axis = 0; axis < list_axis; ++axis) inner *= (*h.sizes)[static_cast<std::size_t>(axis)];
        const std::size_t run = inner * sample_size;
        gather_runs(all.get() + frame_index * run, run, frames * run, frame_bytes / run,
                    static_cast<unsigned char*>(volume.mutable_data()));
    }
    if (swap) {
        swap_bytes(volume.mutable_data(), volume.sample_count(), sample_size);
    }
    volume.spacing = spacing;
    volume.origin = origin;
    volume.axes = axes;
    volume.space = h.space;
    volume.description = path;
    volume.file_volumes = frames;
    return volume;
}

} // namespace warpcubes
