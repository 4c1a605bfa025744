#!/usr/bin/python3
"""Round trip through independent writers: the same volume, with non-unit spacing and an origin, is
written as NRRD (header written here), NIfTI-1/2 and .nii.gz (nibabel, one with scl_slope), VTK
legacy binary and ASCII, MetaImage .mhd/.mha and XML ImageData .vti in every encoding (VTK's
writers) and a multi-page TIFF (tifffile).
Each file is meshed with `warpcubes extract FILE --no-warp`, and each mesh must equal the mesh of the
NRRD file: same vertex count, positions within 1e-4 world units, same triangles.

Usage: format_roundtrip.py WARPCUBES. Exit 77 (skipped) when numpy, or all of nibabel, vtk and
tifffile, are missing."""
import os
import shutil
import subprocess
import sys
import tempfile

try:
    import numpy as np
except ImportError:
    print("skipped: numpy is not installed")
    sys.exit(77)


def optional(name):
    try:
        return __import__(name)
    except ImportError:
        print(f"note: python module {name} is not installed; its cases are skipped")
        return None


nib = optional("nibabel")
vtk = optional("vtk")
tifffile = optional("tifffile")
if nib is None and vtk is None and tifffile is None:
    print("skipped: none of nibabel, vtk, tifffile is installed")
    sys.exit(77)

cli = sys.argv[1]
work = tempfile.mkdtemp(prefix="warpcubes_roundtrip_")
SPACING = (0.7, 1.3, 2.1)
ORIGIN = (-5.5, 3.25, 10.0)
ISO = "50.0625"
rng = np.random.default_rng(20240517)
# Array indexed [z, y, x]: C order is x fastest, as the volume is stored. Multiples of 1/8 print
# exactly in text formats.
FLOAT = (rng.integers(0, 800, size=(9, 11, 13)) / 8.0).astype(np.float32)
INT = rng.integers(0, 100, size=(9, 11, 13)).astype(np.int16)


def write_nrrd(path, data, spacing, origin):
    kind = {np.dtype(np.float32): "float", np.dtype(np.int16): "short"}[data.dtype]
    nz, ny, nx = data.shape
    directions = " ".join(f"({','.join(repr(spacing[a]) if b == a else '0' for b in range(3))})" for a in range(3))
    header = (f"NRRD0004\ntype: {kind}\ndimension: 3\nsizes: {nx} {ny} {nz}\nspace dimension: 3\n"
              f"space directions: {directions}\nspace origin: ({','.join(repr(o) for o in origin)})\n"
              f"endian: little\nencoding: raw\n\n")
    with open(path, "wb") as f:
        f.write(header.encode())
        f.write(data.astype(data.dtype.newbyteorder("<")).tobytes())


def read_ply(path):
    with open(path, "rb") as f:
        blob = f.read()
    end = blob.index(b"end_header\n") + len(b"end_header\n")
    counts = {}
    for line in blob[:end].decode().splitlines():
        w = line.split()
        if w and w[0] == "element":
            counts[w[1]] = int(w[2])
    nv, nf = counts["vertex"], counts["face"]
    vertices = np.frombuffer(blob, dtype="<f4", count=3 * nv, offset=end).reshape(nv, 3)
    faces = np.frombuffer(blob, dtype=np.dtype([("n", "u1"), ("i", "<i4", 3)]), count=nf, offset=end + 12 * nv)
    assert (faces["n"] == 3).all()
    return vertices.astype(np.float64), faces["i"].copy()


def mesh(path, iso=ISO):
    out = path + ".ply"
    r = subprocess.run([cli, "extract", path, "--no-warp", "--iso", iso, "-o", out, "--quiet"],
                       capture_output=True, text=True)
    if r.returncode != 0:
        raise RuntimeError(f"warpcubes exited {r.returncode}: {r.stderr.strip()}")
    return read_ply(out)


failures = 0
passed = 0


def compare(name, path, reference, shift=(0.0, 0.0, 0.0), iso=ISO):
    global failures, passed
    try:
        v, f = mesh(path, iso)
    except RuntimeError as e:
        print(f"FAIL {name}: {e}")
        failures += 1
        return
    rv, rf = reference
    problems = []
    if len(v) != len(rv):
        problems.append(f"{len(v)} vertices, reference {len(rv)}")
    elif len(rv) == 0:
        problems.append("empty mesh")
    else:
        err = np.abs(v - (rv - np.asarray(shift))).max()
        if err > 1e-4:
            problems.append(f"positions differ by up to {err:g}")
        if f.shape != rf.shape or not np.array_equal(f, rf):
            problems.append("triangles differ")
    if problems:
        failures += 1
        print(f"FAIL {name}: " + "; ".join(problems))
    else:
        passed += 1
        print(f"ok   {name}: {len(v)} vertices, {len(f)} triangles")


def affine(spacing, origin):
    a = np.diag([spacing[0], spacing[1], spacing[2], 1.0])
    a[:3, 3] = origin
    return a


