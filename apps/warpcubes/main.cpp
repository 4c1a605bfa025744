// warpcubes: the command-line tool, a thin layer over the library.
#include <algorithm>
#include <cctype>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <iostream>
#include <limits>
#include <optional>
#include <sstream>
#include <string>
#include <vector>

#include <unistd.h>

#include "progress_bar.hpp"
#include "warpcubes/error.hpp"
#include "warpcubes/extract.hpp"
#include "warpcubes/fields.hpp"
#include "warpcubes/label_mask.hpp"
#include "warpcubes/memory_estimate.hpp"
#include "warpcubes/pipeline.hpp"
#include "warpcubes/quality.hpp"
#include "warpcubes/read_mesh.hpp"
#include "warpcubes/read_volume.hpp"
#include "warpcubes/report.hpp"
#include "warpcubes/self_intersection.hpp"
#include "warpcubes/smooth_volume.hpp"
#include "warpcubes/subsample_volume.hpp"
#include "warpcubes/write_mesh.hpp"

using namespace warpcubes;

namespace {

const char* const usage_text =
    R"(warpcubes )" WARPCUBES_VERSION R"( - isosurface meshes with well-shaped triangles

usage:
  warpcubes extract INPUT [-o OUT] [options]       mesh a volume file (.nrrd .nhdr .nii[.gz] .hdr/.img .mhd .mha
                                                   .mgh .mgz .vtk .vti .pvti .tif[f] .npy .vdb, a DICOM
                                                   folder or .dcm file, or raw)
  warpcubes extract --field NAME[:RES] [options]   mesh a built-in field (default RES 64)
  warpcubes info INPUT [--json] [input options]    what a volume file holds and where it lies: dims,
                                                   type, spacing, origin, axes, anatomical frame,
                                                   world box, range; of a 4D file, how many volumes
  warpcubes quality MESH [--json] [--intersections]
                                                   measure a mesh file (.ply .obj .stl .off .glb .vtp);
                                                   --intersections also counts triangles that meet
  warpcubes fields                                 list the built-in fields
  warpcubes --help | --version

extract options:
  -o, --output FILE        write the mesh; format from the extension: .ply .obj .stl .off .glb .vtp
  --iso V                  iso value; inside is value >= V (default: the field's own value,
                           or the midpoint of the data range for files)
  --topology classic|mc33  classic (default): crack-free 256-case table, one vertex per crossed
                           grid edge; mc33: Chernyaev's Marching Cubes 33 (trilinear topology)
  --no-warp                plain Marching Cubes (no short-edge/short-altitude warping)
  --close-border           close the surface where it meets the volume's border: capped half
                           a sample outside the faces, every mesh is closed (meshes a padded
                           f32 copy of the volume, f64 for 32-bit integers and f64; not .vdb)
  --label L[,L...]         mesh the region of these labels in a label map (a segmentation):
                           the boundary of the samples equal to one of them, each crossing
                           half-way along its grid edge (not with --iso)
  --label each             every label but 0, each as its own job and files: -o, --stats and
                           --report need {label} in their paths (at most 1000 labels)
  --smooth SIGMA[mm]       blur the field meshed (with --label, the labels' mask) by a Gaussian
                           of SIGMA samples first (SIGMAmm: SIGMA world units, millimetres for
                           medical formats, so SIGMA / spacing samples along each axis), into an
                           f32 copy: a smooth surface from noisy samples, or from a label map
                           instead of one along the voxels' faces (parts thinner than about
                           2 SIGMA shrink or vanish; at most 64 samples per axis; not .vdb)
  --step N                 mesh every N-th sample along each axis (after --label and --smooth;
                           spacing N times larger): about N^2 fewer triangles (not .vdb)
  --largest-component      keep only the largest piece of the mesh (most triangles; pieces
                           join through shared vertices), e.g. a body without the specks of
                           noise around it
  --min-component N        drop every piece of fewer than N triangles
  --check-intersections    look for triangles that meet in the whole warped mesh (by default,
                           only where sheets come close); where there are some, warp again,
                           every change there tested in space (the check takes about as long
                           as the warp; a rerun as long as the whole job)
  --no-rewarp              where the warp leaves triangles over the bound, do not check it and
                           warp again guarded around crossings (done by default: docs/warping.md)
  --no-close-sheet-check   do not check the warped mesh for triangles that meet where two sheets
                           of the surface come close, nor warp again guarded around any found
                           (done by default; it costs little where there are few such places)
  --epsilon E              shortest edge kept by warping, grid units (default 0.4)
  --eta H                  smallest altitude kept by warping, grid units (default 0.35)
  --normals                write per-vertex normals from the field gradient
  --flip                   orient toward increasing values (default: toward decreasing values)
  --ascii                  ASCII PLY instead of binary little-endian
  --threads N              worker threads (default: all); the mesh does not depend on it
  --stats FILE.json        write vertices, triangles, timings and quality as JSON
  --report FILE.html       write a self-contained HTML quality report of the run
  --quality-attribute      .ply/.vtp: add each triangle's B (PLY face property 'quality',
                           VTP cell arrays 'B' and 'min_angle_deg'), world coordinates
  --quiet                  print nothing on success (no progress bar, and no quality
                           measurement unless --stats or --report asks for it)
  --max-memory SIZE        refuse (exit 2) a job estimated to need more memory than SIZE (512M, 8G;
                           0 = no limit; default: the memory available, MemAvailable)
NIfTI, NRRD, MetaImage or MGH input, or a DICOM time series, holding several volumes (4D: fMRI,
diffusion, time series, 4D CT, cardiac phases; vector channels; frames):
  --frame N                the volume to mesh, 0 for the first (refused without it)
DICOM input (a folder, or a .dcm file: its series, or one multi-frame image):
  --series UID             the SeriesInstanceUID to read when the folder holds several
