"""warpcubes module: zero-copy input, errors, quality(), self_intersections() and read_volume().

Run with Debian's /usr/bin/python3 and PYTHONPATH at the built module. Exits 77 (skipped) without
numpy.
"""

import os
import subprocess
import sys
import tempfile
import textwrap
import unittest

try:
    import numpy as np
except ImportError:
    print("numpy is not installed: skipped")
    sys.exit(77)

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import mesh_checks as mc  # noqa: E402
import warpcubes  # noqa: E402

NATIVE = ["u1", "i1", "u2", "i2", "u4", "i4", "f4", "f8"]
LIBRARY_NAME = {"u1": "u8", "i1": "i8", "u2": "u16", "i2": "i16", "u4": "u32", "i4": "i32", "f4": "f32",
                "f8": "f64"}


class ZeroCopy(unittest.TestCase):
    def test_contiguous_arrays_are_viewed_in_place(self):
        for name in NATIVE + ["bool"]:
            for order in ("C", "F"):
                with self.subTest(dtype=name, order=order):
                    a = np.zeros((3, 4, 5), dtype=name, order=order)
                    info = warpcubes.view_info(a)
                    self.assertFalse(info["copied"])
                    self.assertEqual(info["data_pointer"], a.ctypes.data)
                    self.assertEqual(info["axes_reversed"], order == "C")
                    self.assertEqual(info["dims"], [5, 4, 3] if order == "C" else [3, 4, 5])
                    self.assertEqual(info["dtype"], LIBRARY_NAME.get(name, "u8"))

    def test_other_arrays_are_copied(self):
        base = np.zeros((6, 8, 10), dtype=np.float32)
        cases = {
            "strided": base[::2],
            "transposed (1, 0, 2)": base.transpose(1, 0, 2),
            "int64": base.astype(np.int64),
            "uint64": base.astype(np.uint64),
            "float16": base.astype(np.float16),
            "big-endian": base.astype(">f4"),
        }
        for what, a in cases.items():
            with self.subTest(what):
                info = warpcubes.view_info(a)
                self.assertTrue(info["copied"])
                self.assertNotEqual(info["data_pointer"], a.ctypes.data)
        self.assertEqual(warpcubes.view_info(cases["int64"])["dtype"], "f64")
        self.assertEqual(warpcubes.view_info(cases["float16"])["dtype"], "f32")
        # A Fortran-ordered array's strided view is copied in Fortran order.
        self.assertFalse(warpcubes.view_info(np.asfortranarray(base)[:, ::2])["axes_reversed"])

    def test_meshing_does_not_copy_the_volume(self):
        # Peak resident memory of a fresh interpreter, before and after meshing a 96 MiB volume whose
        # surface is small. A copy of the volume would add 96 MiB; the last case forces one (a reversed
        # view is not contiguous) to show that the measurement sees it.
        script = textwrap.dedent("""
            import resource, sys
            import numpy as np
            import warpcubes
            def peak_mib():
                return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
            shape = (192, 256, 512)
            for order, reverse in (("C", False), ("F", False), ("C", True)):
                a = np.full(shape, -1.0, dtype=np.float32, order=order)
                a[40:60, 50:70, 60:80] = 1.0
                view = a[:, :, ::-1] if reverse else a
                before = peak_mib()
                verts, faces, normals, values = warpcubes.marching_cubes(view, 0.0, warp=False, threads=2)
                assert len(faces) > 0
                print(order, int(reverse), round(peak_mib() - before, 1), round(a.nbytes / 2**20, 1))
                del a, view
        """)
        env = dict(os.environ)
        out = subprocess.run([sys.executable, "-c", script], env=env, capture_output=True, text=True, timeout=300)
        self.assertEqual(out.returncode, 0, out.stderr)
        rows = [line.split() for line in out.stdout.split("\n") if line.strip()]
        self.assertEqual(len(rows), 3, out.stdout)
        for order, reverse, grew, size in rows:
            print(f"  peak RSS growth meshing a {size} MiB {order}-order array"
                  f"{' (reversed view, copied)' if reverse == '1' else ''}: {grew} MiB", file=sys.stderr)
            if reverse == "1":
                self.assertGreater(float(grew), 0.9 * float(size))
            else:
                self.assertLess(float(grew), 0.25 * float(size))


