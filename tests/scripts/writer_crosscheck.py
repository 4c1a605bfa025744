#!/usr/bin/python3
"""Reads what `warpcubes extract` writes with readers that share no code with warpcubes.

- PLY (binary and ASCII) with VTK's vtkPLYReader and with a small PLY parser written here, which also
  reads the face property `float quality` (vtkPLYReader does not read face properties other than
  colours); quality is compared with B computed here from the positions alone.
- VTP with VTK's vtkXMLPolyDataReader: points, triangles, normals, CellData "B" and "min_angle_deg".
- GLB with a parser written here from the glTF 2.0 specification: header, chunk types, lengths and
  4-byte alignment, JSON padding, buffer and buffer-view lengths, accessor bounds, index range; and
  with VTK's vtkGLTFReader when VTK has it.

Usage: writer_crosscheck.py WARPCUBES_CLI. Exits 77 (skip) when numpy or VTK is missing.
"""
import json
import os
import struct
import subprocess
import sys
import tempfile

try:
    import numpy as np
    import vtk
    from vtk.util.numpy_support import vtk_to_numpy
except ImportError as e:  # optional packages: python3-numpy, python3-vtk9
    print(f"skipped: {e}")
    sys.exit(77)

failures = []


def check(condition, what):
    if not condition:
        failures.append(what)
        print(f"FAIL: {what}")


def run(cli, *args):
    subprocess.run([cli, *args, "--quiet"], check=True)


# --- geometry computed here ------------------------------------------------------------------------


def reference_shapes(pos, tri):
    """B = R / shortest edge and the smallest angle (degrees) from the edge lengths (Kahan's Heron)."""
    p = pos.astype(np.float64)[tri]
    lengths = np.stack([np.linalg.norm(p[:, (i + 1) % 3] - p[:, i], axis=1) for i in range(3)], axis=1)
    lengths.sort(axis=1)
    c, b, a = lengths[:, 0], lengths[:, 1], lengths[:, 2]
    with np.errstate(invalid="ignore", divide="ignore"):
        area = 0.25 * np.sqrt(np.maximum(0, (a + (b + c)) * (c - (a - b)) * (c + (a - b)) * (a + (b - c))))
        B = a * b * c / (4 * area) / c
        angle = np.degrees(np.arcsin(np.minimum(1.0, 2 * area / (a * b))))
    return B, angle


# --- PLY parsed here --------------------------------------------------------------------------------

PLY_TYPES = {"char": "i1", "uchar": "u1", "short": "i2", "ushort": "u2", "int": "i4", "uint": "u4",
             "float": "f4", "double": "f8", "int8": "i1", "uint8": "u1", "int16": "i2", "uint16": "u2",
             "int32": "i4", "uint32": "u4", "float32": "f4", "float64": "f8"}


