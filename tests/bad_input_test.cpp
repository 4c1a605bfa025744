// The bad-input corpus: every case in tests/bad_input/*/cases.tsv is run through the CLI, which must
// exit with the expected status within a time limit, print exactly one line on stderr that contains
// the expected fragment (and names the file), and leave nothing in the output folder.
#include <gtest/gtest.h>

#include <grp.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <functional>
#include <string>
#include <vector>

#include "cli_process.hpp"
#include "test_files.hpp"

namespace fs = std::filesystem;
using warpcubes::testing::TempDir;

namespace {

struct Case {
    std::string folder; // format folder name, e.g. "nrrd"
    std::string file;   // as written in cases.tsv
    std::vector<std::string> args;
    int status = 0;
    std::string fragment;
    bool quality = false; // run `warpcubes quality FILE` instead of extract
    bool names_file = true;
    int line = 0;
};

fs::path corpus_root() {
    return fs::path(WARPCUBES_TEST_DATA).parent_path() / "bad_input";
}

std::vector<std::string> split(const std::string& text, char sep) {
    std::vector<std::string> parts;
    std::string part;
    for (char c : text) {
        if (c == sep) {
            parts.push_back(part);
            part.clear();
        } else {
            part += c;
        }
    }
    parts.push_back(part);
    return parts;
}

std::vector<std::string> words(const std::string& text) {
    std::vector<std::string> out;
    for (const std::string& w : split(text, ' '))
        if (!w.empty()) out.push_back(w);
    return out;
}

std::vector<Case> load_corpus() {
    std::vector<Case> cases;
    std::vector<fs::path> folders;
    for (const auto& entry : fs::directory_iterator(corpus_root()))
        if (entry.is_directory() && fs::exists(entry.path() / "cases.tsv")) folders.push_back(entry.path());
    std::sort(folders.begin(), folders.end());
    for (const fs::path& folder : folders) {
        std::ifstream in(folder / "cases.tsv");
        bool quality = false, names_file = true;
        std::string line;
        int number = 0;
        while (std::getline(in, line)) {
            ++number;
            if (!line.empty() && line.back() == '\r') line.pop_back();
            if (line.empty()) continue;
            if (line.rfind("#!", 0) == 0) {
                const auto w = words(line.substr(2));
                if (w.size() == 2 && w[0] == "command") quality = w[1] == "quality";
                if (w.size() == 2 && w[0] == "names-file") names_file = w[1] != "no";
                continue;
            }
            if (line[0] == '#') continue;
            const auto fields = split(line, '\t');
            EXPECT_EQ(fields.size(), 4u) << folder / "cases.tsv"
                                         << ":" << number << ": " << line;
            if (fields.size() != 4) continue;
            Case c;
            c.folder = folder.filename().string();
            c.file = fields[0];
            if (fields[1] != "-") c.args = words(fields[1]);
            c.status = std::stoi(fields[2]);
            c.fragment = fields[3];
            c.quality = quality;
            c.names_file = names_file;
            c.line = number;
            cases.push_back(std::move(c));
        }
    }
    return cases;
}

std::vector<std::string> folder_entries(const fs::path& dir) {
    std::vector<std::string> names;
    for (const auto& entry : fs::directory_iterator(dir)) names.push_back(entry.path().filename().string());
    return names;
}

/// Runs one case.
void run_case(const Case& c) {
    TempDir inputs, outputs, scratch;
    const fs::path folder = corpus_root() / c.folder;
    std::string path;
    std::function<void()> in_child;
    if (c.file.rfind("mkfifo:", 0) == 0) {
        path = inputs.file(c.file.substr(7));
        EXPECT_EQ(::mkfifo(path.c_str(), 0600), 0) << path;
    } else if (c.file.rfind("unreadable:", 0) == 0) {
        // Root reads files whatever their mode: the CLI then runs as the unprivileged user nobody.
        if (::geteuid() == 0) {
            in_child = [] {
                if (::setgroups(0, nullptr) != 0 || ::setgid(65534) != 0 || ::setuid(65534) != 0)
                    ::_exit(125);
            };
        }
        path = inputs.file(c.file.substr(11));
        fs::copy_file(folder / c.file.substr(11), path);
        fs::permissions(path, fs::perms::none);
    } else if (!c.file.empty() && c.file[0] == '/') {
        path = c.file;
    } else {
        path = (folder / c.file).string();
    }
    const std::vector<std::string> before = folder_entries(folder);

    std::vector<std::string> args;
    const std::string out = outputs.file("OUT.ply");
    if (c.quality) {
        args = {"quality", path};
        args.insert(args.end(), c.args.begin(), c.args.end());
    } else {
        args = {"extract", path};
        args.insert(args.end(), c.args.begin(), c.args.end());
        args.insert(args.end(), {"-o", out, "--quiet"});
    }
    const auto r =
        warpcubes::testing::run_process(WARPCUBES_CLI, args, scratch.path().string(), 30.0, in_child);
    EXPECT_FALSE(r.timed_out) << "no exit within 30 s";
    EXPECT_EQ(r.signal, 0) << "killed by signal " << r.signal;
    EXPECT_EQ(r.status, c.status) << "stderr: " << r.err;
    const auto newline = r.err.find('\n');
    EXPECT_TRUE(newline != std::string::npos && newline + 1 == r.err.size())
        << "stderr must be exactly one line: " << r.err;
    EXPECT_NE(r.err.find(c.fragment), std::string::npos) << "stderr: " << r.err;
    if (c.names_file) {
        EXPECT_NE(r.err.find(path), std::string::npos) << "stderr does not name the file: " << r.err;
    }
    EXPECT_TRUE(folder_entries(outputs.path()).empty()) << "output folder is not empty";
    EXPECT_EQ(folder_entries(folder), before) << "the corpus folder changed";
}

} // namespace

TEST(BadInputCorpus, HasEnoughCasesAndEveryFolderHasCases) {
    const auto cases = load_corpus();
    EXPECT_GE(cases.size(), 40u);
    for (const auto& entry : fs::directory_iterator(corpus_root())) {
        if (!entry.is_directory()) continue;
        const bool listed = std::any_of(cases.begin(), cases.end(), [&](const Case& c) {
            return c.folder == entry.path().filename().string();
        });
        EXPECT_TRUE(listed) << entry.path() << " has no cases.tsv or no cases";
    }
}

TEST(BadInputCorpus, EveryCaseFailsCleanly) {
    for (const Case& c : load_corpus()) {
        SCOPED_TRACE(c.folder + "/cases.tsv:" + std::to_string(c.line) + ": " + c.file);
        run_case(c);
    }
}
