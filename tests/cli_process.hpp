// Running the warpcubes CLI as a child process with a time limit, capturing its output.
#pragma once

#include <fcntl.h>
#include <signal.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdint>
#include <fstream>
#include <functional>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

namespace warpcubes::testing {

struct ProcessResult {
    /// Exit status, or -1 when the process was killed by a signal or by the time limit.
    int status = -1;
    bool timed_out = false;
    int signal = 0;
    /// Peak resident memory of the process (ru_maxrss), in bytes.
    std::uint64_t max_rss_bytes = 0;
    std::string out, err;
};

inline std::string slurp(const std::string& path) {
    std::ifstream in(path, std::ios::binary);
    std::stringstream s;
    s << in.rdbuf();
    return s.str();
}

/// Runs `program args...` with stdout and stderr sent to files under `scratch` (a folder that exists),
/// killing it after `limit_s` seconds. `in_child` (optional) runs in the child just before exec.
inline ProcessResult run_process(const std::string& program, const std::vector<std::string>& args,
                                 const std::string& scratch, double limit_s,
                                 const std::function<void()>& in_child = {}) {
    static int counter = 0;
    const std::string tag = std::to_string(::getpid()) + "_" + std::to_string(counter++);
    const std::string out_path = scratch + "/stdout_" + tag, err_path = scratch + "/stderr_" + tag;
    std::vector<std::string> argv_text{program};
    argv_text.insert(argv_text.end(), args.begin(), args.end());
    std::vector<char*> argv;
    for (std::string& a : argv_text) argv.push_back(a.data());
    argv.push_back(nullptr);

    ProcessResult r;
    const pid_t pid = ::fork();
    if (pid < 0) return r;
    if (pid == 0) {
        const int in = ::open("/dev/null", O_RDONLY);
        const int out = ::open(out_path.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
        const int err = ::open(err_path.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
        if (in < 0 || out < 0 || err < 0) ::_exit(126);
        ::dup2(in, 0);
        ::dup2(out, 1);
        ::dup2(err, 2);
        if (in_child) in_child();
        ::execv(program.c_str(), argv.data());
        ::_exit(127);
    }
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::duration<double>(limit_s);
    int raw = 0;
    for (;;) {
        struct rusage usage {};
        const pid_t done = ::wait4(pid, &raw, WNOHANG, &usage);
        r.max_rss_bytes = static_cast<std::uint64_t>(usage.ru_maxrss) * 1024;
        if (done == pid) break;
        if (std::chrono::steady_clock::now() > deadline) {
            ::kill(pid, SIGKILL);
            ::waitpid(pid, &raw, 0);
            r.timed_out = true;
            break;
        }
        std::this_thread::sleep_for(std::chrono::milliseconds(5));
    }
    if (!r.timed_out && WIFEXITED(raw)) r.status = WEXITSTATUS(raw);
    if (WIFSIGNALED(raw)) r.signal = WTERMSIG(raw);
    r.out = slurp(out_path);
    r.err = slurp(err_path);
    ::unlink(out_path.c_str());
    ::unlink(err_path.c_str());
    return r;
}

} // namespace warpcubes::testing
