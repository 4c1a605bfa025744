// The Python module `warpcubes`: a thin binding over the library with scikit-image's
// marching_cubes interface.
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <cmath>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "numpy_volume.hpp"
#include "surface.hpp"
#include "warpcubes/error.hpp"
#include "warpcubes/quality.hpp"
#include "warpcubes/read_volume.hpp"
#include "warpcubes/self_intersection.hpp"

namespace py = pybind11;
using namespace warpcubes;
using namespace warpcubes::python;

namespace {

/// A numpy array of `shape` that owns `data` (moved onto the heap, freed with the array).
template <class T, class A>
py::array_t<T> to_numpy(std::vector<T, A>&& data, std::vector<py::ssize_t> shape) {
    using Owner = std::vector<T, A>;
    auto* owner = new Owner(std::move(data));
    py::capsule free_owner(owner, [](void* p) { delete static_cast<Owner*>(p); });
    return py::array_t<T>(shape, owner->data(), free_owner);
}

std::array<double, 3> parse_spacing(const py::handle& spacing) {
    std::vector<double> s;
    try {
        s = spacing.cast<std::vector<double>>();
    } catch (const py::cast_error&) {
        throw py::value_error("spacing: expected three numbers");
    }
    if (s.size() != 3)
        throw py::value_error("spacing: expected three numbers, got " + std::to_string(s.size()));
    for (double h : s)
        if (!(h > 0) || !std::isfinite(h)) throw py::value_error("spacing: expected positive finite numbers");
    return {s[0], s[1], s[2]};
}

double choose_level(const std::optional<double>& level, const std::array<double, 2>& range) {
    if (std::isnan(range[0])) throw py::value_error("volume: every sample is NaN");
    if (!level) {
        const double mid = 0.5 * (range[0] + range[1]);
        if (!std::isfinite(mid)) throw py::value_error("volume: the data range is not finite; give a level");
        return mid;
    }
    const double l = *level;
    if (std::isnan(l)) throw py::value_error("level: NaN is not a valid level");
    if (l < range[0] || l > range[1]) {
        throw py::value_error("level: " + py::repr(py::float_(l)).cast<std::string>() +
                              " is outside the data range [" +
                              py::repr(py::float_(range[0])).cast<std::string>() + ", " +
                              py::repr(py::float_(range[1])).cast<std::string>() + "]");
    }
    return l;
}

py::tuple marching_cubes_py(const py::object& volume, std::optional<double> level, const py::object& spacing,
                            bool warp, double epsilon, double eta, const std::string& gradient_direction,
                            int step_size, bool allow_degenerate, const std::string& method,
                            const py::object& mask, const std::string& topology, int threads,
                            bool check_intersections, bool check_close_sheets, bool close_border,
                            bool largest_component, long long min_component) {
    if (!mask.is_none()) throw py::value_error("mask: not supported by warpcubes (pass mask=None)");
    if (method != "lewiner" && method != "lorensen")
        throw py::value_error("method: expected 'lewiner' or 'lorensen', got '" + method + "'");
    if (gradient_direction != "descent" && gradient_direction != "ascent") {
        throw py::value_error("gradient_direction: expected 'descent' or 'ascent', got '" +
                              gradient_direction + "'");
    }
    if (topology != "classic" && topology != "mc33")
        throw py::value_error("topology: expected 'classic' or 'mc33', got '" + topology + "'");
    if (step_size < 1) throw py::value_error("step_size: must be at least 1");
    if (threads < 0 || threads > 1024) throw py::value_error("threads: expected 0 (all) to 1024");
    if (min_component < 0) throw py::value_error("min_component: expected a count of triangles >= 0");
    if (!(epsilon > 0 && epsilon < 0.5))
        throw py::value_error("epsilon: expected a value in (0, 0.5) grid units");
    if (!(eta > 0 && eta < 1)) throw py::value_error("eta: expected a value in (0, 1) grid units");

    SurfaceOptions options;
    std::array<double, 3> array_spacing = parse_spacing(spacing);
    py::object input = volume;
    if (step_size > 1) {
        // Every step_size-th sample along each axis, at its place in the full grid (a 3-d array only:
        // anything else is left for numpy_volume to reject).
        py::array full = py::module_::import("numpy").attr("asarray")(volume);
        if (full.ndim() == 3) {
            py::slice every(std::nullopt, std::nullopt, step_size);
            input = full[py::make_tuple(every, every, every)];
        }
        for (double& h : array_spacing) h *= step_size;
    }
    NumpyVolume view = numpy_volume(input);
    options.spacing = to_volume_axes(view, array_spacing);
    options.warp = warp;
    options.epsilon = epsilon;
    options.eta = eta;
    options.ascent = gradient_direction == "ascent";
    options.allow_degenerate = allow_degenerate;
    options.topology = topology == "mc33" ? Topology::mc33 : Topology::classic;
    options.threads = static_cast<unsigned>(threads);
    options.check_intersections = check_intersections;
    options.check_close_sheets = check_close_sheets;
    options.close_border = close_border;
    options.components.largest_only = largest_component;
    options.components.min_triangles = static_cast<std::uint64_t>(min_component);

    std::array<double, 2> range;
    {
        py::gil_scoped_release release;
        range = sample_range(view.volume);
    }
    options.level = choose_level(level, range);
    Surface surface;
    {
        py::gil_scoped_release release;
        surface = extract_surface(view.volume, options);
    }
    // As scikit-image: a level inside the data range that no grid edge crosses (a constant volume).
    if (surface.no_crossing) throw std::runtime_error("No surface found at the given iso value.");
    if (view.axes_reversed) {
        // Back to array axis order: a mirror, so the winding is reversed too.
        reverse_coordinates(surface.verts);
        reverse_coordinates(surface.normals);
        for (std::size_t t = 0; t < surface.faces.size(); t += 3)
            std::swap(surface.faces[t + 1], surface.faces[t + 2]);
    }
    const auto nv = static_cast<py::ssize_t>(surface.values.size());
    const auto nf = static_cast<py::ssize_t>(surface.faces.size() / 3);
    return py::make_tuple(
        to_numpy(std::move(surface.verts), {nv, 3}), to_numpy(std::move(surface.faces), {nf, 3}),
        to_numpy(std::move(surface.normals), {nv, 3}), to_numpy(std::move(surface.values), {nv}));
}

py::dict view_info(const py::object& volume) {
    NumpyVolume view = numpy_volume(volume);
    py::dict info;
    info["copied"] = view.copied;
    info["axes_reversed"] = view.axes_reversed;
    info["data_pointer"] = reinterpret_cast<std::uintptr_t>(view.volume.data());
    info["dims"] = view.volume.dims();
    info["dtype"] = scalar_name(view.volume.type());
    return info;
}

Mesh mesh_from_arrays(const py::object& verts, const py::object& faces) {
    auto v = py::array_t<float, py::array::c_style | py::array::forcecast>::ensure(verts);
    if (!v || v.ndim() != 2 || v.shape(1) != 3)
        throw py::value_error("verts: expected an (N, 3) array of numbers");
    auto f = py::array_t<std::int64_t, py::array::c_style | py::array::forcecast>::ensure(faces);
    if (!f || f.ndim() != 2 || f.shape(1) != 3)
        throw py::value_error("faces: expected an (M, 3) array of integers");
    Mesh mesh;
    mesh.positions.assign(v.data(), v.data() + v.size());
    mesh.triangles.resize(static_cast<std::size_t>(f.size()));
    const std::int64_t n = v.shape(0);
    for (py::ssize_t i = 0; i < f.size(); ++i) {
        const std::int64_t index = f.data()[i];
        if (index < 0 || index >= n) {
            throw py::value_error("faces: index " + std::to_string(index) + " is out of range for " +
                                  std::to_string(n) + " vertices");
        }
        mesh.triangles[static_cast<std::size_t>(i)] = static_cast<std::uint32_t>(index);
    }
    return mesh;
}

py::array_t<std::int64_t> self_intersections_py(const py::object& verts, const py::object& faces,
                                                int threads) {
    if (threads < 0 || threads > 1024) throw py::value_error("threads: expected 0 (all) to 1024");
    const Mesh mesh = mesh_from_arrays(verts, faces);
    SelfIntersections found;
    {
        py::gil_scoped_release release;
        found = find_self_intersections(mesh, static_cast<unsigned>(threads), std::size_t(-1));
    }
    py::array_t<std::int64_t> out({static_cast<py::ssize_t>(found.listed.size()), py::ssize_t{2}});
    auto o = out.mutable_unchecked<2>();
    for (std::size_t i = 0; i < found.listed.size(); ++i)
        o(py::ssize_t(i), 0) = found.listed[i].first, o(py::ssize_t(i), 1) = found.listed[i].second;
    return out;
}

py::dict quality_py(const py::object& verts, const py::object& faces, int threads) {
    if (threads < 0 || threads > 1024) throw py::value_error("threads: expected 0 (all) to 1024");
    const Mesh mesh = mesh_from_arrays(verts, faces);
    QualityReport q;
    {
        py::gil_scoped_release release;
        q = measure_quality(mesh, static_cast<unsigned>(threads));
    }
    py::dict d;
    d["vertices"] = q.vertices;
    d["unreferenced_vertices"] = q.unreferenced_vertices;
    d["triangles"] = q.triangles;
    d["edges"] = q.edges;
    d["min_angle_deg"] = q.min_angle_deg;
    d["max_angle_deg"] = q.max_angle_deg;
    d["mean_min_angle_deg"] = q.mean_min_angle_deg;
    d["b_max"] = q.B_max;
    d["b_mean"] = q.B_mean;
    d["b_p50"] = q.B_p50;
    d["b_p90"] = q.B_p90;
    d["b_p99"] = q.B_p99;
    d["b_p999"] = q.B_p999;
    d["min_angle_below_10"] = q.min_angle_below_10;
    d["min_angle_below_19_47"] = q.min_angle_below_19_47;
    d["min_angle_below_30"] = q.min_angle_below_30;
    d["zero_area"] = q.zero_area;
    d["b_over_1_5"] = q.B_over_1_5;
    d["shortest_edge"] = q.shortest_edge;
    d["longest_edge"] = q.longest_edge;
    d["min_altitude"] = q.min_altitude;
    d["worst_triangle"] = q.worst_triangle;
    d["worst_centroid"] = q.worst_centroid;
    d["min_angle_histogram"] = q.min_angle_histogram;
    d["b_histogram"] = q.B_histogram;
    d["boundary_edges"] = q.boundary_edges;
    d["non_manifold_edges"] = q.non_manifold_edges;
    d["non_manifold_vertices"] = q.non_manifold_vertices;
    d["inconsistently_oriented_edges"] = q.inconsistently_oriented_edges;
    d["degenerate_index_triangles"] = q.degenerate_index_triangles;
    d["euler_characteristic"] = q.euler_characteristic;
    d["components"] = q.components;
    d["closed"] = q.closed;
    d["oriented"] = q.oriented;
    d["manifold"] = q.manifold;
    d["genus"] = q.genus;
    return d;
}

py::tuple read_volume_py(const std::string& path, bool with_axes, std::optional<std::size_t> frame,
                         std::optional<std::string> space) {
    AnatomicalSpace wanted = AnatomicalSpace::none;
    if (space && !parse_space(*space, wanted))
        throw py::value_error("space: expected 'ras', 'lps' or 'las', got '" + *space + "'");
    auto volume = std::make_shared<Volume>();
    {
        py::gil_scoped_release release;
        VolumeReadOptions options;
        options.frame = frame;
        *volume = read_volume(path, options);
    }
    if (space) {
        if (volume->space == AnatomicalSpace::none)
            throw py::value_error(path + ": space='" + *space +
                                  "': the file names no anatomical frame for its coordinates");
        change_space(*volume, wanted);
    }
    const Volume& v = *volume;
    const auto size = static_cast<py::ssize_t>(scalar_size(v.type()));
    const auto& d = v.dims();
    const std::vector<py::ssize_t> shape{py::ssize_t(d[0]), py::ssize_t(d[1]), py::ssize_t(d[2])};
    const std::vector<py::ssize_t> strides{size, size * shape[0], size * shape[0] * shape[1]};
    auto* owner = new std::shared_ptr<Volume>(volume);
    py::capsule free_owner(owner, [](void* p) { delete static_cast<std::shared_ptr<Volume>*>(p); });
    static const char* const dtypes[] = {"u1", "i1", "u2", "i2", "u4", "i4", "f4", "f8"};
    py::array array(py::dtype(dtypes[static_cast<int>(v.type())]), shape, strides, v.data(), free_owner);
    array.attr("setflags")(py::arg("write") = false);
    const py::tuple spacing = py::make_tuple(v.spacing[0], v.spacing[1], v.spacing[2]);
    const py::tuple origin = py::make_tuple(v.origin[0], v.origin[1], v.origin[2]);
    if (with_axes) {
        py::tuple axes(3);
        for (std::size_t a = 0; a < 3; ++a)
            axes[a] = py::make_tuple(v.axes[a][0], v.axes[a][1], v.axes[a][2]);
        return py::make_tuple(array, spacing, origin, axes);
    }
    // Spacing and origin alone would place an oblique grid wrongly.
    if (v.axes != identity_axes)
        throw py::value_error(
            path + ": the grid's axes are turned in world space (an oblique or permuted "
                   "orientation); read_volume(path, with_axes=True) also returns their directions");
    return py::make_tuple(array, spacing, origin);
}

} // namespace

