"""Checks shared by the Python tests, computed with numpy alone (independent of warpcubes)."""

import functools

import numpy as np


def smooth_field(shape, seed, smoothness=200.0):
    """Gaussian-smoothed white noise with unit standard deviation, float64, C order."""
    rng = np.random.default_rng(seed)
    noise = rng.standard_normal(shape)
    freqs = np.meshgrid(*[np.fft.fftfreq(n) for n in shape], indexing="ij")
    k2 = sum(f * f for f in freqs)
    field = np.real(np.fft.ifftn(np.fft.fftn(noise) * np.exp(-k2 * smoothness)))
    field /= field.std()
    return np.ascontiguousarray(field)


def grid_edges(verts, spacing, tol=1e-3):
    """The grid edge (i, j, k, axis) each vertex lies on, from its position alone.

    A Marching Cubes vertex has two integer index coordinates; the third is fractional and names the
    edge's axis and lower end. Returns an (V, 4) int64 array; raises AssertionError for a vertex
    that is not on a grid edge.
    """
    p = np.asarray(verts, dtype=np.float64) / np.asarray(spacing, dtype=np.float64)
    off = np.abs(p - np.round(p))
    axis = np.argmax(off, axis=1)
    keys = np.empty((len(p), 4), dtype=np.int64)
    for a in range(3):
        keys[:, a] = np.round(p[:, a])
    rows = np.arange(len(p))
    keys[rows, axis] = np.floor(p[rows, axis])
    keys[:, 3] = axis
    others = off.copy()
    others[rows, axis] = 0
    assert others.max(initial=0.0) < tol, "a vertex is not on a grid edge"
    return keys


def edge_index(keys):
    """Map from an edge key tuple to the vertex index; raises AssertionError on a repeated edge."""
    index = {tuple(k): i for i, k in enumerate(keys.tolist())}
    assert len(index) == len(keys), "two vertices on one grid edge"
    return index


def on_grid_edge(verts, spacing, tol=1e-3):
    """Boolean mask of the vertices having at least two integer index coordinates."""
    p = np.asarray(verts, dtype=np.float64) / np.asarray(spacing, dtype=np.float64)
    off = np.abs(p - np.round(p))
    return (off < tol).sum(axis=1) >= 2


def cubes_of_edge(key):
    """The cubes (lower corners) that have grid edge `key` = (i, j, k, axis)."""
    i, j, k, axis = key
    base = [i, j, k]
    others = [a for a in range(3) if a != axis]
    cubes = set()
    for d0 in (0, 1):
        for d1 in (0, 1):
            c = list(base)
            c[others[0]] -= d0
            c[others[1]] -= d1
            cubes.add(tuple(c))
    return cubes


def cube_boundaries(faces, keys):
    """Per cube, the directed edges (pairs of grid-edge keys) used once by the cube's triangles.

    The union of one cube's triangles is its isosurface polygon(s); its boundary does not depend on how
    the polygon was cut into triangles, but does on its orientation. Triangles whose cube is not unique
    are put under every candidate cube's key as a frozenset of candidates.
    """
    per_cube = {}
    for tri in np.asarray(faces).tolist():
        ks = [tuple(keys[v]) for v in tri]
        cubes = cubes_of_edge(ks[0]) & cubes_of_edge(ks[1]) & cubes_of_edge(ks[2])
        assert cubes, "a triangle spans more than one cube"
        cube = min(cubes) if len(cubes) == 1 else frozenset(cubes)
        directed = per_cube.setdefault(cube, {})
        for a, b in ((ks[0], ks[1]), (ks[1], ks[2]), (ks[2], ks[0])):
            if (b, a) in directed:
                del directed[(b, a)]
            else:
                directed[(a, b)] = True
    return {cube: set(edges) for cube, edges in per_cube.items()}


CORNERS = [(a, b, c) for a in (0, 1) for b in (0, 1) for c in (0, 1)]


