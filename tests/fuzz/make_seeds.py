#!/usr/bin/python3
"""Writes the seed corpora in tests/fuzz/corpus/<harness>/: a few small well-formed inputs per
harness. Run with /usr/bin/python3 tests/fuzz/make_seeds.py."""
import base64
import gzip
import os
import struct
import zlib

HERE = os.path.dirname(os.path.abspath(__file__))


def put(harness, name, data):
    d = os.path.join(HERE, "corpus", harness)
    os.makedirs(d, exist_ok=True)
    with open(os.path.join(d, name), "wb") as f:
        f.write(data)


def ramp(n):
    return bytes((i * 37) % 256 for i in range(n))


def vti(array, appended=b"", root="", encoding="raw"):
    """A 3 x 3 x 3 VTK ImageData file around one DataArray element, with optional appended data."""
    text = ('<?xml version="1.0"?>\n<VTKFile type="ImageData" version="1.0" byte_order="LittleEndian" '
            f'header_type="UInt32"{root}>\n<ImageData WholeExtent="0 2 0 2 0 2" Origin="1 2 3" '
            'Spacing="0.5 1 2" Direction="0.6 0.8 0 -0.8 0.6 0 0 0 1">\n<Piece Extent="0 2 0 2 0 2">'
            f'<PointData Scalars="v">{array}</PointData></Piece>\n</ImageData>\n')
    if appended:
        text += f'<AppendedData encoding="{encoding}">\n_'
        return text.encode() + appended + b"\n</AppendedData>\n</VTKFile>\n"
    return (text + "</VTKFile>\n").encode()


def nrrd_header(fields):
    return ("NRRD0004\n" + "".join(f + "\n" for f in fields) + "\n").encode()


def vti_seeds():
    values = ramp(27)
    raw = struct.pack("<I", 27) + values
    block = zlib.compress(values)
    compressed = struct.pack("<4I", 1, 27, 27, len(block)) + block
    appended = '<DataArray type="UInt8" Name="v" format="appended" offset="0"/>'
    put("read_vti", "raw.vti", vti(appended, raw))
    put("read_vti", "base64_zlib.vti",
        vti(appended, base64.b64encode(compressed[:16]) + base64.b64encode(compressed[16:]),
            ' compressor="vtkZLibDataCompressor"', "base64"))
    put("read_vti", "ascii.vti",
        vti('<DataArray type="UInt8" Name="v" format="ascii">' + " ".join(map(str, values)) + "</DataArray>"))
    put("read_vti", "binary.vti",
        vti('<DataArray type="UInt8" Name="v" format="binary">' + base64.b64encode(raw).decode() + "</DataArray>"))


def mgh(type_code, dims, frames, data, good_ras=1, delta=(1, 1, 1),
        cosines=((1, 0, 0), (0, 1, 0), (0, 0, 1)), centre=(0, 0, 0), version=1):
    """A FreeSurfer MGH file: the 284-byte big-endian header, then `data`."""
    head = struct.pack(">7ih", version, *dims, frames, type_code, 0, good_ras)
    head += struct.pack(">15f", *delta, *(c for axis in cosines for c in axis), *centre)
    return head + bytes(284 - len(head)) + data


