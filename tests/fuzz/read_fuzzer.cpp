// libFuzzer harness for one file reader, named by WARPCUBES_FUZZ_HARNESS (an entry of
// read_harnesses in read_check.hpp): the bytes are read as that reader's input and checked as
// read_check.hpp describes. Aborts on a violation; the sanitizers abort on any memory or
// undefined-behaviour error. A failed allocation throws std::bad_alloc (throwing_new.hpp); a reader
// must not let one that a header caused escape, so the harness counts it as a violation.
#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <string>

#include "read_check.hpp"
#include "throwing_new.hpp"

#ifndef WARPCUBES_FUZZ_HARNESS
#error "define WARPCUBES_FUZZ_HARNESS, e.g. \"nrrd\""
#endif

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
    static const warpcubes::fuzz::ReadHarness* harness = [] {
        const auto* h = warpcubes::fuzz::find_read_harness(WARPCUBES_FUZZ_HARNESS);
        if (h == nullptr) {
            std::fprintf(stderr, "read_fuzzer: no harness named %s\n", WARPCUBES_FUZZ_HARNESS);
            std::abort();
        }
        return h;
    }();
    static const std::filesystem::path dir = [] {
        auto d = std::filesystem::temp_directory_path() / ("warpcubes_fuzz_" + std::to_string(::getpid()));
        std::filesystem::create_directories(d);
        std::atexit([] {
            std::error_code ec;
            std::filesystem::remove_all(std::filesystem::temp_directory_path(ec) /
                                            ("warpcubes_fuzz_" + std::to_string(::getpid())),
                                        ec);
        });
        return d;
    }();
    const std::string what = warpcubes::fuzz::check_read_input(*harness, dir, data, size);
    if (!what.empty()) {
        std::fprintf(stderr, "read_fuzzer %s: %s\n", harness->name, what.c_str());
        std::abort();
    }
    return 0;
}
