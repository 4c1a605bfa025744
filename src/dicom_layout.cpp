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
            if (size_ - pos < 8) throw Damaged{"truncated element header at byte " + std::to_string(pos)};
            if (++count_ > max_elements) throw Damaged{"too many elements"};
            unsigned char b[12];
            file_.read_exact(pos, b, 8);
            const std::uint32_t group = u16(b), element = u16(b + 2);
            if (group == 0xfffe) {
                if (element == 0xe00d && undefined) return pos + 8; // item delimiter
                throw Damaged{"unexpected item tag " + tag_text(group, element) + " at byte " +
                              std::to_string(pos)};
            }
            std::uint64_t length = 0;
            bool sequence = false, inner_explicit = explicit_vr;
            if (explicit_vr && is_vr(b + 4)) {
                if (has_long_length(b + 4)) {
                    if (size_ - pos < 12)
                        throw Damaged{"truncated element header at byte " + std::to_string(pos)};
                    file_.read_exact(pos + 8, b + 8, 4);
                    length = u32(b + 8);
                    pos += 12;
                } else {
                    length = u16(b + 6);
                    pos += 8;
                }
                if (length != undefined_length && length % value_size(b + 4) != 0)
                    throw Damaged{"element " + tag_text(group, element) + " has a length of " +
                                  std::to_string(length) + ", not a whole number of values"};
                sequence = (b[4] == 'S' && b[5] == 'Q') ||
                           (b[4] == 'U' && b[5] == 'N' && length == undefined_length);
                // The items of a UN sequence of undefined length are encoded in implicit VR.
                inner_explicit = !(b[4] == 'U' && b[5] == 'N');
            } else if (explicit_vr) {
                throw Damaged{"element " + tag_text(group, element) + " has no valid value representation"};
            } else {
                length = u32(b + 4);
                pos += 8;
                sequence = length == undefined_length;
            }
            const std::uint64_t limit = end;
            if (depth == 0 && group == 0x7fe0 && element == 0x0010) {
                // GDCM reads on past the pixel data when decoding, so the walk goes on too.
                if (length == undefined_length) {
                    pos = fragments(pos);
                    continue;
                }
                if (length > limit - pos)
                    throw Damaged{"truncated: the pixel data run past the end of the file"};
                pos += length;
                continue;
            }
            if (sequence) {
                pos = items(pos, length, limit, depth + 1, inner_explicit);
                continue;
            }
            if (length == undefined_length)
                throw Damaged{"element " + tag_text(group, element) + " has an undefined length"};
            if (length > limit - pos)
                throw Damaged{"element " + tag_text(group, element) + " at byte " + std::to_string(pos) +
                              " runs past the end of " +
                              (limit == size_ ? "the file" : "its item or sequence")};
            pos += length;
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

    std::uint32_t u16(const unsigned char* b) const {
        return little_ ? std::uint32_t(b[0]) | std::uint32_t(b[1]) << 8
                       : std::uint32_t(b[1]) | std::uint32_t(b[0]) << 8;
    }
    std::uint32_t u32(const unsigned char* b) const {
        return little_ ? u16(b) | u16(b + 2) << 16 : u16(b + 2) | u16(b) << 16;
    }

    const InputFile& file_;
    std::uint64_t size_;
    bool little_;
    std::uint64_t count_ = 0;
};

/// The file meta group (always explicit VR little endian); returns the position after it and the
/// transfer syntax UID.
std::uint64_t file_meta(const InputFile& file, std::uint64_t pos, std::string& syntax) {
    const std::uint64_t size = file.size();
    auto u16 = [](const unsigned char* b) { return std::uint32_t(b[0]) | std::uint32_t(b[1]) << 8; };
    std::uint64_t group_end = 0; // where (0002,0000) says the group ends, when present
    while (size - pos >= 8) {
        unsigned char b[12];
        file.read_exact(pos, b, 8);
        const std::uint32_t group = u16(b), element = u16(b + 2);
        if (group != 0x0002) break;
        const bool explicit_vr = is_vr(b + 4);
        std::uint64_t length = 0;
        if (!explicit_vr) {
            length = u16(b + 4) | std::uint64_t(u16(b + 6)) << 16; // implicit VR, tolerated
            pos += 8;
        } else if (has_long_length(b + 4)) {
            if (size - pos < 12) throw Damaged{"truncated file meta information"};
            file.read_exact(pos + 8, b + 8, 4);
            length = u16(b + 8) | std::uint64_t(u16(b + 10)) << 16;
            pos += 12;
        } else {
            length = u16(b + 6);
            pos += 8;
        }
        if (length == undefined_length)
            throw Damaged{"damaged file meta information (element " + tag_text(group, element) +
                          " has an undefined length)"};
        if (length > size - pos)
            throw Damaged{"damaged file meta information (element " + tag_text(group, element) +
                          " runs past the end of the file)"};
        if (explicit_vr && length % value_size(b + 4) != 0)
            throw Damaged{"damaged file meta information (element " + tag_text(group, element) +
                          " has a length of " + std::to_string(length) + ")"};
        if (element == 0x0000) {
            // The group length, which GDCM believes: the elements after it must end where it says.
            if (length != 4)
                throw Damaged{"damaged file meta information (group length of " + std::to_string(length) +
                              " bytes)"};
            unsigned char v[4];
            file.read_exact(pos, v, 4);
            group_end = pos + 4 + (u16(v) | std::uint64_t(u16(v + 2)) << 16);
        }
        if (element == 0x0010 && length <= 64) {
            syntax.resize(length);
            file.read_exact(pos, syntax.data(), length);
            while (!syntax.empty() && (syntax.back() == '\0' || syntax.back() == ' ')) syntax.pop_back();
        }
        pos += length;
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
            return "not a DICOM file";
        big_endian_start = b[0] == 0 && b[1] != 0;
    }
    try {
        std::string syntax;
        pos = file_meta(file, pos, syntax);
        bool little = !big_endian_start, explicit_vr = true;
        if (syntax == "1.2.840.10008.1.2") {
            explicit_vr = false;
        } else if (syntax == "1.2.840.10008.1.2.2") {
            little = false;
        } else if (syntax == "1.2.840.10008.1.2.1.99") {
            return std::nullopt; // deflated: left to GDCM, which inflates it
        }
        // Writers get this wrong: the data set is implicit VR when its first element has no VR,
        // whatever the meta group says (GDCM reads such files too).
        if (size - pos >= 6) {
            file.read_exact(pos, b, 6);
            explicit_vr = is_vr(b + 4);
        }
        // GDCM fails an assertion on a file that ends with its meta group.
        if (pos == size) return "no data set after the file meta information";
        Walker(file, little).elements(pos, size, false, 0, explicit_vr);
    } catch (const Damaged& d) {
        return d.what;
    }
    return std::nullopt;
}

} // namespace warpcubes::detail
