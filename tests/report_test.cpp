// The run report (HTML and --stats JSON from the library) and the CLI options --report and
// --quality-attribute.
#include <gtest/gtest.h>

#include <sys/wait.h>

#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

#include "test_files.hpp"
#include "warpcubes/fields.hpp"
#include "warpcubes/pipeline.hpp"
#include "warpcubes/report.hpp"

using namespace warpcubes;
using warpcubes::testing::TempDir;
namespace fs = std::filesystem;

namespace {

struct CliResult {
    int status = -1;
    std::string err;
};

CliResult cli(const TempDir& dir, const std::string& args) {
    const std::string err = dir.file("stderr.txt");
    const std::string command = std::string(WARPCUBES_CLI) + " " + args + " >/dev/null 2>" + err;
    const int raw = std::system(command.c_str());
    std::ifstream in(err);
    std::stringstream s;
    s << in.rdbuf();
    return {WIFEXITED(raw) ? WEXITSTATUS(raw) : -1, s.str()};
}

std::string read_text(const std::string& path) {
    std::ifstream in(path, std::ios::binary);
    std::stringstream s;
    s << in.rdbuf();
    return s.str();
}

std::size_t count_of(const std::string& text, const std::string& what) {
    std::size_t n = 0;
    for (std::size_t at = text.find(what); at != std::string::npos; at = text.find(what, at + 1)) ++n;
    return n;
}

struct Fixture {
    Volume volume;
    PipelineOptions options;
    PipelineResult result;
    RunInfo info;
};

Fixture torus(bool warp, const std::string& input) {
    Fixture f;
    f.volume = make_field("torus", 20);
    f.options.extract.iso = field_iso("torus");
    f.options.warp = warp;
    f.options.list_over_bound = 100000;
    f.result = mesh_isosurface(f.volume, f.options);
    f.info = run_info(input, f.volume);
    return f;
}

} // namespace

TEST(Report, EscapesInputTextAndFetchesNothing) {
    const Fixture f = torus(true, "a<script>alert(1)</script>&\"'\x01\xff.nrrd");
    const std::string page = run_report_html(f.info, f.options, f.result);
    EXPECT_EQ(page.rfind("<!DOCTYPE html>", 0), 0u);
    EXPECT_EQ(page.find("<script"), std::string::npos);
    EXPECT_NE(
        page.find("a&lt;script&gt;alert(1)&lt;/script&gt;&amp;&quot;&#39;\xEF\xBF\xBD\xEF\xBF\xBD.nrrd"),
        std::string::npos);
    EXPECT_EQ(page.find("http:"), std::string::npos);
    EXPECT_EQ(page.find("https:"), std::string::npos);
    EXPECT_EQ(count_of(page, "<svg"), count_of(page, "</svg>"));
    EXPECT_EQ(count_of(page, "<svg"), 3u);
    EXPECT_NE(page.find(">none</p>"), std::string::npos);
}

TEST(Report, ListsAtMostTheCappedNumberOfOverBoundTriangles) {
    const Fixture f = torus(false, "field:torus:20");
    ASSERT_GT(f.result.over_bound.size(), report_over_bound_rows);
    ASSERT_EQ(f.result.over_bound.size(), f.result.quality.B_over_1_5);
    const std::string page = run_report_html(f.info, f.options, f.result);
    const std::size_t table = page.find("id=\"over-bound\"");
    ASSERT_NE(table, std::string::npos);
    const std::string rows = page.substr(table, page.find("</table>", table) - table);
    EXPECT_EQ(count_of(rows, "<tr>"), report_over_bound_rows + 1); // the header row too
    EXPECT_NE(page.find("the first " + std::to_string(report_over_bound_rows)), std::string::npos);
    EXPECT_NE(page.find("data-key=\"quality.b_over_1_5\" data-value=\"" +
                        std::to_string(f.result.quality.B_over_1_5) + "\""),
              std::string::npos);
    EXPECT_NE(page.find("not met"), std::string::npos);
}