class Errors(unittest.TestCase):
    def setUp(self):
        self.volume = mc.smooth_field((10, 11, 12), seed=41)

    def check(self, pattern, *args, **kwargs):
        with self.assertRaisesRegex(ValueError, pattern):
            warpcubes.marching_cubes(*args, **kwargs)

    def test_bad_volumes(self):
        self.check("expected a 3-d array, got 2-d", np.zeros((4, 4)))
        self.check("expected a 3-d array, got 4-d", np.zeros((2, 2, 2, 2)))
        self.check(r"at least 2 samples, got shape \(1, 4, 4\)", np.zeros((1, 4, 4)))
        self.check("unsupported dtype complex128", np.zeros((3, 3, 3), dtype=complex))
        self.check("unsupported dtype", np.array([[["a", "b"]] * 2] * 2))
        self.check("every sample is NaN", np.full((3, 3, 3), np.nan))
        self.check("expected a 3-d array, got 2-d", np.zeros((4, 4)), step_size=2)
        self.check(r"at least 2 samples, got shape \(1, 2, 2\)", np.zeros((3, 4, 4)), step_size=3)

    def test_bad_options(self):
        v = self.volume
        self.check("NaN is not a valid level", v, float("nan"))
        self.check("outside the data range", v, 100.0)
        self.check("mask: not supported", v, 0.0, mask=np.ones(v.shape, bool))
        self.check("method: expected 'lewiner' or 'lorensen'", v, 0.0, method="flying")
        self.check("gradient_direction: expected", v, 0.0, gradient_direction="up")
        self.check("topology: expected 'classic' or 'mc33'", v, 0.0, topology="mc34")
        self.check("spacing: expected three numbers, got 2", v, 0.0, spacing=(1.0, 1.0))
        self.check("spacing: expected three numbers", v, 0.0, spacing="abc")
        self.check("spacing: expected positive finite", v, 0.0, spacing=(1.0, -1.0, 1.0))
        self.check("step_size: must be at least 1", v, 0.0, step_size=0)
        self.check(r"threads: expected 0 \(all\) to 1024", v, 0.0, threads=-1)
        self.check(r"threads: expected 0 \(all\) to 1024", v, 0.0, threads=100000)
        self.check(r"epsilon: expected a value in \(0, 0.5\)", v, 0.0, epsilon=0.6)
        self.check(r"eta: expected a value in \(0, 1\)", v, 0.0, eta=0.0)
        with self.assertRaises(TypeError):
            warpcubes.marching_cubes(v, 0.0, (1.0, 1.0, 1.0))  # spacing is keyword-only

    def test_constant_volume_has_no_surface(self):
        with self.assertRaisesRegex(RuntimeError, "No surface found"):
            warpcubes.marching_cubes(np.ones((3, 3, 3)), 1.0)

    def test_quality_errors(self):
        verts = np.zeros((3, 3))
        with self.assertRaisesRegex(ValueError, "index 3 is out of range for 3 vertices"):
            warpcubes.quality(verts, [[0, 1, 3]])
        with self.assertRaisesRegex(ValueError, "index -1 is out of range"):
            warpcubes.quality(verts, [[0, 1, -1]])
        with self.assertRaisesRegex(ValueError, r"verts: expected an \(N, 3\) array"):
            warpcubes.quality(np.zeros((3, 2)), [[0, 1, 2]])
        with self.assertRaisesRegex(ValueError, r"faces: expected an \(M, 3\) array"):
            warpcubes.quality(verts, [0, 1, 2])

    def test_read_volume_errors_name_the_file(self):
        with tempfile.TemporaryDirectory() as tmp:
            missing = os.path.join(tmp, "missing.npy")
            with self.assertRaisesRegex(ValueError, "missing.npy"):
                warpcubes.read_volume(missing)
            bad = os.path.join(tmp, "bad.npy")
            with open(bad, "wb") as f:
                f.write(b"not an npy file at all")
            with self.assertRaisesRegex(ValueError, "bad.npy: not an npy file"):
                warpcubes.read_volume(bad)


