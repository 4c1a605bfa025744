// The parallel VTK ImageData summary (.pvti): pieces put together into the whole grid, checked sample
// by sample against the function that made them, and every way a summary can be wrong.
#include <gtest/gtest.h>

#include <array>
#include <string>
#include <vector>

#include "input_error.hpp"
#include "test_files.hpp"
#include "warpcubes/read_volume.hpp"

namespace {

using warpcubes::Volume;
using warpcubes::testing::TempDir;
using warpcubes::testing::write_file;
using Extent = std::array<int, 6>;

/// The sample at whole-grid index (i, j, k), whole extent starting at (-2, 1, 0).
double value_at(int i, int j, int k) {
    return 100 * k + 10 * j + i;
}

std::string extent_text(const Extent& e) {
    std::string out;
    for (int v : e) {
        if (!out.empty()) out += ' ';
        out += std::to_string(v);
    }
    return out;
}

/// An ascii .vti of the piece `e` (indices of the whole grid), with `type` samples of value_at.
std::string piece_vti(const Extent& e, const std::string& type = "Float32",
                      const std::string& origin = "1 2 3") {
    std::string x =
        "<?xml version=\"1.0\"?>\n<VTKFile type=\"ImageData\" version=\"0.1\" byte_order=\"LittleEndian\">\n";
    x += "  <ImageData WholeExtent=\"";
    x += extent_text(e);
    x += "\" Origin=\"";
    x += origin;
    x += "\" Spacing=\"0.5 1 2\" Direction=\"1 0 0 0 1 0 0 0 1\">\n    <Piece Extent=\"";
    x += extent_text(e);
    x += "\">\n      <PointData Scalars=\"f\">\n        <DataArray type=\"";
    x += type;
    x += "\" Name=\"f\" format=\"ascii\">";
    for (int k = e[4]; k <= e[5]; ++k)
        for (int j = e[2]; j <= e[3]; ++j)
            for (int i = e[0]; i <= e[1]; ++i) {
                x += ' ';
                x += std::to_string(int(value_at(i, j, k)));
            }
    x += "</DataArray>\n      </PointData>\n    </Piece>\n  </ImageData>\n</VTKFile>\n";
    return x;
}

std::string summary(const Extent& whole, const std::vector<std::pair<Extent, std::string>>& pieces) {
    std::string x = "<?xml version=\"1.0\"?>\n<VTKFile type=\"PImageData\" version=\"0.1\" "
                    "byte_order=\"LittleEndian\">\n";
    x += "  <PImageData WholeExtent=\"";
    x += extent_text(whole);
    x += "\" GhostLevel=\"0\" Origin=\"1 2 3\" Spacing=\"0.5 1 2\">\n";
    x += "    <PPointData Scalars=\"f\"><PDataArray type=\"Float32\" Name=\"f\"/></PPointData>\n";
    for (const auto& [e, source] : pieces) {
        x += "    <Piece Extent=\"";
        x += extent_text(e);
        x += "\" Source=\"";
        x += source;
        x += "\"/>\n";
    }
    x += "  </PImageData>\n</VTKFile>\n";
    return x;
}

const Extent whole{-2, 3, 1, 4, 0, 4}; // 6 x 4 x 5 samples
// Four pieces as VTK splits a grid: sharing their boundary samples.
const std::vector<Extent> split{
    {-2, 1, 1, 4, 0, 2}, {1, 3, 1, 4, 0, 2}, {-2, 3, 1, 2, 2, 4}, {-2, 3, 2, 4, 2, 4}};

class PvtiReader : public ::testing::Test {
protected:
    TempDir dir;
    std::string write_split(const std::string& name, const std::vector<Extent>& extents) {
        std::vector<std::pair<Extent, std::string>> pieces;
        for (std::size_t n = 0; n < extents.size(); ++n) {
            std::string source = "parts/";
            source += name;
            source += '_';
            source += std::to_string(n);
            source += ".vti";
            write_file(dir.file(source), piece_vti(extents[n]));
            pieces.push_back({extents[n], source});
        }
        std::string file = name;
        file += ".pvti";
        const std::string path = dir.file(file);
        write_file(path, summary(whole, pieces));
        return path;
    }
};

} // namespace

