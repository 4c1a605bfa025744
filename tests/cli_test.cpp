// The command line, run as a user runs it: exit codes, one-line errors, no partial files, and the
// numbers in --stats agreeing with `warpcubes quality` on the written mesh.
#include <gtest/gtest.h>

#include <sys/wait.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <unistd.h>
#include <vector>

#include "test_files.hpp"
#include "test_volumes.hpp"

namespace fs = std::filesystem;

namespace {

struct CliRun {
    int status = -1;
    std::string out, err;
};

// The folders for the CLI's captured output and for the files the tests write; removed at exit.
const fs::path& capture_dir() {
    static const warpcubes::testing::TempDir dir;
    return dir.path();
}

const fs::path& files_dir() {
    static const warpcubes::testing::TempDir dir;
    return dir.path();
}

CliRun run(const std::string& args) {
    static int counter = 0;
    const fs::path& dir = capture_dir();
    const fs::path out = dir / ("out" + std::to_string(counter)),
                   err = dir / ("err" + std::to_string(counter++));
    const std::string command =
        std::string(WARPCUBES_CLI) + " " + args + " >" + out.string() + " 2>" + err.string();
    const int raw = std::system(command.c_str());
    CliRun r;
    r.status = WIFEXITED(raw) ? WEXITSTATUS(raw) : -1;
    std::ifstream o(out), e(err);
    std::stringstream so, se;
    so << o.rdbuf();
    se << e.rdbuf();
    r.out = so.str();
    r.err = se.str();
    return r;
}

fs::path scratch(const std::string& name) {
    return files_dir() / name;
}

// `extract ARGS -o OUTPUT` refused as bad input: exit 2, one line on stderr naming `option`, and no
// output file.
void expect_refused(const std::string& args, const std::string& option,
                    const fs::path& output = scratch("refused.ply")) {
    const CliRun r = run("extract " + args + " -o " + output.string());
    EXPECT_EQ(r.status, 2) << args;
    EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << args << "\n" << r.err;
    EXPECT_NE(r.err.find(option), std::string::npos) << r.err;
    EXPECT_FALSE(fs::exists(output)) << args;
}

std::string read_text(const fs::path& p) {
    std::ifstream in(p);
    std::stringstream s;
    s << in.rdbuf();
    return s.str();
}

// The number after "key": in a JSON text (first occurrence).
double json_number(const std::string& json, const std::string& key) {
    const auto at = json.find("\"" + key + "\":");
    if (at == std::string::npos) return -1e300;
    return std::stod(json.substr(at + key.size() + 3));
}

} // namespace

TEST(Cli, HelpAndVersion) {
    const CliRun help = run("--help");
    EXPECT_EQ(help.status, 0);
    EXPECT_NE(help.out.find("warpcubes extract"), std::string::npos);
    const CliRun version = run("--version");
    EXPECT_EQ(version.status, 0);
    EXPECT_EQ(version.out.rfind("warpcubes ", 0), 0u);
}

TEST(Cli, BuiltInFieldMeetsTheBoundAndStatsAgreeWithQuality) {
    const fs::path mesh = scratch("torus.ply"), stats = scratch("torus.json");
    const CliRun r = run("extract --field torus:48 -o " + mesh.string() + " --stats " + stats.string());
    ASSERT_EQ(r.status, 0) << r.err;
    EXPECT_NE(r.out.find("bound B <= 1.5: met"), std::string::npos) << r.out;
    const std::string json = read_text(stats);
    for (const char* key :
         {"\"vertices\"", "\"triangles\"", "\"timings_s\"", "\"read\"", "\"extract\"", "\"warp\"",
          "\"write\"", "\"total\"", "\"quality\"", "\"quality_before_warp\"", "\"clusters\""})
        EXPECT_NE(json.find(key), std::string::npos) << key;
    const CliRun q = run("quality " + mesh.string() + " --json");
    ASSERT_EQ(q.status, 0) << q.err;
    // The quality section is the last object in the stats file.
    const std::string extract_quality = json.substr(json.rfind("\"quality\":"));
    EXPECT_EQ(json_number(q.out, "euler_characteristic"),
              json_number(extract_quality, "euler_characteristic"));
    EXPECT_EQ(json_number(q.out, "euler_characteristic"), 0);
    EXPECT_EQ(json_number(q.out, "triangles"), json_number(json, "triangles"));
    EXPECT_EQ(json_number(q.out, "boundary_edges"), 0);
    EXPECT_LE(json_number(q.out, "b_max"), 1.5);
}

