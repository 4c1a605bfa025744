#!/usr/bin/python3
"""The whole job done with VTK, for bench/whole_job.sh: read a raw-encoded little-endian NRRD with
numpy (np.fromfile at the header's end), wrap it in a vtkImageData, run vtkFlyingEdges3D and write
binary PLY with vtkPLYWriter.

    vtk_job.py VOLUME.nrrd ISO THREADS OUT.ply
"""
import sys

import numpy as np
import vtk
from vtk.util import numpy_support


def read_nrrd(path):
    fields = {}
    with open(path, "rb") as f:
        offset = 0
        for raw in f:
            offset += len(raw)
            line = raw.decode("ascii").rstrip("\r\n")
            if not line:
                break
            if ":" in line and not line.startswith("#"):
                key, value = line.split(":", 1)
                fields[key.strip()] = value.strip()
    assert fields["encoding"] == "raw" and fields.get("endian", "little") == "little"
    dtype = {"float": "<f4", "uchar": "u1", "short": "<i2", "ushort": "<u2"}[fields["type"]]
    sizes = [int(s) for s in fields["sizes"].split()]
    return np.fromfile(path, dtype=dtype, offset=offset), sizes


def main():
    path, iso, threads, out = sys.argv[1], float(sys.argv[2]), int(sys.argv[3]), sys.argv[4]
    vtk.vtkSMPTools.SetBackend("TBB")
    vtk.vtkSMPTools.Initialize(threads)
    flat, sizes = read_nrrd(path)
    image = vtk.vtkImageData()
    image.SetDimensions(*sizes)
    image.GetPointData().SetScalars(numpy_support.numpy_to_vtk(flat, deep=0))
    fe = vtk.vtkFlyingEdges3D()
    fe.ComputeNormalsOff()
    fe.ComputeGradientsOff()
    fe.ComputeScalarsOff()
    fe.SetInputData(image)
    fe.SetValue(0, iso)
    writer = vtk.vtkPLYWriter()
    writer.SetFileTypeToBinary()
    writer.SetFileName(out)
    writer.SetInputConnection(fe.GetOutputPort())
    if writer.Write() != 1:
        sys.exit("vtkPLYWriter failed")


if __name__ == "__main__":
    main()