TEST(Report, StatsJsonCarriesTheRunsNumbers) {
    Fixture f = torus(true, "field:torus:20");
    f.info.read_s = 0.25;
    const std::string json = run_stats_json(f.info, f.options, f.result);
    EXPECT_NE(json.find("\"input\": \"field:torus:20\""), std::string::npos);
    EXPECT_NE(json.find("\"timings_s\": {\"read\": 0.25, \"extract\": "), std::string::npos);
    EXPECT_NE(json.find("\"triangles\": " + std::to_string(f.result.mesh.triangle_count()) + ",\n"),
              std::string::npos);
    EXPECT_NE(json.find("\"quality_before_warp\": " + quality_to_json(f.result.quality_before_warp)),
              std::string::npos);
    EXPECT_EQ(json.substr(json.size() - 3), std::string("}\n}\n").substr(1));
}

TEST(Report, ComponentsAppearOnlyWhenDropped) {
    Fixture f = torus(false, "field:torus:20");
    EXPECT_EQ(run_stats_json(f.info, f.options, f.result).find("\"components\": {"), std::string::npos);
    EXPECT_EQ(run_report_html(f.info, f.options, f.result).find("pieces kept"), std::string::npos);
    f.options.components.min_triangles = 40;
    f.result = mesh_isosurface(f.volume, f.options);
    const std::string json = run_stats_json(f.info, f.options, f.result);
    EXPECT_NE(json.find("\"components\": {\"largest_only\": false, \"min_triangles\": 40, \"found\": 1, "
                        "\"kept\": 1, \"largest_triangles\": " +
                        std::to_string(f.result.mesh.triangle_count()) +
                        ", \"triangles_removed\": 0, \"vertices_removed\": 0},"),
              std::string::npos)
        << json;
    const std::string html = run_report_html(f.info, f.options, f.result);
    EXPECT_NE(html.find("those of 40 triangles or more: 1 of 1 (0 triangles removed)"), std::string::npos);
}

TEST(Report, NamesTheLabelsTheBlurTheCoarserGridAndTheFrame) {
    Fixture f = torus(false, "labels.nrrd");
    const std::string plain = run_stats_json(f.info, f.options, f.result);
    for (const char* key : {"\"labels\"", "\"smooth_sigma\"", "\"step\"", "\"frame\""})
        EXPECT_EQ(plain.find(key), std::string::npos) << key;
    f.info.labels = {3, 5.5};
    f.info.smooth = 1.5;
    f.info.step = 2;
    f.info.frame = 3;
    const std::string json = run_stats_json(f.info, f.options, f.result);
    EXPECT_NE(json.find("\"labels\": [3, 5.5],\n"), std::string::npos) << json;
    EXPECT_NE(json.find("\"smooth_sigma\": 1.5,\n"), std::string::npos) << json;
    EXPECT_NE(json.find("\"step\": 2,\n"), std::string::npos) << json;
    EXPECT_NE(json.find("\"frame\": 3,\n"), std::string::npos) << json;
    const std::string html = run_report_html(f.info, f.options, f.result);
    EXPECT_NE(html.find("3, 5.5 (the boundary of their region"), std::string::npos);
    EXPECT_NE(html.find("Gaussian blur of sigma 1.5 samples (--smooth)"), std::string::npos);
    EXPECT_NE(html.find("one sample in 2 along each axis (--step)"), std::string::npos);
    EXPECT_NE(html.find("3 (--frame; 0 is the first)"), std::string::npos);
}

TEST(Report, NamesTheAxesOfATurnedGrid) {
    Fixture f = torus(false, "turned.nrrd");
    EXPECT_NE(
        run_stats_json(f.info, f.options, f.result).find("\"axes\": [[1, 0, 0], [0, 1, 0], [0, 0, 1]],\n"),
        std::string::npos);
    EXPECT_EQ(run_report_html(f.info, f.options, f.result).find("axis directions"), std::string::npos);
    f.info.axes = {{{0, 1, 0}, {-1, 0, 0}, {0, 0, 1}}};
    const std::string json = run_stats_json(f.info, f.options, f.result);
    EXPECT_NE(json.find("\"axes\": [[0, 1, 0], [-1, 0, 0], [0, 0, 1]],\n"), std::string::npos) << json;
    const std::string html = run_report_html(f.info, f.options, f.result);
    EXPECT_NE(html.find("<th>axis directions</th>"), std::string::npos);
    EXPECT_NE(html.find("data-key=\"axes.1.0\" data-value=\"-1\""), std::string::npos);
}

