#!/usr/bin/env python3
"""Runs a reference set of magloc commands with two binaries and compares what they print.

    tools/compare_outputs.py BEFORE AFTER [--only NAME] [--keep DIR]

BEFORE and AFTER are `magloc` executables (e.g. the previous commit's build/bin/magloc, copied
aside, and the current one). Every command runs once with each, in its own empty folder, from
the repository root's data; the comparison covers the exit status, the --json document with
wall-time fields removed (VOLATILE_KEYS: figures of the machine, not of the run), and every
file the command wrote (byte for byte, JSON files also with those fields removed). Stderr is
not compared (progress bars). Exit 0 when every command matches, 1 otherwise, 2 on bad usage.

Used to show that a change which should not move any output (a refactor) does not. The set is
chosen to cross every module: simulated levitation in four configurations (lockstep), the
localization experiment, replay, calibration, error, the coil test and its analysis, and one
shard of the study.
"""
import argparse
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
DATA = os.path.join(ROOT, "data")

# Keys whose value is a figure of the machine the command ran on (wall time, deadlines,
# compute time, scheduling), removed at any depth before comparing.
VOLATILE_KEYS = re.compile(
    r"^(realtime_factor|wall_s|wall_time_s|elapsed_s|seconds|throughput.*|.*_per_wall_s|"
    r"worst_lateness_ms|measured_rate_hz|realtime|cycle_us|control_us|solves_per_s|.*_us|"
    r".*_per_second|solve_rate_hz)$")

LEV = ["sim", "levitate", "--lockstep", "--json"]
OPTOTRAK_LOG = "{data}/optotrak_errors5.lcmlog"
# Each command: a name and its steps, run in order in one folder (later steps read what the
# earlier ones wrote); the outputs of every step are compared.
COMMANDS = [
    ("levitate-optotrak", [LEV + ["--localizer", "optotrak", "--path", "circle",
                                  "--duration", "5"]]),
    ("levitate-alpha-beta", [LEV + ["--estimator", "alpha-beta", "--path", "circle",
                                    "--duration", "5"]]),
    ("levitate-future-calibrated", [LEV + ["--localizer", "maglev", "--sensor", "future",
                                           "--coil-model", "calibrated", "--path", "circle",
                                           "--duration", "5", "--alongside", "none"]]),
    ("levitate-hmc-alternation", [LEV + ["--localizer", "maglev", "--sensor", "hmc5983",
                                         "--alternation", "--allocation-rows", "6",
                                         "--coil-model", "calibrated", "--height-mm", "20",
                                         "--duration", "5", "--alongside", "none",
                                         "--path", "hold"]]),
    ("sim-localize", [["sim", "localize", "--frames", "200", "--json"]]),
    ("calibrate-error-replay", [
        ["calibrate", "--data", "optotrak", "--in", OPTOTRAK_LOG, "--out", "cal.yaml",
         "--injected", OPTOTRAK_LOG + ".injected.yaml", "--json"],
        ["error", "--data", "optotrak", "--in", OPTOTRAK_LOG, "--calibration", "cal.yaml",
         "--out", "error.csv", "--json"],
        ["replay", OPTOTRAK_LOG, "--fast", "--calibration", "cal.yaml", "--json"],
        ["replay", OPTOTRAK_LOG, "--fast", "--json"],
    ]),
    ("replay-velmex", [["replay", "{data}/velmex_errors5.lcmlog", "--fast", "--json"]]),
    ("coil-test", [
        ["coil-test", "--source", "sim", "--out", "coil.lcmlog", "--seed", "1",
         "--frames-per-step", "2", "--json"],
        ["coil-test", "--analyze", "coil.lcmlog", "--save-model", "model.yaml", "--json"],
    ]),
    ("study-shard", [["sim", "study", "--shard", "0/16", "--duration", "1", "--json"]]),
]


def strip(doc):
    if isinstance(doc, dict):
        return {k: strip(v) for k, v in doc.items() if not VOLATILE_KEYS.match(k)}
    if isinstance(doc, list):
        return [strip(v) for v in doc]
    return doc


def as_json(text):
    try:
        return strip(json.loads(text))
    except ValueError:
        return None