OpenVDB input (.vdb, meshed block by block; no --normals):
  --grid NAME              the float or double grid to read (default: the first one)
medical input (NIfTI, NRRD with a 'space' field, MetaImage, DICOM):
  --space ras|lps          world coordinates in this anatomical frame (default: the file's own,
                           NIfTI RAS, DICOM and MetaImage LPS, NRRD as its 'space' says); mesh
                           files name it as 3D Slicer reads it (SPACE=RAS or SPACE=LPS)
raw input (any other extension):
  --dims X,Y,Z --type u8|i8|u16|i16|u32|i32|f32|f64 [--spacing X,Y,Z] [--origin X,Y,Z]
  [--endian little|big] [--header-bytes N]

exit status: 0 success, 2 bad input (file, header, data or option), 1 any other failure.
)";

[[noreturn]] void bad_option(const std::string& message) {
    throw InputError(message);
}

double parse_double(const std::string& option, const std::string& text) {
    double value = 0;
    const char* end = text.data() + text.size();
    const auto r = std::from_chars(text.data(), end, value);
    if (r.ec != std::errc() || r.ptr != end || !std::isfinite(value))
        bad_option(option + ": expected a finite number, got '" + text + "'");
    return value;
}

std::size_t parse_size(const std::string& option, const std::string& text) {
    std::size_t value = 0;
    const char* end = text.data() + text.size();
    const auto r = std::from_chars(text.data(), end, value);
    if (r.ec != std::errc() || r.ptr != end)
        bad_option(option + ": expected a non-negative integer, got '" + text + "'");
    return value;
}

std::vector<std::string> split_commas(const std::string& text) {
    std::vector<std::string> parts;
    std::string part;
    std::istringstream in(text);
    while (std::getline(in, part, ',')) parts.push_back(part);
    return parts;
}

std::array<double, 3> parse_triple(const std::string& option, const std::string& text) {
    const auto parts = split_commas(text);
    if (parts.size() != 3) bad_option(option + ": expected X,Y,Z, got '" + text + "'");
    return {parse_double(option, parts[0]), parse_double(option, parts[1]), parse_double(option, parts[2])};
}

/// Calls fn(arg, value) for each argument in turn; value() takes the next argument as the option's
/// value (a bad option when there is none).
template <class Fn> void for_each_argument(const std::vector<std::string>& args, Fn&& fn) {
    for (std::size_t n = 0; n < args.size(); ++n) {
        const std::string& arg = args[n];
        auto value = [&]() -> const std::string& {
            if (n + 1 >= args.size()) bad_option(arg + ": missing value");
            return args[++n];
        };
        fn(arg, value);
    }
}

/// Where a volume comes from: a file, read by its extension, or raw samples with their layout.
struct VolumeSource {
    bool raw = false;
    RawVolumeOptions raw_options;
    VolumeReadOptions read_options;
    /// --space: the anatomical frame to give world coordinates in (the file's own when unset).
    std::optional<AnatomicalSpace> space;
};

/// Parses the options that say how to read the input (raw layout, DICOM series, OpenVDB grid,
/// NIfTI frame); false for any other option. `value()` takes the option's value.
template <class Value> bool parse_source_option(const std::string& arg, Value&& value, VolumeSource& source) {
    if (arg == "--dims") {
        const auto parts = split_commas(value());
        if (parts.size() != 3) bad_option("--dims: expected X,Y,Z");
        for (int i = 0; i < 3; ++i) source.raw_options.dims[i] = parse_size("--dims", parts[i]);
        source.raw = true;
    } else if (arg == "--type") {
        const std::string& t = value();
        if (!parse_scalar_type(t, source.raw_options.type))
            bad_option("--type: unknown sample type '" + t + "'");
        source.raw = true;
    } else if (arg == "--spacing") {
        source.raw_options.spacing = parse_triple(arg, value());
    } else if (arg == "--origin") {
        source.raw_options.origin = parse_triple(arg, value());
    } else if (arg == "--endian") {
        const std::string& e = value();
        if (e != "little" && e != "big") bad_option("--endian: expected little or big");
        source.raw_options.big_endian = e == "big";
    } else if (arg == "--series") {
        source.read_options.dicom_series = value();
    } else if (arg == "--frame") {
        source.read_options.frame = parse_size(arg, value());
    } else if (arg == "--grid") {
        source.read_options.vdb_grid = value();
    } else if (arg == "--header-bytes") {
        source.raw_options.header_bytes = parse_size(arg, value());
    } else if (arg == "--space") {
        const std::string& name = value();
        AnatomicalSpace space{};
        if (!parse_space(name, space)) bad_option("--space: expected ras, lps or las, got '" + name + "'");
        source.space = space;
    } else {
        return false;
    }
    return true;
}

/// An argument that is no option: the input, once.
void take_input(const std::string& arg, std::string& input) {
    if (!arg.empty() && arg[0] == '-') bad_option("unknown option '" + arg + "' (see warpcubes --help)");
    if (!input.empty()) bad_option("unexpected argument '" + arg + "'");
    input = arg;
}

/// The refusal of --space for an input whose coordinates are in no anatomical frame.
[[noreturn]] void no_space(const std::string& what, AnatomicalSpace wanted) {
    std::string name = space_name(wanted);
    for (char& c : name) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
    bad_option(what + ": --space " + name +
               ": the input names no anatomical frame for its coordinates (NIfTI with an sform or qform, "
               "NRRD with a 'space' field, MetaImage and DICOM do)");
}

