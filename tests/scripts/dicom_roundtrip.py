#!/usr/bin/python3
"""DICOM round trip: a CT-like series written with pydicom and the same Hounsfield data written as
NRRD (header written here) must give the same mesh from `warpcubes extract --no-warp`, in world units.

Cases: axial slices stored as uint16 and int16 (RescaleIntercept -1024), an axial series with both
in-plane axes reversed (negative spacings), a coronal series (volume axes permuted onto the
patient axes) and an oblique one (turned in space, read with its own axis directions). Files are written in shuffled order under random names. Also checks the folder with two
series (an error without --series, the right one with it), a single .dcm path, and a time series
(each position three times: --frame N meshes phase N), and enhanced multi-frame images (frames
placed by their functional groups; one file of the axial series, one of three phases, and three
damaged ones).

Usage: dicom_roundtrip.py WARPCUBES WORKDIR. Exit 77 (skipped) without pydicom or numpy."""
import os
import random
import shutil
import subprocess
import sys

try:
    import numpy as np
    import pydicom
    from pydicom.dataset import Dataset, FileMetaDataset
    from pydicom.uid import ExplicitVRLittleEndian, generate_uid
except ImportError as e:
    print(f"skipped: {e}")
    sys.exit(77)

cli, work = sys.argv[1], sys.argv[2]
shutil.rmtree(work, ignore_errors=True)
os.makedirs(work)
rng = random.Random(7)

ROWS, COLS, SLICES = 20, 24, 14
PIXEL_SPACING = (0.7, 0.8)  # (between rows, between columns)
STEP = 1.25
ORIGIN = (-12.5, 30.25, -101.0)


def hounsfield():
    """HU[slice][row][column]: air, a soft-tissue ellipsoid and a bony ball inside it."""
    k, j, i = np.meshgrid(np.arange(SLICES), np.arange(ROWS), np.arange(COLS), indexing="ij")
    x, y, z = i * 0.8, j * 0.7, k * 1.25
    hu = np.full((SLICES, ROWS, COLS), -1000, dtype=np.int32)
    tissue = ((x - 9.5) / 8.0) ** 2 + ((y - 6.5) / 6.0) ** 2 + ((z - 8.0) / 7.0) ** 2 < 1
    bone = (x - 11.0) ** 2 + (y - 7.0) ** 2 + (z - 9.0) ** 2 < 3.5**2
    hu[tissue] = 40
    hu[bone] = 900
    noise = np.array([rng.randint(-30, 30) for _ in range(hu.size)]).reshape(hu.shape)
    return np.maximum(hu + noise, -1024)  # stored values (HU + 1024) stay >= 0


def write_series(folder, hu, stored_dtype, orientation, positions, series_uid, pixel_spacing=PIXEL_SPACING,
                 tags=None, first_instance=1):
    """One file per slice of hu, in shuffled order under random names; `tags` (a dict) are set on
    every file, and the instance numbers run from first_instance in the shuffled order."""
    os.makedirs(folder, exist_ok=True)
    order = list(range(len(positions)))
    rng.shuffle(order)
    for n, k in enumerate(order):
        meta = FileMetaDataset()
        meta.MediaStorageSOPClassUID = "1.2.840.10008.5.1.4.1.1.2"
        meta.MediaStorageSOPInstanceUID = generate_uid()
        meta.TransferSyntaxUID = ExplicitVRLittleEndian
        ds = Dataset()
        ds.file_meta = meta
        ds.is_little_endian, ds.is_implicit_VR = True, False
        ds.SOPClassUID = meta.MediaStorageSOPClassUID
        ds.SOPInstanceUID = meta.MediaStorageSOPInstanceUID
        ds.Modality = "CT"
        ds.SeriesInstanceUID = series_uid
        ds.StudyInstanceUID = "1.2.826.0.1.3680043.8.498.1"
        ds.InstanceNumber = first_instance + n
        ds.ImagePositionPatient = [f"{c:.6f}" for c in positions[k]]
        ds.ImageOrientationPatient = [f"{c:g}" for c in orientation]
        ds.PixelSpacing = [f"{pixel_spacing[0]:g}", f"{pixel_spacing[1]:g}"]
        ds.SliceThickness = f"{STEP:g}"
        ds.Rows, ds.Columns = hu.shape[1], hu.shape[2]
        ds.SamplesPerPixel = 1
        ds.PhotometricInterpretation = "MONOCHROME2"
        ds.BitsAllocated = ds.BitsStored = 16
        ds.HighBit = 15
        ds.PixelRepresentation = 1 if stored_dtype == np.int16 else 0
        ds.RescaleSlope = "1"
        ds.RescaleIntercept = "-1024"
        ds.PixelData = (hu[k] + 1024).astype(stored_dtype).tobytes()
        for name, value in (tags or {}).items():
            setattr(ds, name, value)
        ds.save_as(os.path.join(folder, f"img{rng.randrange(10**8):08d}.dcm"), write_like_original=False)


