// Private file helpers for the readers and writers: checked input files, bounded gzip inflation,
// byte order conversion and an atomic buffered output file.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <string>
#include <string_view>

namespace warpcubes::detail {

/// Throws InputError("PREFIX: WHAT").
[[noreturn]] void throw_input_error(const std::string& prefix, const std::string& what);

/// `text` in single quotes, shortened to a sane length, with control characters replaced by '?'
/// so that it can be embedded in a one-line error message.
std::string quote_text(std::string_view text);

/// The extension of the file name in `path`, including the dot, lowercased ("" when none).
std::string lowercase_extension(const std::string& path);

/// ASCII lowercase copy.
std::string to_lower(std::string_view text);

/// True when the host stores multi-byte numbers little-endian.
bool host_is_little_endian();

/// Reverses the bytes of each of `count` elements of `element_size` (1, 2, 4 or 8) bytes, in place.
void swap_bytes(void* data, std::size_t count, std::size_t element_size);

/// Formats `index` into a "name%03d.raw" pattern (one %d, %i or %u with optional 0 flag and width,
/// as NRRD and MetaImage file lists use). False when the pattern is not of that form.
bool format_pattern(std::string_view pattern, long long index, std::string& out);

/// Multiplies with overflow detection; returns false on overflow.
bool checked_mul(std::size_t a, std::size_t b, std::size_t& result);
/// Adds with overflow detection; returns false on overflow.
bool checked_add(std::size_t a, std::size_t b, std::size_t& result);

/// Checks that every extent is at least 2 and that the sample count and byte size fit in size_t;
/// returns the byte size. Throws InputError("PREFIX: ...").
std::size_t checked_volume_bytes(const std::string& prefix, const std::array<std::size_t, 3>& dims,
                                 std::size_t sample_size);
/// Checks that spacings are finite and positive and origin components finite.
void check_geometry(const std::string& prefix, const std::array<double, 3>& spacing,
                    const std::array<double, 3>& origin);

/// A regular file opened for reading. Every failure throws InputError whose message starts with the
/// error prefix (by default the path).
class InputFile {
public:
    explicit InputFile(const std::string& path);
    InputFile(const std::string& path, std::string error_prefix);
    ~InputFile();
    InputFile(const InputFile&) = delete;
    InputFile& operator=(const InputFile&) = delete;

    const std::string& path() const { return path_; }
    const std::string& error_prefix() const { return prefix_; }
    std::uint64_t size() const { return size_; }

    /// Reads up to `n` bytes at `offset`; returns the count read (short only at end of file).
    std::size_t read_some(std::uint64_t offset, void* dst, std::size_t n) const;
    /// Reads exactly `n` bytes at `offset` or throws "truncated".
    void read_exact(std::uint64_t offset, void* dst, std::size_t n) const;

    /// Throws InputError("PREFIX: WHAT").
    [[noreturn]] void fail(const std::string& what) const;

    /// Maps `n` bytes at `offset` read-only and sets `data` to the address of byte `offset`; the returned
    /// handle unmaps them when its last copy goes. Returns null (and leaves `data` alone) when the range
    /// is not in the file or cannot be mapped: the caller then reads it instead. The mapping stays valid
    /// after the file is closed; the file must not be truncated while it is in use.
    std::shared_ptr<const void> map(std::uint64_t offset, std::size_t n, const void*& data) const;

private:
    std::string path_;
    std::string prefix_;
    int fd_ = -1;
    std::uint64_t size_ = 0;
};

/// Whether the file starts with the gzip magic (0x1f 0x8b), whatever its name.
bool starts_as_gzip(const InputFile& file);

/// Sample blocks at least this large are memory-mapped rather than read, when their layout allows
/// (contiguous, aligned for the sample type, host byte order).
inline constexpr std::size_t map_threshold = std::size_t{16} << 20;

/// True when `n` bytes at `offset` of `file` holding samples of `sample_size` bytes can be viewed in
/// place: at least map_threshold bytes, aligned for the type, and no byte swap needed.
bool worth_mapping(std::uint64_t offset, std::size_t n, std::size_t sample_size, bool needs_swap);

/// Bytes of a whole file in one uninitialised (not zero-filled) heap block.
struct FileBytes {
    std::shared_ptr<unsigned char[]> data;
    std::size_t size = 0;
};

/// Reads the whole file (`file.size()` bytes).
FileBytes read_all(const InputFile& file);
/// Reads `n` bytes at `offset` into a new block; throws "truncated" when the file is shorter.
FileBytes read_range(const InputFile& file, std::uint64_t offset, std::size_t n);

/// Largest ratio of inflated to deflated size that a deflate stream can reach, rounded up.
inline constexpr std::uint64_t max_deflate_ratio = 1032;

/// Inflates gzip (or zlib) data in `src`, discards the first `skip` inflated bytes, and writes exactly
/// `n` bytes to `dst`. Throws InputError (prefixed by `error_prefix`) when the stream is corrupt, ends
/// before skip + n bytes ("truncated"), or holds more than that ("trailing data"). Concatenated gzip
/// members are read as one stream; non-gzip bytes after the end of the stream are ignored.
/// `more_follows`: the stream may go on past skip + n bytes (later volumes of a file holding several);
/// it is not inflated past them.
void inflate_exact(const std::string& error_prefix, const unsigned char* src, std::size_t src_size,
                   std::uint64_t skip, void* dst, std::size_t n, bool more_follows = false);

/// Inflates the first `n` bytes of gzip (or zlib) data in `src` into `dst`: a header read before the
/// rest. Returns how many it got (fewer when the stream is shorter); throws InputError("PATH: corrupt
/// gzip data: ...") when the stream is corrupt before them.
std::size_t inflate_prefix(const std::string& path, const unsigned char* src, std::size_t src_size,
                           unsigned char* dst, std::size_t n);

/// A file written through a large buffer into a temporary file next to `path`, renamed into place by
/// commit(). Destroying it without commit() removes the temporary file. Write failures throw
/// RuntimeError("PATH: cannot write: REASON").
class AtomicFileWriter {
public:
    explicit AtomicFileWriter(std::string path);
    ~AtomicFileWriter();
    AtomicFileWriter(const AtomicFileWriter&) = delete;
    AtomicFileWriter& operator=(const AtomicFileWriter&) = delete;

    /// A pointer to at least `n` free bytes of buffer (n must not exceed buffer_capacity).
    /// Fill some of them and hand the end of what was written to advance().
    char* reserve(std::size_t n) {
        if (static_cast<std::size_t>(end_ - cursor_) < n) flush();
        return cursor_;
    }
    void advance(char* new_cursor) { cursor_ = new_cursor; }
    void write(const void* data, std::size_t n);
    void write(std::string_view text) { write(text.data(), text.size()); }

    /// Flushes, closes and renames the temporary file onto the path.
    void commit();

    static constexpr std::size_t buffer_capacity = std::size_t{1} << 22;

private:
    void flush();
    [[noreturn]] void fail(int error_number);
    void discard() noexcept;

    std::string path_;
    std::string temp_path_;
    int fd_ = -1;
    std::unique_ptr<char[]> buffer_;
    char* cursor_ = nullptr;
    char* end_ = nullptr;
};

} // namespace warpcubes::detail
