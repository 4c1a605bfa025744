#!/usr/bin/env bash
# Real scans from Debian packages (mricron-data, insighttoolkit5-examples, invesalius-examples,
# libvolpack1-dev): each is meshed with warping and must meet the bound, stay manifold and oriented,
# and keep plain Marching Cubes' Euler characteristic less the dropped bubbles.
# Usage: real_scans.sh WARPCUBES WORKDIR. Exit 77 (skipped) when none of the packages is installed.
set -euo pipefail
cli=$1
work=$2
rm -rf "$work" && mkdir -p "$work"

ch2=/usr/share/mricron/templates/ch2.nii.gz
itk=/usr/share/doc/insighttoolkit5-examples/examples/Data/KmeansTest_T1UCharRaw.nii.gz
ct=/usr/share/doc/invesalius-examples/examples/Cranium.inv3
den=/usr/share/doc/libvolpack1-dev/examples/brainsmall.den

cases=()
# NIfTI-1 files are a 352-byte header and the samples: a detached NRRD header reads them in place.
if [ -f "$ch2" ]; then
    printf 'NRRD0004\ntype: uint8\ndimension: 3\nsizes: 181 217 181\nspacings: 1 1 1\nencoding: gzip\nbyte skip: 352\ndata file: %s\n' "$ch2" >"$work/ch2.nhdr"
    cases+=("ch2-skin|$work/ch2.nhdr --iso 50")
fi
if [ -f "$itk" ]; then
    printf 'NRRD0004\ntype: short\ndimension: 3\nsizes: 128 128 62\nspacings: 2 2 3\nendian: little\nencoding: gzip\nbyte skip: 352\ndata file: %s\n' "$itk" >"$work/t1.nhdr"
    cases+=("t1-anisotropic|$work/t1.nhdr --iso 45")
fi
# The InVesalius project is a gzipped tar; its matrix.dat holds the CT in int16 Hounsfield units.
if [ -f "$ct" ] && tar -xzf "$ct" -C "$work" --strip-components=1 --wildcards '*/matrix.dat' 2>/dev/null; then
    printf 'NRRD0004\ntype: short\ndimension: 3\nsizes: 256 256 108\nspacings: 0.9570312 0.9570312 1.5\nendian: little\nencoding: raw\ndata file: matrix.dat\n' >"$work/ct.nhdr"
    cases+=("ct-bone|$work/ct.nhdr --iso 226" "ct-skin|$work/ct.nhdr --iso -400")
fi
# VolPack's example brain: a 62-byte header, then 128x128x84 u8 samples.
if [ -f "$den" ]; then
    cases+=("brainsmall|$den --dims 128,128,84 --type u8 --header-bytes 62 --iso 30")
fi
if [ ${#cases[@]} -eq 0 ]; then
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
if q["euler_characteristic"] != b["euler_characteristic"] - w["bubbles_euler"]: problems.append("Euler characteristic")
if s["triangles"] < 10000: problems.append("too few triangles")
print(("ok  " if not problems else "FAIL"), sys.argv[2], s["dims"], "spacing", s["spacing"], f"{s['triangles']} triangles",
      f"max B {q['b_max']:.6f} (plain MC {b['b_max']}), min angle {q['min_angle_deg']:.4f}, chi {b['euler_characteristic']} -> {q['euler_characteristic']} ({w['bubbles_dropped']} bubbles)",
      f"extract {s['timings_s']['extract']:.2f} s, warp {s['timings_s']['warp']:.2f} s", "; ".join(problems))
sys.exit(1 if problems else 0)
PY
done
echo "$passed passed, $failed failed"
[ "$failed" -eq 0 ]