def write_enhanced(path, phases, orientation, positions, temporal=True):
    """One enhanced multi-frame CT image (per-frame functional groups, PS3.3 C.7.6.16) holding every
    slice of every phase, the frames in shuffled order: each frame's ImagePositionPatient in its
    PlanePositionSequence, its phase (from 1) as TemporalPositionIndex when `temporal`, orientation,
    pixel spacing and rescale shared."""
    frames = [(p, k) for p in range(len(phases)) for k in range(len(positions))]
    rng.shuffle(frames)
    meta = FileMetaDataset()
    meta.MediaStorageSOPClassUID = "1.2.840.10008.5.1.4.1.1.2.1"  # Enhanced CT Image Storage
    meta.MediaStorageSOPInstanceUID = generate_uid()
    meta.TransferSyntaxUID = ExplicitVRLittleEndian
    ds = Dataset()
    ds.file_meta = meta
    ds.is_little_endian, ds.is_implicit_VR = True, False
    ds.SOPClassUID = meta.MediaStorageSOPClassUID
    ds.SOPInstanceUID = meta.MediaStorageSOPInstanceUID
    ds.Modality = "CT"
    ds.SeriesInstanceUID = generate_uid()
    ds.StudyInstanceUID = "1.2.826.0.1.3680043.8.498.1"
    ds.InstanceNumber = 1
    ds.NumberOfFrames = len(frames)
    ds.Rows, ds.Columns = phases[0].shape[1], phases[0].shape[2]
    ds.SamplesPerPixel = 1
    ds.PhotometricInterpretation = "MONOCHROME2"
    ds.BitsAllocated = ds.BitsStored = 16
    ds.HighBit = 15
    ds.PixelRepresentation = 1
    measures, plane, rescale = Dataset(), Dataset(), Dataset()
    measures.PixelSpacing = [f"{PIXEL_SPACING[0]:g}", f"{PIXEL_SPACING[1]:g}"]
    measures.SliceThickness = f"{STEP:g}"
    plane.ImageOrientationPatient = [f"{c:g}" for c in orientation]
    rescale.RescaleIntercept, rescale.RescaleSlope, rescale.RescaleType = "-1024", "1", "HU"
    shared = Dataset()
    shared.PixelMeasuresSequence = [measures]
    shared.PlaneOrientationSequence = [plane]
    shared.PixelValueTransformationSequence = [rescale]
    ds.SharedFunctionalGroupsSequence = [shared]
    per_frame = []
    for p, k in frames:
        position, item = Dataset(), Dataset()
        position.ImagePositionPatient = [f"{c:.6f}" for c in positions[k]]
        item.PlanePositionSequence = [position]
        if temporal:
            content = Dataset()
            content.TemporalPositionIndex = p + 1
            item.FrameContentSequence = [content]
        per_frame.append(item)
    ds.PerFrameFunctionalGroupsSequence = per_frame
    ds.PixelData = b"".join((phases[p][k] + 1024).astype(np.int16).tobytes() for p, k in frames)
    ds.save_as(path, write_like_original=False)


def write_nrrd(path, array_zyx, directions, origin):
    """array_zyx[z][y][x] as a NRRD of shorts, x fastest, with space directions and origin."""
    dirs = " ".join("(" + ",".join(f"{c:.17g}" for c in d) + ")" for d in directions)
    header = (
        "NRRD0004\ntype: short\ndimension: 3\n"
        f"sizes: {array_zyx.shape[2]} {array_zyx.shape[1]} {array_zyx.shape[0]}\n"
        "space dimension: 3\n"
        f"space directions: {dirs}\n"
        "space origin: (" + ",".join(f"{c:.17g}" for c in origin) + ")\n"
        "endian: little\nencoding: raw\n\n"
    )
    with open(path, "wb") as f:
        f.write(header.encode())
        f.write(np.ascontiguousarray(array_zyx).astype("<i2").tobytes())


def read_off(path):
    with open(path) as f:
        words = " ".join(line.split("#")[0] for line in f).split()
    assert words[0] == "OFF", path
    nv, nf = int(words[1]), int(words[2])
    pos = np.array(words[4 : 4 + 3 * nv], dtype=float).reshape(nv, 3)
    faces = np.array(words[4 + 3 * nv :], dtype=int).reshape(nf, 4)
    assert (faces[:, 0] == 3).all()
    return pos, faces[:, 1:]


