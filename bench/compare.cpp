// Speed and memory of warpcubes against VTK (vtkFlyingEdges3D, vtkMarchingCubes) and scikit-image
// (measure.marching_cubes) on the same volumes, side by side in one Markdown table.
//
//   warpcubes_compare [--work DIR] [--repeats N] [--peers PATH/peers.py] [--python PY]
//                     [--only VOLUME,...] [--tools TOOL,...]
// VOLUME: gyroid512 blobs512 gyroid1024u8 ch2; TOOL: flying-edges marching-cubes skimage warpcubes
// warpcubes-nowarp warpcubes-in-memory warpcubes-nowarp-in-memory.
//
// The volumes are generated (or read, for the real scan) once and saved as Fortran-ordered .npy
// files in DIR. Every (tool, volume, threads) case then runs in its own child process, which loads
// the volume, runs the filter N times and reports the best time; the parent takes the child's peak
// RSS from wait4(), so cases do not pollute each other. Timed: the filter alone (no file I/O):
// warpcubes mesh_isosurface without quality measurement (Marching Cubes, warping, world
// coordinates), VTK filter->Update(), scikit-image marching_cubes() (which also computes normals and
// converts the volume to float32 when it is not). warpcubes maps the .npy file, as its command line
// does, and Marching Cubes gives the pages it has read back as it goes (so the file's pages are read
// again in every timed run: about 0.2 s for 512 MiB); the "-in-memory" tools copy the volume into
// memory first (not timed), as numpy's read does for the peers.
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>
#include <zlib.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <functional>
#include <map>
#include <sstream>
#include <string>
#include <vector>

#include "warpcubes/fields.hpp"
#include "warpcubes/pipeline.hpp"
#include "warpcubes/read_volume.hpp"

using namespace warpcubes;
namespace fs = std::filesystem;

