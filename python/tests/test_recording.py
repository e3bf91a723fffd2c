"""A recording written by `magloc record` read back with magloc.Recording: the same frames,
currents and truth as `magloc export` writes to CSV, the live estimates, and the Python
localizer on the recorded frames agreeing with the recorded estimates and the truth."""
import csv
import os
import subprocess

import numpy as np
import pytest

import magloc


@pytest.fixture(scope="module")
def recorded(tmp_path_factory, magloc_bin):
    d = tmp_path_factory.mktemp("rec")
    log, table = d / "run.lcmlog", d / "run.csv"
    subprocess.run([magloc_bin, "record", "--source", "sim", "--path", "optotrak",
                    "--duration", "1", "--currents", "wander", "--coil-error", "none",
                    "--localizer", "maglev",
                    "--seed", "3", "--out", str(log)], check=True, capture_output=True,
                   timeout=120)
    subprocess.run([magloc_bin, "export", str(log), "--csv", str(table)], check=True,
                   capture_output=True, timeout=120)
    with open(table) as f:
        rows = list(csv.DictReader(f))
    return magloc.Recording.open(str(log)), rows


def _col(rows, name):
    return np.array([float(r[name]) if r[name] != "" else np.nan for r in rows])


def test_channels_as_arrays(recorded):
    rec, rows = recorded
    n = len(rec)
    assert n == len(rows) and n > 100  # about 160 frames in one simulated second
    assert rec.frames.shape == (n, 16, 3)
    assert rec.utime.shape == rec.utime_sample.shape == (n,)
    assert np.all(np.diff(rec.utime_sample) > 0)
    assert rec.currents is not None and rec.currents.shape == (n, 27)
    assert rec.truth is not None and rec.truth["valid"].all()
    assert rec.report["complete"]
    assert "MAGLOC_POSE_MAGLEV" in rec.poses
    assert rec.poses["MAGLOC_POSE_MAGLEV"]["position"].shape[1] == 3


def test_same_numbers_as_magloc_export(recorded):
    rec, rows = recorded
    # Frames in gauss in the CSV, tesla here (6 significant digits in the CSV).
    for s, a in ((0, "x"), (7, "y"), (15, "z")):
        ref = _col(rows, f"b{s}{a}_gauss") * 1e-4
        got = rec.frames[:, s, "xyz".index(a)]
        np.testing.assert_allclose(got, ref, rtol=1e-5, atol=1e-12)
    np.testing.assert_allclose(rec.currents[:, 5], _col(rows, "i5_A"), rtol=1e-5, atol=1e-9)
    np.testing.assert_allclose(rec.truth["position"][:, 2] * 1e3, _col(rows, "truth_z_mm"),
                               atol=1e-4)
    np.testing.assert_array_equal(rec.sequence, _col(rows, "sequence"))


def test_python_localizer_on_recorded_frames(recorded, rig):
    rec, _ = recorded
    est = magloc.Localizer(rig, algo="maglev", sensor="hmc5983").localize(
        rec.frames, currents=rec.currents)
    err = np.linalg.norm(est["position"] - rec.truth["position"], axis=1)
    assert np.mean(est["status"] == "ok") > 0.9
    assert np.median(err) < 2e-3
    live = rec.poses["MAGLOC_POSE_MAGLEV"]
    by_time = dict(zip(live["utime_sample"], live["position"]))
    common = [k for k, t in enumerate(rec.utime_sample) if t in by_time]
    assert len(common) > 0.9 * len(rec)
    live_err = np.linalg.norm(np.array([by_time[rec.utime_sample[k]] for k in common]) -
                              rec.truth["position"][common], axis=1)
    # Same algorithm on the same frames: the same accuracy as the live estimates.
    assert np.median(err[common]) < 2 * np.median(live_err) + 1e-4


def test_calibration_apply_matches_the_cli(tmp_path, magloc_bin):
    # The shipped log's array errors: the calibration `magloc calibrate` fits, applied in Python
    # to the log's raw frames, localizes about as well as the CLI's held-out validation says
    # (0.3 mm against 4 mm uncalibrated).
    log = os.path.join(os.path.dirname(__file__), "..", "..", "data", "optotrak_errors5.lcmlog")
    cal_path = str(tmp_path / "cal.yaml")
    r = subprocess.run([magloc_bin, "calibrate", "--data", "optotrak", "--in", log, "--out",
                        cal_path], stdin=subprocess.DEVNULL, capture_output=True, text=True,
                       timeout=300)
    assert r.returncode == 0, r.stderr
    cal = magloc.Calibration.load(cal_path)
    assert cal.num_sensors == 16
    rec = magloc.Recording.open(log)
    rig = magloc.Rig.load()
    B = cal.apply(rec.frames)
    assert B.shape == rec.frames.shape and np.isfinite(B).mean() > 0.99
    truth = rec.truth["position"]
    raw = magloc.Localizer(rig, algo="dipole", sensor="hmc5983").localize(rec.frames)
    fixed = magloc.Localizer(cal.rig(rig), algo="dipole", sensor="hmc5983").localize(B)
    e_raw = np.nanmedian(np.linalg.norm(raw["position"] - truth, axis=1))
    e_cal = np.nanmedian(np.linalg.norm(fixed["position"] - truth, axis=1))
    assert e_cal < 0.5e-3 < e_raw, (e_cal, e_raw)
    with pytest.raises(ValueError, match="Calibration.load"):
        magloc.Calibration.load(log)
    with pytest.raises(ValueError, match="sensors"):
        cal.apply(rec.frames[:, :8])