def extract(source, out, *extra):
    cmd = [cli, "extract", source, "--no-warp", "--iso", "200", "-o", out, "--quiet", *extra]
    r = subprocess.run(cmd, capture_output=True, text=True)
    if "built without DICOM support" in r.stderr:
        print("skipped: warpcubes was built without GDCM")
        sys.exit(77)
    if r.returncode != 0:
        print("FAIL:", " ".join(cmd), "->", r.returncode, r.stderr.strip())
        sys.exit(1)
    return read_off(out)


failures = []


def check(name, a, b):
    (pa, ta), (pb, tb) = a, b
    if pa.shape != pb.shape or ta.shape != tb.shape:
        failures.append(f"{name}: {len(pa)}/{len(ta)} vs {len(pb)}/{len(tb)} vertices/triangles")
        return
    worst = float(np.abs(pa - pb).max()) if len(pa) else 0.0
    if worst > 1e-4 or not (ta == tb).all() or len(ta) < 200:
        failures.append(f"{name}: max position difference {worst}, triangles equal {(ta == tb).all()}, {len(ta)} triangles")
        return
    print(f"ok   {name}: {len(pa)} vertices, {len(ta)} triangles, max position difference {worst:.3g}")


hu = hounsfield()
ox, oy, oz = ORIGIN
axial = [(ox, oy, oz + k * STEP) for k in range(SLICES)]
uid_u16, uid_i16 = generate_uid(), generate_uid()

# 1, 2: axial, rows along +x, columns along +y, slices along +z.
write_nrrd(f"{work}/axial.nrrd", hu, [(0.8, 0, 0), (0, 0.7, 0), (0, 0, STEP)], ORIGIN)
reference = extract(f"{work}/axial.nrrd", f"{work}/axial_nrrd.off")
# World bounding box of the mesh lies inside the volume's world box.
lo, hi = reference[0].min(axis=0), reference[0].max(axis=0)
box_hi = (ox + 0.8 * (COLS - 1), oy + 0.7 * (ROWS - 1), oz + STEP * (SLICES - 1))
if not all(ORIGIN[a] <= lo[a] and hi[a] <= box_hi[a] for a in range(3)):
    failures.append(f"axial mesh box {lo}..{hi} outside the volume {ORIGIN}..{box_hi}")
write_series(f"{work}/u16", hu, np.uint16, (1, 0, 0, 0, 1, 0), axial, uid_u16)
check("axial uint16 folder", reference, extract(f"{work}/u16", f"{work}/u16.off"))
write_series(f"{work}/i16", hu, np.int16, (1, 0, 0, 0, 1, 0), axial, uid_i16)
check("axial int16 folder", reference, extract(f"{work}/i16", f"{work}/i16.off"))
one_file = sorted(os.listdir(f"{work}/i16"))[3]
check("axial int16 via one .dcm", reference, extract(f"{work}/i16/{one_file}", f"{work}/i16_file.off"))

# The series in RAS (--space ras): DICOM's patient frame is LPS, so x and y change sign, the
# triangles stay (a half turn about z), and the file says so.
ras = extract(f"{work}/i16", f"{work}/i16_ras.off", "--space", "ras")
check("axial int16 folder in RAS", (reference[0] * np.array([-1.0, -1.0, 1.0]), reference[1]), ras)
with open(f"{work}/i16_ras.off") as f:
    if "# SPACE=RAS" not in f.read(200):
        failures.append("the RAS mesh of a DICOM series does not say SPACE=RAS")
with open(f"{work}/i16.off") as f:
    if "# SPACE=LPS" not in f.read(200):
        failures.append("the mesh of a DICOM series does not say SPACE=LPS")

# 3: rows along -x, columns along -y (normal still +z): negative spacings, same world mesh.
flipped_origin = (ox + 0.8 * (COLS - 1), oy + 0.7 * (ROWS - 1), oz)
flip = hu[:, ::-1, ::-1]
write_series(f"{work}/flipped", flip, np.int16, (-1, 0, 0, 0, -1, 0),
             [(flipped_origin[0], flipped_origin[1], oz + k * STEP) for k in range(SLICES)], generate_uid())
write_nrrd(f"{work}/flipped.nrrd", flip, [(-0.8, 0, 0), (0, -0.7, 0), (0, 0, STEP)], flipped_origin)
check("flipped in-plane axes", extract(f"{work}/flipped.nrrd", f"{work}/flipped_nrrd.off"),
      extract(f"{work}/flipped", f"{work}/flipped.off"))

