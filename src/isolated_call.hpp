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
/// PREFIX being prefix(k) for the item k it was on. `work` must not start threads or rely on the
/// caller's other threads.
std::vector<std::string> run_isolated(std::size_t count,
                                      const std::function<std::string(std::size_t)>& prefix,
                                      const char* library, double seconds,
                                      const std::function<std::string(std::size_t)>& work);

/// Appends to and reads from the byte strings run_isolated passes back.
class Packer {
public:
    void u64(std::uint64_t v) { bytes_.append(reinterpret_cast<const char*>(&v), sizeof v); }
    void f64(double v) { bytes_.append(reinterpret_cast<const char*>(&v), sizeof v); }
    void text(const std::string& s) {
        u64(s.size());
        bytes_ += s;
    }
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
    /// Whether every byte was read.
    bool done() const { return at_ == bytes_.size(); }

private:
    void take(void* out, std::size_t n);
    const std::string& bytes_;
    std::size_t at_ = 0;
};

} // namespace warpcubes::detail
