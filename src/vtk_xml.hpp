// Private: the VTK XML file structure shared by the PolyData (.vtp) and ImageData (.vti) readers:
// the tags, the data arrays of one piece, and their values in any of VTK's encodings (ascii,
// inline base64 "binary", appended raw or base64), uncompressed or zlib-compressed in blocks, with a
// UInt32 or UInt64 header. Every size is checked against the bytes actually present before
// anything is allocated.
#pragma once

#include <cstdint>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

namespace warpcubes::detail {

struct XmlTag {
    std::string_view name;
    bool closing = false;      // </name>
    bool self_closing = false; // <name ... />
    std::vector<std::pair<std::string_view, std::string>> attributes;
    const char* begin = nullptr; // at '<'
    const char* end = nullptr;   // just after '>'

    const std::string* attribute(std::string_view key) const {
        for (const auto& [k, v] : attributes)
            if (k == key) return &v;
        return nullptr;
    }
};

/// One DataArray element: where it sits (the element it is in: Points, PointData, Polys, ...), what
/// it holds and where its values are.
struct VtkDataArray {
    std::string section;
    std::string name, type, format;
    std::uint64_t components = 1;
    std::uint64_t offset = 0;
    std::string_view text; // the element's content (ascii values, or base64 for format "binary")
};

/// A parsed VTK XML file: its root's encoding, the dataset element, its one piece and the arrays
/// in it. Views into the file's bytes, which must outlive it.
class VtkXmlFile {
public:
    /// Parses the markup of a file whose VTKFile type must be `dataset` ("PolyData", "ImageData");
    /// `kind` ("vtp", "vti") names the format in messages. More than one piece is refused unless
    /// `several_pieces` (the summary file of a parallel dataset, "PImageData", whose pieces name
    /// their files): then pieces() lists them all.
    VtkXmlFile(const std::string& path, const char* begin, const char* end, std::string_view dataset,
               std::string_view kind, bool several_pieces = false);

    /// InputError "PATH: invalid KIND: WHAT".
    [[noreturn]] void fail(const std::string& what) const;

    /// The dataset element (<PolyData>, <ImageData>), the piece, and the other elements inside the
    /// piece (PointData, CellData, Points, Polys, ...), as their opening tags.
    const XmlTag& dataset() const { return dataset_; }
    const XmlTag& piece() const { return piece_; }
    const std::vector<XmlTag>& pieces() const { return pieces_; }
    const XmlTag* element(std::string_view name) const;

    /// The first array in `section` named `name` (any name when empty), or null.
    const VtkDataArray* find(std::string_view section, std::string_view name) const;
    const std::vector<VtkDataArray>& arrays() const { return arrays_; }

    /// Exactly `count` values of `array` converted to T (double or std::int64_t); throws when it holds
    /// another number or an unsupported type.
    template <class T> std::vector<T> values(const VtkDataArray& array, std::uint64_t count) const;
    /// Exactly `count` values of a binary or appended `array` in its own type (vtk_type_size bytes
    /// each) and in host byte order, into `dst`.
    void raw_values(const VtkDataArray& array, std::uint64_t count, void* dst) const;
    /// The bytes of the file, for bounds.
    std::uint64_t file_size() const { return std::uint64_t(end_ - begin_); }
    /// The most bytes of values an array of this file can hold: the file's size, times
    /// max_deflate_ratio when the arrays are compressed.
    std::uint64_t most_value_bytes() const;

private:
    std::string path_;
    std::string kind_;
    const char* begin_;
    const char* end_;
    bool swap_ = false, header64_ = false, zlib_ = false;
    XmlTag dataset_, piece_;
    std::vector<XmlTag> pieces_;
    std::vector<XmlTag> elements_;
    std::vector<VtkDataArray> arrays_;
    const char* appended_ = nullptr; // just after AppendedData's '_'
    bool appended_base64_ = false;
};

/// A non-negative integer attribute of `tag` (`fallback` when absent).
std::uint64_t parse_count(const VtkXmlFile& file, const XmlTag& tag, std::string_view key,
                          std::uint64_t fallback);
/// Bytes per value of a VTK data type name ("Float32", "UInt8", ...); 0 for an unknown one.
std::size_t vtk_type_size(std::string_view type);

} // namespace warpcubes::detail