/// Reads a volume densely (an OpenVDB grid too: its bounding box), its coordinates in the frame
/// --space asks for; `file_space` (when not null) gets the file's own frame.
Volume read_source(const std::string& input, const VolumeSource& source,
                   AnatomicalSpace* file_space = nullptr) {
    Volume volume;
    if (!source.raw) {
        volume = read_volume(input, source.read_options);
    } else {
        if (source.raw_options.dims[0] == 0) bad_option("raw input needs --dims X,Y,Z and --type T");
        volume = read_raw(input, source.raw_options);
    }
    if (file_space) *file_space = volume.space;
    if (source.space) {
        if (volume.space == AnatomicalSpace::none) no_space(input, *source.space);
        change_space(volume, *source.space);
    }
    return volume;
}

struct ExtractArgs {
    std::string input, field, output, stats, report;
    bool quality_attribute = false;
    std::optional<double> iso;
    Topology topology = Topology::classic;
    bool check_intersections = false;
    bool rewarp_over_bound = true;
    bool check_close_sheets = true;
    bool close_border = false;
    ComponentFilter components;
    std::vector<double> labels; // --label: mesh the region of these labels
    bool each_label = false;    // --label each: every label but 0, each to its own files
    double smooth = 0;          // --smooth: the Gaussian blur of the field meshed, in samples
    bool smooth_world = false;  // ... or in world units (--smooth SIGMAmm)
    std::size_t step = 1;       // --step: every step-th sample along each axis
    bool warp = true, normals = false, flip = false, ascii = false, quiet = false;
    double epsilon = 0.4, eta = 0.35;
    unsigned threads = 0;
    std::optional<std::uint64_t> max_memory;
    VolumeSource source;
    /// The anatomical frame of the file's coordinates (set once it is read).
    AnatomicalSpace file_space = AnatomicalSpace::none;
};

ExtractArgs parse_extract(const std::vector<std::string>& args) {
    ExtractArgs a;
    for_each_argument(args, [&](const std::string& arg, auto&& value) {
        if (arg == "-o" || arg == "--output")
            a.output = value();
        else if (arg == "--field")
            a.field = value();
        else if (arg == "--iso")
            a.iso = parse_double(arg, value());
        else if (arg == "--topology") {
            const std::string& t = value();
            if (t == "classic")
                a.topology = Topology::classic;
            else if (t == "mc33")
                a.topology = Topology::mc33;
            else
                bad_option("--topology: expected classic or mc33, got '" + t + "'");
        } else if (arg == "--no-warp")
            a.warp = false;
        else if (arg == "--check-intersections")
            a.check_intersections = true;
        else if (arg == "--no-rewarp")
            a.rewarp_over_bound = false;
        else if (arg == "--no-close-sheet-check")
            a.check_close_sheets = false;
        else if (arg == "--close-border")
            a.close_border = true;
        else if (arg == "--label") {
            const std::string& list = value();
            if (list == "each")
                a.each_label = true;
            else
                for (const std::string& part : split_commas(list))
                    a.labels.push_back(parse_double(arg, part));
        } else if (arg == "--step") {
            a.step = parse_size(arg, value());
            if (a.step < 1 || a.step > 1024) bad_option("--step: expected 1 to 1024 samples");
        } else if (arg == "--smooth") {
            std::string text = value();
            a.smooth_world = text.size() > 2 && text.ends_with("mm");
            if (a.smooth_world) text.resize(text.size() - 2);
            a.smooth = parse_double(arg, text);
            if (a.smooth_world && !(a.smooth > 0 && std::isfinite(a.smooth)))
                bad_option("--smooth: expected a positive standard deviation in world units before 'mm'");
            if (!a.smooth_world && !(a.smooth > 0 && a.smooth <= 64))
                bad_option("--smooth: expected a standard deviation in (0, 64] samples, or one in world "
                           "units as SIGMAmm");
        } else if (arg == "--largest-component")
            a.components.largest_only = true;
        else if (arg == "--min-component") {
            a.components.min_triangles = parse_size(arg, value());
            if (a.components.min_triangles < 1)
                bad_option("--min-component: expected a count of triangles >= 1");
        } else if (arg == "--epsilon") {
            a.epsilon = parse_double(arg, value());
            if (!(a.epsilon > 0 && a.epsilon < 0.5))
                bad_option("--epsilon: expected a value in (0, 0.5) grid units");
        } else if (arg == "--eta") {
            a.eta = parse_double(arg, value());
            if (!(a.eta > 0 && a.eta < 1)) bad_option("--eta: expected a value in (0, 1) grid units");
        } else if (arg == "--normals")
            a.normals = true;
        else if (arg == "--flip")
            a.flip = true;
        else if (arg == "--ascii")
            a.ascii = true;
        else if (arg == "--quiet" || arg == "-q")
            a.quiet = true;
        else if (arg == "--threads") {
            const std::size_t t = parse_size(arg, value());
            if (t < 1 || t > 1024) bad_option("--threads: expected 1 to 1024");
            a.threads = static_cast<unsigned>(t);
        } else if (arg == "--stats")
            a.stats = value();
        else if (arg == "--report")
            a.report = value();
        else if (arg == "--quality-attribute")
            a.quality_attribute = true;
        else if (arg == "--max-memory") {
            const std::string& m = value();
            std::uint64_t bytes = 0;
            if (!parse_memory_size(m, bytes))
                bad_option("--max-memory: expected a size such as 512M or 8G (0 = no limit), got '" + m +
                           "'");
            a.max_memory = bytes;
        } else if (!parse_source_option(arg, value, a.source)) {
            take_input(arg, a.input);
        }
    });
    if (a.input.empty() == a.field.empty())
        bad_option("extract: give exactly one of INPUT or --field NAME[:RES]");
    if (a.each_label) {
        if (!a.labels.empty()) bad_option("--label: give labels or 'each', not both");
        if (!a.field.empty()) bad_option("--label each: needs a label map file, not a built-in field");
        for (const std::string* path : {&a.output, &a.stats, &a.report})
            if (!path->empty() && path->find("{label}") == std::string::npos)
                bad_option("--label each: every output path needs {label} in it, for the label's value (" +
                           *path + ")");
    }
    if ((!a.labels.empty() || a.each_label) && a.iso)
        bad_option(
            "--label: meshes the labels' region at its own iso value; give --label or --iso, not both");
    // Refused now rather than after the work.
    if (!a.output.empty() && !is_mesh_output_format(a.output))
        bad_option(a.output + ": unknown mesh format (use .ply, .obj, .stl, .off, .glb or .vtp)");
    if (a.quality_attribute && !a.output.empty()) {
        std::string ext = a.output.size() >= 4 ? a.output.substr(a.output.size() - 4) : "";
        for (char& c : ext) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
        if (ext != ".ply" && ext != ".vtp")
            bad_option("--quality-attribute: only .ply and .vtp output carry a per-triangle attribute");
    }
    return a;
}