namespace {

struct VolumeCase {
    std::string name;        // short name, also the .npy file name
    std::string description; // for the table
    double iso;
    std::array<std::size_t, 3> dims;
    ScalarType type;
};

constexpr double pi = 3.14159265358979323846;

/// Writes `v` as a Fortran-ordered .npy (x-fastest, as a Volume stores it).
void write_npy(const std::string& path, const Volume& v) {
    const char* descr = v.type() == ScalarType::u8 ? "|u1" : v.type() == ScalarType::f32 ? "<f4" : nullptr;
    if (descr == nullptr) throw std::runtime_error("write_npy: only u8 and f32");
    std::string dict = std::string("{'descr': '") + descr + "', 'fortran_order': True, 'shape': (" +
                       std::to_string(v.dims()[0]) + ", " + std::to_string(v.dims()[1]) + ", " +
                       std::to_string(v.dims()[2]) + "), }";
    while ((10 + dict.size() + 1) % 64 != 0) dict += ' ';
    dict += '\n';
    std::string head = "\x93NUMPY";
    head += '\x01';
    head += '\x00';
    head += static_cast<char>(dict.size() & 0xff);
    head += static_cast<char>(dict.size() >> 8);
    const std::string tmp = path + ".tmp";
    std::ofstream out(tmp, std::ios::binary);
    out.write(head.data(), static_cast<std::streamsize>(head.size()));
    out.write(dict.data(), static_cast<std::streamsize>(dict.size()));
    out.write(static_cast<const char*>(v.data()), static_cast<std::streamsize>(v.byte_size()));
    out.close();
    if (!out) throw std::runtime_error("cannot write " + tmp);
    fs::rename(tmp, path);
}

/// The real scan: the MNI "ch2" template from Debian's mricron-data (NIfTI-1, 352-byte header, u8).
bool read_ch2(const std::string& path, Volume& volume) {
    gzFile gz = gzopen(path.c_str(), "rb");
    if (gz == nullptr) return false;
    const std::array<std::size_t, 3> dims{181, 217, 181};
    std::vector<unsigned char> bytes(352 + dims[0] * dims[1] * dims[2]);
    const int got = gzread(gz, bytes.data(), static_cast<unsigned>(bytes.size()));
    gzclose(gz);
    if (got != static_cast<int>(bytes.size())) return false;
    volume = Volume(ScalarType::u8, dims);
    std::memcpy(volume.mutable_data(), bytes.data() + 352, volume.byte_size());
    return true;
}

/// Generates (or finds in `work`) the benchmark volumes.
std::vector<VolumeCase> prepare_volumes(const std::string& work, const std::vector<std::string>& only) {
    std::vector<VolumeCase> cases;
    auto wanted = [&](const std::string& name) {
        return only.empty() || std::find(only.begin(), only.end(), name) != only.end();
    };
    auto add = [&](VolumeCase c, const std::function<Volume()>& make) {
        if (!wanted(c.name)) return;
        const std::string path = work + "/" + c.name + ".npy";
        if (!fs::exists(path)) {
            std::fprintf(stderr, "generating %s\n", path.c_str());
            write_npy(path, make());
        }
        cases.push_back(std::move(c));
    };
    // Dense: a gyroid of 8 periods across the box (64 voxels per period).
    add({"gyroid512", "gyroid 512³ f32, 8 periods (dense)", 0.0, {512, 512, 512}, ScalarType::f32}, [] {
        const double h = 16 * pi / 511;
        return sample_function({512, 512, 512}, {0, 0, 0}, {h, h, h}, [](double x, double y, double z) {
            return std::sin(x) * std::cos(y) + std::sin(y) * std::cos(z) + std::sin(z) * std::cos(x);
        });
    });
    // Sparse: 32 random Gaussians.
    add({"blobs512", "32 Gaussians 512³ f32 (sparse)", 0.0, {512, 512, 512}, ScalarType::f32}, [] {
        const double h = 1.0 / 511;
        return sample_function({512, 512, 512}, {0, 0, 0}, {h, h, h}, random_blobs(7, 32));
    });
    // Large integer volume: a gyroid of 4 periods quantized to u8.
    add({"gyroid1024u8", "gyroid 1024³ u8, 4 periods", 127.5, {1024, 1024, 1024}, ScalarType::u8}, [] {
        const double h = 8 * pi / 1023;
        return sample_function(
            {1024, 1024, 1024}, {0, 0, 0}, {h, h, h},
            [](double x, double y, double z) {
                const double g =
                    std::sin(x) * std::cos(y) + std::sin(y) * std::cos(z) + std::sin(z) * std::cos(x);
                return 127.5 + 127.5 * g / 1.5;
            },
            ScalarType::u8);
    });
    const std::string ch2 = "/usr/share/mricron/templates/ch2.nii.gz";
    Volume scan;
    if (wanted("ch2") && (fs::exists(work + "/ch2.npy") || read_ch2(ch2, scan))) {
        add({"ch2", "MRI ch2 181×217×181 u8 (mricron-data)", 128.0, {181, 217, 181}, ScalarType::u8},
            [&] { return scan; });
    } else if (wanted("ch2")) {
        std::fprintf(stderr, "%s not found (Debian package mricron-data): real scan skipped\n", ch2.c_str());
    }
    return cases;
}

// ---------------------------------------------------------------------------------------------
// Child: one warpcubes case.

std::string format(const char* fmt, double v) {
    char text[64];
    std::snprintf(text, sizeof text, fmt, v);
    return text;
}

/// VmHWM (peak resident set) of this process so far, MiB.
double peak_rss_mib() {
    std::ifstream status("/proc/self/status");
    std::string line;
    while (std::getline(status, line)) {
        if (line.rfind("VmHWM:", 0) == 0) return std::atof(line.c_str() + 6) / 1024.0;
    }
    return 0;
}

/// A copy of `mapped` in memory the volume owns, every page touched (what numpy's read gives the
/// peers), so that the timed runs read no file pages.
Volume in_memory(const Volume& mapped) {
    Volume copy(mapped.type(), mapped.dims());
    std::memcpy(copy.mutable_data(), mapped.data(), mapped.byte_size());
    copy.spacing = mapped.spacing;
    copy.origin = mapped.origin;
    return copy;
}

int run_child(const std::string& npy, double iso, bool warp, bool resident, unsigned threads, int repeats) {
    const Volume volume = resident ? in_memory(read_npy(npy)) : read_npy(npy);
    PipelineOptions options;
    options.extract.iso = iso;
    options.extract.threads = threads;
    options.warp = warp;
    options.measure = false;
    // Peak RSS at the stage boundaries of the first run: where the memory goes.
    std::string hwm = "load " + format("%.0f", peak_rss_mib());
    std::string last_stage;
    double last_fraction = -1;
    options.progress = [&](const char* stage, double fraction) {
        const bool boundary = stage != last_stage || fraction == 1 || fraction - last_fraction >= 0.25;
        if (!boundary || (!hwm.empty() && hwm.back() == '|')) return;
        last_stage = stage;
        last_fraction = fraction;
        hwm += std::string(", ") + stage + " " + format("%.2f", fraction) + ": " +
               format("%.0f", peak_rss_mib());
    };
    double best = 1e300;
    PipelineResult best_result;
    std::size_t triangles = 0, vertices = 0;
    for (int r = 0; r < repeats; ++r) {
        const double t0 = seconds_now();
        PipelineResult result = mesh_isosurface(volume, options);
        const double t = seconds_now() - t0;
        if (r == 0) hwm += ", end: " + format("%.0f", peak_rss_mib()) + "|";
        triangles = result.mesh.triangle_count();
        vertices = result.mesh.vertex_count();
        result.mesh = Mesh{}; // free it now: the next run's peak must not include it
        if (t < best) {
            best = t;
            best_result = std::move(result);
        }
    }
    const PipelineResult& r = best_result;
    std::string stages;
    for (const auto& [stage, s] : r.timings) {
        char text[64];
        std::snprintf(text, sizeof text, "%s%s %.2f", stages.empty() ? "" : ", ",
                      stage == "extract" ? "MC" : stage.c_str(), s);
        stages += text;
    }
    if (r.warped) {
        char check[32] = "";
        if (r.warp.intersections_checked || r.warp.close_sheets_checked)
            std::snprintf(check, sizeof check, ", check %.2f", r.warp.check_s);
        char text[160];
        std::snprintf(text, sizeof text, " (corners %.2f, altitudes %.2f, final %.2f, repair %.2f%s)",
                      r.warp.short_edges_s, r.warp.altitudes_s, r.warp.final_short_edges_s, r.warp.repair_s,
                      check);
        // Put the passes right after the warp time.
        const std::size_t at = stages.find("warp ");
        const std::size_t end = stages.find(',', at);
        stages.insert(end == std::string::npos ? stages.size() : end, text);
    }
    std::printf("RESULT\tbest_s=%.6f\ttriangles=%zu\tvertices=%zu\tbackend=std::thread\tstages=%s\thwm=%s\n",
                best, triangles, vertices, stages.c_str(), hwm.c_str());
    return 0;
}

// ---------------------------------------------------------------------------------------------
// Parent: runs the cases in child processes and prints the table.

struct Outcome {
    bool ok = false;
    std::map<std::string, std::string> fields;
    double rss_mib = 0;
    std::string error;
};

Outcome run_case(const std::vector<std::string>& argv) {
    Outcome o;
    int pipe_fd[2];
    if (::pipe(pipe_fd) != 0) {
        o.error = "pipe failed";
        return o;
    }
    const pid_t pid = ::fork();
    if (pid == 0) {
        ::dup2(pipe_fd[1], STDOUT_FILENO);
        ::close(pipe_fd[0]);
        ::close(pipe_fd[1]);
        std::vector<char*> args;
        for (const std::string& a : argv) args.push_back(const_cast<char*>(a.c_str()));
        args.push_back(nullptr);
        ::execv(args[0], args.data());
        std::perror(args[0]);
        std::_Exit(127);
    }
    ::close(pipe_fd[1]);
    std::string out;
    char buf[4096];
    ssize_t n;
    while ((n = ::read(pipe_fd[0], buf, sizeof buf)) > 0) out.append(buf, static_cast<std::size_t>(n));
    ::close(pipe_fd[0]);
    int status = 0;
    struct rusage usage {};
    ::wait4(pid, &status, 0, &usage);
    o.rss_mib = static_cast<double>(usage.ru_maxrss) / 1024.0; // KiB on Linux
    std::istringstream lines(out);
    std::string line;
    while (std::getline(lines, line)) {
        if (line.rfind("RESULT\t", 0) != 0) continue;
        std::istringstream fields(line.substr(7));
        std::string field;
        while (std::getline(fields, field, '\t')) {
            const std::size_t eq = field.find('=');
            if (eq != std::string::npos) o.fields[field.substr(0, eq)] = field.substr(eq + 1);
        }
        o.ok = o.fields.count("best_s") > 0;
    }
    if (!o.ok) {
        o.error = o.fields.count("error") ? o.fields["error"]
                                          : "failed (status " + std::to_string(WEXITSTATUS(status)) + ")";
        if (WIFSIGNALED(status)) o.error = "killed by signal " + std::to_string(WTERMSIG(status));
    }
    return o;
}

} // namespace