TEST(Report, NamesTheAnatomicalFrameAndTheFilesWhenConverted) {
    Fixture f = torus(false, "frame.nrrd");
    // No frame: null in the stats, no row in the report.
    EXPECT_NE(run_stats_json(f.info, f.options, f.result).find("\"space\": null,\n"), std::string::npos);
    EXPECT_EQ(run_report_html(f.info, f.options, f.result).find("anatomical frame"), std::string::npos);
    f.info.space = f.info.file_space = warpcubes::AnatomicalSpace::lps;
    std::string json = run_stats_json(f.info, f.options, f.result);
    EXPECT_NE(json.find("\"space\": \"LPS\",\n"), std::string::npos) << json;
    EXPECT_EQ(json.find("file_space"), std::string::npos) << json;
    EXPECT_NE(run_report_html(f.info, f.options, f.result).find("<th>anatomical frame</th><td>LPS</td>"),
              std::string::npos);
    f.info.file_space = warpcubes::AnatomicalSpace::ras;
    json = run_stats_json(f.info, f.options, f.result);
    EXPECT_NE(json.find("\"space\": \"LPS\",\n  \"file_space\": \"RAS\",\n"), std::string::npos) << json;
    EXPECT_NE(
        run_report_html(f.info, f.options, f.result).find("<td>LPS (converted from the file&#39;s RAS)</td>"),
        std::string::npos);
}

TEST(ReportCli, WritesTheReportAndRejectsBadRequests) {
    TempDir dir;
    const std::string page = dir.file("r.html");
    CliResult r = cli(dir, "extract --field sphere:24 -o " + dir.file("m.vtp") +
                               " --quality-attribute --report " + page + " --quiet");
    ASSERT_EQ(r.status, 0) << r.err;
    EXPECT_NE(read_text(page).find("warpcubes quality report"), std::string::npos);

    // A format without a per-triangle attribute: bad option, nothing written.
    r = cli(dir, "extract --field sphere:24 -o " + dir.file("m.obj") + " --quality-attribute --quiet");
    EXPECT_EQ(r.status, 2);
    EXPECT_NE(r.err.find("--quality-attribute"), std::string::npos) << r.err;
    EXPECT_EQ(count_of(r.err, "\n"), 1u) << r.err;
    EXPECT_FALSE(fs::exists(dir.file("m.obj")));

    // A report that cannot be written: exit 1, no file and no temporary left.
    r = cli(dir, "extract --field sphere:24 --report " + dir.file("missing/r.html") + " --quiet");
    EXPECT_EQ(r.status, 1);
    EXPECT_NE(r.err.find("cannot write"), std::string::npos) << r.err;
    fs::create_directories(dir.file("is_a_dir.html"));
    r = cli(dir, "extract --field sphere:24 --report " + dir.file("is_a_dir.html") + " --quiet");
    EXPECT_EQ(r.status, 1);
    for (const auto& entry : fs::directory_iterator(dir.path()))
        EXPECT_EQ(entry.path().filename().string().find(".tmp"), std::string::npos) << entry.path();
}

TEST(ReportCli, QualityOfGlbAndVtpEqualsQualityOfPly) {
    TempDir dir;
    for (const char* ext : {"ply", "glb", "vtp"}) {
        const CliResult r = cli(dir, std::string("extract --field gyroid:24 --normals -o ") +
                                         dir.file(std::string("m.") + ext) + " --quiet");
        ASSERT_EQ(r.status, 0) << r.err;
    }
    std::string reference;
    for (const char* ext : {"ply", "glb", "vtp"}) {
        const std::string out = dir.file(std::string("q_") + ext + ".json");
        const std::string command =
            std::string(WARPCUBES_CLI) + " quality " + dir.file(std::string("m.") + ext) + " --json >" + out;
        ASSERT_EQ(std::system(command.c_str()), 0) << ext;
        const std::string json = read_text(out);
        if (reference.empty())
            reference = json;
        else
            EXPECT_EQ(json, reference) << ext;
    }
    EXPECT_NE(reference.find("\"triangles\""), std::string::npos);
}
