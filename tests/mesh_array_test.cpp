// The mesh arrays' allocator: large arrays are advised onto transparent huge pages (Linux), unless
// WARPCUBES_HUGE_PAGES=0; small ones are not. The advice is read back from the kernel's own record of
// the mapping (the "hg" flag of /proc/self/smaps), whatever huge pages happen to be free.
#include <gtest/gtest.h>

#include <cstdint>
#include <cstdlib>
#include <fstream>
#include <sstream>
#include <string>

#include "warpcubes/mesh.hpp"

namespace {

#if defined(__linux__)

/// The VmFlags line of the mapping that holds `address`, or "" when none is found.
std::string mapping_flags(const void* address) {
    const auto at = reinterpret_cast<std::uintptr_t>(address);
    std::ifstream smaps("/proc/self/smaps");
    std::string line;
    bool inside = false;
    while (std::getline(smaps, line)) {
        std::uintptr_t begin = 0, end = 0;
        char dash = 0;
        std::istringstream head(line);
        if (head >> std::hex >> begin >> dash >> end && dash == '-' && line.find(':') > line.find(' ')) {
            inside = begin <= at && at < end;
            continue;
        }
        if (inside && line.rfind("VmFlags:", 0) == 0) return line;
    }
    return "";
}

bool has_flag(const std::string& flags, const char* flag) {
    return (flags + " ").find(std::string(" ") + flag + " ") != std::string::npos;
}

bool transparent_huge_pages_available() {
    std::ifstream enabled("/sys/kernel/mm/transparent_hugepage/enabled");
    std::string modes;
    std::getline(enabled, modes);
    return modes.find("[madvise]") != std::string::npos || modes.find("[always]") != std::string::npos;
}

TEST(MeshArray, LargeArraysAreAdvisedOntoHugePagesAndSmallOnesAreNot) {
    if (!transparent_huge_pages_available()) GTEST_SKIP() << "no transparent huge pages here";
    ::unsetenv("WARPCUBES_HUGE_PAGES");
    warpcubes::MeshArray<std::uint32_t> large(std::size_t{64} << 20 >> 2); // 64 MiB
    // A 2 MiB page well inside the array (the advice covers its whole 2 MiB pages).
    const std::string large_flags = mapping_flags(large.data() + large.size() / 2);
    ASSERT_FALSE(large_flags.empty());
    EXPECT_TRUE(has_flag(large_flags, "hg")) << large_flags;

    warpcubes::MeshArray<std::uint32_t> small(std::size_t{1} << 20 >> 2); // 1 MiB: under the threshold
    EXPECT_FALSE(has_flag(mapping_flags(small.data() + small.size() / 2), "hg"));

    ::setenv("WARPCUBES_HUGE_PAGES", "0", 1);
    warpcubes::MeshArray<std::uint32_t> off(std::size_t{64} << 20 >> 2);
    const std::string off_flags = mapping_flags(off.data() + off.size() / 2);
    ::unsetenv("WARPCUBES_HUGE_PAGES");
    ASSERT_FALSE(off_flags.empty());
    EXPECT_FALSE(has_flag(off_flags, "hg")) << off_flags;
}

#endif

} // namespace