// Every stage the job spends time in is listed: the stage times add up to the total. (The
// quality measured before warping once went unlisted: a sixth of a default run.)
TEST(Cli, StageTimesAddUpToTheTotal) {
    // A float gyroid in a raw NRRD, meshed without --iso: the default iso takes a scan of the samples.
    const std::size_t n = 96;
    const fs::path volume = scratch("sum.nrrd"), stats = scratch("sum.json");
    const warpcubes::Volume gyroid =
        warpcubes::testing::float_volume({n, n, n}, [](double x, double y, double z) {
            const double u = 0.4 * x, v = 0.4 * y, w = 0.4 * z;
            return std::sin(u) * std::cos(v) + std::sin(v) * std::cos(w) + std::sin(w) * std::cos(u);
        });
    const std::string header = "NRRD0004\ntype: float\ndimension: 3\nsizes: " + std::to_string(n) + " " +
                               std::to_string(n) + " " + std::to_string(n) +
                               "\nencoding: raw\nendian: little\n\n";
    warpcubes::testing::write_file(
        volume.string(),
        header + std::string(static_cast<const char*>(gyroid.data()), n * n * n * sizeof(float)));
    for (const std::string& args :
         {volume.string(), volume.string() + " --no-warp", volume.string() + " --iso 0.1",
          volume.string() + " --close-border", volume.string() + " --smooth 2 --label 0 --min-component 5",
          volume.string() + " --step 3"}) {
        const CliRun r = run("extract " + args + " -o " + scratch("sum.ply").string() + " --stats " +
                             stats.string() + " --quiet");
        ASSERT_EQ(r.status, 0) << r.err;
        const std::string json = read_text(stats);
        const std::size_t begin = json.find("\"timings_s\": {");
        ASSERT_NE(begin, std::string::npos);
        const std::string timings = json.substr(begin + 14, json.find('}', begin) - begin - 14);
        // "key": value pairs, the last one the total.
        double sum = 0, total = -1;
        std::vector<std::string> keys;
        for (std::size_t at = timings.find(": "); at != std::string::npos; at = timings.find(": ", at + 1)) {
            const std::size_t key_end = timings.rfind('"', at - 1),
                              key_begin = timings.rfind('"', key_end - 1);
            keys.push_back(timings.substr(key_begin + 1, key_end - key_begin - 1));
            const double value = std::stod(timings.substr(at + 2));
            if (keys.back() == "total")
                total = value;
            else
                sum += value;
        }
        ASSERT_FALSE(keys.empty());
        EXPECT_EQ(keys.back(), "total") << timings;
        EXPECT_GT(total, 0) << timings;
        EXPECT_NEAR(sum, total, 0.01 + 0.05 * total) << args << ": " << timings;
        auto has = [&](const char* key) { return std::find(keys.begin(), keys.end(), key) != keys.end(); };
        EXPECT_EQ(has("quality_before_warp"), args.find("--no-warp") == std::string::npos) << timings;
        const bool labelled = args.find("--label") != std::string::npos;
        EXPECT_EQ(has("sample_range"), args.find("--iso") == std::string::npos && !labelled) << timings;
        EXPECT_EQ(has("label_mask"), labelled) << timings;
        EXPECT_EQ(has("smooth"), args.find("--smooth") != std::string::npos) << timings;
        EXPECT_EQ(has("step"), args.find("--step") != std::string::npos) << timings;
        if (has("step")) {
            EXPECT_NE(json.find("\"dims\": [32, 32, 32],"), std::string::npos) << json;
        }
        EXPECT_EQ(has("components"), args.find("--min-component") != std::string::npos) << timings;
        EXPECT_EQ(has("pad"), args.find("--close-border") != std::string::npos) << timings;
    }
}

// --close-border: the gyroid meets every face of its volume, and comes out closed, in the bound, as
// `warpcubes quality` finds in the file; not for OpenVDB input (one line, exit 2).
TEST(Cli, CloseBorderClosesTheSurfaceAtTheVolumesFaces) {
    const fs::path mesh = scratch("closed.ply"), stats = scratch("closed.json");
    const CliRun open = run("extract --field gyroid:40 -o " + mesh.string() + " --quiet");
    ASSERT_EQ(open.status, 0) << open.err;
    EXPECT_GT(json_number(run("quality " + mesh.string() + " --json").out, "boundary_edges"), 0);
    const CliRun r =
        run("extract --field gyroid:40 --close-border -o " + mesh.string() + " --stats " + stats.string());
    ASSERT_EQ(r.status, 0) << r.err;
    EXPECT_NE(r.out.find("closed at the border"), std::string::npos) << r.out;
    EXPECT_NE(r.out.find("bound B <= 1.5: met"), std::string::npos) << r.out;
    EXPECT_NE(read_text(stats).find("\"close_border\": true"), std::string::npos);
    const CliRun q = run("quality " + mesh.string() + " --json");
    ASSERT_EQ(q.status, 0) << q.err;
    EXPECT_EQ(json_number(q.out, "boundary_edges"), 0);
    EXPECT_EQ(json_number(q.out, "non_manifold_edges"), 0);
    EXPECT_EQ(json_number(q.out, "inconsistently_oriented_edges"), 0);
    EXPECT_LE(json_number(q.out, "b_max"), 1.5);
    const CliRun vdb =
        run("extract " + scratch("none.vdb").string() + " --close-border -o " + scratch("none.ply").string());
    EXPECT_EQ(vdb.status, 2);
    EXPECT_EQ(std::count(vdb.err.begin(), vdb.err.end(), '\n'), 1) << vdb.err;
    EXPECT_NE(vdb.err.find("--close-border"), std::string::npos) << vdb.err;
    EXPECT_FALSE(fs::exists(scratch("none.ply")));
}

