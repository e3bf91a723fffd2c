#!/usr/bin/env python3
"""Makes (once) a venv the Python suites run in: this interpreter's packages (Debian's numpy,
scipy, pytest) plus the requirements file from PyPI (the magpylib suites), or with --plain a
venv of the requirements alone (the current numpy from PyPI: where users are). Reused while the
stamp (the requirements' text) matches; rebuilt when they change. PyPI unreachable: fails within
about a minute with a message saying so (pip timeouts), never hangs."""
import argparse
import os
import shutil
import subprocess
import sys
import time


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--venv", required=True)
    ap.add_argument("--requirements", required=True)
    ap.add_argument("--plain", action="store_true",
                    help="no system site packages: everything from the requirements")
    args = ap.parse_args()
    wanted = open(args.requirements).read()
    stamp = os.path.join(args.venv, "magloc-requirements.txt")
    python = os.path.join(args.venv, "bin", "python")
    if os.path.exists(stamp) and open(stamp).read() == wanted and os.path.exists(python):
        print(f"test venv {args.venv}: up to date")
        return 0
    t0 = time.monotonic()
    shutil.rmtree(args.venv, ignore_errors=True)
    venv = [sys.executable, "-m", "venv"] + ([] if args.plain else ["--system-site-packages"])
    subprocess.run(venv + [args.venv], check=True)
    cmd = [python, "-m", "pip", "install", "--disable-pip-version-check", "--no-input",
           "--timeout", "15", "--retries", "2", "-r", args.requirements]
    try:
        r = subprocess.run(cmd, capture_output=True, text=True, timeout=420)
    except subprocess.TimeoutExpired:
        print(f"test venv: pip install did not finish in 420 s: {' '.join(cmd)}")
        return 1
    if r.returncode != 0:
        sys.stdout.write(r.stdout[-4000:] + r.stderr[-4000:])
        print("test venv: could not install the test requirements "
              f"({args.requirements}) from PyPI. Is PyPI reachable? The suites in this venv need it.")
        return 1
    with open(stamp, "w") as f:
        f.write(wanted)
    print(f"test venv {args.venv}: made in {time.monotonic() - t0:.1f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