def blurred_noise(seed, n=32):
    """White noise blurred by three passes of a 7-point average: sheets of the surface a voxel apart."""
    v = np.random.default_rng(seed).uniform(-1, 1, (n, n, n))
    for _ in range(3):
        p = np.pad(v, 1, mode="edge")
        v = (p[1:-1, 1:-1, 1:-1] + p[:-2, 1:-1, 1:-1] + p[2:, 1:-1, 1:-1] + p[1:-1, :-2, 1:-1]
             + p[1:-1, 2:, 1:-1] + p[1:-1, 1:-1, :-2] + p[1:-1, 1:-1, 2:]) / 7
    return v.astype(np.float32)


class SelfIntersections(unittest.TestCase):
    def test_pairs_of_two_crossing_triangles(self):
        verts = np.array([[0, 0, 0], [2, 0, 0], [1, 2, 0], [1, 1, -1], [1, 1, 1], [1, 3, 0]], np.float32)
        pairs = warpcubes.self_intersections(verts, np.array([[0, 1, 2], [3, 4, 5]]))
        self.assertEqual(pairs.dtype, np.int64)
        self.assertEqual(pairs.tolist(), [[0, 1]])
        verts[3:, 2] += 5  # apart
        self.assertEqual(warpcubes.self_intersections(verts, np.array([[0, 1, 2], [3, 4, 5]])).shape, (0, 2))
        with self.assertRaises(ValueError):
            warpcubes.self_intersections(verts, np.array([[0, 1, 2], [3, 4, 9]]))

    def test_check_intersections_leaves_none_on_rough_volumes(self):
        # Seeds 9 and 11 keep 5 and 3 crossing pairs after the warp alone (2026-12-21); the check
        # where sheets come close (on by default) and the whole check both leave none.
        crossed = 0
        for seed in (9, 11):
            v = blurred_noise(seed)
            verts, faces, _, _ = warpcubes.marching_cubes(v, 0.0, check_close_sheets=False)
            crossed += len(warpcubes.self_intersections(verts, faces)) > 0
            for options in ({}, {"check_intersections": True}):
                verts, faces, _, _ = warpcubes.marching_cubes(v, 0.0, **options)
                self.assertEqual(len(warpcubes.self_intersections(verts, faces)), 0, (seed, options))
                self.assertLessEqual(warpcubes.quality(verts, faces)["b_max"], 1.5)
        self.assertGreater(crossed, 0)  # else this tests nothing


class Quality(unittest.TestCase):
    def test_regular_tetrahedron(self):
        verts = np.array([[1, 1, 1], [1, -1, -1], [-1, 1, -1], [-1, -1, 1]], dtype=np.float64)
        faces = np.array([[0, 1, 2], [0, 3, 1], [0, 2, 3], [1, 3, 2]])
        q = warpcubes.quality(verts, faces)
        self.assertEqual(q["triangles"], 4)
        self.assertEqual(q["vertices"], 4)
        self.assertEqual(q["edges"], 6)
        self.assertAlmostEqual(q["min_angle_deg"], 60.0, places=4)
        self.assertAlmostEqual(q["max_angle_deg"], 60.0, places=4)
        self.assertAlmostEqual(q["b_max"], 1 / np.sqrt(3), places=6)
        self.assertAlmostEqual(q["shortest_edge"], np.sqrt(8), places=5)
        self.assertEqual(q["min_angle_histogram"], [0] * 9 + [4])
        self.assertEqual(q["b_histogram"], [4, 0, 0, 0, 0])
        self.assertTrue(q["closed"] and q["manifold"] and q["oriented"])
        self.assertEqual(q["euler_characteristic"], 2)
        self.assertEqual(q["genus"], 0)

    def test_matches_numpy_on_a_plain_mesh(self):
        v, f, *_ = warpcubes.marching_cubes(mc.smooth_field((14, 15, 16), seed=42), 0.2, warp=False)
        q = warpcubes.quality(v, f)
        b = mc.triangle_b(v, f)
        finite = np.isfinite(b)
        self.assertEqual(q["triangles"], len(f))
        self.assertEqual(q["zero_area"], int((~finite).sum()))
        self.assertEqual(q["b_over_1_5"], int((b > 1.5).sum()))
        if finite.all():
            self.assertAlmostEqual(q["b_max"], b.max(), delta=1e-6 * b.max())
        self.assertEqual(sum(q["b_histogram"]), len(f))
        edges = np.unique(np.sort(np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]]), axis=1), axis=0)
        self.assertEqual(q["edges"], len(edges))
        lengths = np.linalg.norm(v[edges[:, 0]] - v[edges[:, 1]], axis=1)
        self.assertAlmostEqual(q["shortest_edge"], lengths.min(), places=6)
        self.assertAlmostEqual(q["longest_edge"], lengths.max(), places=5)


