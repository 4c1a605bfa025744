"""`cmake --install` puts the module at PREFIX/lib/python3.X/dist-packages (Debian's layout, the one
/usr/bin/python3 searches for PREFIX=/usr/local), and it imports from there.

Usage: test_install.py CMAKE BUILD_DIR WORK_DIR
"""

import os
import shutil
import subprocess
import sys
import sysconfig


def main():
    cmake, build_dir, work_dir = sys.argv[1:4]
    shutil.rmtree(work_dir, ignore_errors=True)
    prefix = os.path.join(work_dir, "prefix")
    subprocess.run([cmake, "--install", build_dir, "--prefix", prefix], check=True, stdout=subprocess.DEVNULL)

    site = os.path.join(prefix, "lib", f"python{sys.version_info.major}.{sys.version_info.minor}", "dist-packages")
    module = os.path.join(site, "warpcubes" + sysconfig.get_config_var("EXT_SUFFIX"))
    if not os.path.isfile(module):
        found = [os.path.join(d, f) for d, _, files in os.walk(prefix) for f in files if f.startswith("warpcubes.")]
        print(f"FAIL: {module} was not installed; found {found}")
        return 1

    # A fresh interpreter, outside the build tree, with only the installed folder added.
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    env["PYTHONPATH"] = site
    probe = ("import warpcubes; print(warpcubes.__file__); print(warpcubes.__version__)\n"
             "try:\n    import numpy as np\nexcept ImportError:\n    raise SystemExit(0)\n"
             "v = np.zeros((4, 4, 4)); v[1:3, 1:3, 1:3] = 1\n"
             "verts, faces, normals, values = warpcubes.marching_cubes(v, 0.5)\n"
             "assert len(faces) > 0 and warpcubes.quality(verts, faces)['b_max'] <= 1.5\n")
    out = subprocess.run([sys.executable, "-c", probe], env=env, cwd=work_dir, capture_output=True, text=True)
    if out.returncode != 0:
        print(f"FAIL: importing the installed module failed:\n{out.stdout}{out.stderr}")
        return 1
    imported = out.stdout.split("\n")[0]
    if os.path.realpath(imported) != os.path.realpath(module):
        print(f"FAIL: imported {imported}, expected {module}")
        return 1
    print(f"installed and imported {module} (version {out.stdout.split()[1]})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
