"""warpcubes.marching_cubes against scikit-image, across dtypes and memory orders, and its warping.

Run with Debian's /usr/bin/python3 and PYTHONPATH at the built module. Exits 77 (skipped) without
numpy; the scikit-image comparisons are skipped without scikit-image.
"""

import os
import sys
import unittest

try:
    import numpy as np
except ImportError:
    print("numpy is not installed: skipped")
    sys.exit(77)

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import mesh_checks as mc  # noqa: E402
import warpcubes  # noqa: E402

try:
    from skimage.measure import marching_cubes as sk_marching_cubes
except ImportError:
    sk_marching_cubes = None

SHAPE = (18, 21, 25)  # every axis different, so a mixed-up axis shows
SPACINGS = [(1.0, 1.0, 1.0), (0.7, 1.3, 2.1)]


def in_order(array, order):
    return np.ascontiguousarray(array) if order == "C" else np.asfortranarray(array)


def levels_of(field):
    return [float(np.quantile(field, q)) for q in (0.3, 0.55, 0.85)]


@unittest.skipIf(sk_marching_cubes is None, "scikit-image is not installed")
class AgreesWithScikitImage(unittest.TestCase):
    """warp=False is plain Marching Cubes: the same vertices, the same surface in every cube where
    Marching Cubes has a single answer, normals and winding as scikit-image's."""

    def compare(self, volume, level, spacing, direction, method):
        verts, faces, normals, values = warpcubes.marching_cubes(
            volume, level, spacing=spacing, warp=False, gradient_direction=direction, allow_degenerate=True)
        sk_verts, sk_faces, sk_normals, _ = sk_marching_cubes(
            volume, level, spacing=spacing, gradient_direction=direction, method=method)

        self.assertEqual(verts.dtype, np.float32)
        self.assertEqual(faces.dtype, np.int32)
        self.assertEqual(normals.dtype, np.float32)
        self.assertEqual(values.dtype, np.float32)
        self.assertEqual(verts.shape, (len(values), 3))
        self.assertEqual(normals.shape, verts.shape)

        # Vertices: scikit-image's Lewiner variant may add vertices inside ambiguous cubes; every
        # other vertex is on a grid edge, one per crossed edge, as ours.
        sk_on_edge = mc.on_grid_edge(sk_verts, spacing)
        if method == "lorensen":
            self.assertTrue(sk_on_edge.all())
        self.assertEqual(len(verts), int(sk_on_edge.sum()))
        keys = mc.grid_edges(verts, spacing)
        sk_keys = np.zeros((len(sk_verts), 4), dtype=np.int64)
        sk_keys[sk_on_edge] = mc.grid_edges(sk_verts[sk_on_edge], spacing)
        ours = mc.edge_index(keys)
        theirs = mc.edge_index(sk_keys[sk_on_edge])
        self.assertEqual(set(ours), set(theirs))
        match = np.array([ours[tuple(k)] for k in sk_keys[sk_on_edge].tolist()])
        np.testing.assert_allclose(verts[match], sk_verts[sk_on_edge], rtol=0, atol=1e-5)

        # Surface: per cube, the boundary of its triangles (independent of how a polygon is cut into
        # triangles, dependent on orientation) is the same wherever the cube is not ambiguous.
        sk_faces_on_edge = sk_faces[sk_on_edge[sk_faces].all(axis=1)]
        amb = mc.ambiguous_cubes(volume, level)

        def unambiguous(boundaries):
            return {c: e for c, e in boundaries.items()
                    if not (c in amb if isinstance(c, tuple) else c & amb)}

        mine = unambiguous(mc.cube_boundaries(faces, keys))
        sk = unambiguous(mc.cube_boundaries(sk_faces_on_edge, sk_keys))
        self.assertGreater(len(mine), 100)
        self.assertEqual(set(mine), set(sk))
        differing = [c for c in mine if mine[c] != sk[c]]
        self.assertEqual(differing, [])

        # Normals: the unit gradient direction, toward decreasing values for 'descent' (as scikit-image),
        # toward increasing values for 'ascent' (scikit-image keeps them toward decreasing values).
        sign = 1.0 if direction == "descent" else -1.0
        # scikit-image's normals average per-cube gradient estimates, a coarser estimate than the
        # trilinear gradient: a few vertices (near the border, or at the end of an edge) are off by up to
        # 40 degrees, so 99% must agree within 25 degrees and all within 90.
        # scikit-image 0.19's normals are index-space gradients (they ignore spacing); ours are in world
        # space: compare with scikit-image's mapped to world space (divided by the spacing).
        defined = np.linalg.norm(sk_normals[sk_on_edge], axis=1) > 0.5
        sk_world = sk_normals[sk_on_edge] / np.asarray(spacing)
        sk_world /= np.maximum(np.linalg.norm(sk_world, axis=1, keepdims=True), 1e-30)
        dots = sign * (normals[match] * sk_world).sum(axis=1)[defined]
        self.assertGreater(np.mean(dots > 0.9), 0.99, f"worst dot {dots.min()}")
        self.assertGreater(dots.min(), 0.0)
        np.testing.assert_allclose(np.linalg.norm(normals, axis=1), 1.0, atol=1e-5)

        # Values: the field at each vertex, which is on the level set.
        np.testing.assert_allclose(values, level, rtol=0, atol=1e-5)

    def test_random_smooth_fields(self):
        field = mc.smooth_field(SHAPE, seed=7)
        for dtype in (np.float32, np.float64):
            for order in ("C", "F"):
                volume = in_order(field.astype(dtype), order)
                for spacing in SPACINGS:
                    for level in levels_of(field):
                        for direction in ("descent", "ascent"):
                            with self.subTest(dtype=dtype.__name__, order=order, spacing=spacing, level=level,
                                              direction=direction):
                                self.compare(volume, level, spacing, direction, "lewiner")
                with self.subTest(dtype=dtype.__name__, order=order, method="lorensen"):
                    self.compare(volume, levels_of(field)[1], SPACINGS[1], "descent", "lorensen")

    def test_mc33_resolves_ambiguous_cubes_as_lewiner(self):
        # A rough field has many ambiguous cubes. There, topology='mc33' (asymptotic decider on the faces)
        # draws the same polygon boundaries as scikit-image's Lewiner variant, and 'classic' does not.
        # Cubes where either adds a vertex inside the cube are left out.
        def split(verts, faces):
            on = mc.on_grid_edge(verts, (1, 1, 1))
            keys = np.zeros((len(verts), 4), dtype=np.int64)
            keys[on] = mc.grid_edges(verts[on], (1, 1, 1))
            inner = set(map(tuple, np.floor(verts[~on]).astype(np.int64).tolist()))
            return keys, on, faces[on[faces].all(axis=1)], inner

        for seed in (51,):
            field = mc.smooth_field(SHAPE, seed=seed, smoothness=15)
            for level in levels_of(field):
                sk_keys, sk_on, sk_faces, sk_inner = split(*sk_marching_cubes(field, level)[:2])
                sk_bounds = mc.cube_boundaries(sk_faces, sk_keys)
                amb = mc.ambiguous_cubes(field, level)
                self.assertGreater(len(amb), 100)
                differ = {}
                for topology in ("mc33", "classic"):
                    with self.subTest(seed=seed, level=level, topology=topology):
                        verts, faces, *_ = warpcubes.marching_cubes(field, level, warp=False, topology=topology,
                                                                    allow_degenerate=True)
                        keys, on, faces, inner = split(verts, faces)
                        self.assertEqual(set(map(tuple, keys[on].tolist())), set(map(tuple, sk_keys[sk_on].tolist())))
                        bounds = mc.cube_boundaries(faces, keys)
                        cubes = [c for c in set(bounds) | set(sk_bounds)
                                 if isinstance(c, tuple) and c not in inner and c not in sk_inner]
                        self.assertGreater(len(cubes), 1000)
                        differ[topology] = [c for c in cubes if bounds.get(c) != sk_bounds.get(c)]
                self.assertEqual(differ["mc33"], [])
                self.assertTrue(set(differ["classic"]) <= amb)
                self.assertGreater(len(differ["classic"]), 10)

    def test_step_size(self):
        for shape in ((18, 21, 25), (19, 20, 26)):
            field = mc.smooth_field(shape, seed=10)
            for step in (2, 3):
                with self.subTest(shape=shape, step=step):
                    verts, *_ = warpcubes.marching_cubes(field, 0.2, step_size=step, warp=False)
                    sk_verts, *_ = sk_marching_cubes(field, 0.2, step_size=step)
                    grid = (step, step, step)
                    keys = mc.edge_index(mc.grid_edges(verts, grid))
                    sk_keys = mc.grid_edges(sk_verts, grid)
                    self.assertEqual(set(keys), set(map(tuple, sk_keys.tolist())))
                    match = np.array([keys[tuple(k)] for k in sk_keys.tolist()])
                    np.testing.assert_allclose(verts[match], sk_verts, atol=1e-5)

    def test_level_none_is_the_midpoint_of_the_data_range(self):
        field = mc.smooth_field(SHAPE, seed=8).astype(np.float32)
        mid = 0.5 * (float(field.min()) + float(field.max()))
        *_, values = warpcubes.marching_cubes(field, warp=False)
        np.testing.assert_allclose(values, mid, atol=1e-5)
        sk_verts, *_ = sk_marching_cubes(field)
        self.assertEqual(len(values), len(sk_verts))