/// Refuses (InputError) a job whose estimated peak memory exceeds --max-memory or, by default, the
/// memory that was available when the job started.
void refuse_over_limit(const ExtractArgs& a, const std::string& what, std::uint64_t needed,
                       std::uint64_t available) {
    const std::uint64_t limit = a.max_memory ? *a.max_memory : available;
    if (limit == 0 || needed <= limit) return;
    throw InputError(what + ": needs about " + format_memory_size(needed) + ", more than " +
                     (a.max_memory ? "--max-memory " + format_memory_size(limit)
                                   : "the " + format_memory_size(limit) + " available (see --max-memory)"));
}

/// Holds the job to its memory limit: at once when even every grid edge crossed would fit (no pass
/// over the samples), otherwise from the mesh size Marching Cubes counts, before it allocates.
void check_memory(const ExtractArgs& a, const std::string& what, const Volume& volume,
                  PipelineOptions& options, std::uint64_t available) {
    const std::uint64_t limit = a.max_memory ? *a.max_memory : available;
    if (limit == 0 || worst_case_memory(volume, options) <= limit) return;
    // What the job does, for its costs (not the hook itself, which is being set).
    PipelineOptions job;
    job.warp = options.warp;
    job.measure = options.measure;
    job.close_border = options.close_border;
    job.components = options.components;
    job.extract.compute_normals = options.extract.compute_normals;
    options.extract.counted = [&a, what, &volume, available, job](const MeshSize& size) {
        refuse_over_limit(a, what, estimate_memory(volume, size, job).total_bytes, available);
    };
}

/// A built-in field's own samples (f32, RES^3) checked before they are generated.
void check_field_memory(const ExtractArgs& a, std::uint64_t available) {
    const std::size_t colon = a.field.rfind(':');
    std::uint64_t res = 64;
    if (colon != std::string::npos) {
        const char* first = a.field.data() + colon + 1;
        if (std::from_chars(first, a.field.data() + a.field.size(), res).ec != std::errc() || res > 4096)
            return; // make_field reports a bad resolution
    }
    refuse_over_limit(a, "field " + a.field, estimate_volume_memory(res * res * res, sizeof(float)),
                      available);
}

/// One line on stderr when an explicit --iso lies outside the data range and the mesh is empty.
void warn_iso_outside(const Volume& volume, double iso, const std::string& what, unsigned threads) {
    const auto [lo, hi] = finite_sample_range(volume, threads);
    if (std::isfinite(lo) && iso > lo && iso <= hi) return;
    std::ostringstream text;
    text << "warpcubes: warning: " << what << ": --iso " << iso << " is outside the data range";
    if (std::isfinite(lo))
        text << " [" << lo << ", " << hi << "]";
    else
        text << " (no finite sample)";
    text << "; the mesh is empty\n";
    std::cerr << text.str();
}

/// Distinct labels meshed at most by --label each.
constexpr std::size_t max_each_labels = 1000;

/// A number as text (a label in a file name, a sigma in a message): an integer without a fraction,
/// otherwise the shortest exact form.
std::string number_text(double value) {
    value += 0.0; // -0 as 0
    char text[64];
    const auto r = std::to_chars(text, text + sizeof text, value);
    return std::string(text, r.ptr);
}

/// `path` with every {label} replaced by `name`.
std::string with_label(std::string path, const std::string& name) {
    for (std::size_t at = path.find("{label}"); at != std::string::npos;
         at = path.find("{label}", at + name.size()))
        path.replace(at, 7, name);
    return path;
}