def run(binary, steps, folder):
    """(exit statuses, stdouts, {file: bytes}) of the steps run in `folder`."""
    statuses, outs = [], []
    for args in steps:
        args = [a.replace("{data}", DATA) for a in args]
        p = subprocess.run([binary] + args, cwd=folder, stdin=subprocess.DEVNULL,
                           stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                           timeout=1800)
        statuses.append(p.returncode)
        outs.append(p.stdout)
    files = {}
    for name in sorted(os.listdir(folder)):
        with open(os.path.join(folder, name), "rb") as f:
            files[name] = f.read()
    return statuses, outs, files


def compare(name, a, b):
    """The differences between two runs, as lines ([] when they match)."""
    diffs = []
    for i, (sa, sb, oa, ob) in enumerate(zip(a[0], b[0], a[1], b[1])):
        step = f"step {i + 1}: " if len(a[0]) > 1 else ""
        if sa != sb:
            diffs.append(f"{step}exit status {sa} -> {sb}")
        ja, jb = as_json(oa), as_json(ob)
        if ja is not None or jb is not None:
            if ja != jb:
                diffs.append(f"{step}stdout JSON differs: " + first_difference(ja, jb))
        elif oa != ob:
            diffs.append(f"{step}stdout differs")
    for f in sorted(set(a[2]) | set(b[2])):
        if f not in a[2] or f not in b[2]:
            diffs.append(f"file {f} only in {'after' if f not in a[2] else 'before'}")
        elif a[2][f] != b[2][f]:
            fa, fb = as_json(a[2][f].decode(errors="replace")), as_json(
                b[2][f].decode(errors="replace"))
            if fa is None or fa != fb:
                diffs.append(f"file {f} differs")
    return diffs


def first_difference(a, b, path="$"):
    if type(a) is not type(b):
        return f"{path}: {str(a)[:60]} -> {str(b)[:60]}"
    if isinstance(a, dict):
        for k in sorted(set(a) | set(b)):
            if k not in a or k not in b:
                return f"{path}.{k} only in {'after' if k not in a else 'before'}"
            if a[k] != b[k]:
                return first_difference(a[k], b[k], f"{path}.{k}")
    if isinstance(a, list):
        if len(a) != len(b):
            return f"{path}: {len(a)} -> {len(b)} items"
        for i, (x, y) in enumerate(zip(a, b)):
            if x != y:
                return first_difference(x, y, f"{path}[{i}]")
    return f"{path}: {str(a)[:60]} -> {str(b)[:60]}"


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("before")
    ap.add_argument("after")
    ap.add_argument("--only", action="append", help="run only this command (repeatable)")
    ap.add_argument("--keep", help="keep each run's folder under DIR")
    args = ap.parse_args()
    for b in (args.before, args.after):
        if not os.access(b, os.X_OK):
            print(f"compare_outputs: {b}: not an executable", file=sys.stderr)
            return 2
    names = [n for n, _ in COMMANDS]
    for n in args.only or []:
        if n not in names:
            print(f"compare_outputs: --only {n}: expected one of {', '.join(names)}",
                  file=sys.stderr)
            return 2
    base = args.keep or tempfile.mkdtemp(prefix="magloc-compare-")
    failed = 0
    for name, cmd in COMMANDS:
        if args.only and name not in args.only:
            continue
        runs = []
        for which, binary in (("before", args.before), ("after", args.after)):
            folder = os.path.join(base, name, which)
            os.makedirs(folder, exist_ok=True)
            runs.append(run(os.path.abspath(binary), cmd, folder))
        diffs = compare(name, runs[0], runs[1])
        status = "same" if not diffs else "DIFFERENT"
        codes = ",".join(str(c) for c in runs[1][0])
        print(f"{name:28s} exit {codes:8s} {status}", flush=True)
        for d in diffs:
            print(f"    {d}")
        failed += bool(diffs)
    if not args.keep:
        shutil.rmtree(base, ignore_errors=True)
    total = len(args.only) if args.only else len(COMMANDS)
    print(f"compare_outputs: {total - failed} of {total} commands give the same output")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