// --label: a u8 label map with a ball of label 2 in a slab of label 1 (0 elsewhere).
TEST(Cli, LabelMeshesTheRegionOfTheLabelsGiven) {
    const std::size_t n = 40;
    std::string samples(n * n * n, '\0');
    for (std::size_t k = 0, at = 0; k < n; ++k)
        for (std::size_t j = 0; j < n; ++j)
            for (std::size_t i = 0; i < n; ++i, ++at) {
                const double x = double(i) - 19.3, y = double(j) - 20.1, z = double(k) - 19.6;
                samples[at] = x * x + y * y + z * z <= 11.0 * 11.0 ? 2 : (k > 5 && k < 34 ? 1 : 0);
            }
    const fs::path volume = scratch("labels.nrrd"), mesh = scratch("labels.ply"),
                   stats = scratch("labels.json");
    warpcubes::testing::write_file(volume.string(), "NRRD0004\ntype: uchar\ndimension: 3\nsizes: 40 40 40\n"
                                                    "spacings: 0.5 0.5 0.8\nencoding: raw\n\n" +
                                                        samples);
    const CliRun r =
        run("extract " + volume.string() + " --label 2 -o " + mesh.string() + " --stats " + stats.string());
    ASSERT_EQ(r.status, 0) << r.err;
    EXPECT_NE(r.out.find("40x40x40 u8, label 2 (their mask, at iso 0.5)"), std::string::npos) << r.out;
    EXPECT_NE(read_text(stats).find("\"labels\": [2],"), std::string::npos);
    CliRun q = run("quality " + mesh.string() + " --json");
    ASSERT_EQ(q.status, 0) << q.err;
    EXPECT_EQ(json_number(q.out, "components"), 1);
    EXPECT_EQ(json_number(q.out, "boundary_edges"), 0);
    EXPECT_EQ(json_number(q.out, "euler_characteristic"), 2);
    // Labels 1 and 2 together: the slab with the ball inside it, cut by the volume's sides (its two
    // faces, open there), or closed there as one box.
    for (const std::string border : {"", " --close-border"}) {
        const CliRun both = run("extract " + volume.string() + " --label 1,2 --smooth 1.5" + border + " -o " +
                                mesh.string() + " --stats " + stats.string() + " --quiet");
        ASSERT_EQ(both.status, 0) << both.err;
        EXPECT_NE(read_text(stats).find("\"labels\": [1, 2],\n  \"smooth_sigma\": 1.5,"), std::string::npos);
        q = run("quality " + mesh.string() + " --json");
        EXPECT_EQ(json_number(q.out, "components"), border.empty() ? 2 : 1) << border;
        EXPECT_EQ(json_number(q.out, "boundary_edges") > 0, border.empty()) << border;
        EXPECT_LE(json_number(q.out, "b_max"), 1.5) << border;
    }
    // A blur in world units: 0.8 on spacings 0.5, 0.5, 0.8 is 1.6, 1.6 and 1 samples.
    const CliRun world = run("extract " + volume.string() + " --label 1,2 --smooth 0.8mm -o " +
                             mesh.string() + " --stats " + stats.string() + " --quiet");
    ASSERT_EQ(world.status, 0) << world.err;
    const std::string world_stats = read_text(stats);
    EXPECT_EQ(json_number(world_stats, "smooth_sigma_world"), 0.8);
    // (1.6 as 17 significant digits, as the stats write every number.)
    EXPECT_NE(world_stats.find("\"smooth_sigma_samples\": [1.6000000000000001, 1.6000000000000001, 1],"),
              std::string::npos)
        << world_stats;
    EXPECT_EQ(world_stats.find("\"smooth_sigma\""), std::string::npos);
    EXPECT_LE(json_number(run("quality " + mesh.string() + " --json").out, "b_max"), 1.5);
    // 40 world units are 80 samples along x: refused, naming the axis.
    const CliRun wide = run("extract " + volume.string() + " --smooth 40mm -o " + mesh.string() + " --quiet");
    EXPECT_EQ(wide.status, 2);
    EXPECT_NE(wide.err.find("--smooth 40mm is 80 samples along axis 0 (spacing 0.5); at most 64"),
              std::string::npos)
        << wide.err;
    EXPECT_FALSE(fs::exists(mesh.string() + ".tmp"));
    // A label no sample has: an empty mesh and a one-line warning.
    const CliRun none = run("extract " + volume.string() + " --label 9 -o " + mesh.string() + " --quiet");
    EXPECT_EQ(none.status, 0) << none.err;
    EXPECT_EQ(std::count(none.err.begin(), none.err.end(), '\n'), 1) << none.err;
    EXPECT_NE(none.err.find("no sample has the label 9"), std::string::npos) << none.err;
    for (const auto& [bad, option] :
         {std::pair{"--label 2 --iso 1", "--label"}, std::pair{"--label 2 --smooth 0", "--smooth"},
          std::pair{"--label 2 --smooth 65", "--smooth"}, std::pair{"--label 2,x", "--label"},
          std::pair{"--step 0", "--step"}, std::pair{"--smooth 0mm", "--smooth"},
          std::pair{"--smooth mm", "--smooth"}})
        expect_refused(volume.string() + " " + bad, option);
}