/// The job on a volume read (or a block volume): the label mask, blur and coarser grid asked for,
/// then the pipeline, the files and the summary (`compact`: one line).
int run_job(const ExtractArgs& a, Volume volume, std::optional<BlockVolume>& blocks, double start,
            double read_s, std::uint64_t available, std::optional<ProgressBar>& bar, bool compact) {
    // A label map: its labels' region, as a u8 mask that replaces the volume; then the blur of
    // what is meshed, which replaces it in turn.
    const ScalarType input_type = volume.type();
    const std::string what = a.field.empty() ? a.input : "field " + a.field;
    double mask_s = -1, smooth_s = -1;
    if (!a.labels.empty() && !blocks) {
        const double t = seconds_now();
        refuse_over_limit(a, what, volume.byte_size() + estimate_volume_memory(volume.sample_count(), 1),
                          available);
        LabelMask mask = label_mask(volume, a.labels, a.threads);
        volume = std::move(mask.volume);
        if (mask.matched == 0) {
            std::ostringstream text;
            text << "warpcubes: warning: " << what << ": no sample has the label";
            for (std::size_t i = 0; i < a.labels.size(); ++i) text << (i ? ", " : " ") << a.labels[i];
            text << "; the mesh is empty\n";
            std::cerr << text.str();
        }
        mask_s = seconds_now() - t;
    }
    std::array<double, 3> smooth_samples{a.smooth, a.smooth, a.smooth};
    if (a.smooth > 0 && !blocks) {
        const double t = seconds_now();
        if (a.smooth_world) {
            smooth_samples = world_sigmas(volume, a.smooth);
            for (int axis = 0; axis < 3; ++axis)
                if (!(smooth_samples[axis] <= 64))
                    throw InputError(what + ": --smooth " + number_text(a.smooth) + "mm is " +
                                     number_text(smooth_samples[axis]) + " samples along axis " +
                                     std::to_string(axis) + " (spacing " +
                                     number_text(std::abs(volume.spacing[axis])) + "); at most 64");
        }
        refuse_over_limit(a, what,
                          volume.byte_size() + estimate_volume_memory(volume.sample_count(), sizeof(float)),
                          available);
        volume = smooth_volume(volume, smooth_samples, a.threads);
        smooth_s = seconds_now() - t;
    }
    double step_s = -1;
    if (a.step > 1 && !blocks) {
        const double t = seconds_now();
        volume = subsample_volume(volume, a.step, a.threads);
        step_s = seconds_now() - t;
    }
    // What the reports say about the grid.
    const std::array<std::size_t, 3> dims = blocks ? blocks->source.dims : volume.dims();
    const std::array<double, 3>& spacing = blocks ? blocks->spacing : volume.spacing;
    const std::array<double, 3>& origin = blocks ? blocks->origin : volume.origin;
    const std::string& description = blocks ? blocks->description : volume.description;

    PipelineOptions options;
    options.extract.topology = a.topology;
    options.extract.normals_toward_increasing = a.flip;
    options.extract.compute_normals = a.normals;
    options.extract.threads = a.threads;
    options.warp = a.warp;
    options.close_border = a.close_border;
    options.components = a.components;
    // The quality is only printed or written to the stats: a --quiet run without --stats skips it
    // (it costs about as much memory as the mesh itself).
    options.measure = !a.quiet || !a.stats.empty() || !a.report.empty();
    options.warp_options.epsilon = a.epsilon;
    options.warp_options.eta = a.eta;
    options.warp_options.check_intersections = a.check_intersections;
    options.warp_options.rewarp_over_bound = a.rewarp_over_bound;
    options.warp_options.check_close_sheets = a.check_close_sheets;
    if (!a.report.empty()) options.list_over_bound = report_over_bound_rows;
    if (bar) options.progress = [&bar](const char* stage, double fraction) { bar->update(stage, fraction); };
    double range_s = -1; // the scan for the default iso, when there is one
    if (!a.labels.empty()) {
        options.extract.iso = label_mask_iso;
    } else if (a.iso) {
        options.extract.iso = *a.iso;
    } else if (!a.field.empty()) {
        options.extract.iso = field_iso(a.field);
    } else if (blocks) {
        options.extract.iso = blocks->default_iso;
    } else {
        const double t = seconds_now();
        const auto [lo, hi] = finite_sample_range(volume, a.threads);
        options.extract.iso = std::isfinite(lo) ? (lo + hi) / 2 : 0.0;
        range_s = seconds_now() - t;
    }
    if (!blocks) check_memory(a, what, volume, options, available);
    PipelineResult result = blocks ? mesh_isosurface(*blocks, options) : mesh_isosurface(volume, options);
    if (range_s >= 0) result.timings.insert(result.timings.begin(), {"sample_range", range_s});
    if (step_s >= 0) result.timings.insert(result.timings.begin(), {"step", step_s});
    if (smooth_s >= 0) result.timings.insert(result.timings.begin(), {"smooth", smooth_s});
    if (mask_s >= 0) result.timings.insert(result.timings.begin(), {"label_mask", mask_s});
    if (a.iso && result.mesh.empty() && !blocks)
        warn_iso_outside(volume, options.extract.iso, what, a.threads);

    double write_s = 0;
    if (!a.output.empty()) {
        const double t = seconds_now();
        if (bar) bar->update("write", 0);
        MeshWriteOptions write_options;
        write_options.ascii = a.ascii;
        write_options.triangle_quality = a.quality_attribute;
        if (!blocks) write_options.space = volume.space;
        write_mesh(a.output, result.mesh, write_options);
        write_s = seconds_now() - t;
    }
    const double total_s = seconds_now() - start;
    bar.reset();

    const std::string input_name = a.field.empty() ? a.input : "field:" + a.field;
    RunInfo info;
    if (blocks) {
        info.input = input_name;
        info.description = description;
        info.dims = dims;
        info.sample_type = "sparse";
        info.spacing = spacing;
        info.origin = origin;
    } else {
        info = run_info(input_name, volume);
        info.sample_type = scalar_name(input_type); // the input's, not its label mask's
        info.file_space = a.file_space;
    }
    info.labels = a.labels;
    info.smooth = a.smooth;
    info.smooth_world = a.smooth_world;
    info.smooth_samples = smooth_samples;
    info.step = a.step;
    info.frame = a.source.read_options.frame;
    info.output = a.output;
    info.normals = a.normals;
    info.read_s = read_s;
    info.write_s = write_s;
    info.total_s = total_s;
    try {
        if (!a.stats.empty()) write_text_file(a.stats, run_stats_json(info, options, result));
        if (!a.report.empty()) write_run_report(a.report, info, options, result);
    } catch (...) {
        // A run that fails leaves no output behind, the mesh included.
        if (!a.output.empty()) std::remove(a.output.c_str());
        if (!a.stats.empty() && !a.report.empty()) std::remove(a.stats.c_str());
        throw;
    }
    if (compact) {
        const QualityReport& q = result.quality;
        std::cout << "label " << number_text(a.labels[0]) << ": " << q.triangles << " triangles, "
                  << q.vertices << " vertices, " << q.components << (q.components == 1 ? " piece" : " pieces")
                  << (q.closed ? ", closed" : ", open") << ", max B " << std::setprecision(9) << q.B_max
                  << std::setprecision(6) << ", min angle " << q.min_angle_deg << " deg, " << total_s << " s"
                  << (a.output.empty() ? std::string() : " -> " + a.output) << "\n";
    } else if (!a.quiet) {
        std::cout << (a.field.empty() ? a.input : "field " + a.field) << ": " << dims[0] << "x" << dims[1]
                  << "x" << dims[2] << " " << (blocks ? "sparse" : scalar_name(input_type));
        if (!a.labels.empty()) {
            std::cout << ", label";
            for (std::size_t i = 0; i < a.labels.size(); ++i) std::cout << (i ? ", " : " ") << a.labels[i];
            std::cout << " (their mask, at iso " << label_mask_iso << ")";
        } else {
            std::cout << ", iso " << options.extract.iso;
        }
        if (a.smooth > 0 && !a.smooth_world)
            std::cout << ", smoothed (Gaussian, sigma " << a.smooth << " samples)";
        if (a.smooth > 0 && a.smooth_world)
            std::cout << ", smoothed (Gaussian, sigma " << a.smooth << " world units: " << smooth_samples[0]
                      << ", " << smooth_samples[1] << ", " << smooth_samples[2] << " samples)";
        if (a.source.read_options.frame)
            std::cout << ", volume " << *a.source.read_options.frame << " of "
                      << (blocks ? std::string("the file") : std::to_string(volume.file_volumes));
        if (a.step > 1) std::cout << ", one sample in " << a.step << " along each axis";
        if (!blocks && volume.axes != identity_axes) std::cout << ", grid axes turned in world space";
        if (!blocks && volume.space != AnatomicalSpace::none) {
            std::cout << ", coordinates in " << space_name(volume.space);
            if (a.file_space != volume.space)
                std::cout << " (the file's are " << space_name(a.file_space) << ")";
        }
        std::cout << ", topology " << (a.topology == Topology::mc33 ? "mc33" : "classic")
                  << (a.close_border ? ", closed at the border" : "") << "\n";
        if (result.warped) {
            const WarpStats& w = result.warp;
            std::uint64_t clusters = 0;
            for (std::uint64_t c : w.clusters) clusters += c;
            std::cout << "plain Marching Cubes, grid units:\n";
            print_quality_summary(std::cout, result.quality_before_warp);
            std::cout << "warp (epsilon " << a.epsilon << ", eta " << a.eta << "): " << clusters
                      << " corner clusters collapsed, " << w.clusters_refused << " refused ("
                      << w.vertices_pushed << " vertices moved along their edge), " << w.bubbles_dropped
                      << " bubbles dropped; " << w.altitude_collapses << " altitudes flattened ("
                      << w.altitude_refused << " refused); " << w.final_collapses
                      << " final collapses; repair " << w.repair_flips << " flips, " << w.repair_collapses
                      << " collapses, " << w.repair_moves << " moves, " << w.repair_removals
                      << " vertices removed"
                      << (w.diagonals_parted ? ", " + std::to_string(w.diagonals_parted) +
                                                   " touching face diagonals set apart"
                                             : std::string())
                      << "\n";
            if (w.close_sheets_checked && w.close_sheet_places > 0)
                std::cout << "sheets come close at " << w.close_sheet_places
                          << " places: " << w.close_sheet_triangles << " triangles near them checked, "
                          << w.close_sheet_pairs << " pairs met"
                          << (w.close_sheet_pairs > 0 ? " (warped again, guarded around them)" : "") << "\n";
            if (w.checked_for_bound)
                std::cout << "the first warp left triangles over the bound: checked for self-intersections "
                             "(their usual cause), and warped again guarded around any found\n";
            if (w.intersections_checked)
                std::cout << "self-intersections: " << w.crossing_pairs << " pairs of triangles meet"
                          << (w.rounds > 1 ? " after " + std::to_string(w.rounds) +
                                                 " warps (guarded where the first left " + "crossings; " +
                                                 std::to_string(w.guard_refusals) + " changes refused" +
                                                 (w.untangled ? ", " + std::to_string(w.untangled) +
                                                                    " crossings set apart by a small move"
                                                              : std::string()) +
                                                 ")"
                                           : std::string())
                          << "\n";
            for (std::size_t i = 0; i < result.crossing_centres.size() && i < 3; ++i) {
                const auto& c = result.crossing_centres[i];
                std::cout << "  pair " << i << " at (" << c[0] << ", " << c[1] << ", " << c[2] << ")\n";
            }
        }
        if (a.components.active()) {
            const ComponentCounts& c = result.components;
            std::cout << "pieces: " << c.kept << " of " << c.components << " kept ("
                      << (a.components.largest_only ? "the largest" : "")
                      << (a.components.largest_only && a.components.min_triangles > 1 ? ", " : "")
                      << (a.components.min_triangles > 1
                              ? std::to_string(a.components.min_triangles) + " triangles or more"
                              : std::string())
                      << "), " << c.triangles_removed << " triangles and " << c.vertices_removed
                      << " vertices removed\n";
        }
        std::cout << (result.warped ? "warped, grid units:\n" : "quality in grid units:\n");
        print_quality_summary(std::cout, result.quality);
        std::cout << (result.quality.B_max <= 1.5 ? "bound B <= 1.5: met" : "bound B <= 1.5: NOT met")
                  << " (measured max B " << std::setprecision(9) << result.quality.B_max
                  << std::setprecision(6) << ")\n";
        if (result.warped && a.topology == Topology::mc33 && !(result.quality.B_max <= 1.5))
            std::cout
                << "  (warped mc33 meshes of noisy data can keep tunnels thinner than epsilon, which no "
                   "collapse may close; --topology classic met the bound on every input tested)\n";
        if (result.anisotropic) {
            std::cout
                << "world units (unequal spacings or skewed axes stretch the triangles; the bound is in grid "
                   "units):\n";
            print_quality_summary(std::cout, result.quality_world);
        }
        std::cout << "time: read " << read_s;
        for (const auto& [stage, s] : result.timings) std::cout << ", " << stage << " " << s;
        std::cout << ", write " << write_s << ", total " << total_s << " s\n";
        if (!a.output.empty()) std::cout << "wrote " << a.output << "\n";
    }
    return 0;
}

