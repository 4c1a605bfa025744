// The DICOM structure walk (src/dicom_layout.hpp) against the files of many DICOM writers in
// pydicom's test data (implicit and explicit VR, big endian, deflated, JPEG, RLE, UN sequences): it
// must find nothing wrong with any of them except three that GDCM cannot read either, and must find the
// damage in files made to break GDCM.
#include <gtest/gtest.h>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <map>
#include <string>
#include <vector>

#include "dicom_layout.hpp"
#include "test_files.hpp"

namespace fs = std::filesystem;
using warpcubes::detail::dicom_layout_problem;

namespace {

const fs::path pydicom_data = "/usr/lib/python3/dist-packages/pydicom/data";
const fs::path here = fs::path(__FILE__).parent_path();

std::string bytes_of(const fs::path& p) {
    std::ifstream in(p, std::ios::binary);
    return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

} // namespace

TEST(DicomLayout, AcceptsTheFilesOfManyWriters) {
    if (!fs::is_directory(pydicom_data)) GTEST_SKIP() << "python3-pydicom's test data not installed";
    // The files pydicom ships damaged, and what the walk must say of them (GDCM reads none of them).
    const std::map<std::string, std::string> damaged = {
        {"rtplan_truncated.dcm", "runs past the end of the file"},
        {"MR_truncated.dcm", "truncated: the pixel data run past the end of the file"},
        {"no_meta.dcm", "not a DICOM file"}, // one stray byte before the first element
    };
    int files = 0, found = 0;
    for (const auto& e : fs::recursive_directory_iterator(pydicom_data)) {
        if (!e.is_regular_file() || e.path().extension() != ".dcm") continue;
        ++files;
        const auto problem = dicom_layout_problem(e.path().string());
        const auto d = damaged.find(e.path().filename().string());
        if (d != damaged.end()) {
            ASSERT_TRUE(problem.has_value()) << e.path();
            EXPECT_NE(problem->find(d->second), std::string::npos) << *problem;
            ++found;
        } else {
            EXPECT_FALSE(problem.has_value()) << e.path() << ": " << *problem;
        }
    }
    EXPECT_GE(files, 50);
    EXPECT_EQ(found, int(damaged.size()));
}

TEST(DicomLayout, FindsTheDamageThatStoppedGdcm) {
    // A file meta element (0002,0001) claiming 0x30000002 bytes: GDCM failed an assertion on it.
    const auto meta = dicom_layout_problem((here / "bad_input" / "dicom" / "meta_length.dcm").string());
    ASSERT_TRUE(meta.has_value());
    EXPECT_NE(meta->find("(0002,0001) runs past the end of the file"), std::string::npos) << *meta;

    // A sound series slice, then the same with one data set element claiming more than the file.
    const std::string good = bytes_of(here / "bad_input" / "dicom" / "two_series" / "s0.dcm");
    warpcubes::testing::TempDir tmp;
    warpcubes::testing::write_file(tmp.file("good.dcm"), good);
    EXPECT_FALSE(dicom_layout_problem(tmp.file("good.dcm")).has_value());
    // (0028,0010) Rows, US, length 2: make its length 0xfff0.
    const std::string rows_tag("\x28\x00\x10\x00US\x02\x00", 8);
    const std::size_t at = good.find(rows_tag);
    ASSERT_NE(at, std::string::npos);
    std::string bad = good;
    bad[at + 6] = '\xf0';
    bad[at + 7] = '\xff';
    warpcubes::testing::write_file(tmp.file("bad.dcm"), bad);
    const auto rows = dicom_layout_problem(tmp.file("bad.dcm"));
    ASSERT_TRUE(rows.has_value());
    EXPECT_NE(rows->find("(0028,0010)"), std::string::npos) << *rows;

    // Sequences nested deeper than any real file: each item of undefined length holds the next.
    std::string nested = good.substr(0, at);
    for (int d = 0; d < 40; ++d)
        nested += std::string("\x08\x00\x15\x11SQ\x00\x00\xff\xff\xff\xff", 12) +
                  std::string("\xfe\xff\x00\xe0\xff\xff\xff\xff", 8);
    warpcubes::testing::write_file(tmp.file("nested.dcm"), nested);
    const auto deep = dicom_layout_problem(tmp.file("nested.dcm"));
    ASSERT_TRUE(deep.has_value());
    EXPECT_NE(deep->find("nested too deeply"), std::string::npos) << *deep;
}