def parse_ply(path):
    data = open(path, "rb").read()
    end = data.index(b"end_header\n") + len(b"end_header\n")
    header = data[:end].decode("ascii").splitlines()
    assert header[0] == "ply"
    fmt = header[1].split()[1]
    elements = []
    for line in header[2:]:
        words = line.split()
        if words[0] == "element":
            elements.append((words[1], int(words[2]), []))
        elif words[0] == "property":
            elements[-1][2].append(words[1:])
    out = {}
    if fmt == "ascii":
        tokens = data[end:].split()
        at = 0
        for name, count, props in elements:
            rows = []
            for _ in range(count):
                row = []
                for prop in props:
                    if prop[0] == "list":
                        n = int(tokens[at])
                        row.append([int(t) for t in tokens[at + 1: at + 1 + n]])
                        at += 1 + n
                    else:
                        row.append(float(tokens[at]))
                        at += 1
                rows.append(row)
            out[name] = (props, rows)
        vertex_props, vrows = out["vertex"]
        names = [p[1] for p in vertex_props]
        vertices = np.array(vrows, dtype=np.float32).reshape(-1, len(names))
        face_props, frows = out["face"]
        tri = np.array([r[0] for r in frows], dtype=np.int64).reshape(-1, 3)
        quality = np.array([r[1] for r in frows], dtype=np.float32) if len(face_props) > 1 else None
    else:
        assert fmt == "binary_little_endian"
        at = end
        (vname, vcount, vprops), (fname, fcount, fprops) = elements
        names = [p[1] for p in vprops]
        vdtype = np.dtype([(p[1], "<" + PLY_TYPES[p[0]]) for p in vprops])
        vertices_struct = np.frombuffer(data, dtype=vdtype, count=vcount, offset=at)
        vertices = np.stack([vertices_struct[n].astype(np.float32) for n in names], axis=1)
        at += vdtype.itemsize * vcount
        # Every face is a triangle: count byte, three indices, optional quality.
        fields = [("n", "u1"), ("v", "<" + PLY_TYPES[fprops[0][2]], 3)]
        if len(fprops) > 1:
            fields.append(("quality", "<" + PLY_TYPES[fprops[1][0]]))
        fdtype = np.dtype(fields)
        faces = np.frombuffer(data, dtype=fdtype, count=fcount, offset=at)
        assert (faces["n"] == 3).all()
        assert at + fdtype.itemsize * fcount == len(data), "trailing bytes after the faces"
        tri = faces["v"].astype(np.int64)
        quality = faces["quality"].astype(np.float32) if len(fprops) > 1 else None
    pos = vertices[:, [names.index(c) for c in "xyz"]]
    nrm = vertices[:, [names.index(c) for c in ("nx", "ny", "nz")]] if "nx" in names else None
    return pos, tri, nrm, quality


# --- VTK readers ------------------------------------------------------------------------------------


def vtk_triangles(polydata):
    polys = polydata.GetPolys()
    if polys.GetNumberOfCells() == 0:
        return np.zeros((0, 3), dtype=np.int64)
    offsets = vtk_to_numpy(polys.GetOffsetsArray())
    connectivity = vtk_to_numpy(polys.GetConnectivityArray())
    assert (np.diff(offsets) == 3).all(), "non-triangle cell"
    return connectivity.astype(np.int64).reshape(-1, 3)


def read_vtk(reader_class, path):
    reader = reader_class()
    reader.SetFileName(path)
    reader.Update()
    return reader.GetOutput()


def same_bits(a, b):
    a = np.ascontiguousarray(a, dtype=np.float32)
    b = np.ascontiguousarray(b, dtype=np.float32)
    return a.shape == b.shape and a.tobytes() == b.tobytes()


# --- GLB parsed here --------------------------------------------------------------------------------

COMPONENT_SIZE = {5120: 1, 5121: 1, 5122: 2, 5123: 2, 5125: 4, 5126: 4}
TYPE_COMPONENTS = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4}


