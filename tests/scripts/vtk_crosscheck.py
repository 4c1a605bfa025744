#!/usr/bin/python3
"""Cross-check: warpcubes --topology classic --no-warp against VTK's vtkFlyingEdges3D, and
warpcubes --label L --no-warp against vtkDiscreteFlyingEdges3D.

On seeded random float fields with no sample exactly at iso, and on random label maps, both must
give the same vertex count and the same vertex positions. Exit 77 (skipped) when VTK or numpy is not installed.
"""
import os
import subprocess
import sys
import tempfile

try:
    import numpy as np
    import vtk
    from vtk.util import numpy_support
except ImportError as e:
    print(f"skipped: {e}")
    sys.exit(77)


def smooth_field(rng, shape, blobs):
    grid = np.meshgrid(*[np.arange(n, dtype=np.float64) for n in shape], indexing="ij")
    f = np.full(shape, -0.3)
    for _ in range(blobs):
        c = [rng.uniform(0, n - 1) for n in shape]
        s = rng.uniform(1.0, 0.2 * shape[0])
        w = rng.choice([-0.7, 1.0]) * rng.uniform(0.5, 1.5)
        f += w * np.exp(-sum((g - ci) ** 2 for g, ci in zip(grid, c)) / (2 * s * s))
    return f.astype(np.float32)


def read_obj_vertices(path):
    verts = []
    with open(path) as f:
        for line in f:
            if line.startswith("v "):
                verts.append([float(x) for x in line.split()[1:4]])
    return np.array(verts, dtype=np.float64).reshape(-1, 3)


def contour(filter_class, field, value, spacing=(1.0, 1.0, 1.0), origin=(0.0, 0.0, 0.0)):
    """The points and triangle count of a VTK contour filter (vtkFlyingEdges3D, or
    vtkDiscreteFlyingEdges3D for a label) run on `field` at `value`."""
    image = vtk.vtkImageData()
    image.SetDimensions(*field.shape)
    image.SetSpacing(*spacing)
    image.SetOrigin(*origin)
    # numpy axis k is coordinate k; VTK stores x fastest, i.e. Fortran order.
    image.GetPointData().SetScalars(numpy_support.numpy_to_vtk(field.ravel(order="F"), deep=True))
    fe = filter_class()
    fe.SetInputData(image)
    fe.SetValue(0, value)
    fe.ComputeNormalsOff()
    fe.ComputeGradientsOff()
    fe.ComputeScalarsOff()
    fe.Update()
    out = fe.GetOutput()
    return numpy_support.vtk_to_numpy(out.GetPoints().GetData()).astype(np.float64), out.GetNumberOfCells()


def same_points(ours, theirs):
    if len(ours) != len(theirs):
        return f"vertex count {len(ours)} vs {len(theirs)}"
    a = ours[np.lexsort(ours.T[::-1])]
    b = theirs[np.lexsort(theirs.T[::-1])]
    err = np.abs(a - b).max() if len(a) else 0.0
    return f"max position difference {err}" if err > 1e-5 else None


def main():
    cli = sys.argv[1]
    rng = np.random.default_rng(12345)
    failures = 0
    cases = 0
    with tempfile.TemporaryDirectory() as tmp:
        for trial in range(12):
            shape = tuple(int(n) for n in rng.integers(8, 30, size=3))
            field = smooth_field(rng, shape, int(rng.integers(2, 8)))
            if trial % 3 == 2:
                field = rng.uniform(-1, 1, size=shape).astype(np.float32)  # white noise
            iso = float(rng.uniform(-0.2, 0.2))
            field[field == np.float32(iso)] += np.float32(1e-3)
            order = "F" if trial % 2 else "C"
            path = os.path.join(tmp, f"f{trial}.npy")
            np.save(path, np.asarray(field, order=order))
            out = os.path.join(tmp, f"m{trial}.obj")
            subprocess.run([cli, "extract", path, "--iso", repr(iso), "--topology", "classic", "--no-warp",
                            "-o", out, "--quiet"], check=True)
            ours = read_obj_vertices(out)
            theirs, theirs_tris = contour(vtk.vtkFlyingEdges3D, field, iso)
            problem = same_points(ours, theirs)
            cases += 1
            if problem:
                print(f"trial {trial} {shape}: {problem} (vtkFlyingEdges3D)")
                failures += 1
            else:
                print(f"trial {trial} {shape} {order}-order: {len(ours)} vertices match "
                      f"(VTK triangles {theirs_tris})")
        # Label maps: --label L meshes what vtkDiscreteFlyingEdges3D makes of label L, vertex for vertex.
        for trial in range(6):
            shape = tuple(int(n) for n in rng.integers(8, 24, size=3))
            labels = rng.integers(0, 4, size=shape).astype(np.uint8)
            # Clumps: most samples copy their neighbour along the first axis.
            for i in range(1, shape[0]):
                keep = rng.random(shape[1:]) < 0.6
                labels[i][keep] = labels[i - 1][keep]
            label = int(rng.integers(0, 4))
            path = os.path.join(tmp, f"labels{trial}.npy")
            np.save(path, labels)
            out = os.path.join(tmp, f"labels{trial}.obj")
            subprocess.run([cli, "extract", path, "--label", str(label), "--no-warp", "-o", out, "--quiet"],
                           check=True)
            theirs, theirs_tris = contour(vtk.vtkDiscreteFlyingEdges3D, labels, label)
            problem = same_points(read_obj_vertices(out), theirs)
            cases += 1
            if problem:
                print(f"label trial {trial} {shape} label {label}: {problem} (vtkDiscreteFlyingEdges3D)")
                failures += 1
            else:
                print(f"label trial {trial} {shape} label {label}: {len(theirs)} vertices match "
                      f"vtkDiscreteFlyingEdges3D (VTK triangles {theirs_tris})")
    print(f"{cases - failures} passed, {failures} failed")
    sys.exit(1 if failures else 0)


if __name__ == "__main__":
    main()
