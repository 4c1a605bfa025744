#!/usr/bin/python3
"""Writes the malformed DICOM and OpenVDB inputs of tests/bad_input/dicom and tests/bad_input/openvdb
(committed; rerun only to change them). Needs pydicom, numpy and pyopenvdb (python3-openvdb)."""
import os
import shutil
import sys

import numpy as np
import pyopenvdb as vdb
from pydicom.dataset import Dataset, FileMetaDataset
from pydicom.encaps import encapsulate
from pydicom.uid import ExplicitVRLittleEndian, JPEGBaseline8Bit

here = os.path.dirname(os.path.abspath(__file__))
SERIES = "1.2.826.0.1.3680043.8.498.4242"


def slice_ds(position, rows=4, columns=4, orientation=(1, 0, 0, 0, 1, 0), series=SERIES, samples=1):
    meta = FileMetaDataset()
    meta.MediaStorageSOPClassUID = "1.2.840.10008.5.1.4.1.1.2"
    meta.MediaStorageSOPInstanceUID = f"1.2.826.0.1.3680043.8.498.{abs(hash((position, rows, columns))) % 10**9}"
    meta.TransferSyntaxUID = ExplicitVRLittleEndian
    ds = Dataset()
    ds.file_meta = meta
    ds.is_little_endian, ds.is_implicit_VR = True, False
    ds.SOPClassUID = meta.MediaStorageSOPClassUID
    ds.SOPInstanceUID = meta.MediaStorageSOPInstanceUID
    ds.Modality = "CT"
    ds.SeriesInstanceUID = series
    if position is not None:
        ds.ImagePositionPatient = [f"{c:g}" for c in position]
    ds.ImageOrientationPatient = [f"{c:.6f}" for c in orientation]
    ds.PixelSpacing = ["0.5", "0.5"]
    ds.Rows, ds.Columns = rows, columns
    ds.SamplesPerPixel = samples
    ds.PhotometricInterpretation = "MONOCHROME2" if samples == 1 else "RGB"
    if samples > 1:
        ds.PlanarConfiguration = 0
    ds.BitsAllocated = ds.BitsStored = 16 if samples == 1 else 8
    ds.HighBit = ds.BitsStored - 1
    ds.PixelRepresentation = 0
    ds.RescaleSlope, ds.RescaleIntercept = "1", "-1024"
    dtype = np.uint16 if samples == 1 else np.uint8
    ds.PixelData = (np.arange(rows * columns * samples) * 7 % 200).astype(dtype).tobytes()
    return ds


def series(folder, datasets):
    path = os.path.join(here, "dicom", folder)
    shutil.rmtree(path, ignore_errors=True)
    os.makedirs(path)
    for n, ds in enumerate(datasets):
        ds.save_as(os.path.join(path, f"s{n}.dcm"), write_like_original=False)
    return path


def dicom():
    d = os.path.join(here, "dicom")
    os.makedirs(d, exist_ok=True)
    with open(os.path.join(d, "garbage.dcm"), "wb") as f:
        f.write(b"this is not DICOM at all\n" * 20)
    with open(os.path.join(d, "empty.dcm"), "wb") as f:
        pass
    p = series("truncated", [slice_ds((0, 0, z)) for z in (0, 1, 2)])
    data = open(os.path.join(p, "s1.dcm"), "rb").read()
    open(os.path.join(p, "s1.dcm"), "wb").write(data[:-10])
    series("sizes", [slice_ds((0, 0, 0)), slice_ds((0, 0, 1), rows=5), slice_ds((0, 0, 2))])
    series("uneven", [slice_ds((0, 0, z)) for z in (0, 1, 3, 4)])
    c, s = np.cos(0.5), np.sin(0.5)
    series("skewed", [slice_ds((0, 0, z), orientation=(c, s, 0, s, c, 0)) for z in (0, 1, 2)])
    series("two_series", [slice_ds((0, 0, z)) for z in (0, 1)] +
           [slice_ds((0, 0, z), series=SERIES + ".2") for z in (0, 1)])
    series("single", [slice_ds((0, 0, 0))])
    series("same_position", [slice_ds((0, 0, 0)), slice_ds((0, 0, 0)), slice_ds((0, 0, 1))])
    series("no_position", [slice_ds((0, 0, 0)), slice_ds(None), slice_ds((0, 0, 2))])
    series("shifted", [slice_ds((0, 0, 0)), slice_ds((3, 0, 1)), slice_ds((0, 0, 2))])
    series("colour", [slice_ds((0, 0, z), samples=3) for z in (0, 1, 2)])
    # Encapsulated JPEG whose fragments are garbage: GDCM's decoder must refuse it.
    bad = [slice_ds((0, 0, z)) for z in (0, 1)]
    for ds in bad:
        ds.file_meta.TransferSyntaxUID = JPEGBaseline8Bit
        ds.is_little_endian, ds.is_implicit_VR = True, False
        ds.PixelData = encapsulate([b"\xff\xd8" + b"\x13\x37" * 40 + b"\xff\xd9"])
        ds["PixelData"].is_undefined_length = True
        ds["PixelData"].VR = "OB"
    series("bad_jpeg", bad)
    nodicom = os.path.join(d, "no_images")
    shutil.rmtree(nodicom, ignore_errors=True)
    os.makedirs(nodicom)
    with open(os.path.join(nodicom, "README"), "w") as f:
        f.write("A folder without DICOM files.\n")


def openvdb():
    d = os.path.join(here, "openvdb")
    os.makedirs(d, exist_ok=True)

    def small_grid(name="density"):
        g = vdb.FloatGrid(background=0.0)
        g.name = name
        acc = g.getAccessor()
        for x in range(3):
            for y in range(3):
                for z in range(3):
                    acc.setValueOn((x, y, z), 1.0 if (x, y, z) == (1, 1, 1) else 0.25)
        return g

    with open(os.path.join(d, "not_vdb.vdb"), "wb") as f:
        f.write(b"plain text, not a VDB file\n" * 10)
    good = os.path.join(d, "good.vdb")
    vdb.write(good, grids=[small_grid("density"), small_grid("temperature")])
    data = open(good, "rb").read()
    open(os.path.join(d, "truncated.vdb"), "wb").write(data[: len(data) // 2])
    # Right magic number, garbage after it.
    open(os.path.join(d, "bad_header.vdb"), "wb").write(data[:8] + bytes(range(256)) * 4)
    g = small_grid()
    g.transform = vdb.createLinearTransform([[1, 0, 0, 0], [0, 2, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]])
    vdb.write(os.path.join(d, "nonuniform.vdb"), grids=[g])
    g = small_grid()
    c, s = np.cos(0.4), np.sin(0.4)
    g.transform = vdb.createLinearTransform([[c, s, 0, 0], [-s, c, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]])
    vdb.write(os.path.join(d, "rotated.vdb"), grids=[g])
    b = vdb.BoolGrid()
    b.name = "mask"
    b.getAccessor().setValueOn((0, 0, 0), True)
    vdb.write(os.path.join(d, "bool_only.vdb"), grids=[b])
    e = vdb.FloatGrid()
    e.name = "empty"
    vdb.write(os.path.join(d, "no_active.vdb"), grids=[e])


if __name__ == "__main__":
    dicom()
    openvdb()
    sys.exit(0)
