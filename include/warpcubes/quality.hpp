// Quality: triangle-shape statistics and topology checks of a Mesh.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <iosfwd>
#include <string>
#include <vector>

#include "warpcubes/mesh.hpp"

namespace warpcubes {

/// Shape and topology statistics of a triangle mesh, as computed by measure_quality().
///
/// Geometry (every triangle, positions as given, computed in double):
/// - edge lengths a, b, c, area A = |(p1 - p0) x (p2 - p0)| / 2, longest edge L, shortest edge l;
/// - circumradius R = abc / (4A) and B = R / l (= 1 / (2 sin theta_min); 1/sqrt(3) for an equilateral
///   triangle);
/// - angles: the smallest is the one opposite l, the largest the one opposite L, each as
///   atan2(2A, dot of the two edges leaving the corner);
/// - a triangle is "zero-area" when A <= 1e-12 * L^2 (this includes A == 0, L == 0 and every triangle
///   that repeats a vertex index). It has B = +inf, min angle 0 and max angle 180 degrees.
/// Statistics over an empty mesh (no triangles) are 0, worst_triangle is -1.
///
/// Topology ignores triangles that repeat a vertex index (they are only counted in
/// degenerate_index_triangles and, geometrically, as zero-area). Edges are unordered vertex-index
/// pairs; "uses" of an edge are the triangles having it.
struct QualityReport {
    // --- Sizes ---
    /// Vertices referenced by at least one triangle.
    std::uint64_t vertices = 0;
    /// Vertices of the mesh referenced by no triangle.
    std::uint64_t unreferenced_vertices = 0;
    std::uint64_t triangles = 0;
    /// Unique undirected edges.
    std::uint64_t edges = 0;

    // --- Angles (degrees) ---
    /// Smallest / largest triangle angle in the mesh.
    double min_angle_deg = 0.0;
    double max_angle_deg = 0.0;
    /// Mean over all triangles (zero-area ones count as 0) of the smallest angle.
    double mean_min_angle_deg = 0.0;

    // --- B = R / l ---
    /// Largest B (+inf when any triangle is zero-area).
    double B_max = 0.0;
    /// Mean over the triangles with finite B (0 if none).
    double B_mean = 0.0;
    /// Nearest-rank percentiles of B over all triangles, +inf included: the value of rank
    /// ceil(p / 100 * n) in ascending order (rank at least 1).
    double B_p50 = 0.0;
    double B_p90 = 0.0;
    double B_p99 = 0.0;
    double B_p999 = 0.0;

    // --- Counts of bad triangles ---
    /// Triangles whose smallest angle is below 10 degrees.
    std::uint64_t min_angle_below_10 = 0;
    /// Triangles whose smallest angle is below asin(1/3) = 19.4712206 degrees. Defined as B > 1.5, so it
    /// always equals B_over_1_5.
    std::uint64_t min_angle_below_19_47 = 0;
    /// Triangles whose smallest angle is below 30 degrees.
    std::uint64_t min_angle_below_30 = 0;
    /// Zero-area triangles (see above).
    std::uint64_t zero_area = 0;
    /// Triangles with B > 1.5 (strictly).
    std::uint64_t B_over_1_5 = 0;

    // --- Lengths ---
    double shortest_edge = 0.0;
    double longest_edge = 0.0;
    /// Smallest altitude onto the longest edge, 2A / L (0 when L == 0).
    double min_altitude = 0.0;

    // --- Worst triangle ---
    /// Index of the triangle with the largest B (the first one on ties), -1 for an empty mesh.
    std::int64_t worst_triangle = -1;
    /// Its centroid.
    std::array<double, 3> worst_centroid{0.0, 0.0, 0.0};

    // --- Histograms ---
    /// Smallest angle in 10 buckets of 6 degrees: bucket i holds [6i, 6i + 6); 60 goes to bucket 9.
    std::array<std::uint64_t, 10> min_angle_histogram{};
    /// B in 5 buckets: [0, 1), [1, 1.5], (1.5, 2], (2, 5], (5, +inf]. (B >= 1/sqrt(3) in exact
    /// arithmetic; rounding may give slightly less, which lands in the first bucket.)
    std::array<std::uint64_t, 5> B_histogram{};

    // --- Topology ---
    /// Edges used by exactly 1 triangle.
    std::uint64_t boundary_edges = 0;
    /// Edges used by more than 2 triangles.
    std::uint64_t non_manifold_edges = 0;
    /// Vertices whose triangles form more than one fan; two triangles around v are in the same fan
    /// when they are linked by a chain of triangles around v sharing edges incident to v.
    std::uint64_t non_manifold_vertices = 0;
    /// Edges used by exactly 2 triangles that both traverse it in the same direction.
    std::uint64_t inconsistently_oriented_edges = 0;
    /// Triangles repeating a vertex index.
    std::uint64_t degenerate_index_triangles = 0;
    /// chi = V - E + F over the triangles not repeating an index (V: vertices they reference).
    std::int64_t euler_characteristic = 0;
    /// Connected components of those triangles, connected through shared vertices.
    std::uint64_t components = 0;
    /// boundary_edges == 0 && non_manifold_edges == 0.
    bool closed = true;
    /// inconsistently_oriented_edges == 0.
    bool oriented = true;
    /// non_manifold_edges == 0 && non_manifold_vertices == 0.
    bool manifold = true;
    /// (2 * components - chi) / 2 when closed, manifold and oriented, else -1.
    std::int64_t genus = 0;
};

/// Measures `mesh` using all hardware threads. Runs in a few linear passes; scratch memory is about
/// 20 bytes per triangle plus 16 per vertex. Throws InputError when an index is out of range or an
/// array size is not a multiple of 3.
QualityReport measure_quality(const Mesh& mesh);
/// Same with `threads` worker threads (0: all hardware threads). The report is identical for every
/// thread count (work is split in fixed-size chunks whose partial results are combined in order).
QualityReport measure_quality(const Mesh& mesh, unsigned threads);

/// Shape of one triangle, computed exactly as measure_quality() does for each triangle.
struct TriangleShape {
    /// B = circumradius / shortest edge; +inf for a zero-area triangle.
    double B = 0.0;
    /// Smallest angle in degrees; 0 for a zero-area triangle.
    double min_angle_deg = 0.0;
};

/// The shape of the triangle (a, b, c), each a pointer to x, y, z. Allocates nothing.
TriangleShape triangle_shape(const float* a, const float* b, const float* c);

/// Nearest-rank percentile (percent in [0, 100]) of `values`: the value of rank ceil(percent / 100 * n)
/// (at least 1) in ascending order. 0 for an empty list.
double nearest_rank_percentile(std::vector<double> values, double percent);

/// The report as one JSON object. Keys are the field names in lower case ("b_max", "b_p999",
/// "min_angle_histogram", ...); worst_centroid and the histograms are arrays; also
/// "min_angle_histogram_bucket_deg" (6) and "b_histogram_edges" (the inner bucket edges).
/// Infinities and NaNs are written as null; other numbers with 17 significant digits.
std::string quality_to_json(const QualityReport& report);

/// A human-readable summary of about 8 lines.
void print_quality_summary(std::ostream& out, const QualityReport& report);

} // namespace warpcubes
