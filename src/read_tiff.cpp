// Multi-page TIFF stacks through libtiff: page k is slice z = k.
#include <cmath>
#include <cstdarg>
#include <cstdio>
#include <limits>
#include <string>
#include <vector>

#include "file_util.hpp"
#include "reader_util.hpp"
#include "warpcubes/read_volume.hpp"

#if WARPCUBES_HAVE_TIFF
#include <tiffio.h>
#endif

namespace warpcubes {

#if !WARPCUBES_HAVE_TIFF

Volume read_tiff(const std::string& path) {
    detail::throw_input_error(path, "built without TIFF support (libtiff was not found at build time)");
}

#else

namespace {

using detail::InputFile;
using detail::quote_text;
using detail::throw_input_error;

/// libtiff's messages for one open file, kept instead of printed.
struct Messages {
    std::string first_error;
};

int collect_error(TIFF*, void* user_data, const char* module, const char* format, va_list args) {
    Messages& messages = *static_cast<Messages*>(user_data);
    if (messages.first_error.empty()) {
        char text[512];
        std::vsnprintf(text, sizeof text, format, args);
        std::string line = module != nullptr && *module != '\0' ? std::string(module) + ": " + text : text;
        for (char& c : line) {
            if (c == '\n' || c == '\r') c = ' ';
        }
        messages.first_error = line;
    }
    return 1; // handled: nothing reaches stderr
}

int ignore_warning(TIFF*, void*, const char*, const char*, va_list) {
    return 1;
}

struct TiffCloser {
    void operator()(TIFF* tif) const {
        if (tif != nullptr) TIFFClose(tif);
    }
};
struct OptionsFreer {
    void operator()(TIFFOpenOptions* opts) const { TIFFOpenOptionsFree(opts); }
};

/// One page's layout, as checked before any sample is read.
struct Page {
    std::uint32_t width = 0;
    std::uint32_t height = 0;
    ScalarType type = ScalarType::u8;
    std::uint64_t stored_bytes = 0; // sum of the strip byte counts
    bool compressed = false;
};

class TiffReader {
public:
    explicit TiffReader(const std::string& path) : path_(path) {}

    [[noreturn]] void fail(const std::string& what) const {
        if (messages_.first_error.empty()) throw_input_error(path_, what);
        throw_input_error(path_, what + " (libtiff: " + messages_.first_error + ")");
    }

    TIFF* open() {
        std::unique_ptr<TIFFOpenOptions, OptionsFreer> opts(TIFFOpenOptionsAlloc());
        TIFFOpenOptionsSetErrorHandlerExtR(opts.get(), collect_error, &messages_);
        TIFFOpenOptionsSetWarningHandlerExtR(opts.get(), ignore_warning, nullptr);
        // Bounds any single buffer libtiff allocates on its own (strip buffers, tag arrays).
        TIFFOpenOptionsSetMaxSingleMemAlloc(opts.get(), tmsize_t{1} << 30);
        tif_.reset(TIFFOpenExt(path_.c_str(), "r", opts.get()));
        if (!tif_) fail("not a readable tiff file");
        return tif_.get();
    }

