#!/usr/bin/env bash
# Real scans from Debian packages (mricron-data, insighttoolkit5-examples, invesalius-examples,
# libvolpack1-dev, python3-pydicom for its RT dose file): each is meshed with warping and must meet the bound, stay manifold and oriented,
# and keep plain Marching Cubes' Euler characteristic less the dropped bubbles.
# Usage: real_scans.sh WARPCUBES WORKDIR. Exit 77 (skipped) when none of the packages is installed.
set -euo pipefail
cli=$1
work=$2
rm -rf "$work" && mkdir -p "$work"

ch2=/usr/share/mricron/templates/ch2.nii.gz
aal=/usr/share/mricron/templates/aal.nii.gz
itk=/usr/share/doc/insighttoolkit5-examples/examples/Data/KmeansTest_T1UCharRaw.nii.gz
ct=/usr/share/doc/invesalius-examples/examples/Cranium.inv3
den=/usr/share/doc/libvolpack1-dev/examples/brainsmall.den
rtdose=/usr/lib/python3/dist-packages/pydicom/data/test_files/rtdose.dcm

cases=()
# ch2 is read as NIfTI directly: its sform gives 1 mm spacing and the origin.
if [ -f "$ch2" ]; then
    cases+=("ch2-skin|$ch2 --iso 50")
fi
# The AAL atlas is a label map (116 regions): the hippocampi, parahippocampal gyri and amygdalae
# (labels 37-42) as they are, on the voxels' faces, and smoothed.
if [ -f "$aal" ]; then
    cases+=("aal-mesial-temporal|$aal --label 37,38,39,40,41,42"
            "aal-mesial-temporal-smooth|$aal --label 37,38,39,40,41,42 --smooth 1")
fi
# This T1's sform swaps the y and z axes (the geometry check below reads it as NIfTI); a detached
# NRRD header reads the samples in place, in index space with the header's pixdim.
if [ -f "$itk" ]; then
    printf 'NRRD0004\ntype: short\ndimension: 3\nsizes: 128 128 62\nspacings: 2 2 3\nendian: little\nencoding: gzip\nbyte skip: 352\ndata file: %s\n' "$itk" >"$work/t1.nhdr"
    cases+=("t1-anisotropic|$work/t1.nhdr --iso 45" "t1-permuted|$itk --iso 45")
fi
# The InVesalius project is a gzipped tar; its matrix.dat holds the CT in int16 Hounsfield units.
if [ -f "$ct" ] && tar -xzf "$ct" -C "$work" --strip-components=1 --wildcards '*/matrix.dat' 2>/dev/null; then
    printf 'NRRD0004\ntype: short\ndimension: 3\nsizes: 256 256 108\nspacings: 0.9570312 0.9570312 1.5\nendian: little\nencoding: raw\ndata file: matrix.dat\n' >"$work/ct.nhdr"
    # The head is cut by the scan's first and last slices: open there, closed with --close-border.
    cases+=("ct-bone|$work/ct.nhdr --iso 226" "ct-skin|$work/ct.nhdr --iso -400"
            "ct-skin-closed|$work/ct.nhdr --iso -400 --close-border"
            "ct-bone-largest-closed|$work/ct.nhdr --iso 226 --close-border --largest-component"
            "ct-skin-smooth|$work/ct.nhdr --iso -400 --smooth 1")
fi
# VolPack's example brain: a 62-byte header, then 128x128x84 u8 samples.
if [ -f "$den" ]; then
    cases+=("brainsmall|$den --dims 128,128,84 --type u8 --header-bytes 62 --iso 30")
fi
# A real CT series from pydicom's test data (python3-pydicom): five 16x16 slices, 0.488 mm pixels,
# 2.5 mm apart, read from its folder as a DICOM series.
ct5n=/usr/lib/python3/dist-packages/pydicom/data/test_files/dicomdirtests/98892001/CT5N
if [ -d "$ct5n" ]; then
    cases+=("pydicom-ct-series|$ct5n --iso -400")
