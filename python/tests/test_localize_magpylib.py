"""Localization of readings made by magpylib (not by magloc's own simulator): the magnet as a
magpylib Cylinder, the coils as magpylib current loops, the sensors at the rig's positions and
axes. The dipole and maglev localizers find the magnet to well under a millimetre."""
import magpylib
import numpy as np
import pytest

import magloc
from test_fields_magpylib import MU0_RATIO, _magpylib_coil, _rotation_z_to


def _magpylib_readings(rig, positions, directions):
    d = rig.to_dict()["magnet"]
    out = np.empty((len(positions), 16, 3))
    for k, (p, u) in enumerate(zip(positions, directions)):
        magnet = magpylib.magnet.Cylinder(polarization=(0, 0, d["remanence_T"]),
                                          dimension=(d["diameter_m"], d["length_m"]),
                                          position=p, orientation=_rotation_z_to(u))
        out[k] = np.einsum("sab,sb->sa", rig.sensor_axes, magnet.getB(rig.sensor_positions))
    return out


@pytest.fixture(scope="module")
def poses():
    rig = magloc.Rig.load()
    return magloc.simulate.hand_trajectory(rig, 60, dt=0.02, seed=4)


def test_dipole_on_magpylib_readings(rig, poses, rng):
    p, u = poses
    B = _magpylib_readings(rig, p, u)
    # Same readings as magloc's own simulator (both exact cylinders).
    np.testing.assert_allclose(B, magloc.simulate.readings(rig, p, u), rtol=0,
                               atol=1e-10 * np.abs(B).max())
    B_noisy = B + rng.normal(scale=1e-7, size=B.shape)  # 1 mG noise floor
    est = magloc.Localizer(rig, algo="dipole", sensor="future").localize(B_noisy)
    assert np.mean(est["status"] == "ok") > 0.95
    err = np.linalg.norm(est["position"] - p, axis=1)
    assert np.median(err) < 0.3e-3 and err.max() < 1e-3
    cos = np.clip(np.sum(est["direction"] * u, axis=1), -1, 1)
    assert np.degrees(np.arccos(cos)).max() < 2.0


def test_maglev_on_magpylib_readings_with_coils(rig, poses, rng):
    p, u = poses
    n = len(p)
    # The coils' gain matrix from magpylib loops (coarse quadrature: ~1e-6 at the sensors).
    G = np.empty((48, 27))
    for i in range(27):
        b = _magpylib_coil(rig, i, 1.0, 8, 10).getB(rig.sensor_positions) * MU0_RATIO
        G[:, i] = np.einsum("sab,sb->sa", rig.sensor_axes, b).reshape(-1)
    I = rng.uniform(-2, 2, (n, 27))
    B = _magpylib_readings(rig, p, u).reshape(n, 48) + I @ G.T
    est = magloc.Localizer(rig, algo="maglev", sensor="future").localize(B, currents=I)
    err = np.linalg.norm(est["position"] - p, axis=1)
    assert np.mean(est["status"] == "ok") > 0.95
    assert np.median(err) < 0.3e-3 and err.max() < 1e-3
