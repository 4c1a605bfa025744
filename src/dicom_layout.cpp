// The DICOM element walk of dicom_layout.hpp (PS3.5 chapter 7: data elements, explicit and implicit
// VR, nested sequences of items, encapsulated pixel data).
#include "dicom_layout.hpp"

#include <cstdint>
#include <cstdio>
#include <cstring>

#include "file_util.hpp"

namespace warpcubes::detail {
namespace {

constexpr std::uint32_t undefined_length = 0xffffffffu;
constexpr int max_depth = 16;
constexpr std::uint64_t max_elements = 1u << 20;

bool vr_in(const unsigned char* vr, const char* const* list, std::size_t n) {
    for (std::size_t i = 0; i < n; ++i)
        if (vr[0] == static_cast<unsigned char>(list[i][0]) &&
            vr[1] == static_cast<unsigned char>(list[i][1]))
            return true;
    return false;
}

bool is_vr(const unsigned char* vr) {
    static constexpr const char* known[] = {
        "AE", "AS", "AT", "CS", "DA", "DS", "DT", "FL", "FD", "IS", "LO", "LT", "OB", "OD", "OF", "OL", "OV",
        "OW", "PN", "SH", "SL", "SQ", "SS", "ST", "SV", "TM", "UC", "UI", "UL", "UN", "UR", "US", "UT", "UV"};
    return vr_in(vr, known, std::size(known));
}

/// VRs whose explicit encoding has two reserved bytes and a 4-byte length.
bool has_long_length(const unsigned char* vr) {
    static constexpr const char* long_vrs[] = {"OB", "OD", "OF", "OL", "OV", "OW", "SQ",
                                               "UC", "UN", "UR", "UT", "SV", "UV"};
    return vr_in(vr, long_vrs, std::size(long_vrs));
}

/// The size of one value of a binary VR (its length must be a multiple of it), or 1.
std::uint64_t value_size(const unsigned char* vr) {
    static constexpr const char* two[] = {"US", "SS", "OW"};
    static constexpr const char* four[] = {"UL", "SL", "FL", "AT", "OF", "OL"};
    static constexpr const char* eight[] = {"FD", "OD", "OV", "SV", "UV"};
    if (vr_in(vr, two, std::size(two))) return 2;
    if (vr_in(vr, four, std::size(four))) return 4;
    if (vr_in(vr, eight, std::size(eight))) return 8;
    return 1;
}

std::string tag_text(std::uint32_t group, std::uint32_t element) {
    char text[16];
    std::snprintf(text, sizeof text, "(%04x,%04x)", unsigned(group), unsigned(element));
    return text;
}

/// A failed walk: the problem, as a phrase.
struct Damaged {
    std::string what;
};

std::uint32_t read_u16(const unsigned char* b, bool little) {
    return little ? std::uint32_t(b[0]) | std::uint32_t(b[1]) << 8
                  : std::uint32_t(b[1]) | std::uint32_t(b[0]) << 8;
}

std::uint32_t read_u32(const unsigned char* b, bool little) {
    return little ? read_u16(b, true) | read_u16(b + 2, true) << 16
                  : read_u16(b + 2, false) | read_u16(b, false) << 16;
}

/// The header of one data element: tag, VR (when explicit) and length, and where its value starts.
struct ElementHeader {
    std::uint32_t group = 0, element = 0;
    bool has_vr = false;
    unsigned char vr[2] = {0, 0};
    std::uint64_t length = 0, value = 0;
};

/// Reads the element header at `pos` (at least 8 bytes there, checked by the caller): explicit when
/// `explicit_vr` and a VR follows the tag, else implicit (a 4-byte length after the tag). Item tags
/// (FFFE,xxxx) are read as implicit whatever the syntax.
ElementHeader read_element_header(const InputFile& file, std::uint64_t pos, bool little, bool explicit_vr) {
    unsigned char b[12];
    file.read_exact(pos, b, 8);
    ElementHeader h;
    h.group = read_u16(b, little);
    h.element = read_u16(b + 2, little);
    h.has_vr = explicit_vr && h.group != 0xfffe && is_vr(b + 4);
    if (!h.has_vr) {
        h.length = read_u32(b + 4, little);
        h.value = pos + 8;
        return h;
    }
    h.vr[0] = b[4];
    h.vr[1] = b[5];
    if (has_long_length(b + 4)) {
        if (file.size() - pos < 12) throw Damaged{"truncated element header at byte " + std::to_string(pos)};
        file.read_exact(pos + 8, b + 8, 4);
        h.length = read_u32(b + 8, little);
        h.value = pos + 12;
    } else {
        h.length = read_u16(b + 6, little);
        h.value = pos + 8;
    }
    return h;
}

bool whole_values(const ElementHeader& h) {
    return !h.has_vr || h.length == undefined_length || h.length % value_size(h.vr) == 0;
}

class Walker {
public:
    Walker(const InputFile& file, bool little) : file_(file), size_(file.size()), little_(little) {}