class ReadVolume(unittest.TestCase):
    def test_npy_round_trip(self):
        with tempfile.TemporaryDirectory() as tmp:
            for order in ("C", "F"):
                for name in ("u1", "i2", "f4", "f8"):
                    with self.subTest(order=order, dtype=name):
                        data = (mc.smooth_field((5, 6, 7), seed=43) * 30).astype(name)
                        data = np.asfortranarray(data) if order == "F" else data
                        path = os.path.join(tmp, f"v_{order}_{name}.npy")
                        np.save(path, data)
                        array, spacing, origin = warpcubes.read_volume(path)
                        self.assertEqual(array.dtype, np.dtype(name))
                        np.testing.assert_array_equal(array, data)
                        self.assertEqual(spacing, (1.0, 1.0, 1.0))
                        self.assertEqual(origin, (0.0, 0.0, 0.0))
                        self.assertFalse(array.flags.writeable)
                        # The library's volume is x-fastest: a Fortran-ordered array, meshed in place.
                        self.assertTrue(array.flags.f_contiguous)
                        self.assertFalse(warpcubes.view_info(array)["copied"])

    def test_nrrd_spacing_and_origin(self):
        with tempfile.TemporaryDirectory() as tmp:
            path = os.path.join(tmp, "v.nrrd")
            data = np.arange(2 * 3 * 4, dtype="<i2")  # x fastest: sample (i, j, k) = i + 2 (j + 3 k)
            header = ("NRRD0004\ntype: short\ndimension: 3\nsizes: 2 3 4\nendian: little\nencoding: raw\n"
                      "spacings: 0.5 1.5 2.5\nspace origin: (1,2,3)\n\n")
            with open(path, "wb") as f:
                f.write(header.encode() + data.tobytes())
            array, spacing, origin = warpcubes.read_volume(path)
            self.assertEqual(array.shape, (2, 3, 4))
            self.assertEqual(int(array[1, 2, 3]), 1 + 2 * (2 + 3 * 3))
            self.assertEqual(spacing, (0.5, 1.5, 2.5))
            self.assertEqual(origin, (1.0, 2.0, 3.0))
            _, _, _, axes = warpcubes.read_volume(path, with_axes=True)
            self.assertEqual(axes, ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0)))

    def test_read_volume_in_another_anatomical_frame(self):
        # An LPS NRRD read in RAS: x and y change sign in spacing and origin; a file naming no
        # frame, or a frame by a wrong name, raises.
        with tempfile.TemporaryDirectory() as tmp:
            path = os.path.join(tmp, "lps.nrrd")
            geometry = "space directions: (0.5,0,0) (0,1.5,0) (0,0,2.5)\nspace origin: (1,2,3)\n\n"
            with open(path, "wb") as f:
                f.write(("NRRD0004\ntype: uchar\ndimension: 3\nsizes: 2 3 4\nencoding: raw\n"
                         "space: left-posterior-superior\n" + geometry).encode() + bytes(range(24)))
            array, spacing, origin = warpcubes.read_volume(path)
            self.assertEqual((spacing, origin), ((0.5, 1.5, 2.5), (1.0, 2.0, 3.0)))
            array, spacing, origin = warpcubes.read_volume(path, space="ras")
            self.assertEqual((spacing, origin), ((-0.5, -1.5, 2.5), (-1.0, -2.0, 3.0)))
            self.assertEqual(int(array[1, 2, 3]), 1 + 2 * (2 + 3 * 3))
            self.assertEqual(warpcubes.read_volume(path, space="LPS")[2], (1.0, 2.0, 3.0))
            with self.assertRaisesRegex(ValueError, "expected 'ras', 'lps' or 'las'"):
                warpcubes.read_volume(path, space="rai")
            bare = os.path.join(tmp, "bare.nrrd")
            with open(bare, "wb") as f:
                f.write(("NRRD0004\ntype: uchar\ndimension: 3\nsizes: 2 3 4\nencoding: raw\n"
                         "space dimension: 3\n" + geometry).encode() + bytes(range(24)))
            with self.assertRaisesRegex(ValueError, "names no anatomical frame"):
                warpcubes.read_volume(bare, space="lps")

    def test_nifti_frame(self):
        # A 4D NIfTI-1 of two volumes (header written here): frame=1 reads the second alone.
        import struct
        with tempfile.TemporaryDirectory() as tmp:
            path = os.path.join(tmp, "two.nii")
            h = bytearray(352)
            struct.pack_into("<i", h, 0, 348)
            struct.pack_into("<8h", h, 40, 4, 2, 3, 4, 2, 1, 1, 1)
            struct.pack_into("<hh", h, 70, 2, 8)  # uint8
            struct.pack_into("<8f", h, 76, 1, 1, 1, 1, 1, 0, 0, 0)
            struct.pack_into("<f", h, 108, 352.0)
            h[344:348] = b"n+1\0"
            data = bytes(range(24)) + bytes(100 + n for n in range(24))
            with open(path, "wb") as f:
                f.write(bytes(h) + data)
            with self.assertRaisesRegex(ValueError, "choose one with --frame"):
                warpcubes.read_volume(path)
            array, _, _ = warpcubes.read_volume(path, frame=1)
            self.assertEqual(array.shape, (2, 3, 4))
            self.assertEqual(int(array[1, 2, 3]), 100 + 1 + 2 * (2 + 3 * 3))

    def test_oblique_nrrd_needs_with_axes(self):
        # Space directions turned 90 degrees about z: index axis 0 points along +y, axis 1 along -x.
        with tempfile.TemporaryDirectory() as tmp:
            path = os.path.join(tmp, "o.nrrd")
            header = ("NRRD0004\ntype: uchar\ndimension: 3\nsizes: 2 3 4\nencoding: raw\n"
                      "space dimension: 3\nspace directions: (0,2,0) (-3,0,0) (0,0,1)\nspace origin: (1,2,3)\n\n")
            with open(path, "wb") as f:
                f.write(header.encode() + bytes(range(24)))
            with self.assertRaisesRegex(ValueError, "with_axes=True"):
                warpcubes.read_volume(path)
            array, spacing, origin, axes = warpcubes.read_volume(path, with_axes=True)
            self.assertEqual(array.shape, (2, 3, 4))
            self.assertEqual(spacing, (2.0, 3.0, 1.0))
            self.assertEqual(origin, (1.0, 2.0, 3.0))
            self.assertEqual(axes, ((0.0, 1.0, 0.0), (-1.0, 0.0, 0.0), (0.0, 0.0, 1.0)))


class Module(unittest.TestCase):
    def test_version(self):
        self.assertRegex(warpcubes.__version__, r"^\d+\.\d+\.\d+$")

    def test_gil_is_released_while_meshing(self):
        # Another Python thread keeps running while a large volume is meshed.
        import threading
        volume = mc.smooth_field((96, 96, 96), seed=44).astype(np.float32)
        ticks = []
        done = threading.Event()

        def mesh():
            warpcubes.marching_cubes(volume, 0.0, threads=1)
            done.set()

        worker = threading.Thread(target=mesh)
        worker.start()
        while not done.is_set():
            ticks.append(1)
            done.wait(0.001)
        worker.join()
        self.assertGreater(len(ticks), 5)


if __name__ == "__main__":
    unittest.main()
