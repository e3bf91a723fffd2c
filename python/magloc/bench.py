"""python3 -m magloc.bench: solves per second of Localizer.localize on 10,000 frames, beside
the C++ figure (`magloc bench localize`, run in the same process tree, same machine, same
minute) and a scipy reference (least_squares, analytic Jacobian) on the same frames.

Frames: the hand trajectory of `magloc bench localize` (2 ms apart, the 'future' sensor's
noise), warm-started frame to frame; maglev frames carry random +-4 A coil currents. Rates are
per CPU second of the solving thread (what one free core does on a shared machine) and per
wall-clock second.

    python3 -m magloc.bench [--frames 10000] [--scipy-frames N] [--magloc PATH] [--json]
"""
import argparse
import json
import os
import shutil
import subprocess
import sys
import time

import numpy as np

import magloc

MU0_OVER_4PI = 1e-7


def find_magloc_binary(explicit=None):
    """The magloc executable: --magloc, $MAGLOC_BIN, the build tree this module came from,
    then PATH."""
    here = os.path.dirname(os.path.abspath(__file__))
    for c in (explicit, os.environ.get("MAGLOC_BIN"),
              os.path.join(here, "..", "..", "bin", "magloc"), shutil.which("magloc")):
        if c and os.path.isfile(c) and os.access(c, os.X_OK):
            return os.path.abspath(c)
    return None


def cpp_bench(binary, seconds):
    out = subprocess.run([binary, "bench", "localize", "--json", "--seconds", str(seconds)],
                         capture_output=True, text=True, timeout=300, check=True).stdout
    rows = json.loads(out)["results"]
    return {r["algo"]: r for r in rows if r["start"] == "warm"}


def timed(f):
    w0, c0 = time.perf_counter(), time.thread_time()
    r = f()
    return r, time.perf_counter() - w0, time.thread_time() - c0


class ScipyDipoleFit:
    """The reference: a dipole fit with scipy.optimize.least_squares (MINPACK LM) and an
    analytic Jacobian, as the public Python magnet-tracking codes do it. Unknowns: position (m)
    and the direction's polar angles (theta, phi); residuals in gauss."""

    def __init__(self, rig):
        from scipy.optimize import least_squares
        self.least_squares = least_squares
        self.x_s = rig.sensor_positions
        self.A = rig.sensor_axes
        self.M = rig.magnet_moment

    def _model(self, q, with_jac):
        p, th, ph = q[:3], q[3], q[4]
        st, ct, sp, cp = np.sin(th), np.cos(th), np.sin(ph), np.cos(ph)
        u = np.array([st * cp, st * sp, ct])
        m = self.M * u
        P = self.x_s - p
        R2 = np.einsum("si,si->s", P, P)
        R = np.sqrt(R2)
        iR3, iR5 = 1 / (R2 * R), 1 / (R2 * R2 * R)
        mP = P @ m
        B = MU0_OVER_4PI * (3 * (mP * iR5)[:, None] * P - m[None, :] * iR3[:, None])
        y = np.einsum("sab,sb->sa", self.A, B).reshape(-1) * 1e4
        if not with_jac:
            return y
        eye = np.eye(3)
        # dB/dx (field point): k [3/R^5 (P m^T + (m.P) I + m P^T) - 15 (m.P)/R^7 P P^T]
        PmT = P[:, :, None] * m[None, None, :]
        G = MU0_OVER_4PI * (3 * iR5[:, None, None] * (PmT + mP[:, None, None] * eye +
                                                      PmT.transpose(0, 2, 1))
                            - 15 * (mP * iR5 / R2)[:, None, None] * P[:, :, None] * P[:, None, :])
        dBdm = MU0_OVER_4PI * (3 * iR5[:, None, None] * P[:, :, None] * P[:, None, :] -
                               iR3[:, None, None] * eye)
        du = np.array([[ct * cp, -st * sp], [ct * sp, st * cp], [-st, 0.0]])
        J = np.concatenate([-G, self.M * dBdm @ du], axis=2)  # (S, 3, 5)
        return y, np.einsum("sab,sbk->sak", self.A, J).reshape(-1, 5) * 1e4

    def fit(self, B, start_position, start_direction):
        u0 = start_direction / np.linalg.norm(start_direction)
        q = np.r_[start_position, np.arccos(np.clip(u0[2], -1, 1)), np.arctan2(u0[1], u0[0])]
        positions, directions = [], []
        for k in range(B.shape[0]):
            bk = B[k].reshape(-1) * 1e4
            r = self.least_squares(lambda x: self._model(x, False) - bk, q,
                                   jac=lambda x: self._model(x, True)[1], method="lm",
                                   x_scale="jac")
            q = r.x
            st = np.sin(q[3])
            positions.append(q[:3].copy())
            directions.append([st * np.cos(q[4]), st * np.sin(q[4]), np.cos(q[3])])
        return np.array(positions), np.array(directions)


