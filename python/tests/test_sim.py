"""magloc.sim.levitate: the same library and report as `magloc sim levitate --lockstep --json`."""
import json
import os
import subprocess

import pytest

import magloc

# Figures of the machine, not of the run (the lockstep clock is simulated; these are wall time).
WALL = {"realtime_factor", "deadlines", "realtime"}


def strip(doc):
    return {k: v for k, v in doc.items() if k not in WALL}


def cli(*args):
    exe = os.environ.get("MAGLOC_BIN")
    if not exe:
        pytest.skip("MAGLOC_BIN not set (ctest sets it)")
    p = subprocess.run([exe, "sim", "levitate", "--lockstep", "--json", *args],
                       stdin=subprocess.DEVNULL, capture_output=True, text=True, timeout=300)
    return p.returncode, json.loads(p.stdout)


def test_levitate_reproduces_the_cli():
    options = dict(localizer="maglev", sensor="future", alongside="none", path="circle",
                   duration=1.5, coil_model_error="none")
    rc, expected = cli("--localizer", "maglev", "--sensor", "future", "--alongside", "none",
                       "--path", "circle", "--duration", "1.5", "--coil-model-error", "none",
                       "--seed", "3")
    assert rc == 0
    got = magloc.sim.levitate(magloc.Rig.load(), seed=3, **options)
    assert got["stable"] is True
    assert got["tracking_error_mm"]["count"] > 0
    assert strip(got) == strip(expected)


def test_levitate_seed_matters():
    rig = magloc.Rig.load()
    a = magloc.sim.levitate(rig, seed=1, duration=0.6)
    b = magloc.sim.levitate(rig, seed=2, duration=0.6)
    assert a["tracking_error_mm"]["rms"] != b["tracking_error_mm"]["rms"]


def test_levitate_refuses_unknown_and_bad_options():
    rig = magloc.Rig.load()
    with pytest.raises(ValueError, match="unknown option 'nosie'"):
        magloc.sim.levitate(rig, nosie=0.1)
    with pytest.raises(ValueError, match="needs --allocation-rows 6"):
        magloc.sim.levitate(rig, allocation_rows=5, field_along_axis_mT=1.0)
    with pytest.raises(TypeError, match="duration"):
        magloc.sim.levitate(rig, duration="long")