    Page page(std::size_t index) {
        TIFF* tif = tif_.get();
        const std::string where = "page " + std::to_string(index) + ": ";
        if (TIFFIsTiled(tif)) fail(where + "tiled tiff is not supported (only strips)");
        Page p;
        std::uint16_t spp = 1, bps = 1, format = SAMPLEFORMAT_UINT, photometric = PHOTOMETRIC_MINISBLACK;
        std::uint16_t compression = COMPRESSION_NONE;
        if (!TIFFGetField(tif, TIFFTAG_IMAGEWIDTH, &p.width) ||
            !TIFFGetField(tif, TIFFTAG_IMAGELENGTH, &p.height))
            fail(where + "missing image width or length");
        TIFFGetFieldDefaulted(tif, TIFFTAG_SAMPLESPERPIXEL, &spp);
        TIFFGetFieldDefaulted(tif, TIFFTAG_BITSPERSAMPLE, &bps);
        TIFFGetFieldDefaulted(tif, TIFFTAG_SAMPLEFORMAT, &format);
        TIFFGetFieldDefaulted(tif, TIFFTAG_COMPRESSION, &compression);
        TIFFGetField(tif, TIFFTAG_PHOTOMETRIC, &photometric);
        if (spp != 1)
            fail(where + "only single-channel images are supported, got " + std::to_string(spp) +
                 " samples per pixel");
        if (photometric == PHOTOMETRIC_PALETTE)
            fail(where + "palette (color-mapped) images are not supported");
        if (photometric != PHOTOMETRIC_MINISBLACK && photometric != PHOTOMETRIC_MINISWHITE)
            fail(where + "unsupported photometric interpretation " + std::to_string(photometric));
        if (!TIFFIsCODECConfigured(compression))
            fail(where + "unsupported compression " + std::to_string(compression) +
                 " (not available in libtiff)");
        p.compressed = compression != COMPRESSION_NONE;
        if (format == SAMPLEFORMAT_UINT && bps == 8)
            p.type = ScalarType::u8;
        else if (format == SAMPLEFORMAT_INT && bps == 8)
            p.type = ScalarType::i8;
        else if (format == SAMPLEFORMAT_UINT && bps == 16)
            p.type = ScalarType::u16;
        else if (format == SAMPLEFORMAT_INT && bps == 16)
            p.type = ScalarType::i16;
        else if (format == SAMPLEFORMAT_UINT && bps == 32)
            p.type = ScalarType::u32;
        else if (format == SAMPLEFORMAT_INT && bps == 32)
            p.type = ScalarType::i32;
        else if (format == SAMPLEFORMAT_IEEEFP && bps == 32)
            p.type = ScalarType::f32;
        else if (format == SAMPLEFORMAT_IEEEFP && bps == 64)
            p.type = ScalarType::f64;
        else
            fail(where + "unsupported sample type: " + std::to_string(bps) + "-bit sample format " +
                 std::to_string(format));
        const std::uint32_t strips = TIFFNumberOfStrips(tif);
        std::uint64_t* counts = nullptr;
        if (strips == 0 || !TIFFGetField(tif, TIFFTAG_STRIPBYTECOUNTS, &counts) || counts == nullptr)
            fail(where + "missing strip byte counts");
        for (std::uint32_t s = 0; s < strips; ++s) {
            if (__builtin_add_overflow(p.stored_bytes, counts[s], &p.stored_bytes))
                fail(where + "strip sizes overflow");
        }
        return p;
    }