PYBIND11_MODULE(warpcubes, m) {
    m.doc() =
        "Marching Cubes with a warping phase that bounds triangle shape (B = circumradius / shortest edge "
        "<= 1.5), with scikit-image's marching_cubes interface.";
    m.attr("__version__") = WARPCUBES_VERSION;

    py::register_exception_translator([](std::exception_ptr p) {
        try {
            if (p) std::rethrow_exception(p);
        } catch (const InputError& e) {
            PyErr_SetString(PyExc_ValueError, e.what());
        } catch (const warpcubes::RuntimeError& e) {
            PyErr_SetString(PyExc_RuntimeError, e.what());
        }
    });

    m.def("marching_cubes", &marching_cubes_py, py::arg("volume"), py::arg("level") = py::none(),
          py::kw_only(), py::arg("spacing") = py::make_tuple(1.0, 1.0, 1.0), py::arg("warp") = true,
          py::arg("epsilon") = 0.4, py::arg("eta") = 0.35, py::arg("gradient_direction") = "descent",
          py::arg("step_size") = 1, py::arg("allow_degenerate") = false, py::arg("method") = "lewiner",
          py::arg("mask") = py::none(), py::arg("topology") = "classic", py::arg("threads") = 0,
          py::arg("check_intersections") = false, py::arg("check_close_sheets") = true,
          py::arg("close_border") = false, py::arg("largest_component") = false, py::arg("min_component") = 0,
          R"doc(Isosurface of a 3-d array, as skimage.measure.marching_cubes returns it.

Returns (verts, faces, normals, values): verts (V, 3) float32, array index order times spacing;
faces (F, 3) int32, wound as scikit-image winds them; normals (V, 3) float32, unit gradient
direction, toward decreasing values for 'descent', increasing for 'ascent'; values (V,) float32,
the trilinear interpolant of the volume at each vertex. Inside is value >= level.
level=None takes the midpoint of the data range. warp=True (the default) runs the warping phase
(epsilon, eta in grid units) so every triangle has B <= 1.5 in index space; warp=False gives plain
Marching Cubes. topology is 'classic' or 'mc33'; method is accepted for compatibility and does not
change the result; mask is not supported. threads=0 uses every hardware thread.
check_intersections=True looks for triangles of the warped mesh that meet and, where there are
some, warps again with every change there tested in space (the check takes about as long as the
warp; see warpcubes.self_intersections). check_close_sheets=True (the default) does that
check only where two sheets of the surface come close (two crossings of a grid line a few
samples apart), which costs little on most surfaces. close_border=True closes the surface where
it meets the array's border: it is capped half a sample outside the array (verts may then lie
half a sample below 0 or past the last index), so the mesh is closed. largest_component=True
keeps only the piece with the most faces (pieces join through shared vertices); min_component=N
drops every piece of fewer than N faces. The GIL is released while meshing. Raises ValueError for bad input.)doc");
    m.def("self_intersections", &self_intersections_py, py::arg("verts"), py::arg("faces"), py::kw_only(),
          py::arg("threads") = 0,
          "Pairs of triangles of a mesh that meet other than in shared vertices (the library's "
          "find_self_intersections): an (N, 2) int64 array of face indices, first < second, in order.");
    m.def("quality", &quality_py, py::arg("verts"), py::arg("faces"), py::kw_only(), py::arg("threads") = 0,
          "Triangle shape and topology statistics of a mesh (the library's measure_quality) as a dict.");
    m.def("read_volume", &read_volume_py, py::arg("path"), py::kw_only(), py::arg("with_axes") = false,
          py::arg("frame") = py::none(), py::arg("space") = py::none(),
          "Reads a volume file (NRRD, NIfTI, MetaImage, VTK, NumPy, TIFF, DICOM, ...): (array, spacing, "
          "origin), or with with_axes=True (array, spacing, origin, axes), axes[a] the world direction "
          "of index axis a (world = origin + sum of index[a] * spacing[a] * axes[a]). Without "
          "with_axes, a grid whose axes are turned in world space raises ValueError. frame: which "
          "volume of a NIfTI, NRRD, MetaImage or MGH file, or of a DICOM time series, holding several (4D) to read. space: 'ras' or 'lps', "
          "the anatomical "
          "frame to give spacing, origin and axes in (the file's own by default: NIfTI and MGH RAS, DICOM and "
          "MetaImage LPS, NRRD as its space field says; a file that names none raises ValueError). The array "
          "is read-only, indexed "
          "[i, j, k] for sample (i, j, k).");
    m.def("view_info", &view_info, py::arg("volume"),
          "How marching_cubes reads `volume`: whether it is copied, whether its axes are read reversed, "
          "the address of the samples it reads, their dims (x-fastest) and dtype.");
}