// --label each: every label but 0 of a label map, each to the files its {label} names.
TEST(Cli, LabelEachMeshesEveryLabelToItsOwnFiles) {
    const std::size_t n = 24;
    std::string samples(n * n * n, '\0');
    for (std::size_t k = 0, at = 0; k < n; ++k)
        for (std::size_t j = 0; j < n; ++j)
            for (std::size_t i = 0; i < n; ++i, ++at) {
                const double x = double(i) - 11.5, y = double(j) - 11.5, z = double(k) - 11.5;
                const double r = std::sqrt(x * x + y * y + z * z);
                samples[at] = r < 4.5 ? 5 : (r < 8.5 ? 3 : 0); // a ball of 5 in a shell of 3
            }
    const fs::path volume = scratch("each.nrrd");
    warpcubes::testing::write_file(
        volume.string(), "NRRD0004\ntype: uchar\ndimension: 3\nsizes: 24 24 24\nencoding: raw\n\n" + samples);
    const std::string pattern = scratch("each_{label}").string();
    const CliRun r = run("extract " + volume.string() + " --label each --smooth 1 -o " + pattern +
                         ".ply --stats " + pattern + ".json");
    ASSERT_EQ(r.status, 0) << r.err;
    EXPECT_NE(r.out.find("label 3: "), std::string::npos) << r.out;
    EXPECT_NE(r.out.find("label 5: "), std::string::npos) << r.out;
    EXPECT_EQ(std::count(r.out.begin(), r.out.end(), '\n'), 2) << r.out;
    EXPECT_FALSE(fs::exists(scratch("each_0.ply")));
    for (const char* label : {"3", "5"}) {
        const fs::path mesh = scratch(std::string("each_") + label + ".ply");
        ASSERT_TRUE(fs::exists(mesh)) << label;
        EXPECT_NE(read_text(scratch(std::string("each_") + label + ".json"))
                      .find(std::string("\"labels\": [") + label + "]"),
                  std::string::npos);
        const CliRun q = run("quality " + mesh.string() + " --json");
        EXPECT_EQ(json_number(q.out, "boundary_edges"), 0) << label;
        EXPECT_LE(json_number(q.out, "b_max"), 1.5) << label;
        // The shell's region is a ball with a hole: two spheres; the ball, one.
        EXPECT_EQ(json_number(q.out, "components"), std::string(label) == "3" ? 2 : 1) << label;
    }
    // Every output path needs {label}; a volume of more than 1000 distinct values is no label map.
    expect_refused(volume.string() + " --label each", "{label}"); // -o refused.ply names none
    for (const char* bad : {" --label each --iso 2", " --label each,3"})
        expect_refused(volume.string() + bad, "--label", pattern + ".ply");
    const CliRun many = run("extract --field gyroid:16 --label each -o " + pattern + ".ply");
    EXPECT_EQ(many.status, 2);
    const fs::path raw = scratch("many.raw");
    std::string values(2 * 16 * 16 * 16, '\0');
    for (std::size_t i = 0; i < values.size(); i += 2)
        values[i] = char(i % 256), values[i + 1] = char(i / 512);
    warpcubes::testing::write_file(raw.string(), values);
    const CliRun lots =
        run("extract " + raw.string() + " --dims 16,16,16 --type u16 --label each -o " + pattern + ".ply");
    EXPECT_EQ(lots.status, 2);
    EXPECT_NE(lots.err.find("not a label map"), std::string::npos) << lots.err;
    EXPECT_FALSE(fs::exists(scratch("each_1.ply")));
}

// warpcubes info: a turned NRRD's dims, axes, world box and range, as text and as JSON.
TEST(Cli, InfoTellsWhatAVolumeHoldsAndWhereItLies) {
    // 2 x 3 x 4 samples 0..23; axis 0 along +y (step 2), axis 1 along -x (step 3), axis 2 along +z.
    std::string samples;
    for (int n = 0; n < 24; ++n) samples += char(n);
    const fs::path volume = scratch("turned.nrrd");
    warpcubes::testing::write_file(volume.string(), "NRRD0004\ntype: uchar\ndimension: 3\nsizes: 2 3 4\n"
                                                    "space dimension: 3\nspace directions: (0,2,0) (-3,0,0) "
                                                    "(0,0,1)\nspace origin: (10,20,30)\nencoding: raw\n\n" +
                                                        samples);
    const CliRun text = run("info " + volume.string());
    ASSERT_EQ(text.status, 0) << text.err;
    EXPECT_NE(text.out.find("2x3x4 u8 (24 samples"), std::string::npos) << text.out;
    EXPECT_NE(text.out.find("axes turned in world space: i (0, 1, 0), j (-1, 0, 0), k (0, 0, 1)"),
              std::string::npos)
        << text.out;
    // x from 10 - 3 * 2 to 10, y from 20 to 20 + 2, z from 30 to 33.
    EXPECT_NE(text.out.find("world box [4, 10] x [20, 22] x [30, 33]"), std::string::npos) << text.out;
    EXPECT_NE(text.out.find("samples from 0 to 23 (default iso 11.5); 0 not finite"), std::string::npos)
        << text.out;
    const CliRun json = run("info " + volume.string() + " --json");
    ASSERT_EQ(json.status, 0) << json.err;
    EXPECT_NE(json.out.find("\"axes\": [[0, 1, 0], [-1, 0, 0], [0, 0, 1]]"), std::string::npos) << json.out;
    EXPECT_NE(json.out.find("\"world_box\": [[4, 20, 30], [10, 22, 33]]"), std::string::npos) << json.out;
    EXPECT_EQ(json_number(json.out, "default_iso"), 11.5);
    // Raw input takes the raw options; a bad request is one line and exit 2.
    const fs::path raw_file = scratch("samples.raw");
    warpcubes::testing::write_file(raw_file.string(), samples);
    const CliRun raw = run("info " + raw_file.string() + " --dims 4,3,2 --type u8 --spacing 1,2,3 --json");
    EXPECT_EQ(raw.status, 0) << raw.err;
    EXPECT_NE(raw.out.find("\"dims\": [4, 3, 2]"), std::string::npos) << raw.out;
    EXPECT_NE(raw.out.find("\"world_box\": [[0, 0, 0], [3, 4, 3]]"), std::string::npos) << raw.out;
    for (const std::string& bad : {std::string("info"), "info " + volume.string() + " --iso 3",
                                   "info " + volume.string() + " extra", std::string("info missing.nrrd")}) {
        const CliRun r = run(bad);
        EXPECT_EQ(r.status, 2) << bad;
        EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << bad << "\n" << r.err;
    }
}