int run_extract(const std::vector<std::string>& args) {
    ExtractArgs a = parse_extract(args);
    const std::uint64_t available = a.max_memory ? 0 : available_memory();
    const double start = seconds_now();
    // The progress bar: only for a terminal, never with --quiet; cleared before anything else prints.
    std::optional<ProgressBar> bar;
    if (!a.quiet && ::isatty(STDERR_FILENO)) bar.emplace(start);
    Volume volume;
    std::optional<BlockVolume> blocks; // a sparse OpenVDB grid, meshed block by block
    if (!a.field.empty()) {
        check_field_memory(a, available);
        if (a.source.space) no_space("field " + a.field, *a.source.space);
        volume = make_field_from_spec(a.field, a.threads);
    } else if (!a.source.raw && is_block_volume_path(a.input)) {
        if (a.normals) bad_option(a.input + ": --normals is not supported for OpenVDB input");
        if (a.close_border) bad_option(a.input + ": --close-border is not supported for OpenVDB input");
        if (!a.labels.empty() || a.each_label)
            bad_option(a.input + ": --label is not supported for OpenVDB input");
        if (a.smooth > 0) bad_option(a.input + ": --smooth is not supported for OpenVDB input");
        if (a.step > 1) bad_option(a.input + ": --step is not supported for OpenVDB input");
        if (a.source.space) no_space(a.input, *a.source.space);
        blocks = read_openvdb(a.input, a.source.read_options.vdb_grid);
    } else {
        volume = read_source(a.input, a.source, &a.file_space);
    }
    const double read_s = seconds_now() - start;
    if (!a.each_label) return run_job(a, std::move(volume), blocks, start, read_s, available, bar, false);
    // Every label of a label map, each as its own job (the first timed from the start, with the
    // read), its files named by the {label} in their paths.
    std::vector<double> labels;
    try {
        labels = label_values(volume, max_each_labels + 1, a.threads);
    } catch (const InputError&) {
        throw InputError(a.input + ": more than " + std::to_string(max_each_labels) +
                         " distinct values: not a label map (--label each)");
    }
    labels.erase(std::remove(labels.begin(), labels.end(), 0.0), labels.end()); // the background
    if (labels.size() > max_each_labels)
        throw InputError(a.input + ": more than " + std::to_string(max_each_labels) +
                         " labels: not a label map (--label each)");
    if (labels.empty()) {
        std::cerr << "warpcubes: warning: " << a.input
                  << ": no label but the background (0); nothing written\n";
        return 0;
    }
    double job_start = start, job_read_s = read_s;
    for (double label : labels) {
        ExtractArgs b = a;
        b.each_label = false;
        b.labels = {label};
        const std::string name = number_text(label);
        for (std::string* path : {&b.output, &b.stats, &b.report}) *path = with_label(*path, name);
        if (!bar && !a.quiet && ::isatty(STDERR_FILENO)) bar.emplace(job_start); // each job clears it
        run_job(b, volume, blocks, job_start, job_read_s, available, bar, !a.quiet);
        job_start = seconds_now();
        job_read_s = 0;
    }
    return 0;
}