class WindingAndNormals(unittest.TestCase):
    """Orientation against the field itself (no other implementation needed)."""

    def test_faces_and_normals_follow_gradient_direction(self):
        field = mc.smooth_field(SHAPE, seed=9)
        level = levels_of(field)[1]
        for order in ("C", "F"):
            for spacing in SPACINGS:
                for direction, sign in (("descent", 1.0), ("ascent", -1.0)):
                    with self.subTest(order=order, spacing=spacing, direction=direction):
                        verts, faces, normals, _ = warpcubes.marching_cubes(
                            in_order(field, order), level, spacing=spacing, warp=False,
                            gradient_direction=direction)
                        index = verts / np.asarray(spacing)
                        grad = mc.trilinear_gradient(field, index) / np.asarray(spacing)
                        unit = grad / np.linalg.norm(grad, axis=1, keepdims=True)
                        # Normals point down the gradient for 'descent', up for 'ascent'.
                        self.assertGreater((-sign * (normals * unit).sum(axis=1)).min(), 0.9)
                        # scikit-image's winding: the right-hand normal of a face points toward
                        # increasing values for 'descent', decreasing values for 'ascent'.
                        centroid_grad = mc.trilinear_gradient(field, index[faces].mean(axis=1))
                        face_dir = (mc.face_normals(index, faces) * centroid_grad).sum(axis=1)
                        self.assertGreater(np.mean(sign * face_dir > 0), 0.995)