int main(int argc, char** argv) {
    std::vector<std::string> args(argv + 1, argv + argc);
    if (args.size() >= 6 && args[0] == "--child") {
        // --child warpcubes|warpcubes-nowarp|warpcubes-in-memory|warpcubes-nowarp-in-memory NPY ISO
        //         THREADS REPEATS
        const std::string& tool = args[1];
        const bool resident = tool.size() > 10 && tool.compare(tool.size() - 10, 10, "-in-memory") == 0;
        return run_child(args[2], std::atof(args[3].c_str()), tool.rfind("warpcubes-nowarp", 0) != 0,
                         resident, static_cast<unsigned>(std::atoi(args[4].c_str())),
                         std::atoi(args[5].c_str()));
    }
    std::string work = "/tmp/warpcubes_bench";
    std::string peers = fs::path(__FILE__).parent_path() / "peers.py";
    std::string python = "/usr/bin/python3";
    int repeats = 3;
    std::vector<std::string> only, only_tools;
    for (std::size_t i = 0; i < args.size(); i += 2) {
        if (args[i] == "--help" || args[i] == "-h") {
            std::printf("usage: warpcubes_compare [--work DIR] [--repeats N] [--peers PATH/peers.py] "
                        "[--python PY]\n                         [--only VOLUME,...] [--tools TOOL,...]\n"
                        "VOLUME: gyroid512 blobs512 gyroid1024u8 ch2\n"
                        "TOOL: flying-edges marching-cubes skimage warpcubes warpcubes-nowarp\n"
                        "      warpcubes-in-memory warpcubes-nowarp-in-memory\n");
            return 0;
        }
        if (i + 1 == args.size()) {
            std::fprintf(stderr, "option %s needs a value (see --help)\n", args[i].c_str());
            return 2;
        }
        if (args[i] == "--work")
            work = args[i + 1];
        else if (args[i] == "--repeats")
            repeats = std::max(1, std::atoi(args[i + 1].c_str()));
        else if (args[i] == "--peers")
            peers = args[i + 1];
        else if (args[i] == "--python")
            python = args[i + 1];
        else if (args[i] == "--only") {
            std::istringstream in(args[i + 1]);
            std::string name;
            while (std::getline(in, name, ',')) only.push_back(name);
        } else if (args[i] == "--tools") {
            std::istringstream in(args[i + 1]);
            std::string name;
            while (std::getline(in, name, ',')) only_tools.push_back(name);
        } else {
            std::fprintf(stderr, "unknown option %s\n", args[i].c_str());
            return 2;
        }
    }
    fs::create_directories(work);
    std::vector<std::string> memory_notes;
    const std::string self = fs::read_symlink("/proc/self/exe");
    const std::vector<VolumeCase> volumes = prepare_volumes(work, only);
    const bool have_python = fs::exists(python) && fs::exists(peers);

    std::printf(
        "| volume | tool | threads | Mvoxel/s | × FE3D | 2t/1t | triangles | peak RSS MiB | RSS / input | "
        "RSS / (input + 1.5 mesh) | stage times s |\n"
        "|---|---|---|---|---|---|---|---|---|---|---|\n");
    std::fflush(stdout);
    for (const VolumeCase& v : volumes) {
        const std::string npy = work + "/" + v.name + ".npy";
        const double voxels = double(v.dims[0]) * double(v.dims[1]) * double(v.dims[2]);
        const double input_mib = voxels * double(scalar_size(v.type)) / (1024.0 * 1024.0);
        const std::string iso = format("%.17g", v.iso);
        struct Tool {
            std::string name, label;
            bool ours;
            std::vector<unsigned> threads;
        };
        // FlyingEdges3D first: the warpcubes rows compare with it.
        const std::vector<Tool> tools = {
            {"flying-edges", "VTK vtkFlyingEdges3D", false, {1, 2}},
            {"marching-cubes", "VTK vtkMarchingCubes", false, {1, 2}},
            {"skimage", "scikit-image marching_cubes (1 thread only)", false, {1}},
            {"warpcubes", "warpcubes (warp)", true, {1, 2}},
            {"warpcubes-nowarp", "warpcubes --no-warp", true, {1, 2}},
            // The volume read into memory before the timed runs, as numpy reads it for the peers.
            {"warpcubes-in-memory", "warpcubes (warp), volume in memory", true, {1, 2}},
            {"warpcubes-nowarp-in-memory", "warpcubes --no-warp, volume in memory", true, {1, 2}},
        };
        std::map<std::pair<std::string, unsigned>, double> speed;
        for (const Tool& tool : tools) {
            if (!tool.ours && !have_python) continue;
            if (!only_tools.empty() &&
                std::find(only_tools.begin(), only_tools.end(), tool.name) == only_tools.end())
                continue;
            for (unsigned t : tool.threads) {
                // scikit-image is one run: it is an order of magnitude slower than the others.
                const std::string n = std::to_string(tool.name == "skimage" ? 1 : repeats);
                const std::vector<std::string> argv =
                    tool.ours
                        ? std::vector<std::string>{self, "--child", tool.name, npy, iso, std::to_string(t), n}
                        : std::vector<std::string>{python, peers, tool.name, npy, iso, std::to_string(t), n};
                Outcome o = run_case(argv);
                if (!o.ok) {
                    std::printf("| %s | %s | %u | %s | | | | %.0f | | | |\n", v.description.c_str(),
                                tool.label.c_str(), t, o.error.c_str(), o.rss_mib);
                    std::fflush(stdout);
                    continue;
                }
                const double best = std::atof(o.fields.at("best_s").c_str());
                const double mvox = voxels / best / 1e6;
                speed[{tool.name, t}] = mvox;
                const double triangles = std::atof(o.fields["triangles"].c_str());
                const double vertices = std::atof(o.fields["vertices"].c_str());
                std::string vs_fe, speedup, bound;
                if (tool.ours && speed.count({"flying-edges", t}))
                    vs_fe = format("%.2f", mvox / speed[{"flying-edges", t}]);
                if (t == 2 && speed.count({tool.name, 1}))
                    speedup = format("%.2f", mvox / speed[{tool.name, 1}]);
                if (tool.ours) {
                    const double mesh_mib = (12.0 * vertices + 12.0 * triangles) / (1024.0 * 1024.0);
                    bound = format("%.2f", o.rss_mib / (input_mib + 1.5 * mesh_mib));
                }
                std::string label = tool.label;
                if (!tool.ours && tool.name != "skimage") label += " (SMP " + o.fields["backend"] + ")";
                std::printf("| %s | %s | %u | %.1f | %s | %s | %.0f | %.0f | %.2f | %s | %s |\n",
                            v.description.c_str(), label.c_str(), t, mvox, vs_fe.c_str(), speedup.c_str(),
                            triangles, o.rss_mib, o.rss_mib / input_mib, bound.c_str(),
                            o.fields["stages"].c_str());
                std::fflush(stdout);
                if (tool.ours)
                    memory_notes.push_back(v.description + ", " + label + ", " + std::to_string(t) +
                                           " threads: " + o.fields["hwm"]);
            }
        }
        std::fflush(stdout);
    }
    std::printf("\nwarpcubes peak RSS (VmHWM, MiB) at stage boundaries of the first run:\n\n");
    for (const std::string& note : memory_notes) {
        std::string text = note;
        if (!text.empty() && text.back() == '|') text.pop_back();
        std::printf("- %s\n", text.c_str());
    }
    return 0;
}
