// The fuzzers' corpora (seeds and every reproducer a fuzzer found, tests/fuzz/corpus/<harness>/)
// run through the same checks in the regular test suite, without libFuzzer.
#include <gtest/gtest.h>

#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "fuzz/extract_check.hpp"
#include "fuzz/read_check.hpp"
#include "test_files.hpp"
#include "warpcubes/error.hpp"
#include "warpcubes/read_mesh.hpp"
#include "warpcubes/read_volume.hpp"

namespace fs = std::filesystem;

namespace {

fs::path corpus(const std::string& harness) {
    return fs::path(WARPCUBES_TEST_DATA).parent_path() / "fuzz" / "corpus" / harness;
}

std::vector<fs::path> files_in(const fs::path& dir) {
    std::vector<fs::path> files;
    for (const auto& e : fs::directory_iterator(dir))
        if (e.is_regular_file()) files.push_back(e.path());
    std::sort(files.begin(), files.end());
    return files;
}

std::string bytes_of(const fs::path& p) {
    std::ifstream in(p, std::ios::binary);
    std::stringstream s;
    s << in.rdbuf();
    return s.str();
}

} // namespace

TEST(FuzzCorpus, ExtractInputsMeetEveryCheck) {
    const auto files = files_in(corpus("extract"));
    EXPECT_GE(files.size(), 4u);
    for (const fs::path& f : files) {
        const std::string b = bytes_of(f);
        const auto* data = reinterpret_cast<const std::uint8_t*>(b.data());
        // "known-*": reproducers of open issues (warped mc33 over the bound, docs/robustness.md);
        // every other check still applies to them.
        const bool known = f.filename().string().rfind("known-", 0) == 0;
        const auto v = warpcubes::fuzz::check_extract_input(data, b.size(), !known);
        EXPECT_FALSE(v) << f.filename() << ": " << v.what;
        if (known) {
            const auto open_issue = warpcubes::fuzz::check_extract_input(data, b.size(), true);
            std::printf("%s: %s\n", f.filename().string().c_str(),
                        open_issue ? open_issue.what.c_str()
                                   : "no longer reproduces: rename it without known-");
        }
    }
}

// Every corpus input is read or rejected with an InputError, and every harness has a seed its
// reader accepts (a harness whose seeds are all rejected explores little beyond the first check of
// its reader).
TEST(FuzzCorpus, ReaderInputsAreReadOrRejectedAndEachHarnessHasASeedItAccepts) {
    for (const auto& dir :
         fs::directory_iterator(fs::path(WARPCUBES_TEST_DATA).parent_path() / "fuzz" / "corpus")) {
        const std::string name = dir.path().filename().string();
        if (name.rfind("read_", 0) != 0) continue;
        // read_NAME holds the inputs of harness NAME (read_harnesses in tests/fuzz/read_check.hpp).
        EXPECT_NE(warpcubes::fuzz::find_read_harness(name.substr(5)), nullptr)
            << "corpus " << name << " has no harness";
    }
    int checked = 0;
    warpcubes::testing::TempDir tmp;
    for (const auto& harness : warpcubes::fuzz::read_harnesses) {
        const fs::path dir = corpus(std::string("read_") + harness.name);
        ASSERT_TRUE(fs::is_directory(dir)) << dir;
        const auto files = files_in(dir);
        EXPECT_GE(files.size(), 2u) << dir;
        int accepted = 0;
        for (const fs::path& f : files) {
            const std::string b = bytes_of(f);
            bool ok = false;
            const std::string what = warpcubes::fuzz::check_read_input(
                harness, tmp.path(), reinterpret_cast<const std::uint8_t*>(b.data()), b.size(), &ok);
            EXPECT_EQ(what, "") << dir.filename().string() << "/" << f.filename().string();
            accepted += ok;
            ++checked;
        }
        EXPECT_GE(accepted, 1) << dir;
    }
    EXPECT_GE(checked, 10);
}