def parse_glb(path, label):
    """Checks the container against the specification; returns (json, positions, normals, indices)."""
    data = open(path, "rb").read()
    magic, version, length = struct.unpack_from("<III", data, 0)
    check(magic == 0x46546C67, f"{label}: magic")
    check(version == 2, f"{label}: version")
    check(length == len(data), f"{label}: header length {length} vs file {len(data)}")
    check(len(data) % 4 == 0, f"{label}: file length is a multiple of 4")
    json_length, json_type = struct.unpack_from("<II", data, 12)
    check(json_type == 0x4E4F534A, f"{label}: first chunk is JSON")
    check(json_length % 4 == 0, f"{label}: JSON chunk length is a multiple of 4")
    raw_json = data[20:20 + json_length]
    text = raw_json.decode("utf-8")
    check(text.rstrip(" ") == text.rstrip(), f"{label}: JSON padded with spaces only")
    doc = json.loads(text)
    at = 20 + json_length
    bin_chunk = b""
    if at < len(data):
        bin_length, bin_type = struct.unpack_from("<II", data, at)
        check(bin_type == 0x004E4942, f"{label}: second chunk is BIN")
        check(bin_length % 4 == 0, f"{label}: BIN chunk length is a multiple of 4")
        check(at + 8 + bin_length == len(data), f"{label}: BIN chunk ends the file")
        bin_chunk = data[at + 8: at + 8 + bin_length]
    check(doc["asset"]["version"] == "2.0", f"{label}: asset.version")
    if "meshes" not in doc:
        check(not bin_chunk, f"{label}: no BIN chunk without meshes")
        return doc, None, None, None
    buffers = doc["buffers"]
    check(len(buffers) == 1 and "uri" not in buffers[0], f"{label}: one buffer, the BIN chunk")
    check(buffers[0]["byteLength"] <= len(bin_chunk) < buffers[0]["byteLength"] + 4,
          f"{label}: buffer byteLength vs BIN chunk (padding under 4 bytes)")
    check(bin_chunk[buffers[0]["byteLength"]:] == b"\0" * (len(bin_chunk) - buffers[0]["byteLength"]),
          f"{label}: BIN padding is zeros")
    scene = doc["scenes"][doc.get("scene", 0)]
    check(len(doc["meshes"]) == 1 and len(doc["meshes"][0]["primitives"]) == 1, f"{label}: one mesh, one primitive")
    check(doc["nodes"][scene["nodes"][0]]["mesh"] == 0, f"{label}: the scene's node holds the mesh")
    primitive = doc["meshes"][0]["primitives"][0]
    check(primitive.get("mode", 4) == 4, f"{label}: triangles")

    def accessor(index, expect_type, expect_component):
        a = doc["accessors"][index]
        check(a["type"] == expect_type, f"{label}: accessor {index} type")
        check(a["componentType"] == expect_component, f"{label}: accessor {index} componentType")
        view = doc["bufferViews"][a["bufferView"]]
        size = COMPONENT_SIZE[a["componentType"]] * TYPE_COMPONENTS[a["type"]]
        offset = view.get("byteOffset", 0) + a.get("byteOffset", 0)
        check(offset % COMPONENT_SIZE[a["componentType"]] == 0, f"{label}: accessor {index} aligned")
        check(view.get("byteOffset", 0) % 4 == 0, f"{label}: bufferView of accessor {index} 4-byte aligned")
        check(view.get("byteOffset", 0) + view["byteLength"] <= buffers[0]["byteLength"],
              f"{label}: bufferView inside the buffer")
        check(a.get("byteOffset", 0) + a["count"] * size <= view["byteLength"], f"{label}: accessor {index} inside its view")
        dtype = {5125: "<u4", 5126: "<f4"}[a["componentType"]]
        values = np.frombuffer(bin_chunk, dtype=dtype, count=a["count"] * TYPE_COMPONENTS[a["type"]], offset=offset)
        return a, values.reshape(a["count"], -1) if TYPE_COMPONENTS[a["type"]] > 1 else values

    pos_accessor, pos = accessor(primitive["attributes"]["POSITION"], "VEC3", 5126)
    check(pos_accessor["min"] == [float(v) for v in pos.min(axis=0)], f"{label}: POSITION min is exact")
    check(pos_accessor["max"] == [float(v) for v in pos.max(axis=0)], f"{label}: POSITION max is exact")
    nrm = None
    if "NORMAL" in primitive["attributes"]:
        _, nrm = accessor(primitive["attributes"]["NORMAL"], "VEC3", 5126)
    _, indices = accessor(primitive["indices"], "SCALAR", 5125)
    check(len(indices) % 3 == 0 and (indices < len(pos)).all(), f"{label}: indices in range")
    return doc, pos, nrm, indices.reshape(-1, 3)


def main():
    with tempfile.TemporaryDirectory(prefix="warpcubes_writers_") as tmp:
        return check_writers(sys.argv[1], tmp)