    TIFF* handle() const { return tif_.get(); }
    const std::string& path() const { return path_; }

private:
    std::string path_;
    Messages messages_;
    std::unique_ptr<TIFF, TiffCloser> tif_;
};

/// Spacing from the resolution tags (pixels per unit) and an ImageJ description.
std::array<double, 3> tiff_spacing(TIFF* tif) {
    std::array<double, 3> spacing{1, 1, 1};
    const char* description = nullptr;
    bool imagej = false;
    if (TIFFGetField(tif, TIFFTAG_IMAGEDESCRIPTION, &description) && description != nullptr &&
        std::string_view(description).rfind("ImageJ=", 0) == 0) {
        imagej = true;
        std::string_view text(description);
        while (!text.empty()) {
            const std::size_t nl = text.find('\n');
            const std::string_view line = text.substr(0, nl);
            text = nl == std::string_view::npos ? std::string_view() : text.substr(nl + 1);
            const std::size_t eq = line.find('=');
            if (eq == std::string_view::npos) continue;
            const std::string_view key = detail::trim_blanks(line.substr(0, eq));
            const std::string_view value = detail::trim_blanks(line.substr(eq + 1));
            double v;
            if (key == "spacing" && detail::parse_number(value, v)) spacing[2] = v;
        }
    }
    // Pixels per unit; a file without an ImageJ description gets millimetres where the unit is known.
    std::uint16_t unit = RESUNIT_NONE;
    TIFFGetFieldDefaulted(tif, TIFFTAG_RESOLUTIONUNIT, &unit);
    double scale = 1.0;
    if (!imagej && unit == RESUNIT_INCH) scale = 25.4;
    if (!imagej && unit == RESUNIT_CENTIMETER) scale = 10.0;
    float resolution = 0;
    if (TIFFGetField(tif, TIFFTAG_XRESOLUTION, &resolution) && resolution != 0)
        spacing[0] = scale / static_cast<double>(resolution);
    if (TIFFGetField(tif, TIFFTAG_YRESOLUTION, &resolution) && resolution != 0)
        spacing[1] = scale / static_cast<double>(resolution);
    return spacing;
}

/// Refuses an ImageJ hyperstack whose pages are not all z slices.
void check_imagej_stack(const std::string& path, TIFF* tif) {
    const char* description = nullptr;
    if (!TIFFGetField(tif, TIFFTAG_IMAGEDESCRIPTION, &description) || description == nullptr) return;
    std::string_view text(description);
    if (text.rfind("ImageJ=", 0) != 0) return;
    for (const char* key : {"channels=", "frames="}) {
        const std::size_t at = text.find(std::string("\n") + key);
        if (at == std::string_view::npos) continue;
        long long n = 0;
        const std::string_view rest = text.substr(at + 1 + std::string_view(key).size());
        if (detail::parse_integer(rest.substr(0, rest.find('\n')), n) && n > 1) {
            throw_input_error(path, std::string("ImageJ hyperstack with ") + key + std::to_string(n) +
                                        " is not supported (only one channel and one frame)");
        }
    }
}

} // namespace

Volume read_tiff(const std::string& path) {
    using namespace detail;
    const InputFile file(path); // clear messages for a missing or unreadable file
    TiffReader reader(path);
    TIFF* tif = reader.open();

    // Check every page before allocating.
    constexpr std::size_t max_pages = 1000000;
    const Page first = reader.page(0);
    std::size_t pages = 1;
    std::uint64_t stored = first.stored_bytes;
    bool compressed = first.compressed;
    // A next-page offset that leads nowhere is damage, not the end of the stack.
    while (!TIFFLastDirectory(tif)) {
        if (!TIFFReadDirectory(tif)) {
            reader.fail("truncated or corrupt: cannot read page " + std::to_string(pages));
        }
        if (++pages > max_pages) reader.fail("too many pages");
        const Page p = reader.page(pages - 1);
        if (p.width != first.width || p.height != first.height) {
            reader.fail("page " + std::to_string(pages - 1) + " is " + std::to_string(p.width) + " x " +
                        std::to_string(p.height) + ", page 0 is " + std::to_string(first.width) + " x " +
                        std::to_string(first.height) + " (all pages must have the same size)");
        }
        if (p.type != first.type) {
            reader.fail("page " + std::to_string(pages - 1) + " has sample type " + scalar_name(p.type) +
                        ", page 0 has " + scalar_name(first.type));
        }
        stored += p.stored_bytes;
        compressed = compressed || p.compressed;
    }
    const std::array<std::size_t, 3> dims{first.width, first.height, pages};
    if (pages < 2) {
        throw_input_error(path, "a volume needs at least 2 pages (one per z slice), the file has 1");
    }
    const std::size_t bytes = checked_volume_bytes(path, dims, scalar_size(first.type));
    // Compressed strips cannot expand by more than this; uncompressed ones must hold every byte.
    const std::uint64_t max_ratio = compressed ? 4096 : 1;
    if (stored > file.size() || bytes / max_ratio > stored) {
        reader.fail("truncated: expected " + std::to_string(bytes) +
                    " bytes of samples, but the strips hold " + std::to_string(stored) + " bytes");
    }

    if (!TIFFSetDirectory(tif, 0)) reader.fail("cannot go back to page 0");
    check_imagej_stack(path, tif);
    const std::array<double, 3> spacing = tiff_spacing(tif);
    check_geometry(path, spacing, {0, 0, 0});

    Volume volume(first.type, dims);
    unsigned char* out = static_cast<unsigned char*>(volume.mutable_data());
    const std::size_t row_bytes = static_cast<std::size_t>(first.width) * scalar_size(first.type);
    for (std::size_t z = 0; z < pages; ++z) {
        if (z > 0 && !TIFFReadDirectory(tif)) reader.fail("cannot read page " + std::to_string(z));
        std::uint32_t rows_per_strip = first.height;
        TIFFGetFieldDefaulted(tif, TIFFTAG_ROWSPERSTRIP, &rows_per_strip);
        if (rows_per_strip == 0 || rows_per_strip > first.height) rows_per_strip = first.height;
        const std::uint32_t strips = TIFFNumberOfStrips(tif);
        std::uint32_t row = 0;
        for (std::uint32_t s = 0; s < strips && row < first.height; ++s) {
            const std::uint32_t rows = std::min(rows_per_strip, first.height - row);
            const std::size_t want = rows * row_bytes;
            const tmsize_t got =
                TIFFReadEncodedStrip(tif, s, out + row * row_bytes, static_cast<tmsize_t>(want));
            if (got < 0 || static_cast<std::size_t>(got) != want) {
                reader.fail("page " + std::to_string(z) + ", strip " + std::to_string(s) +
                            ": truncated or corrupt data");
            }
            row += rows;
        }
        if (row != first.height)
            reader.fail("page " + std::to_string(z) + ": the strips do not cover every row");
        out += static_cast<std::size_t>(first.height) * row_bytes;
    }
    // libtiff gives samples in the host's byte order.
    volume.spacing = spacing;
    volume.description = path;
    return volume;
}

#endif

} // namespace warpcubes
