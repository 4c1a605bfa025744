#include "page_release.hpp"
#include "warpcubes/mesh.hpp"

#include <cstdint>
#include <cstdlib>
#include <string_view>

#if defined(__linux__)
#include <sys/mman.h>
#include <unistd.h>
#endif

namespace warpcubes::detail {

#if defined(__linux__)
namespace {

// madvise over the whole pages of `page` bytes inside [data, data + bytes); a failure is ignored
// (the advice is only that).
void advise_whole_pages(void* data, std::size_t bytes, std::uintptr_t page, int advice) {
    if (data == nullptr) return;
    const auto begin = reinterpret_cast<std::uintptr_t>(data);
    const std::uintptr_t first = (begin + page - 1) / page * page, last = (begin + bytes) / page * page;
    if (last > first) (void)madvise(reinterpret_cast<void*>(first), last - first, advice);
}

} // namespace
#endif

void advise_huge_pages(void* data, std::size_t bytes) noexcept {
#if defined(__linux__) && defined(MADV_HUGEPAGE)
    // Read on every call: there are few arrays this large, and a test can then turn it off.
    const char* env = std::getenv("WARPCUBES_HUGE_PAGES");
    const bool wanted = !(env && std::string_view(env) == "0");
    if (wanted && bytes >= huge_page_advice_min)
        advise_whole_pages(data, bytes, std::uintptr_t{2} << 20, MADV_HUGEPAGE);
#else
    (void)data;
    (void)bytes;
#endif
}

void release_pages(const void* data, std::size_t bytes) {
#if defined(__linux__) && defined(MADV_DONTNEED)
    const long page = ::sysconf(_SC_PAGESIZE);
    advise_whole_pages(const_cast<void*>(data), bytes, page > 0 ? std::uintptr_t(page) : 4096, MADV_DONTNEED);
#else
    (void)data;
    (void)bytes;
#endif
}

} // namespace warpcubes::detail