TEST_F(PvtiReader, PiecesMakeTheWholeGrid) {
    const Volume v = warpcubes::read_volume(write_split("ok", split));
    ASSERT_EQ(v.dims(), (std::array<std::size_t, 3>{6, 4, 5}));
    EXPECT_EQ(v.type(), warpcubes::ScalarType::f32);
    for (std::size_t k = 0; k < 5; ++k)
        for (std::size_t j = 0; j < 4; ++j)
            for (std::size_t i = 0; i < 6; ++i)
                ASSERT_EQ(v.value(i, j, k), value_at(int(i) - 2, int(j) + 1, int(k)))
                    << i << " " << j << " " << k;
    // The first sample is at Origin + Spacing * the whole extent's first index.
    EXPECT_EQ(v.spacing, (std::array<double, 3>{0.5, 1, 2}));
    EXPECT_EQ(v.origin, (std::array<double, 3>{1 - 2 * 0.5, 2 + 1, 3}));
    EXPECT_EQ(v.space, warpcubes::AnatomicalSpace::none);
}

TEST_F(PvtiReader, WrongSummariesAreRefused) {
    // A gap: the last piece missing leaves samples uncovered.
    const std::string gap = write_split("gap", {split[0], split[1], split[2]});
    EXPECT_INPUT_ERROR(gap, warpcubes::read_volume(gap), "uncovered");
    // Enough samples in all, but not where they are needed.
    const std::string twice = write_split("twice", {split[0], split[1], split[2], split[2], split[2]});
    EXPECT_INPUT_ERROR(twice, warpcubes::read_volume(twice), "uncovered");
    // A piece outside the whole grid.
    const std::string outside = write_split("outside", {split[0], split[1], split[2], {-2, 3, 2, 5, 2, 4}});
    EXPECT_INPUT_ERROR(outside, warpcubes::read_volume(outside), "outside WholeExtent");
    // Two pieces from one file, a piece without a file, a file that is missing.
    const std::string path = dir.file("bad.pvti");
    write_file(dir.file("p0.vti"), piece_vti(split[0]));
    write_file(path, summary(whole, {{split[0], "p0.vti"}, {split[1], "p0.vti"}}));
    EXPECT_INPUT_ERROR(path, warpcubes::read_volume(path), "the same Source file");
    write_file(path, summary(whole, {{split[0], ""}}));
    EXPECT_INPUT_ERROR(path, warpcubes::read_volume(path), "no Source");
    write_file(
        path,
        summary(whole, {{split[0], "p0.vti"}, {split[1], "missing.vti"}, {split[2], "x"}, {split[3], "y"}}));
    EXPECT_THROW(warpcubes::read_volume(path), warpcubes::InputError);
    // A piece file holding another extent, another type, or placed elsewhere.
    auto with_last = [&](const std::string& vti) {
        write_file(dir.file("p1.vti"), piece_vti(split[1]));
        write_file(dir.file("p2.vti"), piece_vti(split[2]));
        write_file(dir.file("p3.vti"), vti);
        write_file(path, summary(whole, {{split[0], "p0.vti"},
                                         {split[1], "p1.vti"},
                                         {split[2], "p2.vti"},
                                         {split[3], "p3.vti"}}));
    };
    with_last(piece_vti(split[3]));
    EXPECT_NO_THROW(warpcubes::read_volume(path));
    with_last(piece_vti({-2, 3, 2, 4, 2, 3}));
    EXPECT_INPUT_ERROR(path, warpcubes::read_volume(path), "does not hold the piece's Extent");
    with_last(piece_vti(split[3], "Int16"));
    EXPECT_INPUT_ERROR(path, warpcubes::read_volume(path), "another sample type");
    with_last(piece_vti(split[3], "Float32", "1 2 4"));
    EXPECT_INPUT_ERROR(path, warpcubes::read_volume(path), "origins disagree");
    // Not a summary at all, and one with no piece.
    write_file(path, piece_vti(split[0]));
    EXPECT_INPUT_ERROR(path, warpcubes::read_volume(path), "VTKFile type is not PImageData");
    write_file(path, summary(whole, {}));
    EXPECT_INPUT_ERROR(path, warpcubes::read_volume(path), "no Piece");
}