TEST(Cli, SpaceGivesCoordinatesInTheFrameAskedAndTheFileNamesIt) {
    // A ball of 12^3 u8 samples in LPS, its grid placed by space directions and an origin.
    std::string samples;
    for (int k = 0; k < 12; ++k)
        for (int j = 0; j < 12; ++j)
            for (int i = 0; i < 12; ++i)
                samples += char(
                    (i - 5.2) * (i - 5.2) + (j - 6.1) * (j - 6.1) + (k - 5.7) * (k - 5.7) < 16 ? 200 : 10);
    const std::string geometry =
        "space directions: (0.5,0,0) (0,0.75,0) (0,0,1.5)\nspace origin: (10,-20,30)\n"
        "encoding: raw\n\n";
    const fs::path lps = scratch("ball_lps.nrrd"), bare = scratch("ball_bare.nrrd");
    warpcubes::testing::write_file(lps.string(), "NRRD0004\ntype: uchar\ndimension: 3\nsizes: 12 12 12\n"
                                                 "space: left-posterior-superior\n" +
                                                     geometry + samples);
    warpcubes::testing::write_file(bare.string(), "NRRD0004\ntype: uchar\ndimension: 3\nsizes: 12 12 12\n"
                                                  "space dimension: 3\n" +
                                                      geometry + samples);
    const fs::path a = scratch("ball_lps.ply"), b = scratch("ball_ras.ply"), as = scratch("ball_lps.json"),
                   bs = scratch("ball_ras.json");
    const CliRun own = run("extract " + lps.string() + " -o " + a.string() + " --stats " + as.string());
    ASSERT_EQ(own.status, 0) << own.err;
    EXPECT_NE(own.out.find(", coordinates in LPS,"), std::string::npos) << own.out;
    EXPECT_NE(read_text(a).find("\ncomment SPACE=LPS\n"), std::string::npos);
    EXPECT_NE(read_text(as).find("\"space\": \"LPS\","), std::string::npos);
    EXPECT_EQ(read_text(as).find("file_space"), std::string::npos);
    const CliRun ras =
        run("extract " + lps.string() + " --space RAS -o " + b.string() + " --stats " + bs.string());
    ASSERT_EQ(ras.status, 0) << ras.err;
    EXPECT_NE(ras.out.find(", coordinates in RAS (the file's are LPS),"), std::string::npos) << ras.out;
    EXPECT_NE(read_text(b).find("\ncomment SPACE=RAS\n"), std::string::npos);
    EXPECT_NE(read_text(bs).find("\"space\": \"RAS\",\n  \"file_space\": \"LPS\","), std::string::npos);
    // The same mesh with x and y negated (a half turn about z), bit for bit, and as many triangles.
    EXPECT_EQ(json_number(read_text(as), "triangles"), json_number(read_text(bs), "triangles"));
    auto ply_positions = [](const std::string& bytes) {
        const std::size_t at = bytes.find("end_header\n") + 11;
        const std::size_t nv = std::stoul(bytes.substr(bytes.find("element vertex ") + 15));
        std::vector<float> p(3 * nv);
        std::memcpy(p.data(), bytes.data() + at, 12 * nv);
        return p;
    };
    const std::vector<float> pa = ply_positions(read_text(a)), pb = ply_positions(read_text(b));
    ASSERT_EQ(pa.size(), pb.size());
    ASSERT_GT(pa.size(), 300u);
    for (std::size_t i = 0; i < pa.size(); ++i) ASSERT_EQ(pb[i], i % 3 == 2 ? pa[i] : -pa[i]) << i;
    // info gives the geometry in the frame asked for.
    const CliRun info = run("info " + lps.string() + " --space ras --json");
    ASSERT_EQ(info.status, 0) << info.err;
    EXPECT_NE(info.out.find("\"spacing\": [-0.5, -0.75, 1.5], \"origin\": [-10, 20, 30]"), std::string::npos)
        << info.out;
    EXPECT_NE(info.out.find("\"space\": \"RAS\""), std::string::npos) << info.out;
    EXPECT_NE(run("info " + bare.string()).out.find("coordinates in no anatomical frame"), std::string::npos);
    // No frame to convert from, or none named right: one line, exit 2, no file written.
    const fs::path none = scratch("ball_none.ply");
    for (const std::string& bad : {"extract " + bare.string() + " --space lps -o " + none.string(),
                                   "extract --field sphere:16 --space ras -o " + none.string(),
                                   "extract " + lps.string() + " --space rai -o " + none.string(),
                                   "info " + bare.string() + " --space ras"}) {
        const CliRun r = run(bad);
        EXPECT_EQ(r.status, 2) << bad;
        EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << bad << "\n" << r.err;
        EXPECT_TRUE(r.err.find("names no anatomical frame") != std::string::npos ||
                    r.err.find("expected ras, lps or las") != std::string::npos)
            << r.err;
        EXPECT_FALSE(fs::exists(none)) << bad;
    }
}