def main(argv=None):
    ap = argparse.ArgumentParser(prog="python3 -m magloc.bench", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--frames", type=int, default=10000, help="frames per case (default 10000)")
    ap.add_argument("--scipy-frames", type=int, default=None,
                    help="frames for the scipy reference (default: all of them)")
    ap.add_argument("--repeats", type=int, default=3, help="best of this many passes")
    ap.add_argument("--cpp-seconds", type=float, default=1.0, help="`--seconds` of the C++ bench")
    ap.add_argument("--magloc", default=None, help="the magloc binary (default: found)")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--json", action="store_true", help="print JSON")
    args = ap.parse_args(argv)
    if args.frames < 2:
        ap.error("--frames: must be >= 2")
    n_scipy = args.frames if args.scipy_frames is None else min(args.scipy_frames, args.frames)

    rig = magloc.Rig.load()
    p, u = magloc.simulate.hand_trajectory(rig, args.frames, dt=0.002, seed=args.seed)
    I = np.random.default_rng(args.seed).uniform(-4, 4, (args.frames, rig.num_coils))
    B_off = magloc.simulate.readings(rig, p, u, sensor="future", seed=args.seed)
    B_on = magloc.simulate.readings(rig, p, u, sensor="future", seed=args.seed, currents=I)

    result = {"frames": args.frames, "rig": rig.name, "python": {}, "cpp": {}, "ratio": {}}
    for algo, B, cur in (("dipole", B_off, None), ("maglev", B_on, I)):
        best = None
        for _ in range(args.repeats):
            loc = magloc.Localizer(rig, algo=algo, sensor="future")
            est, wall, cpu = timed(lambda: loc.localize(B, currents=cur))
            if best is None or cpu < best[2]:
                best = (est, wall, cpu)
        est, wall, cpu = best
        err = np.linalg.norm(est["position"] - p, axis=1)
        result["python"][algo] = {
            "solves_per_second": args.frames / wall, "solves_per_cpu_second": args.frames / cpu,
            "good_fraction": float(np.mean(est["status"] == "ok")),
            "median_error_mm": 1e3 * float(np.median(err))}

    binary = find_magloc_binary(args.magloc)
    if binary:
        rows = cpp_bench(binary, args.cpp_seconds)
        for algo in ("dipole", "maglev"):
            result["cpp"][algo] = {k: rows[algo][k] for k in
                                   ("solves_per_second", "solves_per_cpu_second", "good_fraction")}
            result["ratio"][f"{algo}_python_over_cpp"] = (
                result["python"][algo]["solves_per_cpu_second"] /
                rows[algo]["solves_per_cpu_second"])
        result["cpp"]["binary"] = binary
    else:
        result["cpp"]["binary"] = None

    try:
        ref = ScipyDipoleFit(rig)
    except ImportError:
        ref = None
    if ref is not None and n_scipy > 0:
        (sp, su), wall, cpu = timed(lambda: ref.fit(B_off[:n_scipy], p[0] + [0.002, 0, 0], u[0]))
        err = np.linalg.norm(sp - p[:n_scipy], axis=1)
        result["scipy"] = {"frames": n_scipy, "solves_per_second": n_scipy / wall,
                           "solves_per_cpu_second": n_scipy / cpu,
                           "median_error_mm": 1e3 * float(np.median(err))}
        result["ratio"]["dipole_python_over_scipy"] = (
            result["python"]["dipole"]["solves_per_cpu_second"] / (n_scipy / cpu))

    if args.json:
        print(json.dumps(result, indent=2))
        return 0
    print(f"magloc.bench: {args.frames} frames, rig {rig.name}, hand trajectory, future sensor, "
          "warm start; rates per CPU second of the solving thread (wall clock in brackets)")
    for algo in ("dipole", "maglev"):
        py = result["python"][algo]
        line = (f"  {algo:<7} Localizer.localize {py['solves_per_cpu_second']:>9.0f}/s "
                f"({py['solves_per_second']:.0f}/s)  median error {py['median_error_mm']:.3f} mm")
        if algo in result["cpp"]:
            c = result["cpp"][algo]
            line += (f" | C++ bench localize {c['solves_per_cpu_second']:.0f}/s "
                     f"({c['solves_per_second']:.0f}/s) | python/C++ "
                     f"{100 * result['ratio'][algo + '_python_over_cpp']:.0f} %")
        print(line)
    if not binary:
        print("  C++ figure: magloc binary not found (pass --magloc PATH or set MAGLOC_BIN)")
    if "scipy" in result:
        s = result["scipy"]
        print(f"  scipy least_squares dipole fit (analytic Jacobian), {s['frames']} frames: "
              f"{s['solves_per_cpu_second']:.0f}/s ({s['solves_per_second']:.0f}/s), median "
              f"error {s['median_error_mm']:.3f} mm | magloc/scipy "
              f"{result['ratio']['dipole_python_over_scipy']:.0f}x")
    return 0


if __name__ == "__main__":
    sys.exit(main())
