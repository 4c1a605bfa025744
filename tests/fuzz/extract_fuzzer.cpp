// libFuzzer harness for extraction and warping: see extract_check.hpp for the input layout and what
// counts as a violation. Aborts on the first one. The bound B <= 1.5 is checked on warped classic
// meshes; set WARPCUBES_FUZZ_MC33_BOUND=1 to check warped mc33 meshes too.
#include <cstdio>
#include <cstdlib>
#include <cstring>

#include "extract_check.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
    static const bool mc33_bound = [] {
        const char* env = std::getenv("WARPCUBES_FUZZ_MC33_BOUND");
        return env != nullptr && std::strcmp(env, "1") == 0;
    }();
    if (const auto v = warpcubes::fuzz::check_extract_input(data, size, mc33_bound)) {
        std::fprintf(stderr, "extract_fuzzer: %s\n", v.what.c_str());
        std::abort();
    }
    return 0;
}