TEST(Cli, InfoAndExtractNameTheVolumeOfAFourDimensionalFile) {
    // Three volumes of 10^3 u8 samples interleaved per voxel (a diffusion list): volume t is a ball
    // of radius 2 + t.
    std::string samples;
    for (int k = 0; k < 10; ++k)
        for (int j = 0; j < 10; ++j)
            for (int i = 0; i < 10; ++i)
                for (int t = 0; t < 3; ++t) {
                    const double r2 = (i - 4.5) * (i - 4.5) + (j - 4.5) * (j - 4.5) + (k - 4.5) * (k - 4.5);
                    samples += char(r2 < (2 + t) * (2 + t) ? 100 : 0);
                }
    const fs::path four = scratch("dwi.nrrd");
    warpcubes::testing::write_file(four.string(), "NRRD0004\ntype: uchar\ndimension: 4\nsizes: 3 10 10 10\n"
                                                  "kinds: list domain domain domain\nencoding: raw\n\n" +
                                                      samples);
    const CliRun info = run("info " + four.string());
    ASSERT_EQ(info.status, 0) << info.err;
    EXPECT_NE(info.out.find("a file of 3 volumes: this is volume 0 (--frame N for another)"),
              std::string::npos)
        << info.out;
    const CliRun json = run("info " + four.string() + " --frame 2 --json");
    ASSERT_EQ(json.status, 0) << json.err;
    EXPECT_EQ(json_number(json.out, "volumes"), 3);
    EXPECT_EQ(json_number(json.out, "frame"), 2);
    // Each volume meshes its own ball: more triangles for a larger one.
    double previous = 0;
    for (int t = 0; t < 3; ++t) {
        const fs::path stats = scratch("dwi" + std::to_string(t) + ".json");
        const CliRun r = run("extract " + four.string() + " --iso 50 --frame " + std::to_string(t) +
                             " --stats " + stats.string());
        ASSERT_EQ(r.status, 0) << r.err;
        EXPECT_NE(r.out.find(", volume " + std::to_string(t) + " of 3,"), std::string::npos) << r.out;
        const double triangles = json_number(read_text(stats), "triangles");
        EXPECT_GT(triangles, previous) << t;
        previous = triangles;
    }
    const CliRun none = run("extract " + four.string() + " --iso 50");
    EXPECT_EQ(none.status, 2);
    EXPECT_NE(none.err.find("a 4d file of 3 volumes: choose one with --frame N (0 to 2)"), std::string::npos)
        << none.err;
}

TEST(Cli, LargestComponentKeepsOnePiece) {
    const fs::path mesh = scratch("largest.ply"), stats = scratch("largest.json");
    const CliRun all = run("extract --field blobs:96 -o " + mesh.string() + " --quiet");
    ASSERT_EQ(all.status, 0) << all.err;
    const double pieces = json_number(run("quality " + mesh.string() + " --json").out, "components");
    ASSERT_GT(pieces, 1) << "the field must have pieces to drop";
    const CliRun r = run("extract --field blobs:96 --largest-component -o " + mesh.string() + " --stats " +
                         stats.string());
    ASSERT_EQ(r.status, 0) << r.err;
    EXPECT_NE(r.out.find("pieces: 1 of " + std::to_string(int(pieces)) + " kept (the largest)"),
              std::string::npos)
        << r.out;
    const std::string json = read_text(stats);
    EXPECT_NE(json.find("\"components\": {\"largest_only\": true"), std::string::npos) << json;
    EXPECT_EQ(json_number(json, "kept"), 1);
    EXPECT_NE(json.find("\"components\": "), std::string::npos);
    const CliRun q = run("quality " + mesh.string() + " --json");
    ASSERT_EQ(q.status, 0) << q.err;
    EXPECT_EQ(json_number(q.out, "components"), 1);
    EXPECT_EQ(json_number(q.out, "triangles"), json_number(json, "largest_triangles"));
    EXPECT_LE(json_number(q.out, "b_max"), 1.5);
    // --min-component above every piece's size leaves an empty mesh; a size of 0 or not a number is
    // refused before any work.
    const CliRun none = run("extract --field blobs:96 --min-component 100000000 -o " + mesh.string() +
                            " --stats " + stats.string() + " --quiet");
    ASSERT_EQ(none.status, 0) << none.err;
    EXPECT_EQ(json_number(read_text(stats), "triangles_removed"),
              json_number(json, "triangles_removed") + json_number(json, "largest_triangles"));
    for (const char* bad : {"0", "x", "-3"})
        expect_refused(std::string("--field blobs:16 --min-component ") + bad, "--min-component");
}

