#!/usr/bin/env python3
"""`python3 -m pip install .` for real: into a venv (made once, reused), with build isolation
(scikit-build-core from PyPI), then imports the installed magloc from outside the source tree
and localizes one simulated frame. The CMake build directory persists (--build-dir) and the
compiler runs through ccache, so an unchanged tree rebuilds in seconds. Prints how long each
step took. PyPI unreachable: fails with a message saying so (pip timeouts), never hangs."""
import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import time

CHECK = r"""
import os, sys, numpy as np, magloc
where = os.path.dirname(magloc.__file__)
assert where.startswith(sys.prefix), (where, sys.prefix)
rig = magloc.Rig.load()
B = magloc.simulate.readings(rig, [[0.0, 0.01, 0.08]], [[0.0, 0.0, 1.0]])
est = magloc.Localizer(rig, algo="dipole").localize(B)
err = float(np.linalg.norm(est["position"][0] - [0.0, 0.01, 0.08]))
assert err < 1e-3, err
print(f"installed magloc at {where}: models {os.environ['MAGLOC_MODELS_DIR']}, error {err:.2e} m")
"""


def run(cmd, timeout, env=None, what="", cwd=None):
    t0 = time.monotonic()
    try:
        r = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, env=env,
                           cwd=cwd)
    except subprocess.TimeoutExpired:
        print(f"{what}: did not finish in {timeout} s: {' '.join(cmd)}")
        sys.exit(1)
    dt = time.monotonic() - t0
    if r.returncode != 0:
        sys.stdout.write(r.stdout[-6000:] + r.stderr[-6000:])
        text = r.stdout + r.stderr
        if any(s in text for s in ("NewConnectionError", "Max retries", "ConnectTimeout",
                                   "Could not find a version", "Temporary failure in name",
                                   "ReadTimeout")):
            print(f"{what}: pip could not reach PyPI (needed for the build backend "
                  "scikit-build-core and, outside this test, numpy)")
        print(f"{what}: failed after {dt:.1f} s (exit {r.returncode})")
        sys.exit(1)
    return r, dt


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--source", required=True)
    ap.add_argument("--venv", required=True)
    ap.add_argument("--build-dir", required=True)
    ap.add_argument("--cxx", help="C++ compiler of the main build (same path: ccache hits)")
    ap.add_argument("--cc", help="C compiler of the main build")
    args = ap.parse_args()
    args.venv = os.path.abspath(args.venv)
    python = os.path.join(args.venv, "bin", "python")
    if not os.path.exists(python):
        shutil.rmtree(args.venv, ignore_errors=True)
        # System site packages: numpy comes from Debian, so only the build backend is fetched.
        _, dt = run([sys.executable, "-m", "venv", "--system-site-packages", args.venv], 120,
                    what="venv")
        print(f"venv made in {dt:.1f} s")
    run([python, "-m", "pip", "uninstall", "-y", "-q", "magloc"], 120, what="pip uninstall")
    env = dict(os.environ)
    env.setdefault("CMAKE_BUILD_PARALLEL_LEVEL", "2")
    env["PIP_DEFAULT_TIMEOUT"] = "15"
    cmd = [python, "-m", "pip", "install", "--disable-pip-version-check", "--no-input",
           "--timeout", "15", "--retries", "2",
           "--config-settings", f"build-dir={args.build_dir}",
           "--config-settings", "cmake.define.CMAKE_CXX_COMPILER_LAUNCHER=ccache",
           "--config-settings", "cmake.define.CMAKE_C_COMPILER_LAUNCHER=ccache",
           ]
    for name, value in (("CMAKE_CXX_COMPILER", args.cxx), ("CMAKE_C_COMPILER", args.cc)):
        if value:
            cmd += ["--config-settings", f"cmake.define.{name}={value}"]
    cmd.append(args.source)
    _, dt = run(cmd, 1200, env=env, what="pip install")
    print(f"pip install {args.source}: {dt:.1f} s")
    clean = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "MAGLOC_MODELS_DIR")}
    with tempfile.TemporaryDirectory() as cwd:
        r, dt = run([python, "-c", CHECK], 120, env=clean, what="import check", cwd=cwd)
        sys.stdout.write(r.stdout)
    print(f"import check: {dt:.1f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
