#!/usr/bin/python3
"""One benchmark case of a peer tool, run by warpcubes_compare in its own process.

    peers.py TOOL VOLUME.npy ISO THREADS REPEATS

TOOL is flying-edges (vtkFlyingEdges3D), marching-cubes (vtkMarchingCubes) or skimage
(skimage.measure.marching_cubes, single-threaded). The volume is loaded first (not timed); then the
filter runs REPEATS times and the best wall time is reported on one line:

    RESULT<TAB>best_s=...<TAB>triangles=...<TAB>vertices=...<TAB>backend=...<TAB>stages=...

Timed for VTK: filter.Update() on a vtkImageData that shares the numpy buffer (normals, gradients
and scalars off); for scikit-image: marching_cubes(), which always computes normals and converts
the volume to C-contiguous float32 first when it is not (given the transposed view of a Fortran
float32 volume, no copy is made; a u8 volume is copied to float32, inside the timed call).
"""
import sys
import time


def result(**fields):
    print("RESULT\t" + "\t".join("%s=%s" % kv for kv in fields.items()), flush=True)


def run_vtk(tool, volume, iso, threads, repeats):
    import vtk
    from vtk.util import numpy_support

    smp = vtk.vtkSMPTools
    smp.SetBackend("TBB")
    smp.Initialize(threads)
    backend = smp.GetBackend()
    nx, ny, nz = volume.shape
    image = vtk.vtkImageData()
    image.SetDimensions(nx, ny, nz)
    flat = volume.ravel(order="F")  # a view: the array is Fortran-ordered
    scalars = numpy_support.numpy_to_vtk(flat, deep=0)
    scalars.SetName("values")
    image.GetPointData().SetScalars(scalars)
    best = float("inf")
    triangles = vertices = 0
    for _ in range(repeats):
        if tool == "flying-edges":
            f = vtk.vtkFlyingEdges3D()
            f.ComputeGradientsOff()
        else:
            f = vtk.vtkMarchingCubes()
        f.ComputeNormalsOff()
        f.ComputeScalarsOff()
        f.SetInputData(image)
        f.SetValue(0, iso)
        t0 = time.perf_counter()
        f.Update()
        best = min(best, time.perf_counter() - t0)
        out = f.GetOutput()
        triangles = out.GetNumberOfPolys()
        vertices = out.GetNumberOfPoints()
        del f, out
    result(best_s="%.6f" % best, triangles=triangles, vertices=vertices,
           backend="%s %d threads" % (backend, smp.GetEstimatedNumberOfThreads()),
           stages="filter %.2f" % best)


def run_skimage(volume, iso, repeats):
    from skimage import measure

    # The transposed view of a Fortran array is C-contiguous: no copy for float32 input.
    data = volume.T
    best = float("inf")
    triangles = vertices = 0
    for _ in range(repeats):
        t0 = time.perf_counter()
        verts, faces, _normals, _values = measure.marching_cubes(data, level=iso)
        best = min(best, time.perf_counter() - t0)
        triangles, vertices = len(faces), len(verts)
        del verts, faces, _normals, _values
    result(best_s="%.6f" % best, triangles=triangles, vertices=vertices, backend="single-threaded",
           stages="marching_cubes %.2f" % best)


def main():
    if len(sys.argv) != 6:
        sys.stderr.write(__doc__)
        return 2
    tool, path, iso, threads, repeats = sys.argv[1], sys.argv[2], float(sys.argv[3]), int(sys.argv[4]), int(sys.argv[5])
    try:
        import numpy as np
        volume = np.load(path)
        if not volume.flags.f_contiguous:
            volume = np.asfortranarray(volume)
        if tool in ("flying-edges", "marching-cubes"):
            run_vtk(tool, volume, iso, threads, repeats)
        elif tool == "skimage":
            run_skimage(volume, iso, repeats)
        else:
            result(error="unknown tool " + tool)
            return 2
    except ImportError as e:
        result(error="not installed (%s)" % e.name)
        return 77
    return 0


if __name__ == "__main__":
    sys.exit(main())