class DtypesAndOrders(unittest.TestCase):
    """Every dtype, C or Fortran order, meshes as its float64 copy."""

    @staticmethod
    def typed(field, dtype):
        dtype = np.dtype(dtype)
        if dtype.kind == "b":
            return field > 0.3, 0.5
        if dtype.kind in "ui":
            offset = 100.0 if dtype.kind == "u" else 0.0
            return (np.round(field * 20) + offset).astype(dtype), offset + 3.5
        return field.astype(dtype), 0.2

    def test_every_dtype_matches_its_float64_copy(self):
        field = mc.smooth_field(SHAPE, seed=11)
        dtypes = ["u1", "i1", "u2", "i2", "u4", "i4", "f4", "f8", "i8", "u8", "f2", "bool", ">i2", ">f8"]
        for name in dtypes:
            data, level = self.typed(field, name)
            for order in ("C", "F"):
                volume = in_order(data, order)
                reference = in_order(data.astype(np.float64), order)
                for warp in (False, True):
                    with self.subTest(dtype=name, order=order, warp=warp):
                        got = warpcubes.marching_cubes(volume, level, warp=warp)
                        want = warpcubes.marching_cubes(reference, level, warp=warp)
                        self.assertGreater(len(got[1]), 100)
                        for a, b in zip(got, want):
                            np.testing.assert_array_equal(a, b)

    def test_c_and_fortran_order_give_the_same_surface(self):
        # The two orders run Marching Cubes with the axes in different orders: the same vertices and,
        # in every cube, the same oriented polygons (which may be cut into triangles differently).
        field = mc.smooth_field(SHAPE, seed=12)
        for spacing in SPACINGS:
            for level in levels_of(field):
                with self.subTest(spacing=spacing, level=level):
                    c = warpcubes.marching_cubes(in_order(field, "C"), level, spacing=spacing, warp=False)
                    f = warpcubes.marching_cubes(in_order(field, "F"), level, spacing=spacing, warp=False)
                    c_keys, f_keys = mc.grid_edges(c[0], spacing), mc.grid_edges(f[0], spacing)
                    c_index, f_index = mc.edge_index(c_keys), mc.edge_index(f_keys)
                    self.assertEqual(set(c_index), set(f_index))
                    order = np.array([f_index[tuple(k)] for k in c_keys.tolist()])
                    np.testing.assert_array_equal(c[0], f[0][order])
                    np.testing.assert_allclose(c[2], f[2][order], atol=1e-6)
                    np.testing.assert_array_equal(c[3], f[3][order])
                    self.assertEqual(mc.cube_boundaries(c[1], c_keys), mc.cube_boundaries(f[1], f_keys))


