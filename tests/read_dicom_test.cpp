// The DICOM reader on pydicom's real RT dose file and on the small series of tests/bad_input/dicom.
#include <gtest/gtest.h>

#include <filesystem>

#include "input_error.hpp"
#include "warpcubes/error.hpp"
#include "warpcubes/read_volume.hpp"

using namespace warpcubes;

namespace {

// Next to this file (CMake compiles it by its absolute path).
const std::string corpus =
    (std::filesystem::path(__FILE__).parent_path() / "bad_input" / "dicom").string() + "/";

bool built_with_dicom() {
    try {
        read_dicom(corpus + "garbage.dcm");
    } catch (const InputError& e) {
        return std::string(e.what()).find("built without DICOM support") == std::string::npos;
    }
    return true;
}

} // namespace

TEST(DicomReader, RealMultiFrameRtDose) {
    if (!built_with_dicom()) GTEST_SKIP() << "built without GDCM";
    const std::string path = "/usr/lib/python3/dist-packages/pydicom/data/test_files/rtdose.dcm";
    if (!std::filesystem::exists(path)) GTEST_SKIP() << "python3-pydicom's test data not installed";
    const Volume v = read_dicom(path);
    // From the file (read with pydicom): 10 x 10 pixels of 10 mm, 15 frames 5 mm apart, DoseGridScaling
    // 1e-6 on u32 samples, doses 0.795 to 1.254 Gy.
    EXPECT_EQ(v.dims(), (std::array<std::size_t, 3>{10, 10, 15}));
    EXPECT_EQ(v.type(), ScalarType::f32);
    EXPECT_EQ(v.spacing, (std::array<double, 3>{10, 10, 5}));
    EXPECT_NEAR(v.origin[0], 189.43125, 1e-9);
    EXPECT_NEAR(v.origin[1], 199.43125, 1e-9);
    EXPECT_NEAR(v.origin[2], -761.87, 1e-9);
    double lo = 1e9, hi = -1e9;
    for (std::size_t n = 0; n < v.sample_count(); ++n) {
        lo = std::min(lo, v.value(n));
        hi = std::max(hi, v.value(n));
    }
    EXPECT_NEAR(lo, 0.795, 1e-6);
    EXPECT_NEAR(hi, 1.254, 1e-6);
}

TEST(DicomReader, SeriesChosenByUidWithRescale) {
    if (!built_with_dicom()) GTEST_SKIP() << "built without GDCM";
    const std::string folder = corpus + "two_series";
    const Volume v = read_dicom(folder, "1.2.826.0.1.3680043.8.498.4242");
    EXPECT_EQ(v.dims(), (std::array<std::size_t, 3>{4, 4, 2}));
    EXPECT_EQ(v.type(), ScalarType::i16);
    EXPECT_EQ(v.spacing, (std::array<double, 3>{0.5, 0.5, 1.0}));
    EXPECT_EQ(v.origin, (std::array<double, 3>{0, 0, 0}));
    EXPECT_EQ(v.space, AnatomicalSpace::lps); // patient coordinates
    // Stored pixel n of each slice is 7 n mod 200; RescaleIntercept -1024.
    EXPECT_EQ(v.value(0, 0, 0), -1024.0);
    EXPECT_EQ(v.value(1, 0, 0), -1017.0);
    EXPECT_EQ(v.value(0, 1, 0), -996.0);
    EXPECT_EQ(v.value(3, 3, 1), double(15 * 7 % 200) - 1024.0);
    // The same through read_volume (a folder) and through one of its files.
    EXPECT_EQ(read_volume(folder, {"1.2.826.0.1.3680043.8.498.4242", "", {}}).dims(), v.dims());
    EXPECT_EQ(read_dicom(folder + "/s0.dcm").dims(), v.dims());
}

TEST(DicomReader, Errors) {
    if (!built_with_dicom()) GTEST_SKIP() << "built without GDCM";
    EXPECT_INPUT_ERROR(corpus + "skewed", read_dicom(corpus + "skewed"), "not perpendicular");
    EXPECT_INPUT_ERROR(corpus + "uneven", read_dicom(corpus + "uneven"), "uneven slice spacing");
    EXPECT_INPUT_ERROR(corpus + "two_series", read_dicom(corpus + "two_series"), "choose one with --series");
    EXPECT_INPUT_ERROR(corpus + "garbage.dcm", read_dicom(corpus + "garbage.dcm"), "not a DICOM file");
    EXPECT_INPUT_ERROR(corpus + "missing.dcm", read_dicom(corpus + "missing.dcm"), "");
}
