// Run reports: the --stats JSON and the self-contained HTML quality report of one extraction.
#pragma once

#include <array>
#include <cstddef>
#include <optional>
#include <string>
#include <vector>

#include "warpcubes/pipeline.hpp"
#include "warpcubes/volume.hpp"

namespace warpcubes {

/// What a report says about the run besides the pipeline's own result.
struct RunInfo {
    /// The input as the user named it: a file path, or "field:NAME[:RES]".
    std::string input;
    /// Volume::description.
    std::string description;
    std::array<std::size_t, 3> dims{0, 0, 0};
    /// Sample type name (scalar_name()).
    std::string sample_type;
    std::array<double, 3> spacing{1.0, 1.0, 1.0};
    std::array<double, 3> origin{0.0, 0.0, 0.0};
    /// Volume::axes: the world directions of the grid axes.
    AxisDirections axes = identity_axes;
    /// The anatomical frame of the world coordinates (Volume::space), and the file's own when the
    /// run converted them (--space); file_space equals space otherwise.
    AnatomicalSpace space = AnatomicalSpace::none;
    AnatomicalSpace file_space = AnatomicalSpace::none;
    /// The mesh file written ("" when none) and whether normals were requested.
    std::string output;
    bool normals = false;
    /// The labels whose region was meshed (--label; the iso then applies to their mask), or none.
    std::vector<double> labels;
    /// The sigma of the Gaussian blur of the field meshed (--smooth; smooth_volume), 0 for none: in
    /// samples, or with smooth_world in world units (--smooth SIGMAmm), smooth_samples then holding
    /// it per axis in samples.
    double smooth = 0.0;
    bool smooth_world = false;
    std::array<double, 3> smooth_samples{0.0, 0.0, 0.0};
    /// Every step-th sample meshed (--step; subsample_volume), 1 for all.
    std::size_t step = 1;
    /// The volume of a file holding several that was meshed (--frame; VolumeReadOptions::frame).
    std::optional<std::size_t> frame;
    /// Seconds spent reading the input, writing the mesh, and in all.
    double read_s = 0.0, write_s = 0.0, total_s = 0.0;
};

/// A JSON string literal of `s`: quoted, with quotes, backslashes and control characters escaped.
std::string json_string(const std::string& s);

/// Fills the volume fields of a RunInfo (description, dims, type, spacing, origin, axes, space, and
/// file_space the same).
RunInfo run_info(const std::string& input, const Volume& volume);

/// The --stats JSON: input, dims, spacing, origin, axes, space (the anatomical frame, null for none;
/// file_space too when it differs), iso, (when set) labels, smoothing, step, frame,
/// topology, sizes, timings_s per stage, the warp statistics and quality before warping (when warped), world
/// quality (when anisotropic), quality.
std::string run_stats_json(const RunInfo& info, const PipelineOptions& options, const PipelineResult& result);

/// The report as one self-contained HTML page (inline CSS and SVG, nothing fetched). Every number taken
/// from the stats carries data-key="PATH" (the JSON path, array items as .INDEX) and data-value (the
/// JSON's text for it). Over-bound triangles come from result.over_bound (see
/// PipelineOptions::list_over_bound).
std::string run_report_html(const RunInfo& info, const PipelineOptions& options,
                            const PipelineResult& result);

/// Writes run_report_html() to `path` atomically (temporary file, then rename). Failures throw
/// RuntimeError("PATH: cannot write: REASON") and leave no file behind.
void write_run_report(const std::string& path, const RunInfo& info, const PipelineOptions& options,
                      const PipelineResult& result);

/// Rows of the over-bound table in the report (the rest are counted, not listed).
inline constexpr std::size_t report_over_bound_rows = 100;

} // namespace warpcubes
