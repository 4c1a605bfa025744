// MetaImage volumes (ITK's MetaIO): a text header (.mhd) with the samples in a separate file, in
// the same file (.mha, ElementDataFile = LOCAL), in a list of files or in numbered files.
#include <cmath>
#include <filesystem>
#include <limits>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "file_util.hpp"
#include "reader_util.hpp"
#include "warpcubes/read_volume.hpp"

namespace warpcubes {
namespace {

using detail::InputFile;
using detail::quote_text;
using detail::throw_input_error;

struct MetaHeader {
    std::optional<long long> ndims;
    std::vector<std::string> dim_size;
    std::vector<std::string> spacing;
    std::vector<std::string> element_size;
    std::vector<std::string> offset;
    std::vector<std::string> transform;
    std::optional<std::string> element_type;
    std::optional<std::string> object_type;
    std::optional<std::string> channels;
    std::optional<std::string> binary_data;
    std::optional<std::string> msb;
    std::optional<std::string> compressed;
    std::optional<std::string> compressed_size;
    std::optional<std::string> header_size;
    std::optional<std::string> data_file;
    std::vector<std::string> data_file_list;
    std::uint64_t local_offset = 0; // first byte after the ElementDataFile line
};

std::vector<std::string> to_strings(const std::vector<std::string_view>& words) {
    return std::vector<std::string>(words.begin(), words.end());
}

MetaHeader parse_header(const InputFile& file) {
    constexpr std::size_t max_header = std::size_t{1} << 20;
    const std::size_t want = static_cast<std::size_t>(std::min<std::uint64_t>(file.size(), max_header));
    std::string text(want, '\0');
    text.resize(file.read_some(0, text.data(), want));
    MetaHeader h;
    std::size_t pos = 0;
    std::size_t line_number = 0;
    bool found_data_file = false;
    bool in_list = false;
    while (pos < text.size()) {
        std::size_t nl = text.find('\n', pos);
        const bool complete = nl != std::string::npos;
        if (!complete) nl = text.size();
        std::string_view line(text.data() + pos, nl - pos);
        pos = complete ? nl + 1 : nl;
        ++line_number;
        if (in_list) {
            const std::string_view name = detail::trim_blanks(line);
            if (!name.empty()) h.data_file_list.emplace_back(name);
            continue;
        }
        line = detail::trim_blanks(line);
        if (line.empty() || line.front() == '#') continue;
        for (char c : line) {
            if (c == '\0' || (static_cast<unsigned char>(c) < 0x20 && c != '\t'))
                throw_input_error(file.path(), "invalid metaimage header: binary data in line " +
                                                   std::to_string(line_number));
        }
        const std::size_t eq = line.find('=');
        if (eq == std::string_view::npos) {
            throw_input_error(file.path(), "invalid metaimage header line " + std::to_string(line_number) +
                                               ": " + quote_text(line));
        }
        const std::string key = detail::to_lower(detail::trim_blanks(line.substr(0, eq)));
        const std::string_view value = detail::trim_blanks(line.substr(eq + 1));
        const auto words = to_strings(detail::blank_words(value));
        if (key == "ndims") {
            long long n;
            if (!detail::parse_integer(value, n))
                throw_input_error(file.path(), "invalid value for NDims: " + quote_text(value));
            h.ndims = n;
        } else if (key == "dimsize") {
            h.dim_size = words;
        } else if (key == "elementspacing") {
            h.spacing = words;
        } else if (key == "elementsize") {
            h.element_size = words;
        } else if (key == "offset" || key == "origin" || key == "position") {
            h.offset = words;
        } else if (key == "transformmatrix" || key == "rotation" || key == "orientation") {
            h.transform = words;
        } else if (key == "elementtype") {
            h.element_type = std::string(value);
        } else if (key == "objecttype") {
            h.object_type = std::string(value);
        } else if (key == "elementnumberofchannels") {
            h.channels = std::string(value);
        } else if (key == "binarydata") {
            h.binary_data = std::string(value);
        } else if (key == "binarydatabyteordermsb" || key == "elementbyteordermsb") {
            h.msb = std::string(value);
        } else if (key == "compresseddata") {
            h.compressed = std::string(value);
        } else if (key == "compresseddatasize") {
            h.compressed_size = std::string(value);
        } else if (key == "headersize") {
            h.header_size = std::string(value);
        } else if (key == "elementdatafile") {
            h.data_file = std::string(value);
            h.local_offset = pos;
            found_data_file = true;
            if (!words.empty() && detail::equals_ignoring_case(words[0], "LIST")) {
                in_list = true;
                continue;
            }
            break; // ElementDataFile is the last header field
        }
        // Other fields (Comment, AnatomicalOrientation, CenterOfRotation, ElementMin/Max, ...) do not
        // change the samples or the axis-aligned geometry.
    }
    if (!found_data_file) {
        if (text.size() >= max_header) throw_input_error(file.path(), "metaimage header is too long");
        throw_input_error(file.path(), "missing required field 'ElementDataFile'");
    }
    return h;
}

bool meta_type(const std::string& name, ScalarType& type) {
    struct Name {
        const char* name;
        ScalarType type;
    };
    static const Name names[] = {
        {"MET_UCHAR", ScalarType::u8},  {"MET_CHAR", ScalarType::i8},    {"MET_USHORT", ScalarType::u16},
        {"MET_SHORT", ScalarType::i16}, {"MET_UINT", ScalarType::u32},   {"MET_INT", ScalarType::i32},
        {"MET_FLOAT", ScalarType::f32}, {"MET_DOUBLE", ScalarType::f64},
    };
    for (const Name& n : names) {
        if (detail::equals_ignoring_case(name, n.name)) {
            type = n.type;
            return true;
        }
    }
    return false;
}

bool parse_bool(const std::string& path, const char* field, const std::optional<std::string>& value) {
    if (!value) return false;
    if (detail::equals_ignoring_case(*value, "true") || *value == "1") return true;
    if (detail::equals_ignoring_case(*value, "false") || *value == "0") return false;
    throw_input_error(path, std::string("invalid value for ") + field + ": " + quote_text(*value));
}

/// The first three of the `count` numbers of a field (one per axis: of a 4D file, the three of space,
/// which it may give alone).
std::array<double, 3> three_numbers(const std::string& path, const char* field,
                                    const std::vector<std::string>& words, std::size_t count) {
    if (words.size() != count && words.size() != 3) { // a 4D file's may name space alone
        throw_input_error(path, std::string(field) + " needs " + std::to_string(count) + " values, got " +
                                    std::to_string(words.size()));
    }
    std::array<double, 3> out{};
    for (std::size_t i = 0; i < 3; ++i) {
        if (!detail::parse_number(words[i], out[i]))
            throw_input_error(path, std::string("invalid value for ") + field + ": " + quote_text(words[i]));
    }
    return out;
}

/// Expands "name%03d.raw first last step" into file names.
bool expand_pattern(const std::string& pattern, long long first, long long last, long long step,
                    std::vector<std::string>& names) {
    if (step == 0 || (step > 0 && first > last) || (step < 0 && first < last)) return false;
    const long long count = (last - first) / step + 1;
    if (count > 1000000) return false;
    for (long long n = 0; n < count; ++n) {
        std::string name;
        if (!detail::format_pattern(pattern, first + n * step, name)) return false;
        names.push_back(std::move(name));
    }
    return true;
}

struct Piece {
    std::string path;
    std::string prefix;
    bool local = false;
};

constexpr std::uint64_t no_size = std::numeric_limits<std::uint64_t>::max();

/// First byte and length of one piece's data; for compressed data the length is the compressed size.
struct Location {
    std::uint64_t start = 0;
    std::uint64_t length = 0;
};

Location locate(const InputFile& file, std::uint64_t start, long long header_size, bool compressed,
                std::uint64_t compressed_size, std::size_t piece_bytes) {
    const std::uint64_t size = file.size();
    Location loc;
    if (header_size == -1) {
        if (compressed) file.fail("HeaderSize -1 is only allowed for uncompressed data");
        if (size < start || size - start < piece_bytes) {
            file.fail("truncated: expected " + std::to_string(piece_bytes) + " bytes of data, found " +
                      std::to_string(size > start ? size - start : 0));
        }
        loc.start = size - piece_bytes;
        loc.length = piece_bytes;
        return loc;
    }
    loc.start = start + static_cast<std::uint64_t>(header_size);
    const std::uint64_t available = size > loc.start ? size - loc.start : 0;
    if (!compressed) {
        if (available < piece_bytes) {
            file.fail("truncated: expected " + std::to_string(piece_bytes) + " bytes of data, found " +
                      std::to_string(available));
        }
        loc.length = piece_bytes;
        return loc;
    }
    loc.length = available;
    if (compressed_size != no_size) {
        if (compressed_size > available) {
            file.fail("truncated: CompressedDataSize is " + std::to_string(compressed_size) +
                      " bytes, found " + std::to_string(available));
        }
        loc.length = compressed_size;
    }
    if (piece_bytes / detail::max_deflate_ratio > loc.length + 64) {
        file.fail("truncated: expected " + std::to_string(piece_bytes) + " bytes of data, but " +
                  std::to_string(loc.length) + " bytes of compressed data cannot hold them");
    }
    return loc;
}

} // namespace

Volume read_metaimage(const std::string& path, std::optional<std::size_t> frame) {
    using namespace detail;
    InputFile header_file(path);
    const MetaHeader h = parse_header(header_file);

    if (h.object_type && !equals_ignoring_case(*h.object_type, "Image")) {
        throw_input_error(path, "unsupported ObjectType " + quote_text(*h.object_type) + " (only Image)");
    }
    if (!h.ndims) throw_input_error(path, "missing required field 'NDims'");
    if (*h.ndims != 3 && *h.ndims != 4)
        throw_input_error(path, "only 3d volumes are supported (and 4d ones of several), got NDims " +
                                    std::to_string(*h.ndims));
    const std::size_t ndims = static_cast<std::size_t>(*h.ndims);
    if (h.dim_size.empty()) throw_input_error(path, "missing required field 'DimSize'");
    if (h.dim_size.size() != ndims) {
        throw_input_error(path, "DimSize needs " + std::to_string(ndims) + " values, got " +
                                    std::to_string(h.dim_size.size()));
    }
    std::array<std::size_t, 4> sizes{1, 1, 1, 1};
    for (std::size_t i = 0; i < ndims; ++i) {
        long long d;
        if (!parse_integer(h.dim_size[i], d) || d < 0)
            throw_input_error(path, "invalid value for DimSize: " + quote_text(h.dim_size[i]));
        sizes[i] = static_cast<std::size_t>(d);
    }
    const std::array<std::size_t, 3> dims{sizes[0], sizes[1], sizes[2]};
    if (!h.element_type) throw_input_error(path, "missing required field 'ElementType'");
    ScalarType type{};
    if (!meta_type(*h.element_type, type)) {
        throw_input_error(path, "unsupported ElementType " + quote_text(*h.element_type));
    }
    // The file's 3D volumes: its channels (interleaved per sample, as ITK writes a vector image),
    // times the fourth axis (a time series); volume n is channel n % channels of the 4D step n / channels.
    std::size_t channels = 1;
    if (h.channels) {
        long long c;
        if (!parse_integer(*h.channels, c) || c < 1 || c > 4096) {
            throw_input_error(path, "invalid value for ElementNumberOfChannels: " + quote_text(*h.channels));
        }
        channels = static_cast<std::size_t>(c);
    }
    if (sizes[3] > (std::size_t{1} << 40) / channels) throw_input_error(path, "too many volumes");
    const std::size_t frames = channels * sizes[3];
    const std::size_t frame_index =
        chosen_frame(path, frames, frame,
                     "a file of " + std::to_string(frames) + " volumes (" + std::to_string(channels) +
                         (channels == 1 ? " channel" : " channels") + " of " + std::to_string(sizes[3]) +
                         (sizes[3] == 1 ? " step" : " steps") + ")");
    if (h.binary_data && !parse_bool(path, "BinaryData", h.binary_data)) {
        throw_input_error(path, "BinaryData False (text samples) is not supported");
    }
    const std::size_t sample_size = scalar_size(type);
    const std::size_t frame_bytes = checked_volume_bytes(path, dims, sample_size);
    if (frames > 1 && frame_bytes > std::numeric_limits<std::size_t>::max() / 2 / frames)
        throw_input_error(path, "volume is too large");
    // All the file's samples (one volume of them is read).
    const std::size_t bytes = frame_bytes * frames;
    const bool big_endian = parse_bool(path, "BinaryDataByteOrderMSB", h.msb);
    const bool compressed = parse_bool(path, "CompressedData", h.compressed);
    std::uint64_t compressed_size = no_size;
    if (h.compressed_size) {
        long long s;
        if (!parse_integer(*h.compressed_size, s) || s < 0)
            throw_input_error(path,
                              "invalid value for CompressedDataSize: " + quote_text(*h.compressed_size));
        compressed_size = static_cast<std::uint64_t>(s);
    }
    long long header_size = 0;
    if (h.header_size) {
        if (!parse_integer(*h.header_size, header_size) || header_size < -1)
            throw_input_error(path, "invalid value for HeaderSize: " + quote_text(*h.header_size));
    }

    std::array<double, 3> spacing{1, 1, 1};
    if (!h.spacing.empty()) {
        spacing = three_numbers(path, "ElementSpacing", h.spacing, ndims);
    } else if (!h.element_size.empty()) {
        spacing = three_numbers(path, "ElementSize", h.element_size, ndims);
    }
    check_geometry(path, spacing, {0, 0, 0});
    std::array<double, 3> origin{0, 0, 0};
    AxisDirections axes = identity_axes;
    if (!h.offset.empty()) origin = three_numbers(path, "Offset", h.offset, ndims);
    if (!h.transform.empty()) {
        if (h.transform.size() != ndims * ndims) {
            throw_input_error(path, "TransformMatrix needs " + std::to_string(ndims * ndims) +
                                        " values, got " + std::to_string(h.transform.size()));
        }
        // MetaIO writes the direction matrix row by row; column k is where index axis k points (of a
        // 4D one, the rows and columns of space).
        double columns[3][3];
        for (std::size_t i = 0; i < ndims * ndims; ++i) {
            double v;
            if (!parse_number(h.transform[i], v))
                throw_input_error(path, "invalid value for TransformMatrix: " + quote_text(h.transform[i]));
            if (i % ndims < 3 && i / ndims < 3) columns[i % ndims][i / ndims] = v;
        }
        for (int axis = 0; axis < 3; ++axis) {
            if (columns[axis][0] == 0.0 && columns[axis][1] == 0.0 && columns[axis][2] == 0.0)
                throw_input_error(path, "TransformMatrix is singular");
            for (int row = 0; row < 3; ++row) columns[axis][row] *= spacing[std::size_t(axis)];
        }
        const GridAxes grid = grid_axes(path, columns);
        spacing = grid.spacing;
        axes = grid.axes;
    }
    check_signed_geometry(path, spacing, origin);

    // Which files hold the samples.
    std::vector<Piece> pieces;
    const std::string& value = *h.data_file;
    const auto words = blank_words(value);
    if (words.empty()) throw_input_error(path, "ElementDataFile is empty");
    if (equals_ignoring_case(words[0], "LOCAL")) {
        pieces.push_back({path, path, true});
    } else if (equals_ignoring_case(words[0], "LIST")) {
        if (h.data_file_list.empty()) throw_input_error(path, "ElementDataFile = LIST names no files");
        for (const std::string& name : h.data_file_list)
            pieces.push_back({detail::resolve_beside(path, name), path + ": data file " + name, false});
    } else if (value.find('%') != std::string::npos && words.size() >= 4) {
        long long first, last, step;
        std::vector<std::string> names;
        if (!parse_integer(words[1], first) || !parse_integer(words[2], last) ||
            !parse_integer(words[3], step) ||
            !expand_pattern(std::string(words[0]), first, last, step, names)) {
            throw_input_error(path, "invalid ElementDataFile pattern " + quote_text(value));
        }
        for (const std::string& name : names)
            pieces.push_back({detail::resolve_beside(path, name), path + ": data file " + name, false});
    } else {
        pieces.push_back({detail::resolve_beside(path, value), path + ": data file " + value, false});
    }
    if (bytes % pieces.size() != 0) {
        throw_input_error(path, std::to_string(pieces.size()) + " data files cannot split " +
                                    std::to_string(bytes) + " bytes of samples evenly");
    }
    const std::size_t piece_bytes = bytes / pieces.size();
    if (pieces.size() > 1) compressed_size = no_size; // the size of one file's stream only

    auto open_piece = [&](const Piece& piece, std::unique_ptr<InputFile>& holder) -> const InputFile& {
        if (piece.local) return header_file;
        holder = std::make_unique<InputFile>(piece.path, piece.prefix);
        return *holder;
    };
    // Validate every piece before allocating the samples.
    for (const Piece& piece : pieces) {
        std::unique_ptr<InputFile> holder;
        const InputFile& file = open_piece(piece, holder);
        locate(file, piece.local ? h.local_offset : 0, header_size, compressed, compressed_size, piece_bytes);
    }
    Volume volume(type, dims);
    // Only the step of the fourth axis that holds the volume asked for is read: bytes [first, end) of
    // the samples the files hold one after another. Of several channels, that step is read into a
    // buffer and the channel gathered from it; of one, it is the volume.
    const std::size_t step_bytes = frame_bytes * channels, step = frame_index / channels;
    const std::size_t first = step * step_bytes, end = first + step_bytes;
    std::unique_ptr<unsigned char[]> block;
    if (channels > 1) block.reset(new unsigned char[step_bytes]);
    unsigned char* out = channels > 1 ? block.get() : static_cast<unsigned char*>(volume.mutable_data());
    for (std::size_t i = 0; i < pieces.size(); ++i) {
        const std::size_t piece_first = i * piece_bytes, piece_end = piece_first + piece_bytes;
        const std::size_t lo = std::max(first, piece_first), hi = std::min(end, piece_end);
        if (lo >= hi) continue;
        std::unique_ptr<InputFile> holder;
        const InputFile& file = open_piece(pieces[i], holder);
        const Location loc = locate(file, pieces[i].local ? h.local_offset : 0, header_size, compressed,
                                    compressed_size, piece_bytes);
        if (compressed) {
            if (loc.length > (std::numeric_limits<std::size_t>::max() >> 2)) file.fail("file is too large");
            const FileBytes packed = read_range(file, loc.start, static_cast<std::size_t>(loc.length));
            // A stream read whole must end there; one read part way may go on.
            inflate_exact(file.error_prefix(), packed.data.get(), packed.size, lo - piece_first,
                          out + (lo - first), hi - lo, hi < piece_end);
        } else {
            file.read_exact(loc.start + (lo - piece_first), out + (lo - first), hi - lo);
        }
    }
    if (channels > 1) {
        // Channel c is every channels-th sample of the step.
        gather_runs(block.get() + (frame_index % channels) * sample_size, sample_size, channels * sample_size,
                    volume.sample_count(), static_cast<unsigned char*>(volume.mutable_data()));
    }
    if (sample_size > 1 && big_endian == host_is_little_endian()) {
        swap_bytes(volume.mutable_data(), volume.sample_count(), sample_size);
    }
    volume.spacing = spacing;
    volume.origin = origin;
    volume.axes = axes;
    volume.space = AnatomicalSpace::lps; // ITK's physical space
    volume.description = path;
    volume.file_volumes = frames;
    return volume;
}

} // namespace warpcubes
