#include "file_util.hpp"

#include <algorithm>
#include <atomic>
#include <bit>
#include <cerrno>
#include <chrono>
#include <climits>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <limits>
#include <random>

#include <fcntl.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <unistd.h>
#include <zlib.h>

#include "warpcubes/error.hpp"

namespace warpcubes::detail {

void throw_input_error(const std::string& prefix, const std::string& what) {
    throw InputError(prefix + ": " + what);
}

std::string quote_text(std::string_view text) {
    constexpr std::size_t max_chars = 60;
    std::string out = "'";
    for (std::size_t i = 0; i < text.size() && i < max_chars; ++i) {
        const unsigned char c = static_cast<unsigned char>(text[i]);
        out += (c < 0x20 || c == 0x7f) ? '?' : static_cast<char>(c);
    }
    if (text.size() > max_chars) out += "...";
    out += '\'';
    return out;
}

std::string to_lower(std::string_view text) {
    std::string out(text);
    for (char& c : out) {
        if (c >= 'A' && c <= 'Z') c = static_cast<char>(c - 'A' + 'a');
    }
    return out;
}

std::string lowercase_extension(const std::string& path) {
    const std::size_t slash = path.find_last_of('/');
    const std::size_t name_start = slash == std::string::npos ? 0 : slash + 1;
    const std::size_t dot = path.find_last_of('.');
    if (dot == std::string::npos || dot < name_start || dot == name_start) return {};
    return to_lower(std::string_view(path).substr(dot));
}

bool host_is_little_endian() {
    return std::endian::native == std::endian::little;
}

namespace {

template <class U> void swap_all(unsigned char* bytes, std::size_t count) {
    for (std::size_t i = 0; i < count; ++i) {
        U v;
        std::memcpy(&v, bytes + i * sizeof(U), sizeof(U));
        if constexpr (sizeof(U) == 2) {
            v = static_cast<U>(__builtin_bswap16(v));
        } else if constexpr (sizeof(U) == 4) {
            v = __builtin_bswap32(v);
        } else {
            v = __builtin_bswap64(v);
        }
        std::memcpy(bytes + i * sizeof(U), &v, sizeof(U));
    }
}

std::string errno_text(int error_number) {
    return std::strerror(error_number);
}

} // namespace

void swap_bytes(void* data, std::size_t count, std::size_t element_size) {
    unsigned char* bytes = static_cast<unsigned char*>(data);
    switch (element_size) {
    case 2:
        swap_all<std::uint16_t>(bytes, count);
        break;
    case 4:
        swap_all<std::uint32_t>(bytes, count);
        break;
    case 8:
        swap_all<std::uint64_t>(bytes, count);
        break;
    default:
        break;
    }
}

bool checked_mul(std::size_t a, std::size_t b, std::size_t& result) {
    return !__builtin_mul_overflow(a, b, &result);
}

bool checked_add(std::size_t a, std::size_t b, std::size_t& result) {
    return !__builtin_add_overflow(a, b, &result);
}

std::size_t checked_volume_bytes(const std::string& prefix, const std::array<std::size_t, 3>& dims,
                                 std::size_t sample_size) {
    if (dims[0] < 2 || dims[1] < 2 || dims[2] < 2) {
        throw_input_error(prefix, "dimensions must be at least 2 along each axis, got " +
                                      std::to_string(dims[0]) + " x " + std::to_string(dims[1]) + " x " +
                                      std::to_string(dims[2]));
    }
    std::size_t bytes = sample_size;
    for (std::size_t d : dims) {
        if (!checked_mul(bytes, d, bytes)) throw_input_error(prefix, "volume size overflows");
    }
    // Stay well below what any allocator or file offset can handle.
    if (bytes > (std::numeric_limits<std::size_t>::max() >> 2))
        throw_input_error(prefix, "volume size overflows");
    return bytes;
}

void check_geometry(const std::string& prefix, const std::array<double, 3>& spacing,
                    const std::array<double, 3>& origin) {
    for (double s : spacing) {
        if (!std::isfinite(s) || s <= 0) {
            char text[64];
            std::snprintf(text, sizeof text, "%g", s);
            throw_input_error(prefix, std::string("spacing must be finite and positive, got ") + text);
        }
    }
    for (double o : origin) {
        if (!std::isfinite(o)) throw_input_error(prefix, "origin must be finite");
    }
}

// ---------------------------------------------------------------------------------------------
// InputFile

InputFile::InputFile(const std::string& path) : InputFile(path, path) {}

InputFile::InputFile(const std::string& path, std::string error_prefix)
    : path_(path), prefix_(std::move(error_prefix)) {
    if (path.empty()) fail("cannot open: empty file name");
    // O_NONBLOCK keeps a FIFO from blocking the open; it is rejected right after by fstat.
    fd_ = ::open(path.c_str(), O_RDONLY | O_CLOEXEC | O_NONBLOCK);
    if (fd_ < 0) fail("cannot open: " + errno_text(errno));
    struct stat st {};
    if (::fstat(fd_, &st) != 0) {
        const int e = errno;
        ::close(fd_);
        fd_ = -1;
        fail("cannot open: " + errno_text(e));
    }
    if (S_ISDIR(st.st_mode)) {
        ::close(fd_);
        fd_ = -1;
        fail("is a directory");
    }
    if (!S_ISREG(st.st_mode)) {
        ::close(fd_);
        fd_ = -1;
        fail("not a regular file");
    }
    size_ = static_cast<std::uint64_t>(st.st_size);
}

InputFile::~InputFile() {
    if (fd_ >= 0) ::close(fd_);
}

void InputFile::fail(const std::string& what) const {
    throw_input_error(prefix_, what);
}

std::size_t InputFile::read_some(std::uint64_t offset, void* dst, std::size_t n) const {
    unsigned char* out = static_cast<unsigned char*>(dst);
    std::size_t done = 0;
    while (done < n) {
        // Linux transfers at most about 2 GiB per call.
        const std::size_t chunk = std::min<std::size_t>(n - done, std::size_t{1} << 30);
        const ssize_t got = ::pread(fd_, out + done, chunk, static_cast<off_t>(offset + done));
        if (got < 0) {
            if (errno == EINTR) continue;
            fail("read error: " + errno_text(errno));
        }
        if (got == 0) break;
        done += static_cast<std::size_t>(got);
    }
    return done;
}

void InputFile::read_exact(std::uint64_t offset, void* dst, std::size_t n) const {
    const std::size_t got = read_some(offset, dst, n);
    if (got != n) {
        fail("truncated: expected " + std::to_string(n) + " bytes of data, found " + std::to_string(got));
    }
}

std::shared_ptr<const void> InputFile::map(std::uint64_t offset, std::size_t n, const void*& data) const {
    if (n == 0 || offset > size_ || size_ - offset < n) return nullptr;
    const long page_size = ::sysconf(_SC_PAGESIZE);
    const std::uint64_t page = page_size > 0 ? static_cast<std::uint64_t>(page_size) : 4096;
    const std::uint64_t start = offset - offset % page;
    const std::size_t lead = static_cast<std::size_t>(offset - start);
    std::size_t length = 0;
    if (!checked_add(n, lead, length)) return nullptr;
    void* base = ::mmap(nullptr, length, PROT_READ, MAP_PRIVATE, fd_, static_cast<off_t>(start));
    if (base == MAP_FAILED) return nullptr;
    data = static_cast<const unsigned char*>(base) + lead;
    return std::shared_ptr<const void>(base,
                                       [length](const void* p) { ::munmap(const_cast<void*>(p), length); });
}

bool starts_as_gzip(const InputFile& file) {
    unsigned char magic[2] = {0, 0};
    file.read_some(0, magic, 2);
    return magic[0] == 0x1f && magic[1] == 0x8b;
}

bool worth_mapping(std::uint64_t offset, std::size_t n, std::size_t sample_size, bool needs_swap) {
    return n >= map_threshold && !needs_swap && sample_size > 0 && offset % sample_size == 0;
}

FileBytes read_range(const InputFile& file, std::uint64_t offset, std::size_t n) {
    const std::uint64_t available = offset < file.size() ? file.size() - offset : 0;
    if (available < n) {
        file.fail("truncated: expected " + std::to_string(n) + " bytes of data, found " +
                  std::to_string(available));
    }
    FileBytes bytes;
    bytes.data = std::make_shared_for_overwrite<unsigned char[]>(n > 0 ? n : 1);
    bytes.size = n;
    file.read_exact(offset, bytes.data.get(), n);
    return bytes;
}

FileBytes read_all(const InputFile& file) {
    if (file.size() > std::numeric_limits<std::size_t>::max() / 2) file.fail("file is too large");
    return read_range(file, 0, static_cast<std::size_t>(file.size()));
}

// ---------------------------------------------------------------------------------------------
// Bounded inflation

namespace {

struct InflateStream {
    z_stream zs{};
    bool open = false;
    ~InflateStream() {
        if (open) inflateEnd(&zs);
    }
};

std::string zlib_message(const z_stream& zs, int rc) {
    if (zs.msg != nullptr) return zs.msg;
    return "zlib error " + std::to_string(rc);
}

} // namespace

void inflate_exact(const std::string& error_prefix, const unsigned char* src, std::size_t src_size,
                   std::uint64_t skip, void* dst, std::size_t n, bool more_follows) {
    InflateStream stream;
    z_stream& zs = stream.zs;
    // 15 + 32: maximum window, gzip or zlib header detected automatically.
    if (inflateInit2(&zs, 15 + 32) != Z_OK) throw RuntimeError(error_prefix + ": cannot initialize zlib");
    stream.open = true;

    constexpr std::size_t max_chunk = std::numeric_limits<uInt>::max();
    const unsigned char* feed = src;
    std::size_t feed_left = src_size;
    unsigned char scratch[16384];
    std::uint64_t skip_left = skip;
    unsigned char* out = static_cast<unsigned char*>(dst);
    std::size_t out_left = n;
    const std::string expected_text = std::to_string(n);

    auto truncated = [&](const char* detail) {
        const std::size_t found = n - out_left;
        throw_input_error(error_prefix, std::string("truncated: expected ") + expected_text +
                                            " bytes of data, found " + std::to_string(found) + detail);
    };

    for (;;) {
        if (more_follows && skip_left == 0 && out_left == 0) return;
        if (zs.avail_in == 0 && feed_left > 0) {
            const std::size_t chunk = std::min(feed_left, max_chunk);
            zs.next_in = const_cast<Bytef*>(feed);
            zs.avail_in = static_cast<uInt>(chunk);
            feed += chunk;
            feed_left -= chunk;
        }
        unsigned char* target;
        std::size_t target_size;
        if (skip_left > 0) {
            target = scratch;
            target_size = static_cast<std::size_t>(std::min<std::uint64_t>(skip_left, sizeof scratch));
        } else if (out_left > 0) {
            target = out;
            target_size = std::min(out_left, max_chunk);
        } else {
            // Everything expected is in: any further byte means the stream is too long.
            target = scratch;
            target_size = 1;
        }
        zs.next_out = target;
        zs.avail_out = static_cast<uInt>(target_size);
        const int rc = inflate(&zs, Z_NO_FLUSH);
        const std::size_t produced = target_size - zs.avail_out;
        if (skip_left > 0) {
            skip_left -= produced;
        } else if (out_left > 0) {
            out += produced;
            out_left -= produced;
        } else if (produced > 0) {
            throw_input_error(error_prefix, "gzip data inflates to more than the expected " + expected_text +
                                                " bytes (trailing data)");
        }

        if (rc == Z_STREAM_END) {
            // Another gzip member may follow; anything else after the stream is ignored.
            const unsigned char* next = zs.avail_in > 0 ? zs.next_in : feed;
            const std::size_t left = zs.avail_in > 0 ? zs.avail_in + feed_left : feed_left;
            if (left >= 2 && next[0] == 0x1f && next[1] == 0x8b) {
                if (inflateReset(&zs) != Z_OK) throw RuntimeError(error_prefix + ": cannot reset zlib");
                continue;
            }
            break;
        }
        if (rc == Z_OK) {
            if (produced == 0 && zs.avail_in == 0 && feed_left == 0) truncated(" (gzip stream ends early)");
            continue;
        }
        if (rc == Z_BUF_ERROR) {
            if (zs.avail_in == 0 && feed_left == 0) truncated(" (gzip stream ends early)");
            continue;
        }
        if (rc == Z_MEM_ERROR) throw RuntimeError(error_prefix + ": out of memory while inflating gzip data");
        throw_input_error(error_prefix, "corrupt gzip data: " + to_lower(zlib_message(zs, rc)));
    }
    if (skip_left > 0 || out_left > 0) truncated("");
}

std::size_t inflate_prefix(const std::string& path, const unsigned char* src, std::size_t src_size,
                           unsigned char* dst, std::size_t n) {
    z_stream zs{};
    if (inflateInit2(&zs, 15 + 32) != Z_OK) throw RuntimeError(path + ": cannot initialize zlib");
    zs.next_in = const_cast<Bytef*>(src);
    zs.avail_in = static_cast<uInt>(std::min<std::size_t>(src_size, std::numeric_limits<uInt>::max()));
    zs.next_out = dst;
    zs.avail_out = static_cast<uInt>(n);
    int rc = Z_OK;
    while (zs.avail_out > 0) {
        rc = inflate(&zs, Z_NO_FLUSH);
        if (rc != Z_OK) break;
    }
    const std::size_t got = n - zs.avail_out;
    std::string message = zs.msg != nullptr ? zs.msg : "";
    inflateEnd(&zs);
    if (rc != Z_OK && rc != Z_STREAM_END && rc != Z_BUF_ERROR) {
        throw_input_error(path,
                          "corrupt gzip data: " + detail::to_lower(message.empty() ? "zlib error" : message));
    }
    return got;
}

// ---------------------------------------------------------------------------------------------
// AtomicFileWriter

namespace {

std::string random_suffix() {
    static std::atomic<unsigned> counter{0};
    static const char alphabet[] = "abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789";
    std::random_device device;
    std::seed_seq seed{device(), static_cast<unsigned>(::getpid()), counter.fetch_add(1),
                       static_cast<unsigned>(std::chrono::steady_clock::now().time_since_epoch().count())};
    std::mt19937 rng(seed);
    std::string s(6, 'x');
    for (char& c : s) c = alphabet[rng() % (sizeof alphabet - 1)];
    return s;
}

} // namespace

AtomicFileWriter::AtomicFileWriter(std::string path) : path_(std::move(path)) {
    if (path_.empty()) throw RuntimeError(": cannot write: empty file name");
    const std::size_t slash = path_.find_last_of('/');
    const std::string folder = slash == std::string::npos ? std::string() : path_.substr(0, slash + 1);
    std::string name = slash == std::string::npos ? path_ : path_.substr(slash + 1);
    if (name.empty()) fail(EISDIR);
    if (name.size() > 200) name.resize(200); // keep the temporary name within NAME_MAX
    for (int attempt = 0; attempt < 100; ++attempt) {
        std::string candidate = folder + "." + name + ".tmp" + random_suffix();
        // 0666 lets the umask decide the permissions, as for any newly created file.
        const int fd = ::open(candidate.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, 0666);
        if (fd >= 0) {
            fd_ = fd;
            temp_path_ = std::move(candidate);
            break;
        }
        if (errno != EEXIST) fail(errno);
    }
    if (fd_ < 0) fail(EEXIST);
    buffer_ = std::make_unique_for_overwrite<char[]>(buffer_capacity);
    cursor_ = buffer_.get();
    end_ = cursor_ + buffer_capacity;
}

AtomicFileWriter::~AtomicFileWriter() {
    discard();
}

void AtomicFileWriter::discard() noexcept {
    if (fd_ >= 0) {
        ::close(fd_);
        fd_ = -1;
    }
    if (!temp_path_.empty()) {
        ::unlink(temp_path_.c_str());
        temp_path_.clear();
    }
}

void AtomicFileWriter::fail(int error_number) {
    discard();
    throw RuntimeError(path_ + ": cannot write: " + errno_text(error_number));
}

void AtomicFileWriter::flush() {
    if (fd_ < 0) throw RuntimeError(path_ + ": cannot write: file is already closed");
    const char* p = buffer_.get();
    while (p < cursor_) {
        const ssize_t put = ::write(fd_, p, static_cast<std::size_t>(cursor_ - p));
        if (put < 0) {
            if (errno == EINTR) continue;
            fail(errno);
        }
        if (put == 0) fail(EIO);
        p += put;
    }
    cursor_ = buffer_.get();
}

void AtomicFileWriter::write(const void* data, std::size_t n) {
    const char* src = static_cast<const char*>(data);
    if (n >= buffer_capacity) {
        // A large block goes straight to the file, without a copy through the buffer.
        flush();
        while (n > 0) {
            const ssize_t put = ::write(fd_, src, std::min<std::size_t>(n, std::size_t{1} << 30));
            if (put < 0) {
                if (errno == EINTR) continue;
                fail(errno);
            }
            if (put == 0) fail(EIO);
            src += put;
            n -= static_cast<std::size_t>(put);
        }
        return;
    }
    while (n > 0) {
        if (cursor_ == end_) flush();
        const std::size_t chunk = std::min(n, static_cast<std::size_t>(end_ - cursor_));
        std::memcpy(cursor_, src, chunk);
        cursor_ += chunk;
        src += chunk;
        n -= chunk;
    }
}

void AtomicFileWriter::commit() {
    flush();
    const int fd = fd_;
    fd_ = -1;
    if (::close(fd) != 0) fail(errno);
    if (::rename(temp_path_.c_str(), path_.c_str()) != 0) fail(errno);
    temp_path_.clear();
}

bool format_pattern(std::string_view pattern, long long index, std::string& out) {
    const std::size_t percent = pattern.find('%');
    if (percent == std::string_view::npos) return false;
    std::size_t i = percent + 1;
    bool zero_pad = false;
    while (i < pattern.size() && (pattern[i] == '0' || pattern[i] == '-' || pattern[i] == '+')) {
        if (pattern[i] == '0') zero_pad = true;
        ++i;
    }
    std::size_t width = 0;
    while (i < pattern.size() && pattern[i] >= '0' && pattern[i] <= '9') {
        width = width * 10 + static_cast<std::size_t>(pattern[i] - '0');
        if (width > 64) return false;
        ++i;
    }
    if (i >= pattern.size() || (pattern[i] != 'd' && pattern[i] != 'u' && pattern[i] != 'i')) return false;
    if (pattern.substr(i + 1).find('%') != std::string_view::npos) return false;
    std::string digits = std::to_string(index);
    if (digits.size() < width) {
        const std::size_t pad = width - digits.size();
        if (zero_pad) {
            digits.insert(index < 0 ? 1 : 0, pad, '0');
        } else {
            digits.insert(0, pad, ' ');
        }
    }
    out = std::string(pattern.substr(0, percent)) + digits + std::string(pattern.substr(i + 1));
    return true;
}

} // namespace warpcubes::detail