int run_quality(const std::vector<std::string>& args) {
    std::string path;
    bool json = false, intersections = false;
    for (const std::string& arg : args) {
        if (arg == "--json")
            json = true;
        else if (arg == "--intersections")
            intersections = true;
        else
            take_input(arg, path);
    }
    if (path.empty()) bad_option("quality: missing MESH");
    const Mesh mesh = read_mesh(path);
    const QualityReport report = measure_quality(mesh);
    SelfIntersections crossings;
    if (intersections) crossings = find_self_intersections(mesh, 0, 5);
    if (json) {
        std::string j = quality_to_json(report);
        if (intersections && !j.empty() && j[0] == '{')
            j.insert(1, "\"self_intersecting_pairs\": " + std::to_string(crossings.pairs) + ", ");
        std::cout << j << "\n";
    } else {
        std::cout << path << ":\n";
        print_quality_summary(std::cout, report);
        if (intersections) {
            std::cout << "self-intersections: " << crossings.pairs << " pairs of triangles meet";
            for (std::size_t i = 0; i < crossings.listed.size(); ++i)
                std::cout << (i ? ", " : " (triangles ") << crossings.listed[i].first << " and "
                          << crossings.listed[i].second;
            std::cout << (crossings.listed.empty()                    ? ""
                          : crossings.pairs > crossings.listed.size() ? ", ...)"
                                                                      : ")")
                      << "\n";
        }
    }
    return 0;
}

int run_fields() {
    for (const FieldInfo& f : builtin_fields())
        std::cout << f.name << "  (iso " << f.iso << ")  " << f.description << "\n";
    return 0;
}

} // namespace

/// A number for the info JSON: its shortest exact text, null when not finite.
std::string json_value(double v) {
    return std::isfinite(v) ? number_text(v) : "null";
}

std::string json_triple(const std::array<double, 3>& v) {
    std::string out = "[";
    for (int a = 0; a < 3; ++a) {
        if (a > 0) out += ", ";
        out += json_value(v[a]);
    }
    return out + "]";
}