ref_path = os.path.join(work, "reference.nrrd")
write_nrrd(ref_path, FLOAT, SPACING, ORIGIN)
reference = mesh(ref_path)

if nib is not None:
    xyz = FLOAT.transpose(2, 1, 0)  # nibabel indexes [i, j, k]
    for cls, name in ((nib.Nifti1Image, "nifti1.nii"), (nib.Nifti2Image, "nifti2.nii"),
                      (nib.Nifti1Image, "nifti1.nii.gz"), (nib.Nifti2Image, "nifti2.nii.gz")):
        img = cls(xyz, affine(SPACING, ORIGIN))
        img.set_sform(affine(SPACING, ORIGIN), code=1)
        p = os.path.join(work, name)
        img.to_filename(p)
        compare("nibabel " + name, p, reference)
    # Big-endian, qform only, with the x axis pointing the other way.
    flipped = (-SPACING[0], SPACING[1], SPACING[2])
    p_ref = os.path.join(work, "flipped.nrrd")
    write_nrrd(p_ref, FLOAT, flipped, ORIGIN)
    hdr = nib.Nifti1Header(endianness=">")
    img = nib.Nifti1Image(xyz.astype(">f4"), None, hdr)
    img.set_qform(affine(flipped, ORIGIN), code=1)
    img.set_sform(None, code=0)
    p = os.path.join(work, "qform_big_endian.nii")
    img.to_filename(p)
    compare("nibabel qform big-endian flipped x", p, mesh(p_ref))
    # Integers stored with scl_slope / scl_inter: the reference holds nibabel's scaled values.
    scaled = (INT.astype(np.float64) * 0.37 - 4.0).transpose(2, 1, 0)
    img = nib.Nifti1Image(scaled, affine(SPACING, ORIGIN))
    img.set_data_dtype(np.int16)
    p = os.path.join(work, "scaled.nii.gz")
    img.to_filename(p)
    back = nib.load(p)
    slope = float(back.dataobj.slope)
    p_ref = os.path.join(work, "scaled.nrrd")
    write_nrrd(p_ref, np.asarray(back.get_fdata(), dtype=np.float64).transpose(2, 1, 0).astype(np.float32),
               SPACING, ORIGIN)
    if not np.isfinite(slope) or slope in (0.0, 1.0):
        print(f"FAIL nibabel scl_slope: nibabel stored slope {slope}, the case does not test scaling")
        failures += 1
    else:
        compare(f"nibabel int16 with scl_slope {slope:.6g}", p, mesh(p_ref, "12.5"), iso="12.5")