TEST(Cli, PlainMarchingCubesOnRandomFieldsHasTheSameEulerCharacteristicInBothCodePaths) {
    for (const char* topology : {"classic", "mc33"}) {
        for (const char* field : {"blobs:40", "gyroid:30", "marschner-lobb:33", "tangle:41"}) {
            const fs::path mesh = scratch(std::string("plain_") + topology + ".off");
            const fs::path stats = scratch(std::string("plain_") + topology + ".json");
            const CliRun r =
                run(std::string("extract --field ") + field + " --no-warp --topology " + topology + " -o " +
                    mesh.string() + " --stats " + stats.string() + " --quiet");
            ASSERT_EQ(r.status, 0) << r.err;
            const std::string json = read_text(stats);
            EXPECT_NE(json.find("\"warped\": false"), std::string::npos);
            const CliRun q = run("quality " + mesh.string() + " --json");
            ASSERT_EQ(q.status, 0) << q.err;
            EXPECT_EQ(json_number(q.out, "euler_characteristic"), json_number(json, "euler_characteristic"))
                << field;
            EXPECT_EQ(json_number(q.out, "non_manifold_edges"), 0) << field;
            EXPECT_EQ(json_number(q.out, "inconsistently_oriented_edges"), 0) << field;
        }
    }
}

TEST(Cli, BadInputGivesOneLineExitTwoAndNoOutputFile) {
    const fs::path garbage = scratch("garbage.nrrd");
    std::ofstream(garbage) << "this is not a nrrd file\n";
    const fs::path out = scratch("never.ply");
    fs::remove(out);
    const std::string cases[] = {
        "extract " + garbage.string() + " -o " + out.string(),
        "extract /nonexistent/volume.nrrd -o " + out.string(),
        "extract " + fs::temp_directory_path().string() + " -o " + out.string(),
        "extract --field nosuchfield -o " + out.string(),
        "extract --field sphere:1 -o " + out.string(),
        "extract --field sphere:16 --topology nonsense -o " + out.string(),
        "extract --field sphere:16 --iso abc -o " + out.string(),
        "extract --field sphere:16 --threads 0 -o " + out.string(),
        "extract --field sphere:16 --frobnicate -o " + out.string(),
        "extract --field sphere:16 -o " + scratch("mesh.xyz").string(),
        "extract " + garbage.string() + " --dims 4,4 --type u8 -o " + out.string(),
        "extract " + garbage.string() + " --dims 100,100,100 --type u8 -o " + out.string(),
        "quality /nonexistent/mesh.ply",
        "frobnicate",
    };
    for (const std::string& args : cases) {
        const CliRun r = run(args);
        EXPECT_EQ(r.status, 2) << args << "\n" << r.err;
        EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << args << "\n" << r.err;
        EXPECT_EQ(r.err.rfind("warpcubes: error: ", 0), 0u) << r.err;
        EXPECT_FALSE(fs::exists(out)) << args;
    }
}

TEST(Cli, AnUnknownOutputFormatIsRefusedBeforeTheWork) {
    // Without --quiet, the work would print the field's summary lines first.
    const CliRun r = run("extract --field gyroid:200 -o " + scratch("mesh.xyz").string());
    EXPECT_EQ(r.status, 2) << r.err;
    EXPECT_EQ(r.out, "") << r.out;
    EXPECT_NE(r.err.find("mesh.xyz: unknown mesh format"), std::string::npos) << r.err;
    EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
}

TEST(Cli, UnwritableOutputExitsOneAndLeavesNothing) {
    const CliRun r = run("extract --field sphere:16 -o /nonexistent_dir/mesh.ply");
    EXPECT_EQ(r.status, 1) << r.err;
    EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
}

TEST(Cli, ReadsRawWithSpacingAndOrigin) {
    // A 6x5x4 u8 ramp along x: iso 2.5 crosses between x = 2 and 3.
    const fs::path raw = scratch("ramp.raw");
    {
        std::ofstream f(raw, std::ios::binary);
        for (int k = 0; k < 4; ++k)
            for (int j = 0; j < 5; ++j)
                for (int i = 0; i < 6; ++i) f.put(static_cast<char>(i));
    }
    const fs::path mesh = scratch("ramp.obj");
    const CliRun r =
        run("extract " + raw.string() + " --dims 6,5,4 --type u8 --spacing 2,1,1 --origin 10,0,0 --iso 2.5" +
            " --no-warp -o " + mesh.string() + " --quiet");
    ASSERT_EQ(r.status, 0) << r.err;
    std::ifstream in(mesh);
    std::string line;
    int vertices = 0;
    while (std::getline(in, line)) {
        if (line.rfind("v ", 0) != 0) continue;
        ++vertices;
        EXPECT_DOUBLE_EQ(std::stod(line.substr(2)), 10.0 + 2.0 * 2.5) << line;
    }
    EXPECT_EQ(vertices, 5 * 4);
}

TEST(Cli, QualityOfAnEmptyMeshSaysSo) {
    const fs::path mesh = scratch("empty.ply");
    std::ofstream(mesh)
        << "ply\nformat ascii 1.0\nelement vertex 0\nproperty float x\nproperty float y\n"
           "property float z\nelement face 0\nproperty list uchar int vertex_indices\nend_header\n";
    const CliRun q = run("quality " + mesh.string());
    EXPECT_EQ(q.status, 0) << q.err;
    EXPECT_NE(q.out.find("triangles 0"), std::string::npos) << q.out;
    EXPECT_NE(q.out.find("empty mesh: no triangles to measure"), std::string::npos) << q.out;
    EXPECT_EQ(q.out.find("closed yes"), std::string::npos) << q.out;
    EXPECT_EQ(q.out.find("triangle -1"), std::string::npos) << q.out;
}

