// DICOM image series (a folder of slices, or one multi-frame file) through GDCM.
//
// Headers are read first (up to the pixel data) to group the files by SeriesInstanceUID, place the
// slices and check them; pixel data are decoded only for the chosen series, and only after the
// volume's size has been checked against the files' sizes.
#include "dicom_layout.hpp"
#include "file_util.hpp"
#include "isolated_call.hpp"
#include "reader_util.hpp"
#include "warpcubes/error.hpp"
#include "warpcubes/read_volume.hpp"

#ifdef WARPCUBES_HAVE_GDCM
#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <limits>
#include <map>
#include <memory>
#include <optional>
#include <string_view>
#include <tuple>
#include <vector>

#include <fcntl.h>
#include <unistd.h>

#include <cstdio>

#include <gdcmImage.h>
#include <gdcmImageReader.h>
#include <gdcmReader.h>
#include <gdcmSequenceOfItems.h>
#include <gdcmStringFilter.h>
#include <gdcmTrace.h>
#include <gdcmTransferSyntax.h>
#endif

namespace warpcubes {

#ifdef WARPCUBES_HAVE_GDCM
namespace {

using detail::quote_text;
using detail::throw_input_error;

/// Largest ratio of decoded to stored pixel bytes accepted for compressed transfer syntaxes.
constexpr std::uint64_t max_decode_ratio = 1032;
/// Orientation components must be within this of 0 or +-1.
constexpr double axis_tolerance = 1e-4;

struct SliceHeader {
    std::string path;
    std::uint64_t file_size = 0;
    std::string series;
    std::string modality;
    std::string transfer_syntax;
    bool encapsulated = false;
    std::size_t rows = 0, columns = 0, frames = 1;
    int samples_per_pixel = 1, bits_allocated = 0;
    std::optional<std::array<double, 3>> position;
    std::optional<std::array<double, 6>> orientation;
    std::optional<std::array<double, 2>> pixel_spacing;
    double slope = 1.0, intercept = 0.0;
    std::vector<double> frame_offsets;
    std::optional<double> spacing_between_slices;
    /// What orders the slices taken at one position in a time series: TemporalPositionIdentifier,
    /// TriggerTime (a cardiac phase), InstanceNumber.
    std::optional<double> temporal_position, trigger_time, instance_number;
    /// An enhanced multi-frame image (per-frame functional groups): each frame's position, and its
    /// TemporalPositionIndex (infinity when it has none). Empty otherwise.
    std::vector<std::array<double, 3>> frame_positions;
    std::vector<double> frame_temporal;
};

std::vector<double> parse_numbers(const std::string& text, bool& ok) {
    std::vector<double> out;
    ok = true;
    std::size_t start = 0;
    while (start <= text.size()) {
        std::size_t end = text.find('\\', start);
        if (end == std::string::npos) end = text.size();
        std::string_view part(text.data() + start, end - start);
        while (!part.empty() && (part.front() == ' ' || part.front() == '\0')) part.remove_prefix(1);
        while (!part.empty() && (part.back() == ' ' || part.back() == '\0')) part.remove_suffix(1);
        if (!part.empty() && part.front() == '+') part.remove_prefix(1);
        double v = 0;
        const auto r = std::from_chars(part.data(), part.data() + part.size(), v);
        if (part.empty() || r.ec != std::errc() || r.ptr != part.data() + part.size() || !std::isfinite(v)) {
            ok = false;
            return {};
        }
        out.push_back(v);
        start = end + 1;
    }
    return out;
}

std::string trimmed(std::string s) {
    while (!s.empty() && (s.back() == ' ' || s.back() == '\0')) s.pop_back();
    std::size_t b = 0;
    while (b < s.size() && s[b] == ' ') ++b;
    return s.substr(b);
}

class TagReader {
public:
    TagReader(const gdcm::File& file, const std::string& path) : path_(path), ds_(file.GetDataSet()) {
        filter_.SetFile(file);
    }
    bool has(std::uint16_t group, std::uint16_t element) const {
        return ds_.FindDataElement(gdcm::Tag(group, element)) &&
               !ds_.GetDataElement(gdcm::Tag(group, element)).IsEmpty();
    }
    std::string text(std::uint16_t group, std::uint16_t element) const {
        if (!has(group, element)) return {};
        return trimmed(filter_.ToString(gdcm::Tag(group, element)));
    }
    /// The numbers of a tag (absent: empty); `count` > 0 requires exactly that many.
    std::vector<double> numbers(std::uint16_t group, std::uint16_t element, const char* name,
                                std::size_t count = 0) const {
        if (!has(group, element)) return {};
        bool ok = false;
        std::vector<double> v = parse_numbers(text(group, element), ok);
        if (!ok || (count && v.size() != count))
            throw_input_error(path_, std::string("invalid ") + name + " " + quote_text(text(group, element)));
        return v;
    }
    std::optional<double> number(std::uint16_t group, std::uint16_t element, const char* name) const {
        const std::vector<double> v = numbers(group, element, name);
        if (v.empty()) return std::nullopt;
        return v[0];
    }

private:
    const std::string& path_;
    const gdcm::DataSet& ds_;
    gdcm::StringFilter filter_;
};

/// Items of nested sequences, kept alive while they are read (GDCM may build a sequence on request).
class NestedItems {
public:
    /// The sequence (group, element) in `ds`, or null when there is none.
    const gdcm::SequenceOfItems* sequence(const gdcm::DataSet* ds, std::uint16_t group,
                                          std::uint16_t element) {
        const gdcm::Tag tag(group, element);
        if (ds == nullptr || !ds->FindDataElement(tag)) return nullptr;
        gdcm::SmartPointer<gdcm::SequenceOfItems> sq = ds->GetDataElement(tag).GetValueAsSQ();
        if (!sq) return nullptr;
        kept_.push_back(sq);
        return sq.GetPointer();
    }
    /// Item `index` (from 0) of a sequence, or null when there is none.
    static const gdcm::DataSet* item(const gdcm::SequenceOfItems* sq, std::size_t index = 0) {
        if (sq == nullptr || sq->GetNumberOfItems() <= index) return nullptr;
        return &sq->GetItem(index + 1).GetNestedDataSet();
    }
    /// Item `index` of the sequence (group, element) in `ds`, or null.
    const gdcm::DataSet* item(const gdcm::DataSet* ds, std::uint16_t group, std::uint16_t element,
                              std::size_t index = 0) {
        return item(sequence(ds, group, element), index);
    }

private:
    std::vector<gdcm::SmartPointer<gdcm::SequenceOfItems>> kept_;
};

/// The numbers of a text element (DS, IS) of a nested data set; empty when it is absent or empty.
std::vector<double> nested_numbers(const gdcm::DataSet* ds, std::uint16_t group, std::uint16_t element,
                                   const char* name, std::size_t count, const std::string& path) {
    const gdcm::Tag tag(group, element);
    if (ds == nullptr || !ds->FindDataElement(tag)) return {};
    const gdcm::ByteValue* value = ds->GetDataElement(tag).GetByteValue();
    if (value == nullptr || value->GetLength() == 0) return {};
    const std::string text = trimmed(std::string(value->GetPointer(), value->GetLength()));
    bool ok = false;
    std::vector<double> v = parse_numbers(text, ok);
    if (!ok || (count && v.size() != count))
        throw_input_error(path, std::string("invalid ") + name + " " + quote_text(text));
    return v;
}

/// An unsigned 32-bit element (UL) of a nested data set, stored little-endian; none when absent.
std::optional<double> nested_ul(const gdcm::DataSet* ds, std::uint16_t group, std::uint16_t element) {
    const gdcm::Tag tag(group, element);
    if (ds == nullptr || !ds->FindDataElement(tag)) return std::nullopt;
    const gdcm::ByteValue* value = ds->GetDataElement(tag).GetByteValue();
    if (value == nullptr || value->GetLength() != 4) return std::nullopt;
    const auto* b = reinterpret_cast<const unsigned char*>(value->GetPointer());
    return double(std::uint32_t{b[0]} | std::uint32_t{b[1]} << 8 | std::uint32_t{b[2]} << 16 |
                  std::uint32_t{b[3]} << 24);
}

/// An enhanced multi-frame image's functional groups (PS3.3 C.7.6.16): the shared ones and each
/// frame's, the frame's own taking precedence. Sets the orientation, pixel spacing and rescale (which
/// must be the same for every frame) and each frame's position and temporal position index.
void read_functional_groups(const gdcm::DataSet& top, bool little_endian, SliceHeader& h) {
    NestedItems items;
    const gdcm::DataSet* shared = items.item(&top, 0x5200, 0x9229);
    auto group_value = [&](const gdcm::DataSet* frame, std::uint16_t sq_group, std::uint16_t sq_element,
                           std::uint16_t group, std::uint16_t element, const char* name, std::size_t count) {
        std::vector<double> v =
            nested_numbers(items.item(frame, sq_group, sq_element), group, element, name, count, h.path);
        if (v.empty())
            v = nested_numbers(items.item(shared, sq_group, sq_element), group, element, name, count, h.path);
        return v;
    };
    const gdcm::SequenceOfItems* per_frame = items.sequence(&top, 0x5200, 0x9230);
    for (std::size_t f = 0; f < h.frames; ++f) {
        const gdcm::DataSet* frame = NestedItems::item(per_frame, f);
        if (frame == nullptr && f == 0) return; // not an enhanced image
        if (frame == nullptr)
            throw_input_error(h.path, "PerFrameFunctionalGroupsSequence has fewer items than the " +
                                          std::to_string(h.frames) + " frames");
        const std::vector<double> position =
            group_value(frame, 0x0020, 0x9113, 0x0020, 0x0032, "ImagePositionPatient", 3);
        if (position.empty())
            throw_input_error(h.path, "frame " + std::to_string(f + 1) + " has no ImagePositionPatient");
        h.frame_positions.push_back({position[0], position[1], position[2]});
        if (f == 0) h.position = h.frame_positions[0];
        const std::vector<double> iop =
            group_value(frame, 0x0020, 0x9116, 0x0020, 0x0037, "ImageOrientationPatient", 6);
        const std::vector<double> ps = group_value(frame, 0x0028, 0x9110, 0x0028, 0x0030, "PixelSpacing", 2);
        std::vector<double> slope = group_value(frame, 0x0028, 0x9145, 0x0028, 0x1053, "RescaleSlope", 1);
        std::vector<double> intercept =
            group_value(frame, 0x0028, 0x9145, 0x0028, 0x1052, "RescaleIntercept", 1);
        if (slope.empty()) slope = {h.slope};
        if (intercept.empty()) intercept = {h.intercept};
        if (f == 0) {
            if (iop.size() == 6)
                h.orientation = std::array<double, 6>{iop[0], iop[1], iop[2], iop[3], iop[4], iop[5]};
            if (ps.size() == 2) h.pixel_spacing = std::array<double, 2>{ps[0], ps[1]};
            h.slope = slope[0];
            h.intercept = intercept[0];
        } else {
            for (std::size_t c = 0; c < iop.size() && h.orientation; ++c)
                if (std::abs(iop[c] - (*h.orientation)[c]) > 1e-4)
                    throw_input_error(h.path, "frames have different orientations");
            for (std::size_t c = 0; c < ps.size() && h.pixel_spacing; ++c)
                if (std::abs(ps[c] - (*h.pixel_spacing)[c]) > 1e-4 * (*h.pixel_spacing)[c])
                    throw_input_error(h.path, "frames have different PixelSpacing");
            if (slope[0] != h.slope || intercept[0] != h.intercept)
                throw_input_error(h.path,
                                  "frames with different RescaleSlope or RescaleIntercept are not supported");
        }
        const std::optional<double> temporal =
            little_endian ? nested_ul(items.item(frame, 0x0020, 0x9111), 0x0020, 0x9128) : std::nullopt;
        h.frame_temporal.push_back(temporal.value_or(std::numeric_limits<double>::infinity()));
    }
}

/// Reads the header of a file; returns nothing when GDCM cannot parse it or it holds no image.
std::optional<SliceHeader> read_header(const std::string& path, std::string* why) {
    // GDCM trusts the lengths it reads (allocating them, or stopping the process with a failed
    // assertion), so the file's structure is checked first. A damaged DICOM file is an error even in
    // a folder, where files that are not DICOM are skipped: leaving out a slice would leave a gap.
    if (const std::optional<std::string> problem = detail::dicom_layout_problem(path)) {
        if (*problem != detail::not_dicom_file) throw_input_error(path, *problem);
        if (why) *why = *problem;
        return std::nullopt;
    }
    gdcm::Reader reader;
    reader.SetFileName(path.c_str());
    if (!reader.ReadUpToTag(gdcm::Tag(0x7fe0, 0x0010))) {
        if (why) *why = "not a DICOM file";
        return std::nullopt;
    }
    const gdcm::File& file = reader.GetFile();
    const TagReader tags(file, path);
    SliceHeader h;
    h.path = path;
    std::error_code ec;
    h.file_size = std::filesystem::file_size(path, ec);
    const std::optional<double> rows = tags.number(0x0028, 0x0010, "Rows");
    const std::optional<double> columns = tags.number(0x0028, 0x0011, "Columns");
    if (!rows || !columns) {
        if (why) *why = "not a DICOM image (no Rows and Columns)";
        return std::nullopt;
    }
    auto count = [&](double v, const char* name) {
        if (!(v >= 1 && v <= 1e9) || v != std::floor(v))
            throw_input_error(path, std::string("invalid ") + name + " " + std::to_string(v));
        return static_cast<std::size_t>(v);
    };
    h.rows = count(*rows, "Rows");
    h.columns = count(*columns, "Columns");
    if (const auto frames = tags.number(0x0028, 0x0008, "NumberOfFrames"))
        h.frames = count(*frames, "NumberOfFrames");
    if (const auto spp = tags.number(0x0028, 0x0002, "SamplesPerPixel")) h.samples_per_pixel = int(*spp);
    if (const auto bits = tags.number(0x0028, 0x0100, "BitsAllocated")) h.bits_allocated = int(*bits);
    h.series = tags.text(0x0020, 0x000e);
    h.modality = tags.text(0x0008, 0x0060);
    const gdcm::TransferSyntax& ts = file.GetHeader().GetDataSetTransferSyntax();
    h.encapsulated = ts.IsEncapsulated();
    const char* ts_name = ts.GetString();
    h.transfer_syntax = ts_name ? ts_name : "unknown";
    const std::vector<double> ipp = tags.numbers(0x0020, 0x0032, "ImagePositionPatient", 3);
    if (!ipp.empty()) h.position = std::array<double, 3>{ipp[0], ipp[1], ipp[2]};
    const std::vector<double> iop = tags.numbers(0x0020, 0x0037, "ImageOrientationPatient", 6);
    if (!iop.empty()) h.orientation = std::array<double, 6>{iop[0], iop[1], iop[2], iop[3], iop[4], iop[5]};
    const std::vector<double> ps = tags.numbers(0x0028, 0x0030, "PixelSpacing", 2);
    if (!ps.empty()) h.pixel_spacing = std::array<double, 2>{ps[0], ps[1]};
    if (const auto slope = tags.number(0x0028, 0x1053, "RescaleSlope")) {
        h.slope = *slope;
    } else if (const auto dose = tags.number(0x3004, 0x000e, "DoseGridScaling")) {
        h.slope = *dose;
    }
    if (const auto intercept = tags.number(0x0028, 0x1052, "RescaleIntercept")) h.intercept = *intercept;
    h.frame_offsets = tags.numbers(0x3004, 0x000c, "GridFrameOffsetVector");
    h.spacing_between_slices = tags.number(0x0018, 0x0088, "SpacingBetweenSlices");
    h.temporal_position = tags.number(0x0020, 0x0100, "TemporalPositionIdentifier");
    h.trigger_time = tags.number(0x0018, 0x1060, "TriggerTime");
    h.instance_number = tags.number(0x0020, 0x0013, "InstanceNumber");
    if (h.frames > 1)
        read_functional_groups(file.GetDataSet(), ts.GetSwapCode() == gdcm::SwapCode::LittleEndian, h);
    return h;
}

std::optional<SliceHeader> read_header_in_process(const std::string& path, std::string* why) {
    try {
        return read_header(path, why);
    } catch (const InputError&) {
        throw;
    } catch (const std::bad_alloc&) {
        throw;
    } catch (...) {
        if (why) *why = "not a DICOM file";
        return std::nullopt;
    }
}

template <class T, std::size_t N> void pack(detail::Packer& out, const std::optional<std::array<T, N>>& v) {
    out.u64(v.has_value());
    if (v)
        for (double x : *v) out.f64(x);
}

template <class T, std::size_t N> void unpack(detail::Unpacker& in, std::optional<std::array<T, N>>& v) {
    if (!in.u64()) return;
    v.emplace();
    for (double& x : *v) x = in.f64();
}

void pack(detail::Packer& out, const std::optional<double>& v) {
    out.u64(v.has_value());
    out.f64(v.value_or(0.0));
}

void unpack(detail::Unpacker& in, std::optional<double>& v) {
    const bool has = in.u64() != 0;
    const double x = in.f64();
    if (has) v = x;
}

std::string pack_header(const std::optional<SliceHeader>& header, const std::string& why) {
    detail::Packer out;
    out.u64(header.has_value());
    if (!header) {
        out.text(why);
        return out.take();
    }
    const SliceHeader& h = *header;
    out.text(h.path);
    out.u64(h.file_size);
    out.text(h.series);
    out.text(h.modality);
    out.text(h.transfer_syntax);
    out.u64(h.encapsulated);
    out.u64(h.rows);
    out.u64(h.columns);
    out.u64(h.frames);
    out.u64(std::uint64_t(std::int64_t(h.samples_per_pixel)));
    out.u64(std::uint64_t(std::int64_t(h.bits_allocated)));
    pack(out, h.position);
    pack(out, h.orientation);
    pack(out, h.pixel_spacing);
    out.f64(h.slope);
    out.f64(h.intercept);
    out.u64(h.frame_offsets.size());
    for (double x : h.frame_offsets) out.f64(x);
    pack(out, h.spacing_between_slices);
    pack(out, h.temporal_position);
    pack(out, h.trigger_time);
    pack(out, h.instance_number);
    out.u64(h.frame_positions.size());
    for (std::size_t f = 0; f < h.frame_positions.size(); ++f) {
        for (double x : h.frame_positions[f]) out.f64(x);
        out.f64(h.frame_temporal[f]);
    }
    return out.take();
}

std::optional<SliceHeader> unpack_header(const std::string& bytes, std::string* why) {
    detail::Unpacker in(bytes);
    if (!in.u64()) {
        const std::string reason = in.text();
        if (why) *why = reason;
        return std::nullopt;
    }
    SliceHeader h;
    h.path = in.text();
    h.file_size = in.u64();
    h.series = in.text();
    h.modality = in.text();
    h.transfer_syntax = in.text();
    h.encapsulated = in.u64() != 0;
    h.rows = in.u64();
    h.columns = in.u64();
    h.frames = in.u64();
    h.samples_per_pixel = int(std::int64_t(in.u64()));
    h.bits_allocated = int(std::int64_t(in.u64()));
    unpack(in, h.position);
    unpack(in, h.orientation);
    unpack(in, h.pixel_spacing);
    h.slope = in.f64();
    h.intercept = in.f64();
    const std::uint64_t offsets = in.u64();
    for (std::uint64_t n = 0; n < offsets; ++n) h.frame_offsets.push_back(in.f64());
    unpack(in, h.spacing_between_slices);
    unpack(in, h.temporal_position);
    unpack(in, h.trigger_time);
    unpack(in, h.instance_number);
    const std::uint64_t placed = in.u64();
    if (placed > h.frames) { // never more than the frames
        if (why) *why = "a damaged header message";
        return std::nullopt;
    }
    for (std::uint64_t f = 0; f < placed; ++f) {
        std::array<double, 3> p{};
        for (double& x : p) x = in.f64();
        h.frame_positions.push_back(p);
        h.frame_temporal.push_back(in.f64());
    }
    return h;
}

double gdcm_time_limit(const std::string& path) {
    std::error_code ec;
    const std::uintmax_t size = std::filesystem::file_size(path, ec);
    return detail::isolated_time_limit(ec ? 0 : size);
}

/// The headers of files, read by GDCM in one child process: GDCM stops the process with a failed
/// assertion (or worse) on some damaged files that the structure check lets through. A file GDCM
/// cannot parse gives nothing (and the reason in `why`, for a single file).
std::vector<std::optional<SliceHeader>> read_headers_quietly(const std::vector<std::string>& paths,
                                                             std::string* why = nullptr) {
    double seconds = 0;
    for (const std::string& p : paths) seconds += gdcm_time_limit(p);
    const std::vector<std::string> packed = detail::run_isolated(
        paths.size(), [&](std::size_t k) { return paths[k]; }, "GDCM", seconds,
        [&](std::size_t k) {
            std::string reason;
            const std::optional<SliceHeader> h = read_header_in_process(paths[k], &reason);
            return pack_header(h, reason);
        });
    std::vector<std::optional<SliceHeader>> headers;
    for (const std::string& bytes : packed) headers.push_back(unpack_header(bytes, why));
    return headers;
}

/// A volume axis: which patient axis it follows and in which direction.
struct AxisMap {
    int axis = 0;
    double sign = 1.0;
};

/// The patient axis a direction cosine vector follows, when it follows one (every component within
/// 1e-4 of 0 or of +-1).
std::optional<AxisMap> patient_axis(const double* v) {
    AxisMap m;
    int found = 0;
    for (int a = 0; a < 3; ++a) {
        if (std::abs(std::abs(v[a]) - 1.0) <= axis_tolerance) {
            m.axis = a;
            m.sign = v[a] > 0 ? 1.0 : -1.0;
            ++found;
        } else if (std::abs(v[a]) > axis_tolerance) {
            found = 2;
        }
    }
    if (found != 1) return std::nullopt;
    return m;
}

/// Whether the uncompressed pixel data (`stored` bytes) are all in the file: GDCM pads data cut short.
/// The element is the first (7FE0,0010) tag in the file (an earlier false match only weakens the check).
bool pixel_data_fits(const SliceHeader& h, std::uint64_t stored) {
    const detail::InputFile file(h.path);
    const detail::FileBytes bytes = detail::read_all(file);
    const unsigned char* b = bytes.data.get();
    static const unsigned char little[4] = {0xe0, 0x7f, 0x10, 0x00}, big[4] = {0x7f, 0xe0, 0x00, 0x10};
    for (std::size_t at = 0; at + 8 <= bytes.size; ++at) {
        if (std::memcmp(b + at, little, 4) != 0 && std::memcmp(b + at, big, 4) != 0) continue;
        const bool explicit_vr = (b[at + 4] == 'O' && (b[at + 5] == 'W' || b[at + 5] == 'B'));
        const std::uint64_t value = at + (explicit_vr ? 12 : 8);
        return value <= bytes.size && bytes.size - value >= stored;
    }
    return false;
}

double dot(const std::array<double, 3>& a, const double* b) {
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
}

/// One slice of the volume: a frame of a file at a position along the slice normal.
struct Slice {
    const SliceHeader* header;
    std::size_t frame;
    std::array<double, 3> position;
    double distance;
    /// What orders the slices at one position of a time series: the temporal position, the trigger
    /// time, the instance (or frame) number; infinity where absent.
    std::array<double, 3> order;
};

constexpr double unordered = std::numeric_limits<double>::infinity();

/// A single-frame file's slice.
Slice file_slice(const SliceHeader& h, const double* normal) {
    return {&h,
            0,
            *h.position,
            dot(*h.position, normal),
            {h.temporal_position.value_or(unordered), h.trigger_time.value_or(unordered),
             h.instance_number.value_or(unordered)}};
}

/// Decoded pixel data of one file, as stored (before rescaling).
struct Pixels {
    std::string bytes;
    gdcm::PixelFormat::ScalarType type = gdcm::PixelFormat::UINT8;
    std::size_t sample_size = 1;

