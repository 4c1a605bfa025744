// What first touching memory costs on this machine, in 4 KiB pages and in 2 MiB huge pages: the
// mesh arrays are advised onto huge pages (warpcubes/mesh.hpp), and on some virtual machines a page
// fault costs far more than filling the page.
//
//   warpcubes_page_faults [MIB [THREADS]]   (defaults: 800 MiB, 2 threads)
//
// Each row maps MIB of fresh anonymous memory (2 MiB aligned), advises it or not, and writes one byte
// per 4 KiB page from THREADS threads, each its own share; then unmaps it. Rows run in the order
// printed, so a "just freed" row gets the memory the row before gave back.
#include <sys/mman.h>

#include <chrono>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <thread>
#include <vector>

namespace {

double seconds_now() {
    return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

/// Seconds to map `bytes`, advise them onto huge pages when `huge`, and touch every 4 KiB page.
double touch_fresh(std::size_t bytes, unsigned threads, bool huge) {
    constexpr std::size_t huge_page = std::size_t{2} << 20;
    const double start = seconds_now();
    void* raw = mmap(nullptr, bytes + huge_page, PROT_READ | PROT_WRITE, MAP_PRIVATE | MAP_ANONYMOUS, -1, 0);
    if (raw == MAP_FAILED) {
        std::perror("mmap");
        std::exit(1);
    }
    auto* data = reinterpret_cast<char*>((reinterpret_cast<std::uintptr_t>(raw) + huge_page - 1) / huge_page *
                                         huge_page);
    if (huge) (void)madvise(data, bytes, MADV_HUGEPAGE);
    std::vector<std::thread> pool;
    for (unsigned t = 0; t < threads; ++t)
        pool.emplace_back([=] {
            for (std::size_t i = bytes * t / threads / 4096 * 4096; i < bytes * (t + 1) / threads; i += 4096)
                data[i] = 1;
        });
    for (std::thread& th : pool) th.join();
    const double elapsed = seconds_now() - start;
    munmap(raw, bytes + huge_page);
    return elapsed;
}

} // namespace

int main(int argc, char** argv) {
    const std::size_t mib = argc > 1 ? std::strtoull(argv[1], nullptr, 10) : 800;
    const unsigned threads = argc > 2 ? unsigned(std::strtoul(argv[2], nullptr, 10)) : 2;
    if (mib == 0 || threads == 0 || threads > 256) {
        std::fprintf(stderr, "usage: warpcubes_page_faults [MIB [THREADS]]\n");
        return 2;
    }
    const std::size_t bytes = mib << 20;
    std::printf("| memory first touched, %zu MiB, %u threads | seconds | us per 4 KiB page and thread |\n",
                mib, threads);
    std::printf("|---|---|---|\n");
    auto row = [&](const char* what, bool huge) {
        const double s = touch_fresh(bytes, threads, huge);
        std::printf("| %s | %.3f | %.2f |\n", what, s, s * 1e6 * threads / double(bytes / 4096));
    };
    row("4 KiB pages", false);
    row("4 KiB pages, just freed", false);
    row("huge pages (advised)", true);
    row("huge pages, just freed", true);
    row("4 KiB pages after huge pages", false);
    return 0;
}