// The known limit of warped mc33 meshes (docs/warping.md): on this white-noise volume a tunnel
// thinner than epsilon keeps B far over 1.5. The summary says so, with the measured value and a
// hint, and classic meets the bound on the same samples.
TEST(Cli, WarpedMc33OverTheBoundSaysSoAndClassicMeetsIt) {
    const std::array<std::size_t, 3> dims{14, 13, 10};
    auto write_noise = [&](std::uint64_t seed) {
        const warpcubes::Volume noise = warpcubes::testing::white_noise(seed, dims);
        const fs::path raw = scratch("noise" + std::to_string(seed) + ".raw");
        std::ofstream f(raw, std::ios::binary);
        f.write(static_cast<const char*>(noise.data()), static_cast<std::streamsize>(noise.byte_size()));
        return raw.string() + " --dims 14,13,10 --type f32 --iso 0 -o " + scratch("n.ply").string();
    };
    // Seed 591: mc33 misses the bound even after the check (it finds no crossing to guard around).
    const std::string input = write_noise(591);
    const CliRun mc33 = run("extract " + input + " --topology mc33");
    ASSERT_EQ(mc33.status, 0) << mc33.err;
    EXPECT_NE(mc33.out.find("bound B <= 1.5: NOT met"), std::string::npos) << mc33.out;
    EXPECT_NE(mc33.out.find("--topology classic met the bound"), std::string::npos) << mc33.out;
    EXPECT_NE(mc33.out.find("the first warp left triangles over the bound: checked"), std::string::npos)
        << mc33.out;
    const CliRun classic = run("extract " + input);
    ASSERT_EQ(classic.status, 0) << classic.err;
    EXPECT_NE(classic.out.find("bound B <= 1.5: met"), std::string::npos) << classic.out;
    EXPECT_EQ(classic.out.find("--topology classic met the bound"), std::string::npos) << classic.out;
    EXPECT_EQ(classic.out.find("left triangles over the bound"), std::string::npos) << classic.out;
    // Seed 1427: the first mc33 warp misses the bound, and the guarded warp after the check meets it
    // (unless --no-rewarp; and without --no-close-sheet-check the check where sheets come close
    // finds crossings there and warps again guarded anyway).
    const CliRun once =
        run("extract " + write_noise(1427) + " --topology mc33 --no-rewarp --no-close-sheet-check");
    ASSERT_EQ(once.status, 0) << once.err;
    EXPECT_NE(once.out.find("bound B <= 1.5: NOT met"), std::string::npos) << once.out;
    EXPECT_EQ(once.out.find("left triangles over the bound"), std::string::npos) << once.out;
    const fs::path report = scratch("rerun.html"), stats = scratch("rerun.json");
    const CliRun rerun = run("extract " + write_noise(1427) + " --topology mc33 --report " + report.string() +
                             " --stats " + stats.string());
    ASSERT_EQ(rerun.status, 0) << rerun.err;
    EXPECT_NE(read_text(report).find("the first warp left triangles over the bound"), std::string::npos);
    EXPECT_NE(read_text(stats).find("\"checked_for_bound\": true"), std::string::npos);
    EXPECT_NE(rerun.out.find("the first warp left triangles over the bound: checked"), std::string::npos)
        << rerun.out;
    EXPECT_NE(rerun.out.find("bound B <= 1.5: met"), std::string::npos) << rerun.out;
}

// `quality --intersections` counts triangles that meet in any mesh file; `extract
// --check-intersections` reports the warped mesh's count (and JSON carries it).
TEST(Cli, IntersectionsAreCountedOnRequest) {
    const fs::path crossing = scratch("crossing.obj");
    {
        std::ofstream f(crossing);
        f << "v 0 0 0\nv 2 0 0\nv 1 2 0\nv 1 1 -1\nv 1 1 1\nv 1 3 0\nf 1 2 3\nf 4 5 6\n";
    }
    const CliRun q = run("quality " + crossing.string() + " --intersections");
    ASSERT_EQ(q.status, 0) << q.err;
    EXPECT_NE(q.out.find("self-intersections: 1 pairs of triangles meet (triangles 0 and 1)"),
              std::string::npos)
        << q.out;
    const CliRun j = run("quality " + crossing.string() + " --intersections --json");
    ASSERT_EQ(j.status, 0) << j.err;
    EXPECT_NE(j.out.find("\"self_intersecting_pairs\": 1"), std::string::npos) << j.out;
    const CliRun plain = run("quality " + crossing.string());
    EXPECT_EQ(plain.out.find("self-intersections"), std::string::npos) << plain.out;

    const fs::path mesh = scratch("tangle.ply"), stats = scratch("tangle.json");
    const CliRun r = run("extract --field tangle:48 --check-intersections -o " + mesh.string() + " --stats " +
                         stats.string());
    ASSERT_EQ(r.status, 0) << r.err;
    EXPECT_NE(r.out.find("self-intersections: 0 pairs of triangles meet"), std::string::npos) << r.out;
    EXPECT_NE(read_text(stats).find("\"crossing_pairs\": 0"), std::string::npos);
    const CliRun again = run("quality " + mesh.string() + " --intersections");
    EXPECT_NE(again.out.find("self-intersections: 0 pairs"), std::string::npos) << again.out;
}