class Warping(unittest.TestCase):
    """warp=True bounds B = circumradius / shortest edge by 1.5 in index space."""

    def check_bound(self, volume, level, spacing=(1.0, 1.0, 1.0), **options):
        verts, faces, normals, values = warpcubes.marching_cubes(volume, level, spacing=spacing, **options)
        index = verts / np.asarray(spacing)
        b = mc.triangle_b(index, faces)
        q = warpcubes.quality(index, faces)
        self.assertGreater(len(faces), 100)
        # Unscaling world positions rounds them: allow that, where the spacing is not 1.
        slack = 0.0 if spacing == (1.0, 1.0, 1.0) else 1e-5
        self.assertLessEqual(b.max(), 1.5 + slack)
        self.assertLessEqual(q["b_max"], 1.5 + slack)
        self.assertAlmostEqual(q["b_max"], b.max(), delta=1e-4)
        self.assertEqual(q["triangles"], len(faces))
        self.assertEqual(q["b_over_1_5"], 0)
        self.assertEqual(q["zero_area"], 0)
        self.assertEqual(len(normals), len(verts))
        self.assertEqual(len(values), len(verts))
        return verts, faces, q

    def test_random_fields(self):
        for seed in (21, 22, 23):
            field = mc.smooth_field(SHAPE, seed=seed)
            plain_b = []
            for order in ("C", "F"):
                for spacing in SPACINGS:
                    for level in levels_of(field):
                        with self.subTest(seed=seed, order=order, spacing=spacing, level=level):
                            self.check_bound(in_order(field, order), level, spacing)
                            v, f, *_ = warpcubes.marching_cubes(in_order(field, order), level, warp=False)
                            plain_b.append(mc.triangle_b(v, f).max())
            # Without warping the bound does not hold: the check above can fail.
            self.assertGreater(max(plain_b), 1.5)

    def test_closed_sphere_stays_a_sphere(self):
        x, y, z = np.meshgrid(*[np.arange(n, dtype=np.float64) for n in SHAPE], indexing="ij")
        field = 7.3 - np.sqrt((x - 8.6) ** 2 + (y - 10.1) ** 2 + (z - 12.4) ** 2)
        for order in ("C", "F"):
            for topology in ("classic", "mc33"):
                with self.subTest(order=order, topology=topology):
                    verts, faces, q = self.check_bound(in_order(field, order), 0.0, topology=topology)
                    edges = np.sort(np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]]), axis=1)
                    unique, counts = np.unique(edges, axis=0, return_counts=True)
                    self.assertTrue((counts == 2).all())  # closed, every edge in two triangles
                    used = len(np.unique(faces))
                    self.assertEqual(used - len(unique) + len(faces), 2)  # Euler characteristic of a sphere
                    self.assertTrue(q["closed"] and q["manifold"] and q["oriented"])
                    self.assertEqual(q["genus"], 0)
                    radius = np.linalg.norm(verts - [8.6, 10.1, 12.4], axis=1)
                    self.assertLess(np.abs(radius - 7.3).max(), 0.5)

    def test_close_border_caps_a_ball_cut_by_the_arrays_faces(self):
        x, y, z = np.meshgrid(*[np.arange(n, dtype=np.float64) for n in SHAPE], indexing="ij")
        field = 8.0 - np.sqrt((x - 2.6) ** 2 + (y - 10.1) ** 2 + (z - 12.4) ** 2)  # cut by the face x = 0
        spacing = (0.5, 1.0, 2.0)
        for order in ("C", "F"):
            with self.subTest(order=order):
                open_verts, open_faces, *_ = warpcubes.marching_cubes(in_order(field, order), 0.0, spacing=spacing)
                self.assertFalse(warpcubes.quality(open_verts, open_faces)["closed"])
                verts, faces, normals, values = warpcubes.marching_cubes(
                    in_order(field, order), 0.0, spacing=spacing, close_border=True)
                edges = np.sort(np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]]), axis=1)
                unique, counts = np.unique(edges, axis=0, return_counts=True)
                self.assertTrue((counts == 2).all())  # closed
                self.assertEqual(len(np.unique(faces)) - len(unique) + len(faces), 2)  # a sphere's Euler characteristic
                index = verts / np.asarray(spacing)
                self.assertLessEqual(mc.triangle_b(index, faces).max(), 1.5)
                # Within the array but for the cap, half a sample before x = 0.
                self.assertGreaterEqual(index.min(), -0.5 - 1e-6)
                self.assertAlmostEqual(index[:, 0].min(), -0.5, delta=0.05)
                self.assertEqual(len(normals), len(verts))
                self.assertEqual(len(values), len(verts))

    def test_largest_component_keeps_the_piece_with_most_faces(self):
        x, y, z = np.meshgrid(*[np.arange(n, dtype=np.float64) for n in (20, 20, 32)], indexing="ij")
        big = 6.0 - np.sqrt((x - 9.5) ** 2 + (y - 9.7) ** 2 + (z - 20.2) ** 2)
        small = 3.0 - np.sqrt((x - 9.3) ** 2 + (y - 9.6) ** 2 + (z - 5.1) ** 2)
        field = np.maximum(big, small)
        verts, faces, *_ = warpcubes.marching_cubes(field, 0.0)
        self.assertEqual(warpcubes.quality(verts, faces)["components"], 2)
        one, one_faces, normals, values = warpcubes.marching_cubes(field, 0.0, largest_component=True)
        self.assertEqual(warpcubes.quality(one, one_faces)["components"], 1)
        self.assertGreater(one[:, 2].min(), 12.0)  # the big ball's
        self.assertEqual(len(np.unique(one_faces)), len(one))  # no vertex left unused
        self.assertEqual(len(normals), len(one))
        self.assertEqual(len(values), len(one))
        # A size between the two pieces' keeps the same piece; one above both keeps none.
        small_faces = len(faces) - len(one_faces)
        kept = warpcubes.marching_cubes(field, 0.0, min_component=small_faces + 1)
        np.testing.assert_array_equal(kept[1], one_faces)
        empty = warpcubes.marching_cubes(field, 0.0, min_component=len(faces) + 1)
        self.assertEqual(len(empty[1]), 0)
        with self.assertRaises(ValueError):
            warpcubes.marching_cubes(field, 0.0, min_component=-1)

    def test_threads_do_not_change_the_mesh(self):
        field = mc.smooth_field(SHAPE, seed=24)
        one = warpcubes.marching_cubes(field, 0.1, threads=1)
        two = warpcubes.marching_cubes(field, 0.1, threads=2)
        for a, b in zip(one, two):
            np.testing.assert_array_equal(a, b)