    /// Elements from `pos` to `end` (or to an item delimiter when `end` is undefined); returns the
    /// position after the last one.
    std::uint64_t elements(std::uint64_t pos, std::uint64_t end, bool undefined, int depth,
                           bool explicit_vr) {
        if (depth > max_depth) throw Damaged{"sequences nested too deeply"};
        for (;;) {
            if (!undefined && pos == end) return pos;
            if (undefined && pos >= end)
                throw Damaged{"an item of undefined length runs past the end of the file"};
            if (end - pos < 8) // GDCM fails an assertion on such a partial element
                throw Damaged{depth == 0 ? "truncated element header at byte " + std::to_string(pos)
                                         : std::string("an element runs past the end of its item")};
            if (++count_ > max_elements) throw Damaged{"too many elements"};
            const ElementHeader h = read_element_header(file_, pos, little_, explicit_vr);
            const std::string tag = tag_text(h.group, h.element);
            if (h.group == 0xfffe) {
                if (h.element == 0xe00d && undefined) return pos + 8; // item delimiter
                throw Damaged{"unexpected item tag " + tag + " at byte " + std::to_string(pos)};
            }
            if (explicit_vr && !h.has_vr)
                throw Damaged{"element " + tag + " has no valid value representation"};
            if (!whole_values(h))
                throw Damaged{"element " + tag + " has a length of " + std::to_string(h.length) +
                              ", not a whole number of values"};
            pos = h.value;
            const bool un = h.has_vr && h.vr[0] == 'U' && h.vr[1] == 'N';
            const bool sequence =
                h.has_vr ? (h.vr[0] == 'S' && h.vr[1] == 'Q') || (un && h.length == undefined_length)
                         : h.length == undefined_length;
            if (depth == 0 && h.group == 0x7fe0 && h.element == 0x0010) {
                // GDCM reads on past the pixel data when decoding, so the walk goes on too.
                if (h.length == undefined_length) {
                    pos = fragments(pos);
                    continue;
                }
                if (h.length > end - pos)
                    throw Damaged{"truncated: the pixel data run past the end of the file"};
                pos += h.length;
                continue;
            }
            if (sequence) {
                // The items of a UN sequence of undefined length are encoded in implicit VR.
                pos = items(pos, h.length, end, depth + 1, explicit_vr && !un);
                continue;
            }
            if (h.length == undefined_length) throw Damaged{"element " + tag + " has an undefined length"};
            if (h.length > end - pos)
                throw Damaged{"element " + tag + " at byte " + std::to_string(pos) +
                              " runs past the end of " +
                              (end == size_ ? "the file" : "its item or sequence")};
            pos += h.length;
        }
    }

private:
    /// The items of a sequence whose value starts at `pos`; returns the position after it.
    std::uint64_t items(std::uint64_t pos, std::uint64_t length, std::uint64_t limit, int depth,
                        bool explicit_vr) {
        const bool undefined = length == undefined_length;
        if (!undefined && length > limit - pos) throw Damaged{"a sequence runs past the end of the file"};
        const std::uint64_t end = undefined ? limit : pos + length;
        for (;;) {
            if (!undefined && pos == end) return pos;
            if (end - pos < 8) throw Damaged{"a sequence runs past the end of the file"};
            if (++count_ > max_elements) throw Damaged{"too many elements"};
            unsigned char b[8];
            file_.read_exact(pos, b, 8);
            const std::uint32_t group = u16(b), element = u16(b + 2), item_length = u32(b + 4);
            pos += 8;
            if (group == 0xfffe && element == 0xe0dd && undefined) return pos; // sequence delimiter
            if (group != 0xfffe || element != 0xe000)
                throw Damaged{"a sequence holds a non-item " + tag_text(group, element)};
            if (item_length == undefined_length) {
                pos = elements(pos, end, true, depth, explicit_vr);
            } else {
                if (item_length > end - pos) throw Damaged{"an item runs past the end of its sequence"};
                pos = elements(pos, pos + item_length, false, depth, explicit_vr);
            }
        }
    }