/// warpcubes info: what a volume file holds and where it lies, without meshing it.
int run_info(const std::vector<std::string>& args) {
    std::string input;
    bool json = false;
    VolumeSource source;
    for_each_argument(args, [&](const std::string& arg, auto&& value) {
        if (arg == "--json")
            json = true;
        else if (!parse_source_option(arg, value, source))
            take_input(arg, input);
    });
    if (input.empty()) bad_option("info: missing INPUT");
    // A file of several volumes tells about its first unless --frame names another.
    if (!source.read_options.frame) source.read_options.frame = 0;
    const Volume volume = read_source(input, source);
    const std::size_t frame = *source.read_options.frame;
    const auto& d = volume.dims();
    const auto [lo, hi] = finite_sample_range(volume);
    std::size_t non_finite = 0;
    visit_samples(volume, [&](const auto* samples) {
        for (std::size_t i = 0, count = volume.sample_count(); i < count; ++i)
            non_finite += !std::isfinite(double(samples[i]));
    });
    // The world box: the extremes of the grid's eight corners.
    const GridToWorld map = volume.grid_to_world();
    std::array<double, 3> box_lo{INFINITY, INFINITY, INFINITY}, box_hi{-INFINITY, -INFINITY, -INFINITY};
    for (int c = 0; c < 8; ++c) {
        const std::array<double, 3> w = map(
            {c & 1 ? double(d[0] - 1) : 0.0, c & 2 ? double(d[1] - 1) : 0.0, c & 4 ? double(d[2] - 1) : 0.0});
        for (int a = 0; a < 3; ++a)
            box_lo[a] = std::min(box_lo[a], w[a]), box_hi[a] = std::max(box_hi[a], w[a]);
    }
    const double iso = std::isfinite(lo) ? (lo + hi) / 2 : 0.0;
    if (json) {
        std::cout << "{\"input\": " << json_string(input) << ", \"dims\": [" << d[0] << ", " << d[1] << ", "
                  << d[2] << "], \"type\": \"" << scalar_name(volume.type())
                  << "\", \"spacing\": " << json_triple(volume.spacing)
                  << ", \"origin\": " << json_triple(volume.origin) << ", \"axes\": ["
                  << json_triple(volume.axes[0]) << ", " << json_triple(volume.axes[1]) << ", "
                  << json_triple(volume.axes[2]) << "], \"space\": "
                  << (volume.space == AnatomicalSpace::none ? std::string("null")
                                                            : json_string(space_name(volume.space)))
                  << ", \"volumes\": " << volume.file_volumes << ", \"frame\": " << frame
                  << ", \"world_box\": [" << json_triple(box_lo) << ", " << json_triple(box_hi)
                  << "], \"min\": " << json_value(lo) << ", \"max\": " << json_value(hi)
                  << ", \"non_finite\": " << non_finite << ", \"default_iso\": " << json_value(iso) << "}\n";
        return 0;
    }
    const double mib = double(volume.byte_size()) / double(1 << 20);
    std::cout << input << ": " << d[0] << "x" << d[1] << "x" << d[2] << " " << scalar_name(volume.type())
              << " (" << volume.sample_count() << " samples, " << std::setprecision(3) << mib << " MiB)\n"
              << std::setprecision(9);
    auto triple = [](const std::array<double, 3>& v) {
        return number_text(v[0]) + ", " + number_text(v[1]) + ", " + number_text(v[2]);
    };
    if (volume.file_volumes > 1) {
        std::error_code ec;
        std::cout << (std::filesystem::is_directory(input, ec) ? "a series of " : "a file of ")
                  << volume.file_volumes << " volumes: this is volume " << frame
                  << " (--frame N for another)\n";
    }
    std::cout << "spacing " << triple(volume.spacing) << "; origin " << triple(volume.origin) << "\n";
    if (volume.axes == identity_axes) {
        std::cout << "axes along x, y, z (axis-aligned)\n";
    } else {
        std::cout << "axes turned in world space: i (" << triple(volume.axes[0]) << "), j ("
                  << triple(volume.axes[1]) << "), k (" << triple(volume.axes[2]) << ")\n";
    }
    if (volume.space != AnatomicalSpace::none)
        std::cout << "coordinates in " << space_name(volume.space) << " (anatomical frame)\n";
    else
        std::cout << "coordinates in no anatomical frame the file names\n";
    std::cout << "world box [" << number_text(box_lo[0]) << ", " << number_text(box_hi[0]) << "] x ["
              << number_text(box_lo[1]) << ", " << number_text(box_hi[1]) << "] x [" << number_text(box_lo[2])
              << ", " << number_text(box_hi[2]) << "]\n";
    if (std::isfinite(lo))
        std::cout << "samples from " << number_text(lo) << " to " << number_text(hi) << " (default iso "
                  << number_text(iso) << ")";
    else
        std::cout << "no finite sample";
    std::cout << "; " << non_finite << " not finite\n";
    return 0;
}

int main(int argc, char** argv) {
    std::vector<std::string> args(argv + 1, argv + argc);
    try {
        if (args.empty()) {
            std::cerr << usage_text;
            return 2;
        }
        const std::string command = args[0];
        const std::vector<std::string> rest(args.begin() + 1, args.end());
        if (command == "--help" || command == "-h" || command == "help") {
            std::cout << usage_text;
            return 0;
        }
        if (command == "--version") {
            std::cout << "warpcubes " WARPCUBES_VERSION "\n";
            return 0;
        }
        for (const std::string& arg : rest) {
            if (arg == "--help" || arg == "-h") {
                std::cout << usage_text;
                return 0;
            }
        }
        if (command == "extract") return run_extract(rest);
        if (command == "quality") return run_quality(rest);
        if (command == "fields") return run_fields();
        if (command == "info") return run_info(rest);
        bad_option("unknown command '" + command + "' (see warpcubes --help)");
    } catch (const InputError& e) {
        std::cerr << "warpcubes: error: " << e.what() << "\n";
        return 2;
    } catch (const std::bad_alloc&) {
        std::cerr << "warpcubes: error: out of memory\n";
        return 1;
    } catch (const std::exception& e) {
        std::cerr << "warpcubes: error: " << e.what() << "\n";
        return 1;
    }
}