# 4: coronal: slices along +y, image rows down -z, columns along +x (normal = row x column = +y).
# Volume axes: x = column (0.8), y = slice (step 0.7), z = row (spacing -1.25, from the top).
coronal_slices = np.stack([hu[::-1, s, :] for s in range(ROWS)])  # [slice][row][column]
top = oz + STEP * (SLICES - 1)
write_series(f"{work}/coronal", coronal_slices, np.int16, (1, 0, 0, 0, 0, -1),
             [(ox, oy + 0.7 * s, top) for s in range(ROWS)], generate_uid(), pixel_spacing=(STEP, 0.8))
write_nrrd(f"{work}/coronal.nrrd", np.transpose(coronal_slices, (1, 0, 2)),
           [(0.8, 0, 0), (0, 0.7, 0), (0, 0, -STEP)], (ox, oy, top))
coronal_ref = extract(f"{work}/coronal.nrrd", f"{work}/coronal_nrrd.off")
check("coronal series", coronal_ref, extract(f"{work}/coronal", f"{work}/coronal.off"))
# The same surface as the axial scan in world coordinates: every vertex has a twin within 1e-4.
pa, pb = reference[0], coronal_ref[0]
worst = 0.0
if len(pa) == len(pb):
    for n in range(0, len(pa), 256):
        d = np.sqrt(((pa[n : n + 256, None, :] - pb[None, :, :]) ** 2).sum(axis=2))
        worst = max(worst, float(d.min(axis=1).max()))
if len(pa) != len(pb) or worst > 1e-4:
    failures.append(f"coronal vs axial world vertices: {len(pa)} vs {len(pb)}, farthest twin {worst}")
else:
    print(f"ok   coronal and axial series give the same world vertices (farthest twin {worst:.3g})")

# 5: oblique: the axial series turned by R (0.3 rad about x, then 0.5 about z) about its origin:
# rows along R x, columns along R y, slices along R z. Turned back by R's transpose, its world
# vertices are the axial series' (to 1e-4), and the triangles keep their order and winding; a NRRD
# with the same space directions gives the same mesh.
cx, sx, cz, sz = np.cos(0.3), np.sin(0.3), np.cos(0.5), np.sin(0.5)
R = np.array([[cz, -sz, 0], [sz, cz, 0], [0, 0, 1]]) @ np.array([[1, 0, 0], [0, cx, -sx], [0, sx, cx]])
o = np.array(ORIGIN)
oblique_positions = [tuple(o + k * STEP * R[:, 2]) for k in range(SLICES)]
write_series(f"{work}/oblique", hu, np.int16, tuple(R[:, 0]) + tuple(R[:, 1]), oblique_positions, generate_uid())
oblique = extract(f"{work}/oblique", f"{work}/oblique.off")
turned_back = ((oblique[0] - o) @ R) + o
check("oblique series turned back", reference, (turned_back, oblique[1]))
write_nrrd(f"{work}/oblique.nrrd", hu, [tuple(0.8 * R[:, 0]), tuple(0.7 * R[:, 1]), tuple(STEP * R[:, 2])], ORIGIN)
check("oblique series and NRRD", extract(f"{work}/oblique.nrrd", f"{work}/oblique_nrrd.off"), oblique)

# Two series in one folder: an error naming both, unless --series picks one.
shutil.copytree(f"{work}/u16", f"{work}/mixed")
for name in os.listdir(f"{work}/i16"):
    shutil.copy(f"{work}/i16/{name}", f"{work}/mixed/i16_{name}")
r = subprocess.run([cli, "extract", f"{work}/mixed", "-o", f"{work}/mixed.off", "--quiet"], capture_output=True, text=True)
if r.returncode != 2 or uid_u16 not in r.stderr or uid_i16 not in r.stderr or os.path.exists(f"{work}/mixed.off"):
    failures.append(f"two series: exit {r.returncode}, stderr {r.stderr.strip()}")
check("--series picks one of two", reference, extract(f"{work}/mixed", f"{work}/mixed.off", "--series", uid_i16))

# A time series (cardiac phases, perfusion): each position three times in one series, the phases
# told apart by TemporalPositionIdentifier, else TriggerTime, else InstanceNumber (phase-major). The
# instance numbers run backward by phase where another tag decides, so that only the right key gives
# the right order. `--frame p` gives the mesh of phase p written as a series of its own.
phases = [hu + 160 * p for p in range(3)]  # the soft tissue crosses the iso value 200 from phase 1 on
for p in range(3):
    write_series(f"{work}/phase{p}", phases[p], np.int16, (1, 0, 0, 0, 1, 0), axial, generate_uid())