def main():
    vti_seeds()
    base = ["type: uchar", "dimension: 3", "sizes: 3 3 3"]
    put("read_nrrd", "raw.nrrd", nrrd_header(base + ["encoding: raw", "spacings: 1 2 0.5"]) + ramp(27))
    put("read_nrrd", "gzip.nrrd", nrrd_header(base + ["encoding: gzip"]) + gzip.compress(ramp(27)))
    put("read_nrrd", "short_be.nrrd",
        nrrd_header(["type: short", "dimension: 3", "sizes: 2 2 2", "encoding: raw", "endian: big",
                     "space: RAS", "space directions: (1,0,0) (0,-1,0) (0,0,2)", "space origin: (1,2,3)"]) +
        ramp(16))
    put("read_nrrd", "oblique.nrrd",
        nrrd_header(base + ["encoding: raw", "space: LPS",
                            "space directions: (0.8,0.6,0) (-0.6,0.8,0) (0,0.5,2)", "space origin: (1,2,3)"]) +
        ramp(27))
    put("read_nrrd", "four_d.nrrd",
        nrrd_header(["type: float", "dimension: 4", "sizes: 1 2 2 2", "encoding: raw", "byte skip: 4"]) +
        ramp(36))
    put("read_nrrd", "dwi_list.nrrd",
        nrrd_header(["type: uchar", "dimension: 4", "sizes: 3 2 2 2", "encoding: raw",
                     "kinds: list domain domain domain", "space: left-posterior-superior",
                     "space directions: none (1,0,0) (0,1,0) (0,0,1)"]) + ramp(24))
    put("read_nhdr", "self.nhdr",
        nrrd_header(["type: uchar", "dimension: 3", "sizes: 2 2 2", "encoding: raw", "data file: input.nhdr",
                     "byte skip: -1"]) + ramp(8))
    put("read_nhdr", "list.nhdr",
        nrrd_header(["type: uchar", "dimension: 3", "sizes: 2 2 2", "encoding: raw", "line skip: 1",
                     "data file: LIST 3", "input.nhdr", "input.nhdr"]))

    def npy(descr, shape, data, fortran=False):
        h = ("{'descr': '%s', 'fortran_order': %s, 'shape': %s, }" %
             (descr, "True" if fortran else "False", shape)).encode()
        h += b" " * ((64 - (10 + len(h) + 1) % 64) % 64) + b"\n"
        return b"\x93NUMPY\x01\x00" + struct.pack("<H", len(h)) + h + data
    put("read_npy", "u1.npy", npy("|u1", "(3, 3, 3)", ramp(27)))
    put("read_npy", "f4_fortran.npy", npy("<f4", "(2, 2, 3)", ramp(48), True))
    put("read_npy", "i2_be.npy", npy(">i2", "(2, 3, 2)", ramp(24)))

    verts = [(0, 0, 0), (1, 0, 0), (0, 1, 0), (0, 0, 1)]
    faces = [(0, 2, 1), (0, 1, 3), (0, 3, 2), (1, 2, 3)]
    head = ("ply\nformat %s 1.0\nelement vertex 4\nproperty float x\nproperty float y\nproperty float z\n"
            "element face 4\nproperty list uchar int vertex_indices\nend_header\n")
    put("read_ply", "ascii.ply", (head % "ascii" + "".join("%g %g %g\n" % v for v in verts) +
                                  "".join("3 %d %d %d\n" % f for f in faces)).encode())
    put("read_ply", "binary.ply", (head % "binary_little_endian").encode() +
        b"".join(struct.pack("<3f", *v) for v in verts) +
        b"".join(struct.pack("<B3i", 3, *f) for f in faces))
    put("read_obj", "tet.obj", ("".join("v %g %g %g\n" % v for v in verts) + "vn 0 0 1\n" +
                                "".join("f %d//1 %d//1 %d//1\n" % tuple(i + 1 for i in f) for f in faces)).encode())
    put("read_obj", "quad.obj", b"v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nf -4 -3 -2 -1\n")
    stl = b"\0" * 80 + struct.pack("<I", 4)
    for f in faces:
        stl += struct.pack("<3f", 0, 0, 0) + b"".join(struct.pack("<3f", *verts[i]) for i in f) + b"\0\0"
    put("read_stl", "binary.stl", stl)
    put("read_stl", "ascii.stl", ("solid t\n" + "".join(
        "facet normal 0 0 0\nouter loop\n" + "".join("vertex %g %g %g\n" % verts[i] for i in f) +
        "endloop\nendfacet\n" for f in faces) + "endsolid t\n").encode())
    put("read_off", "tet.off", ("OFF\n4 4 0\n" + "".join("%g %g %g\n" % v for v in verts) +
                                "".join("3 %d %d %d\n" % f for f in faces)).encode())
    put("read_off", "comments.off", b"OFF # tetra\n# counts\n4 1 0\n0 0 0\n1 0 0\n1 1 0\n0 1 0\n4 0 1 2 3\n")

    # extract: dims bytes, flags, iso, samples (see extract_fuzzer.cpp).
    put("extract", "u8_ball", bytes([3, 3, 3, 0, 128, 0, 0, 0]) + bytes(
        200 if (i, j, k) == (2, 2, 2) or abs(i - 2) + abs(j - 2) + abs(k - 2) == 1 else 0
        for k in range(5) for j in range(5) for i in range(5)))
    put("extract", "u8_ramp", bytes([6, 4, 2, 0, 100, 0, 0, 0]) + ramp(300))
    put("extract", "f32_saddle", bytes([0, 0, 0, 1]) + struct.pack("<f", 0.5) +
        struct.pack("<8f", 1, 0, 0, 1, 0, 1, 1, 0))
    put("extract", "f32_nan_inf", bytes([1, 1, 1, 1]) + struct.pack("<f", 0.0) +
        struct.pack("<27f", *[float("nan") if i % 5 == 0 else float("inf") if i % 7 == 0 else
                              (-1.0) ** i * (i % 3) for i in range(27)]))

    put("read_mgh", "u8.mgh", mgh(0, (3, 3, 3), 1, ramp(27), delta=(1, 2, 0.5), centre=(10, -5, 3)))
    put("read_mgh", "short_frames.mgh", mgh(4, (2, 2, 2), 2, ramp(32)))
    put("read_mgh", "oblique_float.mgh",
        mgh(3, (2, 2, 2), 1, struct.pack(">8f", *[i * 0.5 - 1 for i in range(8)]),
            cosines=((0.8, 0.6, 0), (-0.6, 0.8, 0), (0, 0, 1))) + bytes(20))
    put("read_mgh", "no_ras.mgh", mgh(0, (2, 3, 2), 1, ramp(12), good_ras=0))
    put("read_mgz", "f32.mgz", gzip.compress(mgh(3, (2, 2, 2), 1, struct.pack(">8f", *range(8))) + bytes(20), mtime=0))
    put("read_mgz", "u16_frames.mgz", gzip.compress(mgh(10, (2, 2, 3), 2, ramp(48), version=(2 << 8) | 1), mtime=0))


if __name__ == "__main__":
    main()
