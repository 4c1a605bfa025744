// VTK legacy files (.vtk) holding DATASET STRUCTURED_POINTS with one scalar point array, BINARY
// (big-endian) or ASCII.
#include <charconv>
#include <cmath>
#include <cstring>
#include <limits>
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

/// Reads the header one line at a time from the start of the file.
class LineReader {
public:
    explicit LineReader(const InputFile& file) : file_(file) {
        constexpr std::size_t max_header = std::size_t{1} << 20;
        const std::size_t want = static_cast<std::size_t>(std::min<std::uint64_t>(file.size(), max_header));
        text_.resize(want);
        text_.resize(file.read_some(0, text_.data(), want));
    }
    /// The next line (without its end of line); false at the end of the header text.
    bool next(std::string_view& line) {
        if (pos_ >= text_.size()) return false;
        std::size_t nl = text_.find('\n', pos_);
        if (nl == std::string::npos) {
            if (text_.size() < file_.size()) file_.fail("vtk header is too long");
            nl = text_.size();
        }
        line = std::string_view(text_.data() + pos_, nl - pos_);
        if (!line.empty() && line.back() == '\r') line.remove_suffix(1);
        pos_ = nl < text_.size() ? nl + 1 : nl;
        ++line_number_;
        return true;
    }
    /// The next line that is not blank; fails with `what` at the end.
    std::string_view next_words(std::vector<std::string_view>& words, const char* what) {
        std::string_view line;
        while (next(line)) {
            words = detail::blank_words(line);
            if (!words.empty()) return line;
        }
        file_.fail(std::string("truncated: missing ") + what);
    }
    /// True when the text that follows, after blank lines, starts with `keyword` (any case).
    bool starts_with_keyword(std::string_view keyword) {
        std::size_t p = pos_;
        while (p < text_.size() &&
               (text_[p] == ' ' || text_[p] == '\t' || text_[p] == '\r' || text_[p] == '\n'))
            ++p;
        if (text_.size() - p < keyword.size()) return false;
        if (!detail::equals_ignoring_case(std::string_view(text_).substr(p, keyword.size()), keyword))
            return false;
        for (std::size_t i = pos_; i < p; ++i) {
            if (text_[i] == '\n') ++line_number_;
        }
        pos_ = p;
        return true;
    }
    /// Offset of the first byte after the last line read.
    std::uint64_t offset() const { return pos_; }
    std::size_t line_number() const { return line_number_; }

private:
    const InputFile& file_;
    std::string text_;
    std::size_t pos_ = 0;
    std::size_t line_number_ = 0;
};

bool vtk_type(std::string_view name, ScalarType& type) {
    struct Name {
        const char* name;
        ScalarType type;
    };
    static const Name names[] = {
        {"unsigned_char", ScalarType::u8},
        {"char", ScalarType::i8},
        {"signed_char", ScalarType::i8},
        {"unsigned_short", ScalarType::u16},
        {"short", ScalarType::i16},
        {"unsigned_int", ScalarType::u32},
        {"int", ScalarType::i32},
        {"float", ScalarType::f32},
        {"double", ScalarType::f64},
        {"vtktypeuint8", ScalarType::u8},
        {"vtktypeint8", ScalarType::i8},
        {"vtktypeuint16", ScalarType::u16},
        {"vtktypeint16", ScalarType::i16},
        {"vtktypeuint32", ScalarType::u32},
        {"vtktypeint32", ScalarType::i32},
        {"vtktypefloat32", ScalarType::f32},
        {"vtktypefloat64", ScalarType::f64},
    };
    const std::string lower = detail::to_lower(name);
    for (const Name& n : names) {
        if (lower == n.name) {
            type = n.type;
            return true;
        }
    }
    return false;
}

std::array<double, 3> three_numbers(const InputFile& file, const std::vector<std::string_view>& words) {
    if (words.size() != 4) file.fail(std::string(words[0]) + " needs 3 values");
    std::array<double, 3> v{};
    for (std::size_t i = 0; i < 3; ++i) {
        if (!detail::parse_number(words[i + 1], v[i]))
            file.fail("invalid value for " + std::string(words[0]) + ": " + quote_text(words[i + 1]));
    }
    return v;
}

template <class T> bool in_range(double v) {
    if constexpr (std::is_floating_point_v<T>) {
        return true;
    } else {
        return v == std::floor(v) && v >= static_cast<double>(std::numeric_limits<T>::min()) &&
               v <= static_cast<double>(std::numeric_limits<T>::max());
    }
}

/// Parses `count` blank-separated numbers of `text` into `out`.
template <class T> void parse_ascii(const InputFile& file, std::string_view text, T* out, std::size_t count) {
    const char* p = text.data();
    const char* end = p + text.size();
    auto space = [](char c) {
        return c == ' ' || c == '\t' || c == '\n' || c == '\r' || c == '\f' || c == '\v';
    };
    for (std::size_t n = 0; n < count; ++n) {
        while (p < end && space(*p)) ++p;
        if (p == end) {
            file.fail("truncated: expected " + std::to_string(count) + " values, found " + std::to_string(n));
        }
        if (*p == '+') ++p;
        double v = 0;
        const auto [next, ec] = std::from_chars(p, end, v);
        if (ec != std::errc() || (next < end && !space(*next))) {
            const char* word_end = p;
            while (word_end < end && !space(*word_end)) ++word_end;
            file.fail("invalid value " +
                      quote_text(std::string_view(p, static_cast<std::size_t>(word_end - p))) +
                      " in the scalar data");
        }
        if (!in_range<T>(v)) {
            file.fail("value " + std::string(p, next) + " in the scalar data does not fit the declared type");
        }
        out[n] = static_cast<T>(v);
        p = next;
    }
}

} // namespace