def check_writers(cli, tmp):
    common = ["extract", "--field", "torus:24", "--no-warp", "--normals"]
    run(cli, *common, "--quality-attribute", "-o", os.path.join(tmp, "q.ply"))
    run(cli, *common, "--quality-attribute", "--ascii", "-o", os.path.join(tmp, "qa.ply"))
    run(cli, *common, "--quality-attribute", "-o", os.path.join(tmp, "q.vtp"))
    run(cli, *common, "-o", os.path.join(tmp, "q.glb"))
    run(cli, "extract", "--field", "gyroid:32", "-o", os.path.join(tmp, "w.glb"))
    run(cli, "extract", "--field", "gyroid:32", "--quality-attribute", "-o", os.path.join(tmp, "w.vtp"))
    run(cli, "extract", "--field", "sphere:8", "--iso", "1e9", "-o", os.path.join(tmp, "empty.glb"))

    # PLY: our parser and VTK's agree; quality is B.
    pos, tri, nrm, quality = parse_ply(os.path.join(tmp, "q.ply"))
    check(len(tri) > 1000, "the test mesh has triangles")
    for name in ("q.ply", "qa.ply"):
        p, t, n, q = parse_ply(os.path.join(tmp, name))
        check(same_bits(p, pos) and (t == tri).all() and same_bits(n, nrm), f"{name}: same mesh as q.ply")
        check(q is not None and same_bits(q, quality), f"{name}: face property quality read")
        out = read_vtk(vtk.vtkPLYReader, os.path.join(tmp, name))
        check(same_bits(vtk_to_numpy(out.GetPoints().GetData()), pos), f"{name}: vtkPLYReader points bit-exact")
        check(np.array_equal(vtk_triangles(out), tri), f"{name}: vtkPLYReader triangles")
        normals = out.GetPointData().GetNormals()
        check(normals is not None and same_bits(vtk_to_numpy(normals), nrm), f"{name}: vtkPLYReader normals")
    B, angle = reference_shapes(pos, tri)
    finite = B < 1e3
    check(np.allclose(quality[finite], B[finite], rtol=1e-5, atol=0), "PLY quality equals B computed here")
    check((quality > 1.5).sum() == (B > 1.5).sum() and (B > 1.5).sum() > 0, "PLY quality: same count over 1.5")

    # VTP with VTK's XML reader.
    out = read_vtk(vtk.vtkXMLPolyDataReader, os.path.join(tmp, "q.vtp"))
    check(same_bits(vtk_to_numpy(out.GetPoints().GetData()), pos), "vtp: points bit-exact")
    check(np.array_equal(vtk_triangles(out), tri), "vtp: triangles")
    check(out.GetPointData().GetNormals() is not None and same_bits(vtk_to_numpy(out.GetPointData().GetNormals()), nrm),
          "vtp: normals")
    cell_b = out.GetCellData().GetArray("B")
    cell_angle = out.GetCellData().GetArray("min_angle_deg")
    check(cell_b is not None and same_bits(vtk_to_numpy(cell_b), quality), "vtp: CellData B equals the PLY quality")
    check(cell_angle is not None and np.allclose(vtk_to_numpy(cell_angle)[finite], angle[finite], atol=1e-4),
          "vtp: CellData min_angle_deg equals the angle computed here")
    check(out.GetCellData().GetScalars() is not None and out.GetCellData().GetScalars().GetName() == "B",
          "vtp: B is the active cell scalar")
    warped = read_vtk(vtk.vtkXMLPolyDataReader, os.path.join(tmp, "w.vtp"))
    wb = vtk_to_numpy(warped.GetCellData().GetArray("B"))
    check(warped.GetNumberOfCells() > 1000 and wb.max() <= 1.5 + 1e-6, f"warped vtp: max B {wb.max()} <= 1.5")

    # GLB with the parser written here, then VTK's glTF reader.
    _, gpos, gnrm, gtri = parse_glb(os.path.join(tmp, "q.glb"), "q.glb")
    check(same_bits(gpos, pos) and same_bits(gnrm, nrm) and np.array_equal(gtri, tri), "q.glb: same mesh as q.ply")
    _, wpos, wnrm, wtri = parse_glb(os.path.join(tmp, "w.glb"), "w.glb")
    check(wnrm is None and len(wtri) == warped.GetNumberOfCells(), "w.glb: no normals, same triangles as w.vtp")
    check(same_bits(wpos, vtk_to_numpy(warped.GetPoints().GetData())), "w.glb: positions equal w.vtp's")
    doc, empty_pos, _, _ = parse_glb(os.path.join(tmp, "empty.glb"), "empty.glb")
    check(empty_pos is None, "empty.glb: no mesh")
    if hasattr(vtk, "vtkGLTFReader"):
        blocks = read_vtk(vtk.vtkGLTFReader, os.path.join(tmp, "q.glb"))
        it = blocks.NewIterator()
        it.InitTraversal()
        meshes = []
        while not it.IsDoneWithTraversal():
            meshes.append(it.GetCurrentDataObject())
            it.GoToNextItem()
        check(len(meshes) == 1, "vtkGLTFReader: one mesh")
        if meshes:
            m = meshes[0]
            check(same_bits(vtk_to_numpy(m.GetPoints().GetData()), pos), "vtkGLTFReader: points bit-exact")
            check(np.array_equal(vtk_triangles(m), tri), "vtkGLTFReader: triangles")
            n = m.GetPointData().GetArray("NORMAL")
            # VTK renormalises glTF normals, which moves the last bit of some.
            check(n is not None and np.allclose(vtk_to_numpy(n), nrm, rtol=0, atol=1e-6), "vtkGLTFReader: normals")
    else:
        print("note: this VTK has no vtkGLTFReader; the GLB was checked by the parser here only")

    # The anatomical frame, named as 3D Slicer reads it: a ball in an LPS NRRD, written to each format.
    n = 16
    g = np.mgrid[0:n, 0:n, 0:n].astype(np.float64)
    ball = (36.0 - ((g[0] - 7.3) ** 2 + (g[1] - 8.1) ** 2 + (g[2] - 7.7) ** 2)).astype("<f4")
    nrrd = os.path.join(tmp, "ball_lps.nrrd")
    with open(nrrd, "wb") as f:
        f.write(("NRRD0004\ntype: float\ndimension: 3\nsizes: %d %d %d\nendian: little\nencoding: raw\n"
                 "space: left-posterior-superior\nspace directions: (0.5,0,0) (0,0.5,0) (0,0,0.5)\n"
                 "space origin: (10,20,30)\n\n" % (n, n, n)).encode() + ball.transpose(2, 1, 0).tobytes())
    for ext in ("vtp", "ply", "stl", "glb", "obj"):
        run(cli, "extract", nrrd, "--iso", "0", "-o", os.path.join(tmp, "lps." + ext))
    spaces = read_vtk(vtk.vtkXMLPolyDataReader, os.path.join(tmp, "lps.vtp")).GetFieldData().GetAbstractArray("SPACE")
    check(spaces is not None and spaces.GetNumberOfValues() == 1 and spaces.GetValue(0) == "LPS",
          "vtp: field data SPACE = LPS, read by vtkXMLPolyDataReader")
    ply = vtk.vtkPLYReader()
    ply.SetFileName(os.path.join(tmp, "lps.ply"))
    ply.Update()
    comments = ply.GetComments()
    check(any(comments.GetValue(i) == "SPACE=LPS" for i in range(comments.GetNumberOfValues())),
          "ply: comment SPACE=LPS, read by vtkPLYReader")
    stl = vtk.vtkSTLReader()
    stl.SetFileName(os.path.join(tmp, "lps.stl"))
    stl.Update()
    check("SPACE=LPS" in stl.GetHeader() and stl.GetOutput().GetNumberOfCells() > 100,
          "stl: SPACE=LPS in the header vtkSTLReader reads")
    doc, _, _, _ = parse_glb(os.path.join(tmp, "lps.glb"), "lps.glb")
    check(doc["asset"].get("extras", {}).get("SPACE") == "LPS", "glb: asset.extras.SPACE = LPS")
    obj = vtk.vtkOBJReader()
    obj.SetFileName(os.path.join(tmp, "lps.obj"))
    obj.Update()
    check("SPACE=LPS" in (obj.GetComment() or "") and obj.GetOutput().GetNumberOfCells() > 100,
          "obj: SPACE=LPS in the comment vtkOBJReader reads")

    if failures:
        print(f"{len(failures)} check(s) failed")
        return 1
    print(f"all writer cross-checks passed ({len(tri)} triangles, {(B > 1.5).sum()} over the bound)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
