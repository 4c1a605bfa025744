#!/usr/bin/python3
"""Writes the seeds that need a Python library to write: TIFF stacks (tests/fuzz/corpus/read_tif),
DICOM files and series (read_dcm, read_dcmdir) and OpenVDB files (read_vdb); committed, rerun only to
change them. A read_dcmdir seed is a whole series: its files joined by the separator of
tests/fuzz/read_check.hpp. Needs numpy, tifffile, pydicom and pyopenvdb (python3-openvdb). Run with
/usr/bin/python3."""
import os
import sys

import numpy as np
import pyopenvdb as vdb
import tifffile

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, "..", "bad_input"))
from make_dicom_openvdb_cases import slice_ds, SERIES  # noqa: E402

SEPARATOR = b"\n--next-slice--\n"
CORPUS = os.path.join(HERE, "corpus")


def put(harness, name, data):
    d = os.path.join(CORPUS, harness)
    os.makedirs(d, exist_ok=True)
    with open(os.path.join(d, name), "wb") as f:
        f.write(data)


def encoded(ds):
    path = os.path.join(CORPUS, ".tmp.dcm")
    ds.save_as(path, write_like_original=False)
    data = open(path, "rb").read()
    os.remove(path)
    return data


def series_seed(name, datasets):
    put("read_dcmdir", name, SEPARATOR.join(encoded(ds) for ds in datasets))


def tiff():
    path = os.path.join(CORPUS, ".tmp.tif")

    def seed(name, data, **kwargs):
        tifffile.imwrite(path, data, **kwargs)
        put("read_tif", name, open(path, "rb").read())
        os.remove(path)

    ramp = np.arange(60).reshape(4, 3, 5)
    seed("valid_u8.tif", (ramp * 3).astype(np.uint8), photometric="minisblack")
    seed("valid_u16_planes.tif", (ramp * 900).astype(np.uint16), photometric="minisblack",
         resolution=(2.0, 4.0))
    seed("valid_f32_imagej.tif", (ramp / 7.0).astype(np.float32), imagej=True,
         metadata={"spacing": 2.5, "unit": "um", "axes": "ZYX"})


def dicom():
    series_seed("three_slices", [slice_ds((0, 0, z)) for z in (0, 1.5, 3)])
    series_seed("descending", [slice_ds((1, 2, -z), rows=3, columns=5) for z in (0, 2, 4, 6)])
    signed = [slice_ds((0, 0, z)) for z in (0, 1)]
    for ds in signed:
        ds.PixelRepresentation = 1
        ds.RescaleSlope, ds.RescaleIntercept = "2.5", "0"
    series_seed("signed_rescaled", signed)
    series_seed("coronal", [slice_ds((0, y, 0), orientation=(1, 0, 0, 0, 0, -1)) for y in (0, 1, 2)])
    series_seed("two_series", [slice_ds((0, 0, z)) for z in (0, 1)] +
                [slice_ds((0, 0, z), series=SERIES + ".2") for z in (0, 1, 2)])
    series_seed("uneven", [slice_ds((0, 0, z)) for z in (0, 1, 3)])
    # A multi-frame file: frames placed by GridFrameOffsetVector.
    mf = slice_ds((0, 0, 0))
    mf.NumberOfFrames = 3
    mf.GridFrameOffsetVector = ["0", "2", "4"]
    mf.PixelData = (np.arange(3 * 16) * 5 % 300).astype(np.uint16).tobytes()
    put("read_dcm", "multi_frame.dcm", encoded(mf))
    rtdose = "/usr/lib/python3/dist-packages/pydicom/data/test_files/rtdose.dcm"
    if os.path.exists(rtdose):
        put("read_dcm", "pydicom_rtdose.dcm", open(rtdose, "rb").read())


def openvdb():
    path = os.path.join(CORPUS, ".tmp.vdb")

    def seed(name, grids):
        vdb.write(path, grids=grids)
        put("read_vdb", name, open(path, "rb").read())
        os.remove(path)

    g = vdb.FloatGrid(background=0.0)
    g.name = "density"
    acc = g.getAccessor()
    for x in range(3):
        for y in range(3):
            for z in range(3):
                acc.setValueOn((x, y, z), 1.0 if (x, y, z) == (1, 1, 1) else 0.25)
    seed("one_leaf.vdb", [g])
    s = vdb.createLevelSetSphere(radius=2.5, center=(5, 5, 5), voxelSize=1.0, halfWidth=1.5)
    s.name = "sphere"
    seed("sphere_level_set.vdb", [s])
    t = vdb.FloatGrid(background=0.0)
    t.name = "tiles"
    t.fill((0, 0, 0), (15, 15, 7), 2.0)
    t.getAccessor().setValueOn((20, 3, 3), 1.0)
    seed("tiles.vdb", [t])
    d = vdb.FloatGrid(background=1.0)
    d.name = "second"
    d.getAccessor().setValueOn((-5, 7, 2), -1.0)
    d.getAccessor().setValueOn((-4, 7, 2), 0.5)
    m = vdb.BoolGrid()
    m.name = "mask"
    m.getAccessor().setValueOn((0, 0, 0), True)
    seed("bool_then_float.vdb", [m, d])


if __name__ == "__main__":
    tiff()
    dicom()
    openvdb()
