#!/bin/sh
# The whole job, as a user runs it: read a NRRD, extract, write binary PLY. Compares
#   warpcubes extract vol.nrrd -o out.ply [--no-warp] --threads T --quiet
# against bench/vtk_job.py (numpy read -> vtkImageData -> vtkFlyingEdges3D -> vtkPLYWriter binary),
# timing each whole process (wall time and peak RSS from /usr/bin/time), best of 3.
#   bench/whole_job.sh WARPCUBES_CLI [WORK_DIR] [THREADS] [RES]
# The volume is a RES^3 (default 512) float gyroid of 8 periods, written once by numpy as an attached
# raw NRRD whose data start at a multiple of 4 bytes (so that warpcubes can map it). With --quiet
# and no --stats the CLI does not measure the mesh quality, so neither tool does; a last row runs
# the command line as it runs by default, without --quiet (quality measured before and after the
# warp and printed).
set -eu
cli=$1
work=${2:-/tmp/warpcubes_bench}
threads=${3:-2}
res=${4:-512}
here=$(cd "$(dirname "$0")" && pwd)
py=/usr/bin/python3
mkdir -p "$work"
vol=$work/gyroid$res.nrrd
if [ ! -f "$vol" ]; then
  "$py" - "$vol" "$res" <<'PY'
import sys
import numpy as np
path, n = sys.argv[1], int(sys.argv[2])
t = np.linspace(0, 16 * np.pi, n, dtype=np.float64)
header = "NRRD0004\ntype: float\ndimension: 3\nsizes: %d %d %d\nencoding: raw\nendian: little\n" % (n, n, n)
pad = (-(len(header) + len("# \n\n"))) % 4
header += "# " + "x" * pad + "\n\n"
with open(path + ".tmp", "wb") as f:
    f.write(header.encode("ascii"))
    sx, cx = np.sin(t)[:, None], np.cos(t)[:, None]   # x fastest in the file: rows along x
    for k in range(n):
        z = t[k]
        sy, cy = np.sin(t)[None, :], np.cos(t)[None, :]
        plane = sx * cy + sy * np.cos(z) + np.sin(z) * cx   # [x, y]
        f.write(np.ascontiguousarray(plane.T, dtype="<f4").tobytes())  # y rows of x
import os
os.replace(path + ".tmp", path)
PY
fi

# best_of COMMAND...: prints "wall_s rss_mib" of the fastest of 3 runs.
best_of() {
  best=""
  for _ in 1 2 3; do
    line=$(/usr/bin/time -f "%e %M" "$@" 2>&1 >/dev/null | tail -n 1)
    wall=${line% *}
    rss=${line#* }
    if [ -z "$best" ] || awk "BEGIN{exit !($wall < ${best% *})}"; then best="$wall $((rss / 1024))"; fi
  done
  echo "$best"
}
faces() { "$py" -c "
import sys
with open(sys.argv[1], 'rb') as f:
    for line in f:
        if line.startswith(b'element face'): print(line.split()[2].decode()); break
        if line.startswith(b'end_header'): break" "$1"; }

vtk=$(best_of "$py" "$here/vtk_job.py" "$vol" 0 "$threads" "$work/vtk.ply")
vtk_faces=$(faces "$work/vtk.ply")
wc=$(best_of "$cli" extract "$vol" --iso 0 -o "$work/wc.ply" --threads "$threads" --quiet)
wc_faces=$(faces "$work/wc.ply")
nw=$(best_of "$cli" extract "$vol" --iso 0 --no-warp -o "$work/nw.ply" --threads "$threads" --quiet)
nw_faces=$(faces "$work/nw.ply")
# As it runs by default: the quality of the Marching Cubes mesh and of the warped one measured and
# printed (the summary goes to stdout, which best_of discards).
wq=$(best_of "$cli" extract "$vol" --iso 0 -o "$work/wq.ply" --threads "$threads")
wq_faces=$(faces "$work/wq.ply")
rm -f "$work/vtk.ply" "$work/wc.ply" "$work/nw.ply" "$work/wq.ply"

echo "| whole job, $res³ float gyroid NRRD, $threads threads | wall s | peak RSS MiB | triangles | wall / VTK |"
echo "|---|---|---|---|---|"
row() { awk -v n="$1" -v w="${2% *}" -v r="${2#* }" -v t="$3" -v v="${vtk% *}" \
        'BEGIN{printf "| %s | %.2f | %d | %s | %.2f |\n", n, w, r, t, w / v}'; }
row "VTK: numpy read, vtkFlyingEdges3D, vtkPLYWriter binary" "$vtk" "$vtk_faces"
row "warpcubes extract (warp on)" "$wc" "$wc_faces"
row "warpcubes extract --no-warp" "$nw" "$nw_faces"
row "warpcubes extract (warp on), quality measured and printed (no --quiet)" "$wq" "$wq_faces"
