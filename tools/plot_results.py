#!/usr/bin/env python3
"""Plots of magloc results for people who would rather look.

Reads the CSV/JSON that the magloc subcommands write and saves PNGs (matplotlib, Agg backend;
on Debian the system python3 with python3-matplotlib from tools/install-deps.sh).

  plot_results.py xy ERROR_CSV [--out xy.png] [--max 2000]
      Estimated vs actual XY (Figure 4-8) from `magloc error ... --out error.csv`.
  plot_results.py error-vs-position ERROR_CSV [--out err_pos.png]
      Position error against the true position (Figure 4-6).
  plot_results.py calibration CALIBRATE_JSON [--out cal.png]
      Before/after bars (Table 4-8) from `magloc calibrate --json`.
  plot_results.py noise-sweep LOCALIZE_JSON... [--out noise.png]
      Error bars per noise level (Figures 4-4/4-5) from several `magloc sim localize --json`.
  plot_results.py coil-trace TRACE_CSV [--out trace.png]
      Coil model validation traces (Figure 4-10) from `magloc coil-test ... --trace-csv`.
  plot_results.py coil-errors COILTEST_JSON [--out coil.png]
      Relative error of the coil models (Table 4-11) from `magloc coil-test --json`.
"""
import argparse
import csv
import json
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402


def read_csv(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def col(rows, name, cast=float):
    out = []
    for r in rows:
        v = r.get(name, "")
        out.append(cast(v) if v != "" else float("nan"))
    return out


def plot_xy(args):
    rows = read_csv(args.input[0])[: args.max]
    fig, ax = plt.subplots(figsize=(6, 6))
    ax.plot(col(rows, "truth_x_mm"), col(rows, "truth_y_mm"), ".", ms=2, label="actual (tracker)")
    ax.plot(col(rows, "est_x_mm"), col(rows, "est_y_mm"), ".", ms=2, label="estimated")
    ax.set_xlabel("x (mm)")
    ax.set_ylabel("y (mm)")
    ax.set_aspect("equal")
    ax.legend()
    ax.set_title(f"Estimated vs actual position ({len(rows)} frames)")
    return fig


def plot_error_vs_position(args):
    rows = read_csv(args.input[0])
    fig, ax = plt.subplots(figsize=(7, 6))
    sc = ax.scatter(col(rows, "truth_x_mm"), col(rows, "truth_y_mm"), c=col(rows, "position_error_mm"), s=6,
                    cmap="viridis")
    fig.colorbar(sc, ax=ax, label="position error (mm)")
    ax.set_xlabel("x (mm)")
    ax.set_ylabel("y (mm)")
    ax.set_aspect("equal")
    ax.set_title("Position error against position")
    return fig


def plot_calibration(args):
    j = json.load(open(args.input[0]))
    fig, axes = plt.subplots(1, 2, figsize=(8, 4))
    for ax, key, unit in zip(axes, ["position_error_mm", "orientation_error_rad"], ["mm", "rad"]):
        vals = [j["before"][key], j["after"][key]]
        ax.bar(["before", "after"], vals, color=["tab:red", "tab:green"])
        for i, v in enumerate(vals):
            ax.text(i, v, f"{v:.3g}", ha="center", va="bottom")
        ax.set_ylabel(f"{key.replace('_', ' ')}")
    fig.suptitle("Effect of calibration on held-out frames (Table 4-8)")
    return fig


def plot_noise_sweep(args):
    pts = []
    for p in args.input:
        j = json.load(open(p))
        pe = j["position_error_mm"]
        oe = j["orientation_error_rad"]
        pe = pe["mean"] if isinstance(pe, dict) else pe
        oe = oe["mean"] if isinstance(oe, dict) else oe
        pts.append((100.0 * float(j.get("noise", 0.0)), pe, oe))
    pts.sort()
    labels = [f"{n:g}%" for n, _, _ in pts]
    fig, axes = plt.subplots(1, 2, figsize=(9, 4))
    axes[0].bar(labels, [p for _, p, _ in pts])
    axes[0].set_ylabel("mean position error (mm)")
    axes[1].bar(labels, [o for _, _, o in pts], color="tab:orange")
    axes[1].set_ylabel("mean orientation error (rad)")
    for ax in axes:
        ax.set_xlabel("sensor noise")
    fig.suptitle("Localization error against sensor noise (Figures 4-4/4-5)")
    return fig


def plot_coil_trace(args):
    rows = read_csv(args.input[0])
    fig, axes = plt.subplots(2, 1, figsize=(11, 6), sharex=False)
    for ax, magnet in zip(axes, ["0", "1"]):
        sel = [r for r in rows if r["magnet"] == magnet]
        x = list(range(len(sel)))
        meas = [m if r["valid"] == "1" else float("nan") for m, r in zip(col(sel, "measured_gauss"), sel)]
        ax.plot(x, meas, "k.", ms=3, label="measured (saturated steps left out)")
        ax.plot(x, col(sel, "physical_gauss"), "-", lw=0.8, label="physical model")
        ax.plot(x, col(sel, "empirical_gauss"), "-", lw=0.8, label="empirical model")
        ax.set_ylabel("field (G)")
        ax.set_title("with magnet" if magnet == "1" else "no magnet")
        ax.legend(loc="upper right", fontsize=8)
    axes[-1].set_xlabel("step (single coils, then pairs)")
    fig.suptitle("Coil model validation (Figure 4-10)")
    fig.tight_layout()
    return fig


def plot_coil_errors(args):
    j = json.load(open(args.input[0]))
    rel = j["relative_error"]
    fig, ax = plt.subplots(figsize=(7, 4))
    groups = ["without_magnet", "with_magnet"]
    w = 0.35
    for k, model in enumerate(["physical", "empirical"]):
        vals = [rel[model][g]["overall"] for g in groups]
        ax.bar([i + k * w for i in range(2)], vals, w, label=model)
    ax.set_xticks([i + w / 2 for i in range(2)])
    ax.set_xticklabels(["no magnet", "with magnet"])
    ax.set_yscale("log")
    ax.axhline(1e-4, color="gray", ls="--", lw=0.8, label="1e-4 target")
    ax.set_ylabel("relative error")
    ax.legend()
    ax.set_title("Relative error of the coil models (Table 4-11)")
    return fig


def main(argv):
    kinds = {
        "xy": plot_xy,
        "error-vs-position": plot_error_vs_position,
        "calibration": plot_calibration,
        "noise-sweep": plot_noise_sweep,
        "coil-trace": plot_coil_trace,
        "coil-errors": plot_coil_errors,
    }
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("kind", choices=sorted(kinds))
    p.add_argument("input", nargs="+")
    p.add_argument("--out", default=None)
    p.add_argument("--max", type=int, default=2000)
    args = p.parse_args(argv)
    try:
        fig = kinds[args.kind](args)
    except (OSError, KeyError, ValueError, json.JSONDecodeError) as e:
        print(f"plot_results.py {args.kind}: {args.input[0]}: {e}", file=sys.stderr)
        return 2
    out = args.out or f"{args.kind}.png"
    fig.savefig(out, dpi=120)
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