def cube_codes(volume, level):
    """Per cube, the bit mask of its inside corners (value >= level); bit p is corner CORNERS[p]."""
    inside = np.asarray(volume) >= level
    n = np.array(inside.shape) - 1
    bits = np.stack([inside[a:a + n[0], b:b + n[1], c:c + n[2]] for a, b, c in CORNERS], axis=-1)
    return (bits.astype(np.int64) << np.arange(8)).sum(axis=-1)


def ambiguous_cubes(volume, level):
    """Lower corners of the cubes where Marching Cubes variants may choose different surfaces: a face
    has its inside corners (value >= level) on one diagonal and its outside corners on the other, or
    the inside or the outside corners form more than one group connected by cube edges. In every other
    cube the surface is one polygon, the same for every variant."""
    return set(map(tuple, np.argwhere(ambiguous_codes()[cube_codes(volume, level)]).tolist()))


def _differ(p, q):
    return sum(x != y for x, y in zip(CORNERS[p], CORNERS[q]))


def _groups(mask):
    """Number of groups of the corners in `mask` connected by cube edges."""
    seen, count = 0, 0
    for start in range(8):
        if not (mask >> start) & 1 or (seen >> start) & 1:
            continue
        count += 1
        stack = [start]
        seen |= 1 << start
        while stack:
            p = stack.pop()
            for q in range(8):
                if (mask >> q) & 1 and not (seen >> q) & 1 and _differ(p, q) == 1:
                    seen |= 1 << q
                    stack.append(q)
    return count


def _face_ambiguous(mask):
    on = lambda p: (mask >> p) & 1
    for axis in range(3):
        for side in (0, 1):
            quad = [p for p in range(8) if CORNERS[p][axis] == side]
            (a, b), (c, d) = [(p, q) for p in quad for q in quad if p < q and _differ(p, q) == 2]
            if on(a) == on(b) and on(c) == on(d) and on(a) != on(c):
                return True
    return False


@functools.lru_cache(maxsize=None)
def ambiguous_codes():
    """Per corner mask (0..255), whether the cube is ambiguous (see ambiguous_cubes)."""
    return np.array([_groups(c) > 1 or _groups(255 ^ c) > 1 or _face_ambiguous(c) for c in range(256)])


def triangle_b(verts, faces):
    """B = circumradius / shortest edge of every triangle, in double (inf for zero area)."""
    p = np.asarray(verts, dtype=np.float64)[np.asarray(faces)]
    e0 = np.linalg.norm(p[:, 1] - p[:, 2], axis=1)
    e1 = np.linalg.norm(p[:, 2] - p[:, 0], axis=1)
    e2 = np.linalg.norm(p[:, 0] - p[:, 1], axis=1)
    area = 0.5 * np.linalg.norm(np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]), axis=1)
    with np.errstate(divide="ignore", invalid="ignore"):
        radius = e0 * e1 * e2 / (4.0 * area)
        b = radius / np.minimum(np.minimum(e0, e1), e2)
    return np.where(area > 0, b, np.inf)


def face_normals(verts, faces):
    """Right-hand-rule normal of every face: cross(v1 - v0, v2 - v0)."""
    p = np.asarray(verts, dtype=np.float64)[np.asarray(faces)]
    return np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])


def trilinear_gradient(volume, points):
    """Gradient (index units) of the trilinear interpolant of central differences at index-space points,
    the way a reference gradient at a vertex is usually estimated."""
    vol = np.asarray(volume, dtype=np.float64)
    grads = np.gradient(vol)
    n = np.array(vol.shape)
    p = np.clip(np.asarray(points, dtype=np.float64), 0, n - 1)
    cell = np.minimum(np.floor(p).astype(np.int64), n - 2)
    frac = p - cell
    out = np.zeros_like(p)
    for a in (0, 1):
        for b in (0, 1):
            for c in (0, 1):
                w = ((frac[:, 0] if a else 1 - frac[:, 0]) * (frac[:, 1] if b else 1 - frac[:, 1]) *
                     (frac[:, 2] if c else 1 - frac[:, 2]))
                idx = (cell[:, 0] + a, cell[:, 1] + b, cell[:, 2] + c)
                for axis in range(3):
                    out[:, axis] += w * grads[axis][idx]
    return out