    /// Encapsulated pixel data: items of defined length up to the sequence delimiter; returns the
    /// position after it.
    std::uint64_t fragments(std::uint64_t pos) {
        for (;;) {
            if (size_ - pos < 8) throw Damaged{"encapsulated pixel data run past the end of the file"};
            if (++count_ > max_elements) throw Damaged{"too many pixel data fragments"};
            unsigned char b[8];
            file_.read_exact(pos, b, 8);
            const std::uint32_t group = u16(b), element = u16(b + 2), length = u32(b + 4);
            pos += 8;
            if (group == 0xfffe && element == 0xe0dd) return pos;
            if (group != 0xfffe || element != 0xe000 || length == undefined_length)
                throw Damaged{"damaged encapsulated pixel data (fragment tag " + tag_text(group, element) +
                              ")"};
            if (length > size_ - pos) throw Damaged{"a pixel data fragment runs past the end of the file"};
            pos += length;
        }
    }

    std::uint32_t u16(const unsigned char* b) const { return read_u16(b, little_); }
    std::uint32_t u32(const unsigned char* b) const { return read_u32(b, little_); }

    const InputFile& file_;
    std::uint64_t size_;
    bool little_;
    std::uint64_t count_ = 0;
};

/// The file meta group (explicit VR little endian; an implicit element is tolerated); returns the
/// position after it and the transfer syntax UID.
std::uint64_t file_meta(const InputFile& file, std::uint64_t pos, std::string& syntax) {
    const std::uint64_t size = file.size();
    std::uint64_t group_end = 0; // where (0002,0000) says the group ends, when present
    while (size - pos >= 8) {
        const ElementHeader h = read_element_header(file, pos, true, true);
        if (h.group != 0x0002) break;
        const std::string damaged = "damaged file meta information (element " + tag_text(h.group, h.element);
        if (h.length == undefined_length) throw Damaged{damaged + " has an undefined length)"};
        pos = h.value;
        if (h.length > size - pos) throw Damaged{damaged + " runs past the end of the file)"};
        if (!whole_values(h)) throw Damaged{damaged + " has a length of " + std::to_string(h.length) + ")"};
        if (h.element == 0x0000) {
            // The group length, which GDCM believes: the elements after it must end where it says.
            if (h.length != 4)
                throw Damaged{"damaged file meta information (group length of " + std::to_string(h.length) +
                              " bytes)"};
            unsigned char v[4];
            file.read_exact(pos, v, 4);
            group_end = pos + 4 + read_u32(v, true);
        }
        if (h.element == 0x0010 && h.length <= 64) {
            syntax.resize(h.length);
            file.read_exact(pos, syntax.data(), h.length);
            while (!syntax.empty() && (syntax.back() == '\0' || syntax.back() == ' ')) syntax.pop_back();
        }
        pos += h.length;
    }
    if (group_end != 0 && group_end != pos)
        throw Damaged{"damaged file meta information (its group length ends it at byte " +
                      std::to_string(group_end) + ", its elements end at byte " + std::to_string(pos) + ")"};
    return pos;
}

} // namespace

std::optional<std::string> dicom_layout_problem(const std::string& path) {
    const InputFile file(path);
    const std::uint64_t size = file.size();
    std::uint64_t pos = 0;
    unsigned char b[8] = {};
    bool big_endian_start = false;
    if (size >= 132 && (file.read_exact(128, b, 4), std::memcmp(b, "DICM", 4) == 0)) {
        pos = 132;
    } else {
        // No preamble: a data set must start here, with a group from 0000 to 0008 (either byte
        // order). Anything else is not given to GDCM, which would search the bytes for something to
        // parse.
        if (size >= 8) file.read_exact(0, b, 8);
        if (size < 8 || !((b[1] == 0 && b[0] <= 0x08) || (b[0] == 0 && b[1] <= 0x08)))
            return std::string(not_dicom_file);
        big_endian_start = b[0] == 0 && b[1] != 0;
    }
    try {
        std::string syntax;
        pos = file_meta(file, pos, syntax);
        if (syntax == "1.2.840.10008.1.2.1.99") return std::nullopt; // deflated: GDCM inflates it
        const bool little = !big_endian_start && syntax != "1.2.840.10008.1.2.2";
        // GDCM fails an assertion on a file that ends with its meta group.
        if (pos == size) return "no data set after the file meta information";
        // Explicit or implicit VR is read off the first element, not the transfer syntax: writers get
        // the syntax wrong (GDCM reads such files too).
        bool explicit_vr = false;
        if (size - pos >= 6) {
            file.read_exact(pos, b, 6);
            explicit_vr = is_vr(b + 4);
        }
        Walker(file, little).elements(pos, size, false, 0, explicit_vr);
    } catch (const Damaged& d) {
        return d.what;
    }
    return std::nullopt;
}

} // namespace warpcubes::detail
