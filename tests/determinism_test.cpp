// The output files do not depend on the thread count: noise, gyroid and blobs, warped, with both
// topologies, written as binary PLY and OBJ, are byte-identical for --threads 1, 2, 3, 4 and 8.
#include <gtest/gtest.h>

#include <cstdio>
#include <random>
#include <string>
#include <vector>

#include "cli_process.hpp"
#include "test_files.hpp"

using warpcubes::testing::TempDir;

namespace {

void write_noise(const std::string& path, std::size_t n) {
    std::mt19937 rng(12345);
    std::uniform_real_distribution<float> u(-1.0f, 1.0f);
    std::vector<float> s(n * n * n);
    for (float& x : s) x = u(rng);
    std::FILE* f = std::fopen(path.c_str(), "wb");
    ASSERT_NE(f, nullptr);
    ASSERT_EQ(std::fwrite(s.data(), sizeof(float), s.size(), f), s.size());
    std::fclose(f);
}

} // namespace

class Determinism : public ::testing::TestWithParam<const char*> {};

TEST_P(Determinism, OutputIsByteIdenticalForAnyThreadCount) {
    TempDir dir;
    const std::string name = GetParam();
    std::vector<std::string> input;
    if (name == "noise") {
        write_noise(dir.file("noise.raw"), 32);
        input = {dir.file("noise.raw"), "--dims", "32,32,32", "--type", "f32", "--iso", "0.1"};
    } else {
        input = {"--field", name + ":48"};
    }
    for (const char* topology : {"classic", "mc33"}) {
        for (const char* format : {".ply", ".obj"}) {
            std::string reference;
            for (const char* threads : {"1", "2", "3", "4", "8"}) {
                SCOPED_TRACE(name + " " + topology + " " + format + " threads " + threads);
                const std::string out = dir.file(std::string("mesh") + format);
                std::vector<std::string> args{"extract"};
                args.insert(args.end(), input.begin(), input.end());
                args.insert(args.end(), {"--topology", topology, "--threads", threads, "-o", out, "--quiet"});
                const auto r = warpcubes::testing::run_process(WARPCUBES_CLI, args, dir.path().string(), 300);
                ASSERT_EQ(r.status, 0) << r.err;
                const std::string bytes = warpcubes::testing::slurp(out);
                ASSERT_GT(bytes.size(), 1000u);
                if (reference.empty())
                    reference = bytes;
                else
                    EXPECT_TRUE(bytes == reference) << "output differs from --threads 1";
            }
        }
    }
}

INSTANTIATE_TEST_SUITE_P(Inputs, Determinism, ::testing::Values("noise", "gyroid", "blobs"));