class Options(unittest.TestCase):
    def test_step_size_meshes_every_nth_sample(self):
        field = mc.smooth_field((25, 21, 29), seed=31)
        spacing = (0.5, 1.0, 1.5)
        got = warpcubes.marching_cubes(field, 0.2, spacing=spacing, step_size=2, warp=False)
        want = warpcubes.marching_cubes(np.ascontiguousarray(field[::2, ::2, ::2]), 0.2,
                                        spacing=tuple(2 * h for h in spacing), warp=False)
        for a, b in zip(got, want):
            np.testing.assert_array_equal(a, b)

    def test_method_does_not_change_the_mesh(self):
        field = mc.smooth_field(SHAPE, seed=32)
        a = warpcubes.marching_cubes(field, 0.3, method="lewiner")
        b = warpcubes.marching_cubes(field, 0.3, method="lorensen")
        for x, y in zip(a, b):
            np.testing.assert_array_equal(x, y)

    def test_allow_degenerate(self):
        # Integer samples equal to the level put several vertices on the same sample point.
        field = mc.smooth_field(SHAPE, seed=33)
        volume = np.round(field * 3).astype(np.int16)
        v, f, n, val = warpcubes.marching_cubes(volume, 1.0, warp=False, allow_degenerate=True)
        p = v[f]
        degenerate = ((p[:, 0] == p[:, 1]).all(1) | (p[:, 1] == p[:, 2]).all(1) | (p[:, 0] == p[:, 2]).all(1))
        self.assertGreater(degenerate.sum(), 0)
        v2, f2, n2, val2 = warpcubes.marching_cubes(volume, 1.0, warp=False)
        p2 = v2[f2]
        self.assertFalse(((p2[:, 0] == p2[:, 1]).all(1) | (p2[:, 1] == p2[:, 2]).all(1) |
                          (p2[:, 0] == p2[:, 2]).all(1)).any())
        self.assertEqual(len(f2), len(f) - degenerate.sum())
        self.assertEqual(len(np.unique(v2, axis=0)), len(np.unique(v, axis=0)))
        self.assertEqual((len(v2), 3), n2.shape)
        self.assertEqual((len(v2),), val2.shape)


if __name__ == "__main__":
    unittest.main()