fi
if [ ${#cases[@]} -eq 0 ] && [ ! -f "$rtdose" ]; then
    echo "skipped: no real scan package installed"
    exit 77
fi

passed=0
failed=0
for c in "${cases[@]}"; do
    name=${c%%|*}
    args=${c#*|}
    # shellcheck disable=SC2086
    if ! "$cli" extract $args -o "$work/$name.ply" --stats "$work/$name.json" --quiet; then
        echo "FAIL $name: warpcubes exited non-zero"
        failed=$((failed + 1))
        continue
    fi
    if /usr/bin/python3 - "$work/$name.json" "$name" <<'PY'; then passed=$((passed + 1)); else failed=$((failed + 1)); fi
import json, sys
s = json.load(open(sys.argv[1]))
q, b, w = s["quality"], s["quality_before_warp"], s["warp"]
problems = []
if q["b_max"] is None or q["b_max"] > 1.5: problems.append(f"max B {q['b_max']}")
if q["min_angle_deg"] < 19.4712: problems.append(f"min angle {q['min_angle_deg']}")
if q["shortest_edge"] < 0.4: problems.append(f"shortest edge {q['shortest_edge']}")
if q["zero_area"]: problems.append(f"{q['zero_area']} zero-area triangles")
if q["non_manifold_edges"] or q["non_manifold_vertices"]: problems.append("not manifold")
if q["inconsistently_oriented_edges"]: problems.append("orientation")
if b["boundary_edges"] == 0 and q["boundary_edges"]: problems.append("opened a closed surface")
if sys.argv[2].endswith("-closed") and (not s["close_border"] or q["boundary_edges"] or b["boundary_edges"]):
    problems.append("not closed at the border")
c = s.get("components")
if c is None:
    if q["euler_characteristic"] != b["euler_characteristic"] - w["bubbles_euler"]: problems.append("Euler characteristic")
elif q["components"] != c["kept"] or (c["largest_only"] and (q["components"] != 1 or q["triangles"] != c["largest_triangles"])):
    problems.append(f"pieces: {q['components']} left, {c['kept']} of {c['found']} kept")
if s["triangles"] < (100 if s["dims"][0] * s["dims"][1] * s["dims"][2] < 10000 else 10000): problems.append("too few triangles")
print(("ok  " if not problems else "FAIL"), sys.argv[2], s["dims"], "spacing", s["spacing"], f"{s['triangles']} triangles",
      f"max B {q['b_max']:.6f} (plain MC {b['b_max']}), min angle {q['min_angle_deg']:.4f}, chi {b['euler_characteristic']} -> {q['euler_characteristic']} ({w['bubbles_dropped']} bubbles)",
      f"extract {s['timings_s']['extract']:.2f} s, warp {s['timings_s']['warp']:.2f} s", "; ".join(problems))
sys.exit(1 if problems else 0)
PY
done
# NIfTI geometry, with the header read independently by nibabel: every vertex of the plain Marching
# Cubes mesh, taken back to voxel indices through nibabel's affine, lies on a grid edge where the
# samples' linear interpolation is the iso value, and the triangles face toward decreasing values
# in world space; the mesh spans the thresholded region's extent. So spacing, origin and the
# orientation (the ITK T1's sform swaps the y and z axes and flips x) are honoured.
nibdata=/usr/lib/python3/dist-packages/nibabel/tests/data
geometry=()
[ -f "$ch2" ] && geometry+=("ch2|$ch2|50|$work/ch2-geometry.ply|-")
[ -f "$itk" ] && geometry+=("itk-t1-permuted|$itk|45|$work/itk-t1.ply|-")
# The same T1 and ch2 given in LPS (--space lps): the affine then has x and y negated, and the file
# must say so.
[ -f "$itk" ] && geometry+=("itk-t1-in-lps|$itk|45|$work/itk-t1-lps.ply|-|lps")
[ -f "$ch2" ] && geometry+=("ch2-in-lps|$ch2|50|$work/ch2-lps.ply|-|lps")
for f in anatomical.nii reoriented_anat_moved.nii; do
    [ -f "$nibdata/$f" ] && geometry+=("$f|$nibdata/$f|auto|$work/$f.ply|-")
done
# nibabel's example4d: two volumes of an oblique EPI series (its sform turned about x); the second.
[ -f "$nibdata/example4d.nii.gz" ] && geometry+=("example4d-frame1|$nibdata/example4d.nii.gz|auto|$work/example4d.ply|1")
# FreeSurfer MGZ: nibabel's own test file (two frames of a 3x4x5 grid whose axes are neither unit
# nor perpendicular; the second frame), and the T1, ch2 and example4d above written as .mgz by
# nibabel (voxel sizes, direction cosines and centre, big-endian samples), checked the same way.
[ -f "$nibdata/test.mgz" ] && geometry+=("nibabel-test-mgz-frame1|$nibdata/test.mgz|auto|$work/test-mgz.ply|1")
if /usr/bin/python3 -c 'import nibabel, numpy' 2>/dev/null; then
    /usr/bin/python3 - "$work" "$itk" "$ch2" "$nibdata/example4d.nii.gz" <<'PY'
import os, sys
import nibabel as nib
import numpy as np
work = sys.argv[1]
for source, name in zip(sys.argv[2:], ("itk-t1", "ch2", "example4d")):
    if not os.path.exists(source):
        continue
    img = nib.load(source)
    data = np.asarray(img.dataobj)
    if data.dtype not in (np.uint8, np.int16, np.int32, np.float32):
        data = data.astype(np.float32)
    nib.save(nib.MGHImage(data, img.affine), os.path.join(work, name + ".mgz"))
    # The NIfTI-1 and NIfTI-2 two-file forms: a .hdr and an .img (both gzip-compressed for ch2).
    nib.save(nib.Nifti1Pair(data, img.affine), os.path.join(work, name + "-pair" + (".hdr.gz" if name == "ch2" else ".hdr")))
    nib.save(nib.Nifti2Pair(data, img.affine), os.path.join(work, name + "-pair2.img"))
PY
    [ -f "$work/itk-t1.mgz" ] && geometry+=("itk-t1-mgz|$work/itk-t1.mgz|45|$work/itk-t1-mgz.ply|-")
    [ -f "$work/ch2.mgz" ] && geometry+=("ch2-mgz|$work/ch2.mgz|50|$work/ch2-mgz.ply|-")
    [ -f "$work/example4d.mgz" ] && geometry+=("example4d-mgz-frame1|$work/example4d.mgz|auto|$work/example4d-mgz.ply|1")
    [ -f "$work/itk-t1-pair.hdr" ] && geometry+=("itk-t1-pair|$work/itk-t1-pair.hdr|45|$work/itk-t1-pair.ply|-"
                                                 "itk-t1-pair2-by-img|$work/itk-t1-pair2.img|45|$work/itk-t1-pair2.ply|-")
    [ -f "$work/ch2-pair.hdr.gz" ] && geometry+=("ch2-pair-gz|$work/ch2-pair.hdr.gz|50|$work/ch2-pair.ply|-")
    [ -f "$work/example4d-pair.hdr" ] && geometry+=("example4d-pair-frame1|$work/example4d-pair.hdr|auto|$work/example4d-pair.ply|1")
fi
if [ ${#geometry[@]} -gt 0 ] && /usr/bin/python3 -c 'import nibabel, numpy' 2>/dev/null; then
    for g in "${geometry[@]}"; do
        IFS='|' read -r name file iso ply frame space <<<"$g"
        space=${space:--}
        if [ ! -f "$ply" ]; then
            isoargs=()
            [ "$iso" != auto ] && isoargs=(--iso "$iso")
            [ "$frame" != - ] && isoargs+=(--frame "$frame")
            [ "$space" != - ] && isoargs+=(--space "$space")
            if ! "$cli" extract "$file" "${isoargs[@]}" --no-warp -o "$ply" --quiet; then
                echo "FAIL geometry $name: warpcubes exited non-zero"
                failed=$((failed + 1))
                continue
            fi
        fi
        if /usr/bin/python3 - "$file" "$ply" "$iso" "$name" "$frame" "$space" <<'PY'; then passed=$((passed + 1)); else failed=$((failed + 1)); fi
import sys
import nibabel as nib
import numpy as np
path, ply, iso, name, frame, space = sys.argv[1:7]
img = nib.load(path)
data = np.asarray(img.dataobj, dtype=np.float64)
if frame != "-":
    data = data[..., int(frame)]
if iso == "auto":
    iso = (np.nanmin(data) + np.nanmax(data)) / 2
else:
    iso = float(iso)
a = img.affine
if space == "lps":
    a = np.diag([-1.0, -1.0, 1.0, 1.0]) @ a  # RAS to LPS: x and y the other way
dims = np.array(data.shape[:3])
blob = open(ply, "rb").read()
end = blob.index(b"end_header\n") + len(b"end_header\n")
header = blob[:end].decode().splitlines()
nv = int([l.split()[2] for l in header if l.startswith("element vertex")][0])
nf = int([l.split()[2] for l in header if l.startswith("element face")][0])
v = np.frombuffer(blob, "<f4", 3 * nv, end).reshape(nv, 3).astype(np.float64)
faces = np.frombuffer(blob, np.dtype([("n", "u1"), ("i", "<i4", 3)]), nf, end + 12 * nv)["i"]
problems = []
# The frame the file names, as 3D Slicer reads it.
wanted = "comment SPACE=" + ("LPS" if space == "lps" else "RAS")
if wanted not in header:
    problems.append(f"the header does not say '{wanted}'")
# Back to voxel indices through the header's affine.
ijk = (v - a[:3, 3]) @ np.linalg.inv(a[:3, :3]).T
scale = np.abs(v).max() * 1e-6 / np.abs(np.linalg.svd(a[:3, :3], compute_uv=False)).min() + 1e-4
off_grid = np.abs(ijk - np.round(ijk))
on_edge = (off_grid < scale).sum(1) >= 2
if not on_edge.all():
    problems.append(f"{(~on_edge).sum()} of {nv} vertices are not on a grid edge")
if (ijk.min(0) < -scale).any() or (ijk.max(0) > dims - 1 + scale).any():
    problems.append("mesh leaves the volume")
# The samples' linear interpolation along each vertex's edge is the iso value there.
lo = np.clip(np.floor(ijk + scale), 0, dims - 1).astype(int)
axis = np.argmax(off_grid, 1)
t = off_grid[np.arange(nv), axis] * 0 + (ijk[np.arange(nv), axis] - lo[np.arange(nv), axis])
hi = lo.copy()
hi[np.arange(nv), axis] = np.minimum(lo[np.arange(nv), axis] + 1, dims[axis] - 1)
f0 = data[lo[:, 0], lo[:, 1], lo[:, 2]]
f1 = data[hi[:, 0], hi[:, 1], hi[:, 2]]
value = f0 + t * (f1 - f0)
tolerance = 1e-3 * max(1.0, np.nanmax(np.abs(data)))
bad_value = np.abs(value - iso) > tolerance
if bad_value.any():
    problems.append(f"{bad_value.sum()} vertices where the interpolated sample is not the iso value")
# Orientation: a vertex's grid edge crosses its triangle's plane there, from the inside sample to
# the outside one; facing toward decreasing values, the world normal has a positive part along
# that edge's world direction (zero only where the edge lies in the plane) for every vertex.
p0, p1, p2 = v[faces[:, 0]], v[faces[:, 1]], v[faces[:, 2]]
normal = np.cross(p1 - p0, p2 - p0)
step = np.zeros((nv, 3))
step[np.arange(nv), axis] = np.where(f0 >= iso, 1.0, -1.0)
edge_world = step @ a[:3, :3].T
along = np.einsum("tij,tj->ti", edge_world[faces], normal)
size = np.linalg.norm(normal, axis=1)[:, None] * np.linalg.norm(edge_world[faces], axis=2)
# (A vertex on a sample, where several edges meet, has no one edge: it is not counted.)
inner = (off_grid < scale).sum(1) == 2
against = ((along < -1e-3 * size) & inner[faces]).any(1)
outward = 1.0 - against.mean()
if against.any():
    problems.append(f"{against.sum()} of {nf} triangles face toward increasing values")
# The mesh spans the region of samples >= iso (to one voxel).
inside = np.argwhere(data >= iso)
if (np.abs(ijk.min(0) - inside.min(0)) > 1 + scale).any() or (np.abs(ijk.max(0) - inside.max(0)) > 1 + scale).any():
    problems.append(f"mesh spans voxels {ijk.min(0)}..{ijk.max(0)}, the region {inside.min(0)}..{inside.max(0)}")
print(("ok  " if not problems else "FAIL"), "geometry", name, "dims", dims.tolist(), "affine", np.round(a[:3], 3).tolist(),
      f"{nv} vertices on edges, {outward:.4f} of the triangles face out", "; ".join(problems))
sys.exit(1 if problems else 0)
PY
    done
fi
# An axis-aligned or permuted NIfTI written as .mgz or as a .hdr/.img pair by nibabel (its affine
# exact in float) gives the same mesh, byte for byte past the header.
for pair in "ch2-geometry.ply|ch2-mgz.ply" "itk-t1.ply|itk-t1-mgz.ply" "ch2-geometry.ply|ch2-pair.ply" \
            "itk-t1.ply|itk-t1-pair.ply" "itk-t1.ply|itk-t1-pair2.ply" "example4d.ply|example4d-pair.ply"; do
    a=$work/${pair%|*}
    b=$work/${pair#*|}
    [ -f "$a" ] && [ -f "$b" ] || continue
    if cmp -s <(sed '1,/^end_header$/d' "$a") <(sed '1,/^end_header$/d' "$b"); then
        echo "ok   ${pair#*|} equals ${pair%|*} past the header"
        passed=$((passed + 1))
    else
        echo "FAIL ${pair#*|} differs from ${pair%|*}"
        failed=$((failed + 1))
    fi
done
# A real multi-frame DICOM (RT dose, 10x10 pixels of 10 mm, 15 frames 5 mm apart, DoseGridScaling):
# the mesh's world bounding box must equal that of the edge crossings computed here from pydicom's
# pixels, placed by the file's own position, pixel spacing and frame offsets.
if [ -f "$rtdose" ] && "$cli" extract "$rtdose" --iso 1.0 --no-warp -o "$work/rtdose.off" --quiet; then
    if /usr/bin/python3 - "$rtdose" "$work/rtdose.off" <<'PY'; then passed=$((passed + 1)); else failed=$((failed + 1)); fi
import sys
import numpy as np
import pydicom
d = pydicom.dcmread(sys.argv[1])
v = d.pixel_array.astype(float) * float(d.DoseGridScaling)  # [frame][row][column]
ipp = [float(c) for c in d.ImagePositionPatient]
dy, dx = (float(c) for c in d.PixelSpacing)
z = [ipp[2] + float(o) for o in d.GridFrameOffsetVector]
iso, pts = 1.0, []
for k in range(v.shape[0]):
    for j in range(v.shape[1]):
        for i in range(v.shape[2]):
            for dk, dj, di in ((0, 0, 1), (0, 1, 0), (1, 0, 0)):
                k2, j2, i2 = k + dk, j + dj, i + di
                if k2 >= v.shape[0] or j2 >= v.shape[1] or i2 >= v.shape[2]: continue
                a, b = v[k, j, i], v[k2, j2, i2]
                if (a >= iso) == (b >= iso): continue
                t = (iso - a) / (b - a)
                p0 = (ipp[0] + i * dx, ipp[1] + j * dy, z[k])
                p1 = (ipp[0] + i2 * dx, ipp[1] + j2 * dy, z[k2])
                pts.append([p0[c] + t * (p1[c] - p0[c]) for c in range(3)])
pts = np.array(pts)
words = " ".join(l.split("#")[0] for l in open(sys.argv[2])).split()
nv = int(words[1])
mesh = np.array(words[4 : 4 + 3 * nv], dtype=float).reshape(nv, 3)
err = max(np.abs(mesh.min(0) - pts.min(0)).max(), np.abs(mesh.max(0) - pts.max(0)).max())
ok = nv == len(pts) and err < 1e-3
print("ok  " if ok else "FAIL", "rtdose (DICOM multi-frame)", f"{nv} vertices ({len(pts)} crossings),",
      "world box", np.round(mesh.min(0), 3).tolist(), "to", np.round(mesh.max(0), 3).tolist(), f"(error {err:.2g})")
sys.exit(0 if ok else 1)
PY
elif [ -f "$rtdose" ]; then
    echo "FAIL rtdose: warpcubes exited non-zero"
    failed=$((failed + 1))
fi
echo "$passed passed, $failed failed"
[ "$failed" -eq 0 ]