if vtk is not None:
    from vtk.util import numpy_support

    image = vtk.vtkImageData()
    image.SetDimensions(FLOAT.shape[2], FLOAT.shape[1], FLOAT.shape[0])
    image.SetSpacing(*SPACING)
    image.SetOrigin(*ORIGIN)
    array = numpy_support.numpy_to_vtk(FLOAT.ravel(), deep=True)
    array.SetName("values")
    image.GetPointData().SetScalars(array)
    for file_type, name in ((vtk.VTK_BINARY, "binary.vtk"), (vtk.VTK_ASCII, "ascii.vtk")):
        w = vtk.vtkStructuredPointsWriter()
        w.SetInputData(image)
        w.SetFileType(file_type)
        p = os.path.join(work, name)
        w.SetFileName(p)
        w.Write()
        compare("vtkStructuredPointsWriter " + name, p, reference)
    for name, compression in (("compressed.mhd", True), ("plain.mhd", False), ("compressed.mha", True),
                              ("plain.mha", False)):
        w = vtk.vtkMetaImageWriter()
        w.SetInputData(image)
        p = os.path.join(work, name)
        w.SetFileName(p)
        w.SetCompression(compression)
        w.Write()
        compare("vtkMetaImageWriter " + name, p, reference)
    # VTK XML ImageData in every encoding its writer has: appended base64 and zlib (VTK's default),
    # appended raw, inline binary, ascii, uncompressed, UInt64 headers; plus an extent that does
    # not start at 0 (the same samples one step further along each axis) and a turned Direction.
    def write_vti(name, mode, encode, compress, header64=False, data=image):
        w = vtk.vtkXMLImageDataWriter()
        w.SetInputData(data)
        p = os.path.join(work, name)
        w.SetFileName(p)
        w.SetDataMode(mode)
        w.SetEncodeAppendedData(encode)
        if not compress:
            w.SetCompressorTypeToNone()
        if header64:
            w.SetHeaderTypeToUInt64()
        w.Write()
        return p

    for name, mode, encode, compress, header64 in (
            ("default.vti", 2, True, True, False), ("raw_zlib.vti", 2, False, True, False),
            ("raw.vti", 2, False, False, True), ("binary_zlib.vti", 1, True, True, False),
            ("binary.vti", 1, True, False, True), ("ascii.vti", 0, False, False, False)):
        compare("vtkXMLImageDataWriter " + name, write_vti(name, mode, encode, compress, header64), reference)
    # Many zlib blocks (VTK compresses 32 KiB at a time): a 40 x 41 x 42 float volume, 276 KB.
    big = (rng.integers(0, 800, size=(42, 41, 40)) / 8.0).astype(np.float32)
    big_nrrd = os.path.join(work, "big.nrrd")
    write_nrrd(big_nrrd, big, SPACING, ORIGIN)
    big_image = vtk.vtkImageData()
    big_image.SetDimensions(40, 41, 42)
    big_image.SetSpacing(*SPACING)
    big_image.SetOrigin(*ORIGIN)
    big_array = numpy_support.numpy_to_vtk(big.ravel(), deep=True)
    big_array.SetName("values")
    big_image.GetPointData().SetScalars(big_array)
    for name, mode, encode in (("big_base64.vti", 2, True), ("big_raw.vti", 2, False), ("big_binary.vti", 1, True)):
        compare("vtkXMLImageDataWriter 9 zlib blocks " + name, write_vti(name, mode, encode, True, data=big_image),
                mesh(big_nrrd))
    shifted = vtk.vtkImageData()
    shifted.DeepCopy(image)
    shifted.SetExtent(1, FLOAT.shape[2], 1, FLOAT.shape[1], 1, FLOAT.shape[0])
    shifted.SetOrigin(ORIGIN[0] - SPACING[0], ORIGIN[1] - SPACING[1], ORIGIN[2] - SPACING[2])
    compare("vtkXMLImageDataWriter extent from 1", write_vti("shifted.vti", 2, True, True, data=shifted), reference)
    # Turned by R: its vertices, turned back about the origin, are the reference's.
    c, s = np.cos(0.4), np.sin(0.4)
    R = np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])
    turned = vtk.vtkImageData()
    turned.DeepCopy(image)
    turned.SetDirectionMatrix(*R.ravel())
    tv, tf = mesh(write_vti("turned.vti", 2, True, True, data=turned))
    back = (tv - np.asarray(ORIGIN)) @ R + np.asarray(ORIGIN)
    rv, rf = reference
    err = np.abs(back - rv).max() if back.shape == rv.shape else np.inf
    if err > 1e-4 or not np.array_equal(tf, rf):
        print(f"FAIL vtkXMLImageDataWriter turned Direction: positions differ by {err:g} after turning back")
        failures += 1
    else:
        passed += 1
        print(f"ok   vtkXMLImageDataWriter turned Direction: {len(tv)} vertices, turned back within {err:.2g}")

    # A parallel writer's summary (.pvti) and its five piece files, which share their boundary
    # samples: VTK splits only what a source makes piece by piece, so its wavelet source, placed by
    # vtkImageChangeInformation; the mesh must be that of the same samples in one .vti.
    wavelet = vtk.vtkRTAnalyticSource()
    wavelet.SetWholeExtent(-10, 10, -8, 9, -7, 7)
    placed = vtk.vtkImageChangeInformation()
    placed.SetInputConnection(wavelet.GetOutputPort())
    placed.SetOutputSpacing(*SPACING)
    placed.SetOutputOrigin(*ORIGIN)
    pw = vtk.vtkXMLPImageDataWriter()
    pw.SetInputConnection(placed.GetOutputPort())
    pw.SetFileName(os.path.join(work, "wavelet.pvti"))
    pw.SetNumberOfPieces(5)
    pw.SetStartPiece(0)
    pw.SetEndPiece(4)
    pw.Write()
    ww = vtk.vtkXMLImageDataWriter()
    ww.SetInputConnection(placed.GetOutputPort())
    ww.SetFileName(os.path.join(work, "wavelet.vti"))
    ww.Write()
    with open(os.path.join(work, "wavelet.pvti")) as f:
        piece_count = f.read().count("<Piece ")
    if piece_count != 5:
        print(f"FAIL vtkXMLPImageDataWriter: {piece_count} pieces written, not 5")
        failures += 1
    compare("vtkXMLPImageDataWriter 5 pieces (wavelet)", os.path.join(work, "wavelet.pvti"),
            mesh(os.path.join(work, "wavelet.vti"), iso="150"), iso="150")

if tifffile is not None:
    # TIFF has no origin: compared with the reference moved to the origin.
    p = os.path.join(work, "imagej.tif")
    tifffile.imwrite(p, FLOAT, imagej=True, resolution=(1 / SPACING[0], 1 / SPACING[1]),
                     metadata={"spacing": SPACING[2], "unit": "mm", "axes": "ZYX"})
    compare("tifffile ImageJ float32 stack", p, reference, shift=ORIGIN)
    p_ref = os.path.join(work, "int.nrrd")
    write_nrrd(p_ref, INT, (1.0, 1.0, 1.0), (0.0, 0.0, 0.0))
    p = os.path.join(work, "int16.tiff")
    tifffile.imwrite(p, INT, compression="zlib")
    compare("tifffile int16 deflate stack", p, mesh(p_ref, "49.5"), iso="49.5")

shutil.rmtree(work, ignore_errors=True)
print(f"{passed} passed, {failures} failed")
sys.exit(1 if failures else 0)