alone = [extract(f"{work}/phase{p}", f"{work}/phase{p}.off") for p in range(3)]
if len(alone[0][1]) == len(alone[1][1]) or len(alone[1][1]) == len(alone[2][1]):
    failures.append("the phases of the time series do not differ")
for case, tags, backward in (("TemporalPositionIdentifier", lambda p: {"TemporalPositionIdentifier": p + 1}, True),
                             ("TriggerTime", lambda p: {"TriggerTime": f"{120.5 * p:g}"}, True),
                             ("InstanceNumber", lambda p: {}, False)):
    folder = f"{work}/time_{case}"
    uid = generate_uid()
    for p in range(3):
        first = 1 + SLICES * ((2 - p) if backward else p)
        write_series(folder, phases[p], np.int16, (1, 0, 0, 0, 1, 0), axial, uid, tags=tags(p), first_instance=first)
    for p in range(3):
        check(f"time series by {case}, --frame {p}", alone[p],
              extract(folder, f"{work}/time_{case}_{p}.off", "--frame", str(p)))
    r = subprocess.run([cli, "extract", folder, "-o", f"{work}/time.off", "--quiet"], capture_output=True, text=True)
    if r.returncode != 2 or "a series of 3 volumes (each position 3 times): choose one with --frame N" not in r.stderr:
        failures.append(f"time series without --frame: exit {r.returncode}, stderr {r.stderr.strip()}")
    r = subprocess.run([cli, "info", folder, "--json"], capture_output=True, text=True)
    if r.returncode != 0 or '"volumes": 3' not in r.stdout:
        failures.append(f"info of the time series: exit {r.returncode}, {r.stdout.strip()[:200]} {r.stderr.strip()}")
# Enhanced multi-frame images: one file of all the slices, frames shuffled, each placed by its own
# position: the axial series' mesh; and one of the three phases, --frame p giving phase p's.
write_enhanced(f"{work}/enhanced.dcm", [hu], (1, 0, 0, 0, 1, 0), axial, temporal=False)
check("enhanced multi-frame image", reference, extract(f"{work}/enhanced.dcm", f"{work}/enhanced.off"))
write_enhanced(f"{work}/enhanced_phases.dcm", phases, (1, 0, 0, 0, 1, 0), axial)
for p in range(3):
    check(f"enhanced multi-frame phases, --frame {p}", alone[p],
          extract(f"{work}/enhanced_phases.dcm", f"{work}/enhanced_{p}.off", "--frame", str(p)))
# Damaged enhanced images: one line naming what is wrong, exit 2, no mesh.
def refused(name, change, fragment):
    ds = pydicom.dcmread(f"{work}/enhanced.dcm")
    change(ds)
    path = f"{work}/{name}.dcm"
    ds.save_as(path, write_like_original=False)
    r = subprocess.run([cli, "extract", path, "-o", f"{work}/{name}.off", "--quiet"], capture_output=True, text=True)
    if r.returncode != 2 or fragment not in r.stderr or r.stderr.count("\n") != 1 or os.path.exists(f"{work}/{name}.off"):
        failures.append(f"{name}: exit {r.returncode}, stderr {r.stderr.strip()}")
    else:
        print(f"ok   {name} refused: {r.stderr.strip()}")


def turn_frame(ds):
    plane = Dataset()
    plane.ImageOrientationPatient = ["0", "1", "0", "1", "0", "0"]
    ds.PerFrameFunctionalGroupsSequence[3].PlaneOrientationSequence = [plane]


def drop_position(ds):
    del ds.PerFrameFunctionalGroupsSequence[5].PlanePositionSequence


def rescale_frame(ds):
    rescale = Dataset()
    rescale.RescaleIntercept, rescale.RescaleSlope = "0", "2"
    ds.PerFrameFunctionalGroupsSequence[2].PixelValueTransformationSequence = [rescale]


refused("enhanced_turned_frame", turn_frame, "frames have different orientations")
refused("enhanced_unplaced_frame", drop_position, "frame 6 has no ImagePositionPatient")
refused("enhanced_rescaled_frame", rescale_frame, "different RescaleSlope or RescaleIntercept")

r = subprocess.run([cli, "extract", f"{work}/i16", "-o", f"{work}/past.off", "--frame", "1", "--quiet"],
                   capture_output=True, text=True)
if r.returncode != 2 or "--frame 1 is past the last volume" not in r.stderr:
    failures.append(f"--frame 1 of a 3D series: exit {r.returncode}, stderr {r.stderr.strip()}")

for f in failures:
    print("FAIL", f)
sys.exit(1 if failures else 0)
