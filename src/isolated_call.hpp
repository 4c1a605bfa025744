// Runs a third-party parser on a hostile file in a child process, so that what the parser does on a
// damaged file (a failed assertion that aborts, a crash, a hang) ends that child, not the caller.
#pragma once

#include <cstdint>
#include <functional>
#include <string>
#include <utility>
#include <vector>

namespace warpcubes::detail {

/// Runs work(0), ..., work(count - 1) in order in one child process (fork) and returns what each
/// returned. The first item that throws ends the batch, and its exception is rethrown here: an
/// InputError with the same message, std::bad_alloc, anything else as RuntimeError. A child that dies
/// (the abort of a failed assertion in `library`, a crash), ends without a result, or runs longer than
/// `seconds` (it is then killed) becomes an InputError "PREFIX: LIBRARY stopped on this file (...)",
/// PREFIX being prefix(k) for the item k it was on. `work` may start threads, but must not rely on
/// the caller's other threads or on a lock one of them may hold: the child has only the thread that
/// forked. (A thread pool that outlives its work, like TBB's, must be joined before the call.)
std::vector<std::string> run_isolated(std::size_t count,
                                      const std::function<std::string(std::size_t)>& prefix,
                                      const char* library, double seconds,
                                      const std::function<std::string(std::size_t)>& work);

/// Seconds a library may take on a file of `bytes` before it is taken to hang: 60 s plus 2 s per
/// MiB, generous for decoding compressed data.
inline double isolated_time_limit(std::uint64_t bytes) {
    return 60.0 + double(bytes) / double(1 << 19);
}

/// Appends to and reads from the byte strings run_isolated passes back.
class Packer {
public:
    void u64(std::uint64_t v) { bytes(&v, sizeof v); }
    void f64(double v) { bytes(&v, sizeof v); }
    void text(const std::string& s) {
        u64(s.size());
        bytes_ += s;
    }
    void bytes(const void* data, std::size_t n) { bytes_.append(static_cast<const char*>(data), n); }
    std::string take() { return std::move(bytes_); }

private:
    std::string bytes_;
};

class Unpacker {
public:
    explicit Unpacker(const std::string& bytes) : bytes_(bytes) {}
    std::uint64_t u64();
    double f64();
    std::string text();
    void bytes(void* out, std::size_t n) { take(out, n); }
    /// Bytes read so far.
    std::size_t position() const { return at_; }
    /// Whether every byte was read.
    bool done() const { return at_ == bytes_.size(); }

private:
    void take(void* out, std::size_t n);
    const std::string& bytes_;
    std::size_t at_ = 0;
};

} // namespace warpcubes::detail
