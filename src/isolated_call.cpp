#include "isolated_call.hpp"

#include <fcntl.h>
#include <poll.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cstdint>
#include <cstring>
#include <new>
#include <vector>

#include "file_util.hpp"
#include "warpcubes/error.hpp"

namespace warpcubes::detail {
namespace {

/// What the child sends first.
enum Status : char { result = 'R', input_error = 'E', out_of_memory = 'M', other_error = 'X' };

bool write_all(int fd, const char* data, std::size_t n) {
    while (n > 0) {
        const ssize_t w = ::write(fd, data, n);
        if (w < 0 && errno == EINTR) continue;
        if (w <= 0) return false;
        data += w;
        n -= std::size_t(w);
    }
    return true;
}

bool write_record(int fd, char status, const std::string& payload) {
    const std::uint64_t n = payload.size();
    return write_all(fd, &status, 1) && write_all(fd, reinterpret_cast<const char*>(&n), sizeof n) &&
           write_all(fd, payload.data(), payload.size());
}

extern "C" void __sanitizer_set_death_callback(void (*)(void)) __attribute__((weak));

[[noreturn]] void child(int fd, std::size_t count, const std::function<std::string(std::size_t)>& work) {
    // Crash handlers the process installed (a sanitizer's death callback, a fuzzer's signal
    // handlers that save the input) are the parent's business: this child just dies.
    if (&__sanitizer_set_death_callback != nullptr) __sanitizer_set_death_callback(nullptr);
    for (int sig : {SIGABRT, SIGSEGV, SIGBUS, SIGILL, SIGFPE}) ::signal(sig, SIG_DFL);
    // What the library prints (a failed assertion's message, codec complaints) is not the user's
    // error message, which the parent prints as one line.
    const int null = ::open("/dev/null", O_WRONLY | O_CLOEXEC);
    if (null >= 0) {
        ::dup2(null, STDOUT_FILENO);
        ::dup2(null, STDERR_FILENO);
    }
    for (std::size_t k = 0; k < count; ++k) {
        std::string payload;
        char status = result;
        try {
            payload = work(k);
        } catch (const InputError& e) {
            status = input_error;
            payload = e.what();
        } catch (const std::bad_alloc&) {
            status = out_of_memory;
        } catch (const std::exception& e) {
            status = other_error;
            payload = e.what();
        } catch (...) {
            status = other_error;
            payload = "unknown exception";
        }
        if (!write_record(fd, status, payload)) ::_exit(3);
        if (status != result) break;
    }
    ::_exit(0); // no atexit handlers, no flushing of the parent's stdio buffers
}

} // namespace

std::vector<std::string> run_isolated(std::size_t count,
                                      const std::function<std::string(std::size_t)>& prefix,
                                      const char* library, double seconds,
                                      const std::function<std::string(std::size_t)>& work) {
    std::vector<std::string> results;
    if (count == 0) return results;
    int fds[2];
    if (::pipe2(fds, O_CLOEXEC) != 0)
        throw RuntimeError(prefix(0) + ": cannot create a pipe: " + std::strerror(errno));
    const pid_t pid = ::fork();
    if (pid < 0) {
        ::close(fds[0]);
        ::close(fds[1]);
        throw RuntimeError(prefix(0) + ": cannot start a process: " + std::strerror(errno));
    }
    if (pid == 0) {
        ::close(fds[0]);
        child(fds[1], count, work);
    }
    ::close(fds[1]);
    // Should reading fail here (out of memory), the child is still killed and reaped.
    struct Reaper {
        pid_t pid;
        int fd;
        int status = 0;
        bool reaped = false;
        void reap(bool kill_first) {
            if (fd >= 0) ::close(fd), fd = -1;
            if (reaped) return;
            if (kill_first) ::kill(pid, SIGKILL);
            while (::waitpid(pid, &status, 0) < 0 && errno == EINTR) {
            }
            reaped = true;
        }
        ~Reaper() { reap(true); }
    } reaper{pid, fds[0]};
    // Records: status byte, 8-byte length, payload. Parsed as they arrive, so that the item the
    // child was on when it died is known.
    std::string pending;
    char failed_status = result;
    std::string failed_payload;
    bool timed_out = false;
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::duration<double>(seconds);
    std::vector<char> buffer(1 << 16);
    for (;;) {
        const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(
            deadline - std::chrono::steady_clock::now());
        if (left.count() <= 0) {
            timed_out = true;
            break;
        }
        pollfd p{fds[0], POLLIN, 0};
        const int ready = ::poll(&p, 1, int(std::min<std::int64_t>(left.count(), 1 << 30)));
        if (ready <= 0) continue; // EINTR, or the deadline, checked above
        const ssize_t r = ::read(fds[0], buffer.data(), buffer.size());
        if (r < 0 && errno == EINTR) continue;
        if (r <= 0) break;
        pending.append(buffer.data(), std::size_t(r));
        for (;;) {
            constexpr std::size_t head = 1 + sizeof(std::uint64_t);
            if (pending.size() < head) break;
            std::uint64_t n;
            std::memcpy(&n, pending.data() + 1, sizeof n);
            if (pending.size() - head < n) {
                if (pending.capacity() < head + n) pending.reserve(head + n);
                break;
            }
            const char status = pending[0];
            std::string payload;
            if (pending.size() == head + n) { // the usual case: moved, not copied
                payload = std::move(pending);
                payload.erase(0, head);
                pending.clear();
            } else {
                payload = pending.substr(head, n);
                pending.erase(0, head + n);
            }
            if (status == result) {
                results.push_back(std::move(payload));
            } else {
                failed_status = status;
                failed_payload = std::move(payload);
            }
        }
    }
    reaper.reap(timed_out);
    const int wstatus = reaper.status;
    switch (failed_status) {
    case result:
        break;
    case input_error:
        throw InputError(failed_payload);
    case out_of_memory:
        throw std::bad_alloc();
    default:
        throw RuntimeError(prefix(results.size()) + ": " + failed_payload);
    }
    const std::size_t k = std::min(results.size(), count - 1);
    if (timed_out)
        throw_input_error(prefix(k), std::string(library) + " did not finish reading this file in " +
                                         std::to_string(int(seconds)) + " s (damaged file?)");
    if (WIFSIGNALED(wstatus))
        throw_input_error(prefix(k), std::string(library) + " stopped on this file (signal " +
                                         std::to_string(WTERMSIG(wstatus)) + ", " +
                                         ::strsignal(WTERMSIG(wstatus)) + "); the file is damaged");
    if (!WIFEXITED(wstatus) || WEXITSTATUS(wstatus) != 0 || results.size() != count)
        throw_input_error(prefix(k), std::string(library) + " ended without a result on this file");
    return results;
}

void Unpacker::take(void* out, std::size_t n) {
    if (n > bytes_.size() - at_) throw RuntimeError("internal error: a short reply from a child process");
    if (n == 0) return; // `out` may be null then (an empty vector's data)
    std::memcpy(out, bytes_.data() + at_, n);
    at_ += n;
}

std::uint64_t Unpacker::u64() {
    std::uint64_t v;
    take(&v, sizeof v);
    return v;
}

double Unpacker::f64() {
    double v;
    take(&v, sizeof v);
    return v;
}

std::string Unpacker::text() {
    const std::uint64_t n = u64();
    if (n > bytes_.size() - at_) throw RuntimeError("internal error: a short reply from a child process");
    std::string s(bytes_.data() + at_, n);
    at_ += n;
    return s;
}

} // namespace warpcubes::detail