Volume read_vtk(const std::string& path) {
    using namespace detail;
    InputFile file(path);
    LineReader reader(file);
    std::string_view line;
    if (!reader.next(line) || line.rfind("# vtk DataFile", 0) != 0) {
        file.fail("not a vtk legacy file (missing '# vtk DataFile' first line)");
    }
    if (!reader.next(line)) file.fail("truncated: missing the title line");
    std::vector<std::string_view> words;
    reader.next_words(words, "ASCII or BINARY");
    bool binary = false;
    if (equals_ignoring_case(words[0], "BINARY")) {
        binary = true;
    } else if (!equals_ignoring_case(words[0], "ASCII")) {
        file.fail("expected ASCII or BINARY on line 3, got " + quote_text(words[0]));
    }
    reader.next_words(words, "DATASET");
    if (!equals_ignoring_case(words[0], "DATASET") || words.size() != 2) {
        file.fail("expected 'DATASET STRUCTURED_POINTS', got " + quote_text(line));
    }
    if (!equals_ignoring_case(words[1], "STRUCTURED_POINTS")) {
        file.fail("unsupported dataset " + quote_text(words[1]) + " (only STRUCTURED_POINTS)");
    }

    bool have_dims = false;
    std::array<std::size_t, 3> dims{};
    std::array<double, 3> spacing{1, 1, 1};
    std::array<double, 3> origin{0, 0, 0};
    long long point_count = -1;
    for (;;) {
        const std::string_view l = reader.next_words(words, "POINT_DATA");
        const std::string key = to_lower(words[0]);
        if (key == "dimensions") {
            if (words.size() != 4) file.fail("DIMENSIONS needs 3 values");
            for (std::size_t i = 0; i < 3; ++i) {
                long long d;
                if (!parse_integer(words[i + 1], d) || d < 0)
                    file.fail("invalid value for DIMENSIONS: " + quote_text(words[i + 1]));
                dims[i] = static_cast<std::size_t>(d);
            }
            have_dims = true;
        } else if (key == "spacing" || key == "aspect_ratio") {
            spacing = three_numbers(file, words);
        } else if (key == "origin") {
            origin = three_numbers(file, words);
        } else if (key == "point_data") {
            if (words.size() != 2 || !parse_integer(words[1], point_count) || point_count < 0)
                file.fail("invalid POINT_DATA line " + quote_text(l));
            break;
        } else if (key == "cell_data") {
            file.fail("cell data is not supported (only point scalars)");
        } else if (key == "field") {
            file.fail("field data in the dataset header is not supported");
        } else {
            file.fail("unexpected line " + std::to_string(reader.line_number()) + ": " + quote_text(l));
        }
    }
    if (!have_dims) file.fail("missing DIMENSIONS");
    check_geometry(path, spacing, origin);

    const std::string_view scalars_line = reader.next_words(words, "SCALARS");
    if (!equals_ignoring_case(words[0], "SCALARS")) {
        file.fail("expected SCALARS after POINT_DATA, got " + quote_text(scalars_line) +
                  " (only scalar point data is supported)");
    }
    if (words.size() < 3 || words.size() > 4) file.fail("invalid SCALARS line " + quote_text(scalars_line));
    ScalarType type{};
    if (!vtk_type(words[2], type)) file.fail("unsupported scalar type " + quote_text(words[2]));
    if (words.size() == 4) {
        long long components;
        if (!parse_integer(words[3], components) || components != 1)
            file.fail("only one component per scalar is supported, got " + quote_text(words[3]));
    }
    const std::size_t sample_size = scalar_size(type);
    const std::size_t bytes = checked_volume_bytes(path, dims, sample_size);
    const std::size_t count = dims[0] * dims[1] * dims[2];
    if (static_cast<std::uint64_t>(point_count) != count) {
        file.fail("POINT_DATA " + std::to_string(point_count) + " does not match DIMENSIONS (" +
                  std::to_string(count) + " points)");
    }
    // An optional LOOKUP_TABLE line precedes the values. It is looked for without reading a whole
    // line, since binary samples need not contain a newline.
    std::uint64_t data_start = reader.offset();
    if (reader.starts_with_keyword("LOOKUP_TABLE")) {
        std::string_view table_line;
        reader.next(table_line);
        data_start = reader.offset();
    }

    const std::uint64_t available = file.size() > data_start ? file.size() - data_start : 0;
    Volume volume;
    if (binary) {
        if (available < bytes) {
            file.fail("truncated: expected " + std::to_string(bytes) + " bytes of data, found " +
                      std::to_string(available));
        }
        volume = Volume(type, dims);
        file.read_exact(data_start, volume.mutable_data(), bytes);
        if (sample_size > 1 && host_is_little_endian()) swap_bytes(volume.mutable_data(), count, sample_size);
    } else {
        // Every value takes at least one character and one separator.
        if (available / 2 + 1 < count) {
            file.fail("truncated: expected " + std::to_string(count) + " values, but " +
                      std::to_string(available) + " bytes of text cannot hold them");
        }
        const FileBytes text = read_range(file, data_start, static_cast<std::size_t>(available));
        const std::string_view view(reinterpret_cast<const char*>(text.data.get()), text.size);
        volume = Volume(type, dims);
        visit_samples(volume, [&](const auto* samples) {
            using T = std::remove_const_t<std::remove_pointer_t<decltype(samples)>>;
            parse_ascii<T>(file, view, static_cast<T*>(volume.mutable_data()), count);
        });
    }
    volume.spacing = spacing;
    volume.origin = origin;
    volume.description = path;
    return volume;
}

} // namespace warpcubes