    double value(std::size_t n) const {
        const char* p = bytes.data() + n * sample_size;
        switch (type) {
        case gdcm::PixelFormat::UINT8:
            return double(*reinterpret_cast<const std::uint8_t*>(p));
        case gdcm::PixelFormat::INT8:
            return double(*reinterpret_cast<const std::int8_t*>(p));
        case gdcm::PixelFormat::UINT16: {
            std::uint16_t v;
            std::memcpy(&v, p, 2);
            return double(v);
        }
        case gdcm::PixelFormat::INT16: {
            std::int16_t v;
            std::memcpy(&v, p, 2);
            return double(v);
        }
        case gdcm::PixelFormat::UINT32: {
            std::uint32_t v;
            std::memcpy(&v, p, 4);
            return double(v);
        }
        case gdcm::PixelFormat::INT32: {
            std::int32_t v;
            std::memcpy(&v, p, 4);
            return double(v);
        }
        case gdcm::PixelFormat::FLOAT32: {
            float v;
            std::memcpy(&v, p, 4);
            return double(v);
        }
        default: {
            double v;
            std::memcpy(&v, p, 8);
            return v;
        }
        }
    }
};

Pixels decode_in_process(const SliceHeader& h) {
    gdcm::ImageReader reader;
    reader.SetFileName(h.path.c_str());
    bool read = false;
    // Compressed data are decoded by codecs (libjpeg, pvrg-jpeg...) that print their complaints: the
    // child process this runs in has stdout and stderr on /dev/null.
    try {
        read = reader.Read();
    } catch (const std::bad_alloc&) {
        throw;
    } catch (...) {
        read = false;
    }
    if (!read) throw_input_error(h.path, "cannot read the image (truncated or damaged pixel data?)");
    const gdcm::Image& image = reader.GetImage();
    const gdcm::PixelFormat& format = image.GetPixelFormat();
    if (format.GetSamplesPerPixel() != 1)
        throw_input_error(h.path, "colour images are not supported (SamplesPerPixel " +
                                      std::to_string(format.GetSamplesPerPixel()) + ")");
    Pixels px;
    px.type = format.GetScalarType();
    switch (px.type) {
    case gdcm::PixelFormat::UINT8:
    case gdcm::PixelFormat::INT8:
        px.sample_size = 1;
        break;
    case gdcm::PixelFormat::UINT16:
    case gdcm::PixelFormat::INT16:
        px.sample_size = 2;
        break;
    case gdcm::PixelFormat::UINT32:
    case gdcm::PixelFormat::INT32:
    case gdcm::PixelFormat::FLOAT32:
        px.sample_size = 4;
        break;
    case gdcm::PixelFormat::FLOAT64:
        px.sample_size = 8;
        break;
    default:
        throw_input_error(h.path, std::string("unsupported pixel format ") + format.GetScalarTypeAsString());
    }
    const unsigned* dims = image.GetDimensions();
    const std::size_t frames = image.GetNumberOfDimensions() > 2 ? dims[2] : 1;
    if (dims[0] != h.columns || dims[1] != h.rows || frames != h.frames)
        throw_input_error(h.path, "the image size does not match its header");
    const std::size_t expected = h.rows * h.columns * h.frames * px.sample_size;
    if (image.GetBufferLength() != expected)
        throw_input_error(h.path, "pixel data hold " + std::to_string(image.GetBufferLength()) +
                                      " bytes, expected " + std::to_string(expected));
    px.bytes.resize(expected);
    bool ok = false;
    try {
        ok = image.GetBuffer(px.bytes.data());
    } catch (const std::bad_alloc&) {
        throw;
    } catch (...) {
        ok = false;
    }
    if (!ok)
        throw_input_error(h.path, "cannot decode the pixel data (transfer syntax " + h.transfer_syntax +
                                      "; compressed data need a codec GDCM was built with)");
    return px;
}

/// The pixel data of the files, in their order, decoded by GDCM (and its codecs) in one child
/// process.
std::vector<Pixels> decode(const std::vector<SliceHeader>& files) {
    double seconds = 0;
    for (const SliceHeader& h : files) seconds += gdcm_time_limit(h.path);
    std::vector<std::string> packed = detail::run_isolated(
        files.size(), [&](std::size_t k) { return files[k].path; }, "GDCM", seconds,
        [&](std::size_t k) {
            const Pixels px = decode_in_process(files[k]);
            detail::Packer out;
            out.u64(std::uint64_t(px.type));
            out.u64(px.sample_size);
            out.bytes(px.bytes.data(), px.bytes.size());
            return out.take();
        });
    std::vector<Pixels> pixels;
    for (std::string& bytes : packed) {
        detail::Unpacker in(bytes);
        Pixels px;
        px.type = static_cast<gdcm::PixelFormat::ScalarType>(in.u64());
        px.sample_size = in.u64();
        bytes.erase(0, in.position()); // in place: the pixels are not copied
        px.bytes = std::move(bytes);
        pixels.push_back(std::move(px));
    }
    return pixels;
}

/// The files of a folder that hold DICOM images, in name order.
std::vector<SliceHeader> scan_folder(const std::string& folder) {
    namespace fs = std::filesystem;
    std::vector<std::string> names;
    std::error_code ec;
    fs::directory_iterator it(folder, ec);
    if (ec) throw_input_error(folder, "cannot list the folder: " + ec.message());
    for (; it != fs::directory_iterator(); it.increment(ec)) {
        if (ec) throw_input_error(folder, "cannot list the folder: " + ec.message());
        std::error_code e2;
        if (it->is_regular_file(e2)) names.push_back(it->path().string());
    }
    std::sort(names.begin(), names.end());
    std::vector<SliceHeader> headers;
    for (auto& h : read_headers_quietly(names))
        if (h) headers.push_back(std::move(*h));
    return headers;
}

/// Picks one series out of the headers of a folder.
std::vector<SliceHeader> choose_series(const std::string& prefix, std::vector<SliceHeader> headers,
                                       const std::string& wanted) {
    std::map<std::string, std::size_t> counts;
    for (const SliceHeader& h : headers) ++counts[h.series];
    auto list = [&]() {
        std::string text;
        for (const auto& [uid, n] : counts) {
            if (!text.empty()) text += ", ";
            text += uid.empty() ? std::string("(no uid)") : uid;
            text += " (" + std::to_string(n) + (n == 1 ? " file)" : " files)");
        }
        return text;
    };
    std::string uid = wanted;
    if (uid.empty()) {
        if (counts.size() > 1)
            throw_input_error(prefix, std::to_string(counts.size()) +
                                          " series here; choose one with --series UID: " + list());
        uid = counts.begin()->first;
    } else if (!counts.count(uid)) {
        throw_input_error(prefix, "no series " + quote_text(uid) + " here; found: " + list());
    }
    headers.erase(
        std::remove_if(headers.begin(), headers.end(), [&](const SliceHeader& h) { return h.series != uid; }),
        headers.end());
    return headers;
}

/// Of a series whose positions each hold several slices (a time series: cardiac phases, perfusion),
/// the slices of volume `frame`; `volumes` gets how many there are (1 when no position repeats).
/// The slices at one position are ordered by TemporalPositionIdentifier, then TriggerTime, then
/// InstanceNumber, then file name; volume t takes the t-th of every position. `slices` is sorted by
/// distance along the normal.
std::vector<Slice> slices_of_volume(const std::string& prefix, const std::vector<Slice>& slices,
                                    std::optional<std::size_t> frame, std::size_t& volumes) {
    // Runs of slices at one position (within 1e-4 mm along the normal).
    std::vector<std::size_t> run_start{0};
    for (std::size_t k = 1; k < slices.size(); ++k)
        if (slices[k].distance - slices[k - 1].distance >= 1e-4) run_start.push_back(k);
    run_start.push_back(slices.size());
    volumes = run_start[1] - run_start[0];
    for (std::size_t r = 0; r + 1 < run_start.size(); ++r) {
        const std::size_t here = run_start[r + 1] - run_start[r];
        if (here == volumes) continue;
        // Name two slices that share a position.
        std::size_t repeated = 0;
        while (run_start[repeated + 1] - run_start[repeated] < 2) ++repeated;
        const std::size_t at = run_start[repeated];
        throw_input_error(prefix, "two slices at the same position (" + quote_text(slices[at].header->path) +
                                      ", " + quote_text(slices[at + 1].header->path) +
                                      "), and not every position holds as many (" + std::to_string(volumes) +
                                      " slices at one, " + std::to_string(here) + " at another)");
    }
    const std::size_t chosen =
        detail::chosen_frame(prefix, volumes, frame,
                             "a series of " + std::to_string(volumes) + " volumes (each position " +
                                 std::to_string(volumes) + " times)");
    if (volumes == 1) return slices;
    auto key = [&](const Slice& a) { return std::make_tuple(a.order, std::string_view(a.header->path)); };
    std::vector<Slice> run, out;
    for (std::size_t r = 0; r + 1 < run_start.size(); ++r) {
        run.assign(slices.begin() + std::ptrdiff_t(run_start[r]),
                   slices.begin() + std::ptrdiff_t(run_start[r + 1]));
        std::sort(run.begin(), run.end(), [&](const Slice& a, const Slice& b) { return key(a) < key(b); });
        out.push_back(run[chosen]);
    }
    return out;
}

Volume assemble(const std::string& prefix, const std::vector<SliceHeader>& files,
                std::optional<std::size_t> frame) {
    const SliceHeader& first = files.front();
    for (const SliceHeader& h : files) {
        if (h.samples_per_pixel != 1)
            throw_input_error(h.path, "colour images are not supported (SamplesPerPixel " +
                                          std::to_string(h.samples_per_pixel) + ")");
        if (h.rows != first.rows || h.columns != first.columns)
            throw_input_error(prefix, "inconsistent slice sizes: " + quote_text(first.path) + " is " +
                                          std::to_string(first.columns) + "x" + std::to_string(first.rows) +
                                          ", " + quote_text(h.path) + " is " + std::to_string(h.columns) +
                                          "x" + std::to_string(h.rows));
        if (!h.position) throw_input_error(h.path, "no ImagePositionPatient: the slice cannot be placed");
        if (!h.orientation) throw_input_error(h.path, "no ImageOrientationPatient");
        if (!h.pixel_spacing) throw_input_error(h.path, "no PixelSpacing");
        for (int c = 0; c < 6; ++c)
            if (std::abs((*h.orientation)[c] - (*first.orientation)[c]) > axis_tolerance)
                throw_input_error(prefix, "slices have different orientations");
        for (int c = 0; c < 2; ++c)
            if (std::abs((*h.pixel_spacing)[c] - (*first.pixel_spacing)[c]) >
                1e-4 * (*first.pixel_spacing)[c])
                throw_input_error(prefix, "slices have different PixelSpacing");
        if (h.frames > 1 && files.size() > 1)
            throw_input_error(prefix, "a series of several multi-frame files is not supported");
    }
    const std::array<double, 6>& iop = *first.orientation;
    // An axis-aligned series is stored with its grid axes along the patient axes (flips as negative
    // spacings); an oblique one keeps the image's own axes (row, column, slice normal) as directions.
    const std::optional<AxisMap> row_axis = patient_axis(&iop[0]), column_axis = patient_axis(&iop[3]);
    const bool oblique = !row_axis || !column_axis;
    AxisMap row{0, 1.0}, column{1, 1.0}, slice{2, 1.0};
    double normal[3] = {0, 0, 0};
    AxisDirections axes = identity_axes;
    if (!oblique) {
        row = *row_axis;
        column = *column_axis;
        if (row.axis == column.axis)
            throw_input_error(prefix, "invalid ImageOrientationPatient (parallel axes)");
        const int slice_axis = 3 - row.axis - column.axis;
        // n = row x column for unit vectors along patient axes.
        double r[3] = {0, 0, 0}, c[3] = {0, 0, 0};
        r[row.axis] = row.sign;
        c[column.axis] = column.sign;
        normal[0] = r[1] * c[2] - r[2] * c[1];
        normal[1] = r[2] * c[0] - r[0] * c[2];
        normal[2] = r[0] * c[1] - r[1] * c[0];
        slice = {slice_axis, normal[slice_axis]};
    } else {
        std::array<double, 3> r{iop[0], iop[1], iop[2]}, c{iop[3], iop[4], iop[5]};
        for (auto* u : {&r, &c}) {
            const double length = std::sqrt(dot(*u, u->data()));
            if (!(std::abs(length - 1.0) <= 1e-2))
                throw_input_error(prefix, "invalid ImageOrientationPatient (not unit vectors)");
            for (double& x : *u) x /= length;
        }
        if (std::abs(dot(r, c.data())) > 1e-3)
            throw_input_error(prefix, "invalid ImageOrientationPatient (row and column not perpendicular)");
        std::array<double, 3> n{r[1] * c[2] - r[2] * c[1], r[2] * c[0] - r[0] * c[2],
                                r[0] * c[1] - r[1] * c[0]};
        const double length = std::sqrt(dot(n, n.data()));
        for (int a = 0; a < 3; ++a) normal[a] = n[a] / length;
        axes = {r, c, {normal[0], normal[1], normal[2]}};
    }

    std::vector<Slice> slices;
    if (!first.frame_positions.empty()) {
        // An enhanced image: each frame placed by its own ImagePositionPatient.
        for (std::size_t f = 0; f < first.frames; ++f)
            slices.push_back({&first,
                              f,
                              first.frame_positions[f],
                              dot(first.frame_positions[f], normal),
                              {first.frame_temporal[f], unordered, double(f)}});
    } else if (first.frames > 1) {
        std::vector<double> offsets = first.frame_offsets;
        if (offsets.empty() && first.spacing_between_slices) {
            for (std::size_t f = 0; f < first.frames; ++f)
                offsets.push_back(double(f) * *first.spacing_between_slices);
        }
        if (offsets.empty())
            throw_input_error(first.path, "multi-frame image without GridFrameOffsetVector or "
                                          "SpacingBetweenSlices: the frames cannot be placed");
        if (offsets.size() != first.frames)
            throw_input_error(first.path, "GridFrameOffsetVector has " + std::to_string(offsets.size()) +
                                              " values for " + std::to_string(first.frames) + " frames");
        // Offsets are relative to the first frame's position when the first is 0, else absolute.
        const double base = offsets[0] == 0.0 ? 0.0 : dot(*first.position, normal);
        for (std::size_t f = 0; f < first.frames; ++f) {
            std::array<double, 3> p = *first.position;
            for (int a = 0; a < 3; ++a) p[a] += (offsets[f] - base) * normal[a];
            slices.push_back({&first, f, p, dot(p, normal), {unordered, unordered, double(f)}});
        }
    } else {
        for (const SliceHeader& h : files) slices.push_back(file_slice(h, normal));
    }
    if (slices.size() < 2) throw_input_error(prefix, "a single slice is not a volume");
    std::stable_sort(slices.begin(), slices.end(),
                     [](const Slice& a, const Slice& b) { return a.distance < b.distance; });
    // A time series keeps the slices of the volume asked for, and decodes only their files.
    std::size_t volumes = 1;
    std::vector<SliceHeader> kept;
    if (first.frames == 1 || !first.frame_positions.empty()) {
        slices = slices_of_volume(prefix, slices, frame, volumes);
        if (volumes > 1 && first.frames == 1) {
            kept.reserve(slices.size());
            for (Slice& s : slices) {
                kept.push_back(*s.header);
                s.header = &kept.back();
            }
        }
    } else {
        detail::chosen_frame(prefix, 1, frame, "");
    }
    const std::vector<SliceHeader>& used = kept.empty() ? files : kept;
    const double step = (slices.back().distance - slices.front().distance) / double(slices.size() - 1);
    const double tolerance = std::max(1e-3, 0.01 * step);
    for (std::size_t k = 0; k + 1 < slices.size(); ++k) {
        const double d = slices[k + 1].distance - slices[k].distance;
        if (d < 1e-6)
            throw_input_error(prefix, "two slices at the same position (" +
                                          quote_text(slices[k].header->path) + ", " +
                                          quote_text(slices[k + 1].header->path) + ")");
        if (std::abs(d - step) > tolerance)
            throw_input_error(prefix, "uneven slice spacing: a step of " + std::to_string(d) +
                                          " mm where the mean is " + std::to_string(step) + " mm");
        for (int a = 0; a < 3; ++a) {
            const double in_plane = slices[k + 1].position[a] - slices[0].position[a] -
                                    (slices[k + 1].distance - slices[0].distance) * normal[a];
            if (std::abs(in_plane) > tolerance)
                throw_input_error(prefix,
                                  "slices are not aligned (ImagePositionPatient shifts within the plane)");
        }
    }

    // Sizes, checked against the files before anything is decoded.
    const std::size_t source_dims[3] = {first.columns, first.rows, slices.size()};
    const AxisMap maps[3] = {row, column, slice};
    const double source_spacing[3] = {(*first.pixel_spacing)[1], (*first.pixel_spacing)[0], step};
    std::array<std::size_t, 3> dims{};
    std::array<double, 3> spacing{}, origin = slices.front().position;
    for (int s = 0; s < 3; ++s) {
        dims[maps[s].axis] = source_dims[s];
        spacing[maps[s].axis] = maps[s].sign * source_spacing[s];
    }
    detail::check_geometry(prefix, {std::abs(spacing[0]), std::abs(spacing[1]), std::abs(spacing[2])},
                           origin);
    detail::checked_volume_bytes(prefix, dims, 4);
    for (const SliceHeader& h : used) {
        const std::uint64_t stored =
            std::uint64_t(h.rows) * h.columns * h.frames * std::max(1, h.bits_allocated / 8);
        const std::uint64_t limit =
            h.encapsulated ? h.file_size * max_decode_ratio + (1u << 20) : h.file_size;
        if (stored > limit || (!h.encapsulated && !pixel_data_fits(h, stored)))
            throw_input_error(h.path, "truncated: the header describes " + std::to_string(stored) +
                                          " bytes of pixel data, which the file (" +
                                          std::to_string(h.file_size) + " bytes) does not hold");
    }

    // Decode, keeping each file's pixels once (pixels[f] for used[f]); find the range after rescaling.
    const std::vector<Pixels> pixels = decode(used);
    bool integral = true;
    double low = INFINITY, high = -INFINITY;
    for (std::size_t f = 0; f < used.size(); ++f) {
        const SliceHeader& h = used[f];
        const Pixels& px = pixels[f];
        const bool float_data =
            px.type == gdcm::PixelFormat::FLOAT32 || px.type == gdcm::PixelFormat::FLOAT64;
        if (float_data || h.slope != std::floor(h.slope) || h.intercept != std::floor(h.intercept))
            integral = false;
        const std::size_t n = h.rows * h.columns * h.frames;
        for (std::size_t i = 0; i < n; ++i) {
            const double v = h.slope * px.value(i) + h.intercept;
            low = std::min(low, v);
            high = std::max(high, v);
        }
    }
    ScalarType type = ScalarType::f32;
    if (integral && low >= -32768 && high <= 32767)
        type = ScalarType::i16;
    else if (integral && low >= -2147483648.0 && high <= 2147483647.0)
        type = ScalarType::i32;

    Volume volume(type, dims);
    const std::size_t stride[3] = {1, dims[0], dims[0] * dims[1]};
    const std::size_t st[3] = {stride[row.axis], stride[column.axis], stride[slice.axis]};
    const std::size_t plane = first.rows * first.columns;
    void* out = volume.mutable_data();
    for (std::size_t k = 0; k < slices.size(); ++k) {
        const Slice& s = slices[k];
        const Pixels& px = pixels[std::size_t(s.header - used.data())];
        const double slope = s.header->slope, intercept = s.header->intercept;
        for (std::size_t j = 0; j < first.rows; ++j)
            for (std::size_t i = 0; i < first.columns; ++i) {
                const double v = slope * px.value(s.frame * plane + j * first.columns + i) + intercept;
                const std::size_t at = i * st[0] + j * st[1] + k * st[2];
                if (type == ScalarType::i16)
                    static_cast<std::int16_t*>(out)[at] = static_cast<std::int16_t>(v);
                else if (type == ScalarType::i32)
                    static_cast<std::int32_t*>(out)[at] = static_cast<std::int32_t>(v);
                else
                    static_cast<float*>(out)[at] = static_cast<float>(v);
            }
    }
    volume.spacing = spacing;
    volume.origin = origin;
    volume.axes = axes;
    volume.space = AnatomicalSpace::lps; // patient coordinates
    volume.description = prefix;
    volume.file_volumes = volumes;
    return volume;
}

void silence_gdcm() {
    static const bool done = [] {
        gdcm::Trace::SetDebug(false);
        gdcm::Trace::SetWarning(false);
        gdcm::Trace::SetError(false);
        return true;
    }();
    (void)done;
}

} // namespace
#endif

Volume read_dicom(const std::string& path, const std::string& series_uid, std::optional<std::size_t> frame) {
#ifndef WARPCUBES_HAVE_GDCM
    (void)series_uid;
    (void)frame;
    detail::throw_input_error(path, "built without DICOM support");
#else
    namespace fs = std::filesystem;
    silence_gdcm();
    std::error_code ec;
    if (fs::is_directory(path, ec)) {
        std::vector<SliceHeader> headers = scan_folder(path);
        if (headers.empty()) throw_input_error(path, "no DICOM images in the folder");
        return assemble(path, choose_series(path, std::move(headers), series_uid), frame);
    }
    { const detail::InputFile probe(path); }
    std::string why;
    std::optional<SliceHeader> header = std::move(read_headers_quietly({path}, &why).front());
    if (!header) throw_input_error(path, why);
    if (!series_uid.empty() && header->series != series_uid)
        throw_input_error(path, "the file belongs to series " + quote_text(header->series) + ", not " +
                                    quote_text(series_uid));
    if (header->frames > 1) return assemble(path, {*header}, frame);
    // One slice of a series: the files of its folder with the same SeriesInstanceUID.
    std::string folder = fs::path(path).parent_path().string();
    if (folder.empty()) folder = ".";
    std::vector<SliceHeader> headers = scan_folder(folder);
    headers.erase(std::remove_if(headers.begin(), headers.end(),
                                 [&](const SliceHeader& h) { return h.series != header->series; }),
                  headers.end());
    if (headers.empty()) headers.push_back(*header);
    return assemble(path, headers, frame);
#endif
}

} // namespace warpcubes
